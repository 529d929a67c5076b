//! Convergence study on a manufactured solution (docs/deviations.md D6).
//!
//! `−∇·(T∇u) = f` on the unit cube with `u = sin πx sin πy sin πz` (u = 0 on the boundary),
//! uniform tensor `T`. Unknowns sit on the nodes `x = i h`, `h = 1/n`, `0 < i < n`; the
//! boundary nodes are empty cells (Dirichlet `p = 0`, exact there).
use std::f64::consts::PI;
use tflip_grid::{CellClass, CellClasses, GridDims, Tensor, TensorField};
use tflip_linsolve::{SolverKind, SolverParams};
use tflip_ops::{Method, OpContext};
use tflip_projection::assemble;

fn exact(x: [f64; 3]) -> f64 {
    (PI * x[0]).sin() * (PI * x[1]).sin() * (PI * x[2]).sin()
}

/// `f = −∇·(T∇u)` for the manufactured `u`.
fn source(t: &Tensor, x: [f64; 3]) -> f64 {
    let tm = t.matrix();
    let s = x.map(|v| (PI * v).sin());
    let c = x.map(|v| (PI * v).cos());
    let mut v = 0.0;
    for a in 0..3 {
        for b in 0..3 {
            v += tm[(a, b)] * if a == b { s[0] * s[1] * s[2] } else { -c[a] * c[b] * s[3 - a - b] };
        }
    }
    PI * PI * v
}

/// Max nodal error for `method` at resolution `n`; `mehrstellen` adds `h²/12 Δ_h f` to the
/// right-hand side (Δ_h the 7-point Laplacian).
pub fn max_error(method: Method, t: &Tensor, n: usize, mehrstellen: bool) -> f64 {
    let h = 1.0 / n as f64;
    let dims = GridDims::new([n + 1; 3], h);
    let mut classes = CellClasses::filled(dims, CellClass::Fluid);
    for c in dims.cells().collect::<Vec<_>>() {
        if c.iter().any(|&v| v == 0 || v == n as i64) {
            classes.set(c, CellClass::Empty);
        }
    }
    let field = TensorField::uniform(dims, *t);
    let sys = assemble(method, &OpContext::new(&classes, &field));
    let node = |c: [i64; 3]| c.map(|v| v as f64 * h);
    let b: Vec<f64> = sys
        .unknown_cell
        .iter()
        .map(|&ci| {
            let c = dims.cell(ci);
            let fc = source(t, node(c));
            if !mehrstellen {
                return fc;
            }
            let mut lap = -6.0 * fc;
            for a in 0..3 {
                for s in [-1, 1] {
                    let mut nb = c;
                    nb[a] += s;
                    lap += source(t, node(nb));
                }
            }
            fc + lap / 12.0
        })
        .collect();
    let mut x = vec![0.0; b.len()];
    let kind = if sys.matrix.asymmetry() < 1e-14 { SolverKind::PcgIc0 } else { SolverKind::BicgstabIlu0 };
    kind.build(SolverParams { rel_tol: 1e-12, max_iters: 10000 }).solve(&sys.matrix, &b, &mut x).expect("manufactured-solution solve");
    sys.unknown_cell.iter().zip(&x).map(|(&ci, v)| (v - exact(node(dims.cell(ci)))).abs()).fold(0.0, f64::max)
}

/// Errors at n = 8, 16, 32 and the observed order `log2(e16 / e32)`.
pub fn observed_order(method: Method, t: &Tensor, mehrstellen: bool) -> ([f64; 3], f64) {
    let e = [8, 16, 32].map(|n| max_error(method, t, n, mehrstellen));
    (e, (e[1] / e[2]).log2())
}
