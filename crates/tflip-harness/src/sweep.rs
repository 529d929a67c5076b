//! What accuracy costs in time: a scene run under method × solver × tolerance × resolution,
//! each timed per step and scored by the divergence it leaves, its pressure's distance from
//! a direct LU solve of the same systems, and the volume drift: the liquid volume the
//! particles stand for (`particles::liquid_volume`, rest density capped per cell) against the
//! start; the drift of the fluid-cell count is kept beside it (it grows as a body spreads).
use crate::plot::Series;
use std::fmt::Write;
use std::sync::Arc;
use std::time::Instant;
use tflip_linsolve::{ReferenceChecked, SolverKind, SolverParams};
use tflip_ops::Method;
use tflip_scene::Scene;

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SweepPoint {
    pub method: Method,
    pub solver: SolverKind,
    pub tolerance: f64,
    pub scale: f64,
    pub cells: usize,
    /// `None` when a solve failed (the message is in `error`).
    pub seconds_per_step: Option<f64>,
    pub max_div: f64,
    pub pressure_distance: f64,
    /// Relative change of [`tflip_sim::particles::liquid_volume`] over the run.
    pub volume_drift: f64,
    /// Relative change of the number of fluid cells (not a volume: it grows as a body spreads).
    #[serde(default)]
    pub cell_drift: f64,
    pub iterations: f64,
    pub error: Option<String>,
}

pub struct SweepSpec {
    pub methods: Vec<Method>,
    pub solvers: Vec<SolverKind>,
    pub tolerances: Vec<f64>,
    pub scales: Vec<f64>,
    pub steps: usize,
    /// Run only this shard's configurations (in the nested order scale, method, solver,
    /// tolerance).
    pub shard: Option<crate::shard::Shard>,
}

pub fn sweep(scene: &Scene, spec: &SweepSpec, mut progress: impl FnMut(usize, usize)) -> Vec<SweepPoint> {
    let all = spec.methods.len() * spec.solvers.len() * spec.tolerances.len() * spec.scales.len();
    let total = (0..all).filter(|k| spec.shard.is_none_or(|s| s.keeps(*k))).count();
    let mut out = Vec::new();
    let mut k = 0;
    for &scale in &spec.scales {
        for &method in &spec.methods {
            for &solver in &spec.solvers {
                for &tolerance in &spec.tolerances {
                    k += 1;
                    if !spec.shard.is_none_or(|s| s.keeps(k - 1)) {
                        continue;
                    }
                    let mut s = scene.scaled(scale);
                    s.projection.method = method;
                    let checked = Arc::new(ReferenceChecked::new(solver.build(SolverParams { rel_tol: tolerance, max_iters: 5000 })));
                    let mut sim = tflip_scene::build_with_solver(s, Box::new(checked.clone()));
                    let cells = sim.state.classes.dims.num_cells();
                    let fluid0 = sim.state.fluid_cells() as f64;
                    let ppc = sim.scene.fluid.particles_per_cell;
                    let dims = sim.state.classes.dims;
                    let volume0 = tflip_sim::particles::liquid_volume(&dims, &sim.state.particles, ppc);
                    let (mut max_div, mut its, mut err) = (0.0f64, 0.0, None);
                    let t0 = Instant::now();
                    for _ in 0..spec.steps {
                        match sim.pipeline.step(&mut sim.state) {
                            Ok(m) => {
                                max_div = max_div.max(m.div_max);
                                its += m.solver_iterations as f64;
                            }
                            Err(e) => {
                                err = Some(e.to_string());
                                break;
                            }
                        }
                    }
                    // Charge the configuration its own time, not the reference LU solves.
                    let elapsed = t0.elapsed().as_secs_f64() - *checked.reference_seconds.lock().unwrap();
                    let d = checked.take();
                    out.push(SweepPoint {
                        method,
                        solver,
                        tolerance,
                        scale,
                        cells,
                        seconds_per_step: err.is_none().then(|| elapsed / spec.steps as f64),
                        max_div,
                        pressure_distance: d.iter().copied().fold(0.0, f64::max),
                        volume_drift: tflip_sim::particles::liquid_volume(&dims, &sim.state.particles, ppc) / volume0 - 1.0,
                        cell_drift: sim.state.fluid_cells() as f64 / fluid0 - 1.0,
                        iterations: its / spec.steps as f64,
                        error: err,
                    });
                    progress(out.len(), total);
                }
            }
        }
    }
    out
}

pub fn markdown(points: &[SweepPoint], scene: &str, steps: usize) -> String {
    let mut s = format!(
        "Sweep of `{scene}`, {steps} steps per configuration; s/step excludes the reference LU solves.\n\n\
         | scale | cells | method | solver | tolerance | s/step | max abs(div) | pressure vs LU (max rel.) | volume drift | fluid-cell drift | mean iterations |\n|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for p in points {
        let t = p.seconds_per_step.map_or_else(|| format!("failed: {}", p.error.as_deref().unwrap_or("")), |t| format!("{t:.4}"));
        writeln!(
            s,
            "| {} | {} | {} | {} | {:.0e} | {t} | {:.2e} | {:.2e} | {:+.2}% | {:+.2}% | {:.1} |",
            p.scale,
            p.cells,
            p.method,
            p.solver.name(),
            p.tolerance,
            p.max_div,
            p.pressure_distance,
            100.0 * p.volume_drift,
            100.0 * p.cell_drift,
            p.iterations
        )
        .unwrap();
    }
    s
}

/// Series for the Pareto plot: one per method, (s/step, pressure distance from LU).
pub fn pareto_series(points: &[SweepPoint]) -> Vec<Series> {
    let mut methods: Vec<Method> = points.iter().map(|p| p.method).collect();
    methods.dedup();
    methods.sort_by_key(|m| m.name());
    methods.dedup();
    methods
        .into_iter()
        .map(|m| Series {
            name: m.name().to_string(),
            points: points
                .iter()
                .filter(|p| p.method == m)
                .filter_map(|p| p.seconds_per_step.map(|t| (t, p.pressure_distance.max(1e-18))))
                .collect(),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(method: Method, t: Option<f64>, dist: f64) -> SweepPoint {
        SweepPoint {
            method,
            solver: SolverKind::SparseLu,
            tolerance: 1e-8,
            scale: 1.0,
            cells: 10,
            seconds_per_step: t,
            max_div: 1e-9,
            pressure_distance: dist,
            volume_drift: 0.015,
            cell_drift: 0.2,
            iterations: 3.0,
            error: t.is_none().then(|| "no convergence".to_string()),
        }
    }

    /// The Pareto series: one per method, failed configurations left out, exact distances
    /// floored for the log axis; the table says why a configuration failed.
    #[test]
    fn pareto_series_and_table_rows() {
        let pts = [
            point(Method::FaceEdge, Some(0.2), 1e-9),
            point(Method::FACE, Some(0.1), 0.0),
            point(Method::FaceEdge, None, 0.0),
            point(Method::FaceEdge, Some(0.4), 1e-12),
        ];
        let s = pareto_series(&pts);
        let names: Vec<&str> = s.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["face", "face-edge"]);
        assert_eq!(s[0].points, [(0.1, 1e-18)]);
        assert_eq!(s[1].points, [(0.2, 1e-9), (0.4, 1e-12)]);
        let md = markdown(&pts, "x.toml", 5);
        assert!(md.contains("failed: no convergence") && md.contains("+1.50% | +20.00%"), "{md}");
        assert_eq!(md.lines().filter(|l| l.starts_with("| 1 |")).count(), 4);
    }
}
