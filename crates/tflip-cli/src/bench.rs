//! `tflip bench-projection`: assembly and solve times per method × solver.
use crate::fields::{bench_classes, bench_field, FIELDS};
use clap::Args;
use std::time::Instant;
use tflip_grid::StaggeredVelocity;
use tflip_linsolve::{SolverKind, SolverParams};
use tflip_ops::{Method, OpContext};
use tflip_projection::{assemble, divergence_field, neumann_to_solid};

#[derive(Args)]
pub struct BenchArgs {
    /// Box sizes (cells per side, walls included).
    #[arg(long, value_delimiter = ',', default_value = "32,64")]
    sizes: Vec<usize>,
    /// Tensor fields: planar, linear-rotated, discontinuous.
    #[arg(long, value_delimiter = ',', default_value = "planar,linear-rotated,discontinuous")]
    fields: Vec<String>,
    /// Methods.
    #[arg(long, value_delimiter = ',', default_value = "face-edge,faces-only,face,isotropic")]
    methods: Vec<Method>,
    /// Solvers.
    #[arg(long, value_delimiter = ',', default_value = "bicgstab-ilu0,bicgstab-milu0,pcg-ic0,pcg-milu0,pcg-jacobi,sparse-lu")]
    solvers: Vec<SolverKind>,
    /// Relative residual tolerance of the iterative solvers.
    #[arg(long, default_value_t = 1e-10)]
    tol: f64,
    /// Iteration cap.
    #[arg(long, default_value_t = 2000)]
    max_iters: usize,
    /// Largest number of unknowns given to the direct LU (its cost grows fast).
    #[arg(long, default_value_t = 40_000)]
    lu_max: usize,
    /// Also write every system to `DIR/n<N>_<field>_<method>/` (as `tflip export-system`
    /// does), e.g. for `tflip bench-system … --python` (PyAMG on the same systems).
    #[arg(long)]
    export: Option<std::path::PathBuf>,
}

pub fn run(a: BenchArgs) -> Result<(), String> {
    for f in &a.fields {
        if !FIELDS.contains(&f.as_str()) {
            return Err(format!("unknown field '{f}' (expected one of {FIELDS:?})"));
        }
    }
    if let Some(n) = a.sizes.iter().find(|&&n| n < 4) {
        return Err(format!("box size {n} too small (need ≥ 4)"));
    }
    println!(
        "# tflip bench-projection: {}, {} rayon threads, tol {:e}",
        tflip_harness::machine::description(),
        rayon::current_num_threads(),
        a.tol
    );
    println!(
        "| n | field | method | unknowns | nnz | asymmetry | assembly s | solver | solve s | iterations | rel. residual | final max|div| |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|");
    let params = SolverParams { rel_tol: a.tol, max_iters: a.max_iters };
    for &n in &a.sizes {
        let classes = bench_classes(n);
        let dims = classes.dims;
        for fname in &a.fields {
            let field = bench_field(fname, dims)?;
            let ctx = OpContext::new(&classes, &field);
            for &method in &a.methods {
                let t0 = Instant::now();
                let sys = assemble(method, &ctx);
                let t_asm = t0.elapsed().as_secs_f64();
                let asym = sys.matrix.asymmetry();
                let mut vel = StaggeredVelocity::from_fn(dims, method.layout(), |x, ax| {
                    ((0.3 * x[0]).sin() + (0.2 * x[1]).cos() * (0.25 * x[2]).sin()) * (1.0 + ax as usize as f64)
                });
                neumann_to_solid(method, &ctx, &mut vel);
                let b: Vec<f64> = divergence_field(method, &ctx, &vel).iter().map(|v| -v).collect();
                if let Some(dir) = &a.export {
                    let meta = serde_json::json!({
                        "bench": "bench-projection", "n": n, "field": fname, "method": method.to_string(),
                        "unknowns": sys.num_unknowns(), "nnz": sys.matrix.nnz(), "asymmetry": asym,
                    });
                    let d = dir.join(format!("n{n}_{fname}_{method}"));
                    crate::export_cmd::write_system(&d, &sys, &b, &format!("tflip bench-projection n {n} {fname} {method}"), meta)?;
                }
                for &kind in &a.solvers {
                    let head = format!(
                        "| {n} | {fname} | {method} | {} | {} | {asym:.1e} | {t_asm:.3} | {} |",
                        sys.num_unknowns(),
                        sys.matrix.nnz(),
                        kind.name()
                    );
                    if kind.needs_spd() && asym > 1e-12 {
                        println!("{head} – | – | – | skipped: unsymmetric |");
                        continue;
                    }
                    if kind == SolverKind::SparseLu && sys.num_unknowns() > a.lu_max {
                        println!("{head} – | – | – | skipped: > --lu-max |");
                        continue;
                    }
                    let mut x = vec![0.0; sys.num_unknowns()];
                    let t1 = Instant::now();
                    let out = kind.build(params).solve(&sys.matrix, &b, &mut x);
                    let t_solve = t1.elapsed().as_secs_f64();
                    match out {
                        Ok(info) => {
                            let mut v2 = vel.clone();
                            let mut p = vec![0.0; dims.num_cells()];
                            for (u, &c) in sys.unknown_cell.iter().enumerate() {
                                p[c] = x[u];
                            }
                            tflip_projection::StencilProjection { method }.apply_gradient(&ctx, &p, &mut v2);
                            let dmax = divergence_field(method, &ctx, &v2).iter().fold(0.0f64, |m, v| m.max(v.abs()));
                            println!("{head} {t_solve:.3} | {} | {:.2e} | {dmax:.2e} |", info.iterations, info.rel_residual);
                        }
                        Err(e) => println!("{head} {t_solve:.3} | – | – | failed: {e} |"),
                    }
                }
            }
        }
    }
    Ok(())
}
