//! `tflip export-system SCENE --step N --out DIR`: write the T-Poisson system that step N's
//! projection solves, for solvers outside tflip (PyAMG, PETSc, hypre).
//!
//! Files (each written to a temporary name, checked and renamed, so a file is complete or
//! absent):
//! * `matrix.mtx` — Matrix Market `coordinate real general`, `A = −(T-Laplacian)` in 1/m²;
//! * `rhs.mtx` — Matrix Market `array real general`, `b = −div(u*)` (1/s);
//! * `unknown_cell.txt` — the linear cell index (`i + nx (j + ny k)`) of each unknown;
//! * `system.json` — scene, step, method, grid, sizes.
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use tflip_io::atomic::write_atomic;
use tflip_ops::OpContext;
use tflip_projection::{assemble, divergence_field, neumann_to_solid};
use tflip_scene::Simulation;

#[derive(Args)]
pub struct ExportArgs {
    /// The scene file.
    scene: PathBuf,
    /// The step whose projection system is written (1 = the first step).
    #[arg(long, default_value_t = 1)]
    step: u64,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

/// Write a system as `matrix.mtx`, `rhs.mtx`, `unknown_cell.txt` and `system.json` in `dir`
/// (created if needed), each file atomically.
pub fn write_system(
    dir: &Path,
    sys: &tflip_projection::TPoissonSystem,
    b: &[f64],
    title: &str,
    meta: serde_json::Value,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let m = &sys.matrix;
    let mut mtx = String::with_capacity(m.nnz() * 40);
    let _ = writeln!(mtx, "%%MatrixMarket matrix coordinate real general");
    let _ = writeln!(mtx, "% {title}: A = -(T-Laplacian), 1/m^2");
    let _ = writeln!(mtx, "{} {} {}", m.nrows, m.ncols, m.nnz());
    for i in 0..m.nrows {
        let (c, v) = m.row(i);
        for (j, x) in c.iter().zip(v) {
            let _ = writeln!(mtx, "{} {} {:e}", i + 1, j + 1, x);
        }
    }
    write_atomic(&dir.join("matrix.mtx"), &mtx)?;
    let mut rhs = format!("%%MatrixMarket matrix array real general\n% b = -div(u*), 1/s\n{} 1\n", b.len());
    for v in b {
        let _ = writeln!(rhs, "{v:e}");
    }
    write_atomic(&dir.join("rhs.mtx"), &rhs)?;
    let cells: String = sys.unknown_cell.iter().map(|c| format!("{c}\n")).collect();
    write_atomic(&dir.join("unknown_cell.txt"), &cells)?;
    Ok(write_atomic(&dir.join("system.json"), format!("{meta:#}\n"))?)
}

pub fn run(a: ExportArgs) -> Result<(), String> {
    if a.step == 0 {
        return Err("--step must be at least 1".into());
    }
    let scene = tflip_scene::load(&a.scene).map_err(|e| e.to_string())?;
    let Simulation { scene, mut state, mut pipeline } = tflip_scene::build(scene);
    for _ in 1..a.step {
        pipeline.step(&mut state).map_err(|e| e.to_string())?;
    }
    pipeline.run_until(&mut state, "projection").map_err(|e| e.to_string())?;
    let method = scene.projection.method;
    let ctx = OpContext::new(&state.classes, &state.tensors);
    let mut vel = state.vel.clone();
    neumann_to_solid(method, &ctx, &mut vel);
    let sys = assemble(method, &ctx);
    let b: Vec<f64> = divergence_field(method, &ctx, &vel).iter().map(|v| -v).collect();
    let meta = serde_json::json!({
        "scene": scene.name, "step": a.step, "method": method.to_string(), "grid": scene.grid.size, "h": scene.grid.h,
        "unknowns": sys.matrix.nrows, "nnz": sys.matrix.nnz(), "asymmetry": sys.matrix.asymmetry(),
    });
    write_system(&a.out, &sys, &b, &format!("tflip {} step {} method {}", scene.name, a.step, method), meta)?;
    let m = &sys.matrix;
    eprintln!("tflip export-system: {} unknowns, {} non-zeros → {}", m.nrows, m.nnz(), a.out.display());
    Ok(())
}
