//! Cell divergence of a staggered velocity (eqs. 3.10 and 4.12), 1/s.
//!
//! Six-point methods: `(1/h) Σ_faces u·n`. Face + edge: `(1/3h) Σ_faces u·n +
//! (1/(3h√2)) Σ_edges u·n` with edge normals `(±1, ±1)/√2`, i.e. each stored edge component
//! enters with weight `±1/(6h)`.
use crate::method::Method;
use crate::point::{cell_edges, cell_faces, Point};
use tflip_grid::{Axis, Cell, StaggeredVelocity};

/// One surface term: `coef × (stored component comp at point)`.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceTerm {
    pub point: Point,
    pub comp: Axis,
    /// Quadrature weight × outward normal component, 1/m.
    pub coef: f64,
}

/// The surface terms of a cell's divergence: 6 for six-point methods, 6 + 24 for face + edge.
pub fn surface_terms(method: Method, h: f64, c: Cell) -> ([SurfaceTerm; 30], usize) {
    let dummy = SurfaceTerm { point: Point::Face { axis: Axis::X, at: c }, comp: Axis::X, coef: 0.0 };
    let mut out = [dummy; 30];
    let face_w = if method.uses_edges() { 1.0 / (3.0 * h) } else { 1.0 / h };
    let mut n = 0;
    for (point, sign) in cell_faces(c) {
        let Point::Face { axis, .. } = point else { unreachable!() };
        out[n] = SurfaceTerm { point, comp: axis, coef: sign * face_w };
        n += 1;
    }
    if method.uses_edges() {
        let edge_w = 1.0 / (6.0 * h);
        for (point, signs) in cell_edges(c) {
            let ([a, b], _) = point.components();
            out[n] = SurfaceTerm { point, comp: a, coef: signs[0] * edge_w };
            out[n + 1] = SurfaceTerm { point, comp: b, coef: signs[1] * edge_w };
            n += 2;
        }
    }
    (out, n)
}

/// Divergence at cell `c` (1/s).
pub fn divergence(method: Method, vel: &StaggeredVelocity, c: Cell) -> f64 {
    let (terms, n) = surface_terms(method, vel.faces.dims.h, c);
    terms[..n].iter().map(|t| t.coef * t.point.value(vel, t.comp)).sum()
}
