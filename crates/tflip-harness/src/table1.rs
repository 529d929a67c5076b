//! Table 1 reproduced: each experiment run with its published grid, particles, Δt and
//! method, timed per frame on this machine.
use crate::experiments::{hms_string, Experiment, TABLE1};
use crate::runner::run;
use std::fmt::Write;
use std::path::Path;

pub struct Row {
    pub exp: Experiment,
    pub frames: usize,
    pub particles: usize,
    pub seconds_per_frame: f64,
    pub seconds: f64,
}

/// Run the rows (all, or those whose name contains `only`) for `frames` frames each
/// (`None`: each scene's own frame count, 600).
pub fn run_table(scenes: &Path, frames: Option<usize>, only: Option<&str>, mut progress: impl FnMut(&str, usize, usize)) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for exp in TABLE1.iter().filter(|e| only.map_or(true, |o| e.name.contains(o) || e.scene.contains(o))) {
        let scene = tflip_scene::load(&scenes.join(exp.scene)).map_err(|e| e.to_string())?;
        let n = frames.unwrap_or(scene.frames);
        let r = run(scene, n, |f| progress(exp.name, f, n)).map_err(|e| format!("{}: {e}", exp.name))?;
        rows.push(Row {
            exp: *exp,
            frames: n,
            particles: r.metrics.last().map_or(r.particles_start, |m| m.particles),
            seconds_per_frame: r.seconds_per_frame(),
            seconds: r.seconds,
        });
    }
    if rows.is_empty() {
        return Err(format!("--only {:?} matches no experiment", only.unwrap_or("")));
    }
    Ok(rows)
}

/// The Markdown table: published beside measured, with this machine's description.
pub fn markdown(rows: &[Row], machine: &str) -> String {
    let mut s = format!(
        "Table 1 of the thesis (AMD Ryzen 5 3600, 6 cores) beside this run ({machine}).\n\
         Measured s/frame over the frames run; the 600-frame total is projected from it.\n\n\
         | experiment | grid | particles (published) | particles (run end) | tensor | Δt | published s/frame | measured s/frame | measured / published | published total | projected total (600 frames) | frames run |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        let e = &r.exp;
        writeln!(
            s,
            "| {} ({}) | {}³ | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {} | {} | {} |",
            e.name,
            e.section,
            e.grid,
            e.particles,
            r.particles,
            e.tensor,
            e.dt,
            e.seconds_per_frame,
            r.seconds_per_frame,
            r.seconds_per_frame / e.seconds_per_frame,
            hms_string(e.total_seconds),
            hms_string(r.seconds_per_frame * 600.0),
            r.frames
        )
        .unwrap();
    }
    s
}
