//! Order of accuracy on a manufactured solution (METHOD.md §5, docs/deviations.md D6).
//!
//! `−∇·(T∇u) = f` on the unit cube with `u = sin πx sin πy sin πz` (u = 0 on the boundary).
//! Unknowns sit on the nodes `x = i h`, `h = 1/n`, `0 < i < n`; the boundary nodes are empty
//! cells (Dirichlet `p = 0`, exact there). We measure `max |u_h − u|` for n = 8, 16, 32.
mod common;
use std::f64::consts::PI;
use tflip::grid::{CellClass, CellClasses, GridDims, Tensor, TensorField};
use tflip::linsolve::{SolverKind, SolverParams};
use tflip::ops::{Method, OpContext};
use tflip::projection::assemble;

fn exact(x: [f64; 3]) -> f64 {
    (PI * x[0]).sin() * (PI * x[1]).sin() * (PI * x[2]).sin()
}

/// Max nodal error for `method` with uniform tensor `t`; `mehrstellen` adds `h²/12 Δ_h f`.
fn max_error(method: Method, t: &Tensor, n: usize, mehrstellen: bool) -> f64 {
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
    // f = −∇·(T∇u) = π² (Σ_ab T_ab s_ab) where s_aa = u and s_ab = cos·cos·sin terms.
    let tm = t.matrix();
    let f = |x: [f64; 3]| {
        let s = x.map(|v| (PI * v).sin());
        let c = x.map(|v| (PI * v).cos());
        let mut v = 0.0;
        for a in 0..3 {
            for b in 0..3 {
                let term = if a == b {
                    s[0] * s[1] * s[2]
                } else {
                    let o = 3 - a - b;
                    -c[a] * c[b] * s[o]
                };
                v += tm[(a, b)] * term;
            }
        }
        PI * PI * v
    };
    let node = |c: [i64; 3]| c.map(|v| v as f64 * h);
    let b: Vec<f64> = sys
        .unknown_cell
        .iter()
        .map(|&ci| {
            let c = dims.cell(ci);
            let fc = f(node(c));
            if !mehrstellen {
                return fc;
            }
            let mut lap = -6.0 * fc;
            for a in 0..3 {
                for s in [-1, 1] {
                    let mut nb = c;
                    nb[a] += s;
                    lap += f(node(nb));
                }
            }
            fc + lap / 12.0 // h²/12 · Δ_h f, Δ_h = 7-point / h²
        })
        .collect();
    let mut x = vec![0.0; b.len()];
    let kind = if sys.matrix.asymmetry() < 1e-14 { SolverKind::PcgIc0 } else { SolverKind::BicgstabIlu0 };
    kind.build(SolverParams { rel_tol: 1e-12, max_iters: 10000 }).solve(&sys.matrix, &b, &mut x).unwrap();
    sys.unknown_cell.iter().zip(&x).map(|(&ci, v)| (v - exact(node(dims.cell(ci)))).abs()).fold(0.0, f64::max)
}

fn orders(method: Method, t: &Tensor, mehrstellen: bool) -> (Vec<f64>, f64) {
    let errs: Vec<f64> = [8, 16, 32].iter().map(|&n| max_error(method, t, n, mehrstellen)).collect();
    let order = (errs[1] / errs[2]).log2();
    println!("{method:11} mehrstellen={mehrstellen:5} errors {errs:?} order {order:.3}");
    (errs, order)
}

#[test]
fn nineteen_point_stencil_is_second_order_and_fourth_with_mehrstellen() {
    let id = Tensor::IDENTITY;
    let (_, plain) = orders(Method::FaceEdge, &id, false);
    assert!((plain - 2.0).abs() < 0.1, "19-point plain order {plain}");
    let (_, mehr) = orders(Method::FaceEdge, &id, true);
    assert!((mehr - 4.0).abs() < 0.2, "19-point Mehrstellen order {mehr}");
    let (_, seven) = orders(Method::Isotropic, &id, false);
    assert!((seven - 2.0).abs() < 0.1, "7-point order {seven}");
}

/// The consistent methods stay second order for a rotated anisotropic tensor.
#[test]
fn consistent_methods_are_second_order_for_rotated_tensors() {
    let r = std::f64::consts::FRAC_1_SQRT_2;
    let t = common::eig([1.0, 0.3, 0.1], [r, r, 0.0], [0.0, 0.0, 1.0]);
    for method in [Method::FaceEdge, Method::FacesOnly] {
        let (_, order) = orders(method, &t, false);
        assert!((order - 2.0).abs() < 0.15, "{method}: order {order}");
    }
}
