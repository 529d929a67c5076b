//! Per-step metrics as CSV, appended a frame at a time ([`AppendLog`]): the file always ends
//! with a whole row, and after a kill it holds every step up to the last committed frame.
use crate::atomic::{AppendLog, OutputError};
use std::path::Path;
use tflip_sim::StepMetrics;

pub struct MetricsCsv {
    log: AppendLog,
}

/// The header line; `stages` names the per-stage time columns.
pub fn header(stages: &[&str]) -> String {
    let mut header = String::from(
        "step,time_s,particles,fluid_cells,div_before_max,div_before_sum,div_max,div_sum,solver_iterations,solver_residual,kinetic_energy_j",
    );
    for s in stages {
        header.push_str(&format!(",t_{}_s", s.replace('-', "_")));
    }
    header
}

impl MetricsCsv {
    /// Create the file and write the header.
    pub fn create(path: &Path, stages: &[&str]) -> Result<Self, OutputError> {
        Ok(MetricsCsv { log: AppendLog::create(path, &header(stages))? })
    }
    /// Continue a file at `len` committed bytes (see [`MetricsCsv::committed`]).
    pub fn resume(path: &Path, len: u64) -> Result<Self, OutputError> {
        Ok(MetricsCsv { log: AppendLog::reopen_at(path, len)? })
    }
    /// Buffer one row; it reaches the file at the next [`MetricsCsv::flush`].
    pub fn row(&mut self, m: &StepMetrics) {
        let mut line = format!(
            "{},{:.6},{},{},{:e},{:e},{:e},{:e},{},{:e},{:e}",
            m.step,
            m.time,
            m.particles,
            m.fluid_cells,
            m.div_before_max,
            m.div_before_sum,
            m.div_max,
            m.div_sum,
            m.solver_iterations,
            m.solver_residual,
            m.kinetic_energy
        );
        for t in &m.stage_seconds {
            line.push_str(&format!(",{t:.6}"));
        }
        self.log.push(&line);
    }
    /// Append the buffered rows (once per frame).
    pub fn flush(&mut self) -> Result<(), OutputError> {
        self.log.commit()
    }
    pub fn committed(&self) -> u64 {
        self.log.committed()
    }
}
