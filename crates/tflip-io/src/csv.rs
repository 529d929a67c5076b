//! Per-step metrics as CSV.
use std::io::Write;
use std::path::Path;
use tflip_sim::StepMetrics;

pub struct MetricsCsv {
    out: std::io::BufWriter<std::fs::File>,
}

impl MetricsCsv {
    /// Create the file and write the header; `stages` names the per-stage time columns.
    pub fn create(path: &Path, stages: &[&str]) -> Result<Self, String> {
        let f = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut out = std::io::BufWriter::new(f);
        let mut header = String::from(
            "step,time_s,particles,fluid_cells,div_before_max,div_before_sum,div_max,div_sum,solver_iterations,solver_residual,kinetic_energy_j",
        );
        for s in stages {
            header.push_str(&format!(",t_{}_s", s.replace('-', "_")));
        }
        writeln!(out, "{header}").map_err(|e| e.to_string())?;
        Ok(MetricsCsv { out })
    }
    pub fn row(&mut self, m: &StepMetrics) -> Result<(), String> {
        let mut line = format!(
            "{},{:.6},{},{},{:e},{:e},{:e},{:e},{},{:e},{:e}",
            m.step, m.time, m.particles, m.fluid_cells, m.div_before_max, m.div_before_sum, m.div_max, m.div_sum, m.solver_iterations,
            m.solver_residual, m.kinetic_energy
        );
        for t in &m.stage_seconds {
            line.push_str(&format!(",{t:.6}"));
        }
        writeln!(self.out, "{line}").map_err(|e| e.to_string())
    }
    pub fn flush(&mut self) -> Result<(), String> {
        self.out.flush().map_err(|e| e.to_string())
    }
}
