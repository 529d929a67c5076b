//! T-gradients at faces and edges as linear forms over cell pressures.
//!
//! * Face, all methods but isotropic (eqs. 3.13–3.14 and 4.2–4.3): normal component from the
//!   two incident cells, tangential components from the central differences of both incident
//!   cells, tensor = mean of the two incident tensors.
//! * Edge, face + edge method (eqs. 4.4–4.5): in-plane components from the two pairs of
//!   cells across the edge, the component along the edge from the four incident cells'
//!   central differences, tensor = mean of the four.
//! * Corner, 27-point method (beyond the thesis, docs/deviations.md S19): all three
//!   components, each the mean of the four differences across the corner along it, tensor =
//!   mean of the eight incident cells'.
//! * Isotropic: the normal difference only, T ignored.
//!
//! Boundary rules, applied identically wherever a gradient is used (matrix, update, checks):
//! empty cells hold `p = 0` (eq. 3.16: their terms stay in the form and evaluate to 0, and
//! are dropped as matrix columns); every difference is a sum of differences between adjacent
//! cells, and an adjacent difference across a solid face is zero (zero pressure gradient into
//! walls, the homogeneous Neumann ghost `p_solid = p_neighbour`). Where an edge component
//! averages several differences (the two pairs across the edge, the four incident cells'
//! central differences along it), a pair or cell with a solid cell is left out and the mean
//! is taken over the rest: the ghost of a solid cell is the fluid cell across the wall, so at
//! a flat wall the tangential gradient is the fluid's, not half of it (a column of water at
//! rest stays at rest: tests/physics.rs). Neumann points themselves are handled by
//! [`crate::ComponentStatus`]. See docs/deviations.md (D4).
use crate::linform::LinForm;
use crate::method::{Method, TangentialAverage};
use crate::point::{corner_pairs, CellView, Point};
use tflip_grid::{offset, Axis, Cell};

/// `w (q(plus) − q(minus))` for adjacent cells, or nothing if either is solid.
#[inline]
fn diff(emit: &mut impl FnMut(Cell, f64), ctx: &impl CellView, plus: Cell, minus: Cell, w: f64) {
    if !ctx.solid(plus) && !ctx.solid(minus) {
        emit(plus, w);
        emit(minus, -w);
    }
}

/// `w (q(mid + e) − q(mid − e))` as two adjacent differences through `mid`.
#[inline]
fn central(emit: &mut impl FnMut(Cell, f64), ctx: &impl CellView, mid: Cell, axis: Axis, w: f64) {
    let e = axis.unit();
    let up = offset(mid, e);
    let down = offset(mid, [-e[0], -e[1], -e[2]]);
    diff(emit, ctx, up, mid, w);
    diff(emit, ctx, mid, down, w);
}

/// Component `d` of the plain (untensored) gradient at a point, 1/m: calls `emit(cell, w)`
/// for each term of `Σ w q(cell)`. This is the single definition every gradient, matrix row
/// and velocity update is built from.
pub fn raw_gradient_each(method: Method, ctx: &impl CellView, point: &Point, d: Axis, emit: &mut impl FnMut(Cell, f64)) {
    let h = ctx.h();
    match *point {
        Point::Face { axis, .. } => {
            let (cells, _) = point.incident();
            let (lo, hi) = (cells[0], cells[1]);
            if d == axis {
                diff(emit, ctx, hi, lo, 1.0 / h);
                return;
            }
            let tw = match method {
                Method::Isotropic => return,
                Method::Face(r) if r.tangential == TangentialAverage::HalfSum => 1.0 / (2.0 * h),
                _ => 1.0 / (4.0 * h),
            };
            central(emit, ctx, hi, d, tw);
            central(emit, ctx, lo, d, tw);
        }
        Point::Edge { along, .. } => {
            assert!(method.uses_edges(), "{method} has no edge points");
            let (a, b) = along.others();
            let ([c00, c10, c01, c11, ..], _) = point.incident();
            let open = |c: Cell| !ctx.solid(c);
            // The mean of the pairs (plus, minus) that have no solid cell.
            let mut pairs = |pairs: [(Cell, Cell); 2]| {
                let n = pairs.iter().filter(|(p, m)| open(*p) && open(*m)).count();
                if n > 0 {
                    for (p, m) in pairs {
                        diff(emit, ctx, p, m, 1.0 / (n as f64 * h));
                    }
                }
            };
            if d == a {
                pairs([(c10, c00), (c11, c01)]);
            } else if d == b {
                pairs([(c01, c00), (c11, c10)]);
            } else {
                let cells = [c00, c10, c01, c11];
                let n = cells.iter().filter(|c| open(**c)).count();
                for x in cells.into_iter().filter(|c| open(*c)) {
                    central(emit, ctx, x, along, 1.0 / (2.0 * n as f64 * h));
                }
            }
        }
        Point::Corner { .. } => {
            assert!(method.uses_corners(), "{method} has no corner points");
            // Every component from the four pairs of incident cells across the corner along
            // it, the mean over the pairs without a solid cell (the edge rule, one
            // dimension up).
            let (cells, _) = point.incident();
            let n = corner_pairs(&cells, d).filter(|(p, m)| !ctx.solid(*p) && !ctx.solid(*m)).count();
            if n > 0 {
                for (p, m) in corner_pairs(&cells, d) {
                    diff(emit, ctx, p, m, 1.0 / (n as f64 * h));
                }
            }
        }
    }
}

/// Component `comp` of the T-gradient `T_m ∇q` at a point (1/m), term by term.
pub fn t_gradient_each(method: Method, ctx: &impl CellView, point: &Point, comp: Axis, emit: &mut impl FnMut(Cell, f64)) {
    if method == Method::Isotropic {
        return raw_gradient_each(method, ctx, point, comp, emit);
    }
    let t = point.tensor(ctx);
    for d in Axis::ALL {
        let tcd = t[(comp.index(), d.index())];
        if tcd != 0.0 {
            raw_gradient_each(method, ctx, point, d, &mut |c, w| emit(c, tcd * w));
        }
    }
}

/// The T-gradient's stored components at a point evaluated on cell values `q`: for each
/// component `comps[k]` with `wanted[k]`, `Σ (t_cd w) q(cell)` over the terms of
/// [`t_gradient_each`] in its order, summed from 0 — the same value bit for bit as
/// accumulating `t_gradient_each`'s terms — but with the point tensor and each raw gradient
/// component (and its `q` lookups) generated once for all the components (an edge's two,
/// a corner's three share them). Unwanted components are 0.
pub fn t_gradient_values(
    method: Method,
    ctx: &impl CellView,
    point: &Point,
    comps: &[Axis],
    wanted: [bool; 3],
    q: impl Fn(Cell) -> f64,
) -> [f64; 3] {
    let mut g = [0.0; 3];
    if method == Method::Isotropic {
        for (k, comp) in comps.iter().enumerate().filter(|(k, _)| wanted[*k]) {
            raw_gradient_each(method, ctx, point, *comp, &mut |c, w| g[k] += w * q(c));
        }
        return g;
    }
    let t = point.tensor(ctx);
    // Per direction d, the raw gradient's terms (w, q(cell)), generated once if any wanted
    // component has t_cd ≠ 0 (the terms t_gradient_each would generate for it), each added
    // as it comes to every such component: per component the same sums in the same order
    // (d, then the terms) as summing its own terms, with no buffer of them.
    for d in Axis::ALL {
        // The wanted components with t_cd ≠ 0, in order.
        let (mut ks, mut m) = ([(0usize, 0.0f64); 3], 0);
        for (k, comp) in comps.iter().enumerate() {
            let tcd = t[(comp.index(), d.index())];
            if wanted[k] && tcd != 0.0 {
                ks[m] = (k, tcd);
                m += 1;
            }
        }
        if m > 0 {
            let ks = &ks[..m];
            raw_gradient_each(method, ctx, point, d, &mut |c, w| {
                let qc = q(c);
                for &(k, tcd) in ks {
                    g[k] += tcd * w * qc;
                }
            });
        }
    }
    g
}

/// The plain gradient at a point as three linear forms (for inspection and tests).
pub fn raw_gradient(method: Method, ctx: &impl CellView, point: &Point) -> [LinForm; 3] {
    Axis::ALL.map(|d| {
        let mut f = LinForm::new();
        raw_gradient_each(method, ctx, point, d, &mut |c, w| f.push(c, w));
        f
    })
}
