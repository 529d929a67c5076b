//! Fluid–empty surface conditions, applied after the forces and before the projection.
//!
//! * Face method (eqs. 3.18–3.19): at a face between a fluid and an empty cell, with `n`
//!   pointing from the fluid into the empty cell and `T_ext` the empty cell's tensor, the
//!   velocity becomes `η u` with `η = (2 T_ext − I) n·n` clipped to (−1, 1] when `u·n > 0`.
//!   "η is zero otherwise" is read two ways ([`EtaOtherwise`], docs/deviations.md S2).
//! * Face + edge method (eq. 4.14): every fluid–empty face and edge velocity becomes
//!   `T_m u_m` (stored components only), `T_m` the mean tensor of the incident cells.
use serde::{Deserialize, Serialize};
use tflip_grid::{Axis, CellClass, StaggeredVelocity};
use tflip_ops::{CellView, OpContext, Point};

/// What the face rule does when the fluid is not moving into the empty cell (`u·n ≤ 0`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EtaOtherwise {
    /// Leave the velocity unchanged (the rule only modulates outflow). Default.
    Unchanged,
    /// Literal: η = 0, the face velocity is zeroed.
    Zero,
}

/// The η of eq. 3.19 for an empty neighbour with tensor entry `t_nn = T_ext n·n`.
pub fn eta(t_nn: f64) -> f64 {
    (2.0 * t_nn - 1.0).min(1.0)
}

/// Eqs. 3.18–3.19 on every fluid–empty face.
pub fn face_eta_rule(ctx: &OpContext, vel: &mut StaggeredVelocity, otherwise: EtaOtherwise) {
    let dims = ctx.dims;
    for a in Axis::ALL {
        let f = &mut vel.faces;
        for idx in 0..f.face_u[a.index()].len() {
            let at = f.cell_of(a, idx);
            let p = Point::Face { axis: a, at };
            let ([lo, hi, ..], _) = p.incident();
            let (cl, ch) = (ctx.class(lo), ctx.class(hi));
            let (sign, ext) = match (cl, ch) {
                (CellClass::Fluid, CellClass::Empty) => (1.0, hi),
                (CellClass::Empty, CellClass::Fluid) => (-1.0, lo),
                _ => continue,
            };
            let u = &mut f.face_u[a.index()][idx];
            if *u * sign > 0.0 {
                *u *= eta(ctx.tensor(ext)[(a.index(), a.index())]);
            } else if otherwise == EtaOtherwise::Zero {
                *u = 0.0;
            }
        }
    }
    let _ = dims;
}

/// Eq. 4.14 on every face and edge with at least one fluid and one empty incident cell.
pub fn tensor_boundary_rule(ctx: &OpContext, vel: &mut StaggeredVelocity) {
    let boundary = |p: &Point| {
        let (cells, n) = p.incident();
        let cells = &cells[..n];
        cells.iter().any(|c| ctx.class(*c) == CellClass::Fluid) && cells.iter().any(|c| ctx.class(*c) == CellClass::Empty)
    };
    for a in Axis::ALL {
        let f = &mut vel.faces;
        for idx in 0..f.face_u[a.index()].len() {
            let p = Point::Face { axis: a, at: f.cell_of(a, idx) };
            if boundary(&p) {
                f.face_u[a.index()][idx] *= p.tensor(ctx)[(a.index(), a.index())];
            }
        }
    }
    if let Some(e) = vel.edges.as_mut() {
        for along in Axis::ALL {
            let (ca, cb) = along.others();
            for idx in 0..e.edge_u[along.index()][0].len() {
                let p = Point::Edge { along, at: e.cell_of(along, idx) };
                if boundary(&p) {
                    let t = p.tensor(ctx);
                    let (ua, ub) = (e.edge_u[along.index()][0][idx], e.edge_u[along.index()][1][idx]);
                    let (i, j) = (ca.index(), cb.index());
                    e.edge_u[along.index()][0][idx] = t[(i, i)] * ua + t[(i, j)] * ub;
                    e.edge_u[along.index()][1][idx] = t[(j, i)] * ua + t[(j, j)] * ub;
                }
            }
        }
    }
}
