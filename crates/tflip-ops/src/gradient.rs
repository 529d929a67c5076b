//! T-gradients at faces and edges as linear forms over cell pressures.
//!
//! * Face, all methods but isotropic (eqs. 3.13–3.14 and 4.2–4.3): normal component from the
//!   two incident cells, tangential components from the central differences of both incident
//!   cells, tensor = mean of the two incident tensors.
//! * Edge, face + edge method (eqs. 4.4–4.5): in-plane components from the two pairs of
//!   cells across the edge, the component along the edge from the four incident cells'
//!   central differences, tensor = mean of the four.
//! * Isotropic: the normal difference only, T ignored.
//!
//! Boundary rules, applied identically wherever a gradient is used (matrix, update, checks):
//! empty cells hold `p = 0` (eq. 3.16: their terms stay in the form and evaluate to 0, and
//! are dropped as matrix columns); every difference is a sum of differences between adjacent
//! cells, and an adjacent difference across a solid face is zero (zero pressure gradient into
//! walls, the homogeneous Neumann ghost `p_solid = p_neighbour`). Neumann points themselves
//! are handled by [`crate::ComponentStatus`]. See docs/deviations.md (D4).
use crate::linform::LinForm;
use crate::method::{Method, TangentialAverage};
use crate::point::{OpContext, Point};
use tflip_grid::{offset, Axis, Cell};

/// `w (q(plus) − q(minus))` for adjacent cells, or nothing if either is solid.
#[inline]
fn diff(f: &mut LinForm, ctx: &OpContext, plus: Cell, minus: Cell, w: f64) {
    if !ctx.solid(plus) && !ctx.solid(minus) {
        f.push(plus, w);
        f.push(minus, -w);
    }
}

/// `w (q(mid + e) − q(mid − e))` as two adjacent differences through `mid`.
#[inline]
fn central(f: &mut LinForm, ctx: &OpContext, mid: Cell, axis: Axis, w: f64) {
    let e = axis.unit();
    let up = offset(mid, e);
    let down = offset(mid, [-e[0], -e[1], -e[2]]);
    diff(f, ctx, up, mid, w);
    diff(f, ctx, mid, down, w);
}

/// The plain (untensored) gradient at a point: one linear form per axis, 1/m.
pub fn raw_gradient(method: Method, ctx: &OpContext, point: &Point) -> [LinForm; 3] {
    let h = ctx.dims.h;
    let mut g = [LinForm::new(); 3];
    match *point {
        Point::Face { axis, at } => {
            let (cells, _) = point.incident();
            let (lo, hi) = (cells[0], cells[1]);
            diff(&mut g[axis.index()], ctx, hi, lo, 1.0 / h);
            let tw = match method {
                Method::Isotropic => return g,
                Method::Face(r) if r.tangential == TangentialAverage::HalfSum => 1.0 / (2.0 * h),
                _ => 1.0 / (4.0 * h),
            };
            let _ = at;
            let (b, c) = axis.others();
            for t in [b, c] {
                central(&mut g[t.index()], ctx, hi, t, tw);
                central(&mut g[t.index()], ctx, lo, t, tw);
            }
        }
        Point::Edge { along, .. } => {
            assert!(method.uses_edges(), "{method} has no edge points");
            let (a, b) = along.others();
            let ([c00, c10, c01, c11], _) = point.incident();
            let w = 1.0 / (2.0 * h);
            diff(&mut g[a.index()], ctx, c10, c00, w);
            diff(&mut g[a.index()], ctx, c11, c01, w);
            diff(&mut g[b.index()], ctx, c01, c00, w);
            diff(&mut g[b.index()], ctx, c11, c10, w);
            for x in [c00, c10, c01, c11] {
                central(&mut g[along.index()], ctx, x, along, 1.0 / (8.0 * h));
            }
        }
    }
    g
}

/// Component `comp` of the T-gradient `T_m ∇q` at a point, as a linear form (1/m).
pub fn t_gradient(method: Method, ctx: &OpContext, point: &Point, comp: Axis) -> LinForm {
    let g = raw_gradient(method, ctx, point);
    if method == Method::Isotropic {
        return g[comp.index()];
    }
    let t = point.tensor(ctx);
    let mut out = LinForm::new();
    for d in 0..3 {
        out.add_scaled(&g[d], t[(comp.index(), d)]);
    }
    out
}
