//! Fluid–empty surface conditions, applied after the forces and before the projection.
//!
//! * Face method (eqs. 3.18–3.19): at a face between a fluid and an empty cell, with `n`
//!   pointing from the fluid into the empty cell and `T_ext` the empty cell's tensor, the
//!   velocity becomes `η u` with `η = (2 T_ext − I) n·n` clipped to (−1, 1] when `u·n > 0`.
//!   "η is zero otherwise" is read two ways ([`EtaOtherwise`], docs/deviations.md S2).
//! * Face + edge method (eq. 4.14): every fluid–empty face and edge velocity becomes
//!   `T_m u_m` (stored components only), `T_m` the mean tensor of the incident cells.
use serde::{Deserialize, Serialize};
use tflip_grid::{CellClass, Layout, StaggeredVelocity};
use tflip_ops::{CellView, OpContext, Point};
use tflip_projection::for_each_point;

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
    for_each_point(Layout::Faces, ctx, vel, |p, _, u| {
        let Point::Face { axis: a, .. } = p else { unreachable!("a faces-only walk") };
        let ([lo, hi, ..], _) = p.incident();
        let (sign, ext) = match (ctx.class(lo), ctx.class(hi)) {
            (CellClass::Fluid, CellClass::Empty) => (1.0, hi),
            (CellClass::Empty, CellClass::Fluid) => (-1.0, lo),
            _ => return,
        };
        let u = &mut u[0];
        if *u * sign > 0.0 {
            *u *= eta(ctx.tensor(ext)[(a.index(), a.index())]);
        } else if otherwise == EtaOtherwise::Zero {
            *u = 0.0;
        }
    });
}

/// Eq. 4.14 on every face and edge (and corner, for the 27-point method) with at least one
/// fluid and one empty incident cell.
pub fn tensor_boundary_rule(ctx: &OpContext, vel: &mut StaggeredVelocity) {
    let boundary = |p: &Point| {
        let (cells, n) = p.incident();
        let cells = &cells[..n];
        cells.iter().any(|c| ctx.class(*c) == CellClass::Fluid) && cells.iter().any(|c| ctx.class(*c) == CellClass::Empty)
    };
    let layout = vel.layout();
    for_each_point(layout, ctx, vel, |p, comps, u| {
        if !boundary(&p) {
            return;
        }
        let t = p.tensor(ctx);
        // u_m: the stored components of the point (one at a face, two at an edge, three at
        // a corner), all read before any is written.
        let u_m = [0, 1, 2].map(|k| u.get(k).copied().unwrap_or(0.0));
        for (k, c) in comps.iter().enumerate() {
            let row = c.index();
            u[k] = (1..comps.len()).fold(t[(row, comps[0].index())] * u_m[0], |s, l| s + t[(row, comps[l].index())] * u_m[l]);
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use tflip_grid::{Axis, CellClasses, GridDims, Tensor, TensorField};

    /// One fluid cell (1,1,1) below an empty planar cell (1,1,2) with λ3 = 0.1 along z.
    fn setup(uz: f64) -> (CellClasses, TensorField, StaggeredVelocity) {
        let dims = GridDims::new([3, 3, 4], 1.0);
        let mut classes = CellClasses::filled(dims, CellClass::Empty);
        classes.set([1, 1, 1], CellClass::Fluid);
        let planar = Tensor::from_eigen([1.0, 1.0, 0.1], [1.0, 0.0, 0.0].into(), [0.0, 1.0, 0.0].into()).unwrap();
        let mut tensors = TensorField::identity(dims);
        tensors.set([1, 1, 2], planar);
        let mut vel = StaggeredVelocity::zeros(dims, tflip_grid::Layout::FacesEdges);
        vel.faces.set(Axis::Z, [1, 1, 2], uz); // the top face of the fluid cell
        vel.faces.set(Axis::X, [2, 1, 1], 0.5); // a side face into an identity empty cell
        (classes, tensors, vel)
    }

    #[test]
    fn eta_rule_and_its_two_readings() {
        // Outflow into the planar cell: η = 2·0.1 − 1 = −0.8 (a near-barrier that reflects).
        for otherwise in [EtaOtherwise::Unchanged, EtaOtherwise::Zero] {
            let (c, t, mut v) = setup(2.0);
            face_eta_rule(&OpContext::new(&c, &t), &mut v, otherwise);
            assert!((v.faces.get(Axis::Z, [1, 1, 2]) + 1.6).abs() < 1e-15);
            // Into an identity empty cell η = 1: unchanged.
            assert_eq!(v.faces.get(Axis::X, [2, 1, 1]), 0.5);
        }
        // Inflow from the empty cell (u·n < 0): the two readings differ.
        let (c, t, mut v) = setup(-2.0);
        face_eta_rule(&OpContext::new(&c, &t), &mut v, EtaOtherwise::Unchanged);
        assert_eq!(v.faces.get(Axis::Z, [1, 1, 2]), -2.0);
        let (c, t, mut v) = setup(-2.0);
        face_eta_rule(&OpContext::new(&c, &t), &mut v, EtaOtherwise::Zero);
        assert_eq!(v.faces.get(Axis::Z, [1, 1, 2]), 0.0);
        // η is clipped to 1 for gains.
        assert_eq!(eta(6.0), 1.0);
        assert!((eta(1e-5) + 1.0).abs() < 1e-4 && eta(1e-5) > -1.0);
    }

    #[test]
    fn tensor_rule_scales_boundary_faces_and_edges() {
        let (c, t, mut v) = setup(2.0);
        let e = Point::Edge { along: Axis::X, at: [1, 2, 2] }; // shared by (1,1,1), (1,2,1), (1,1,2), (1,2,2)
        v.edges.as_mut().unwrap().set(Axis::X, Axis::Z, [1, 2, 2], 1.0);
        v.edges.as_mut().unwrap().set(Axis::X, Axis::Y, [1, 2, 2], 1.0);
        tensor_boundary_rule(&OpContext::new(&c, &t), &mut v);
        // Face between fluid (T = I) and planar empty cell: mean T_zz = (1 + 0.1)/2.
        assert!((v.faces.get(Axis::Z, [1, 1, 2]) - 2.0 * 0.55).abs() < 1e-15);
        // Edge: mean of three identities and one planar: T_zz = 3.1/4, T_yy = 1.
        let ed = v.edges.as_ref().unwrap();
        assert!((ed.get(Axis::X, Axis::Z, e_at(&e)) - 3.1 / 4.0).abs() < 1e-15);
        assert_eq!(ed.get(Axis::X, Axis::Y, e_at(&e)), 1.0);
    }

    fn e_at(p: &Point) -> tflip_grid::Cell {
        match p {
            Point::Edge { at, .. } | Point::Face { at, .. } | Point::Corner { at } => *at,
        }
    }
}
