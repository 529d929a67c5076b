//! Divergence fields and their summaries.
use rayon::prelude::*;
use serde::Serialize;
use tflip_grid::{Axis, CellClass, StaggeredVelocity};
use tflip_ops::divergence::divergence;
use tflip_ops::{ComponentStatus, Method, OpContext, Point};

/// `max |div|` and `Σ |div|` over fluid cells, 1/s (Figures 26–27 plot these per frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DivergenceStats {
    pub max_abs: f64,
    pub sum_abs: f64,
}

impl DivergenceStats {
    pub fn of(values: &[f64]) -> Self {
        DivergenceStats {
            max_abs: values.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            sum_abs: values.iter().map(|v| v.abs()).sum(),
        }
    }
}

/// The method's divergence (eq. 3.10 or 4.12) at every fluid cell, in cell-index order.
pub fn divergence_field(method: Method, ctx: &OpContext, vel: &StaggeredVelocity) -> Vec<f64> {
    let dims = ctx.dims;
    (0..dims.num_cells())
        .into_par_iter()
        .filter(|&i| ctx.classes.classes[i] == CellClass::Fluid)
        .map(|i| divergence(method, ctx, vel, dims.cell(i)))
        .collect()
}

/// Set every Neumann component to the solid velocity (0: solids are static, thesis §5).
pub fn neumann_to_solid(method: Method, ctx: &OpContext, vel: &mut StaggeredVelocity) {
    for_each_component(method, ctx, vel, |st, u, _| {
        if st == ComponentStatus::Neumann {
            *u = 0.0;
        }
    });
}

/// Visit every stored component with its point, status and a mutable reference, in
/// parallel over independent entries.
pub(crate) fn for_each_component(
    method: Method,
    ctx: &OpContext,
    vel: &mut StaggeredVelocity,
    f: impl Fn(ComponentStatus, &mut f64, (Point, Axis)) + Sync,
) {
    let faces = &mut vel.faces;
    let shapes = Axis::ALL.map(|a| tflip_grid::FaceField::shape_of(&faces.dims, a));
    for a in Axis::ALL {
        let s = shapes[a.index()];
        faces.face_u[a.index()].par_iter_mut().enumerate().for_each(|(idx, u)| {
            let p = Point::Face { axis: a, at: tflip_grid::staggered_cell(s, idx) };
            f(p.status(ctx, a), u, (p, a));
        });
    }
    if !method.uses_edges() {
        return;
    }
    if let Some(edges) = vel.edges.as_mut() {
        for along in Axis::ALL {
            let s = tflip_grid::EdgeField::shape_of(&edges.dims, along);
            let (a, b) = along.others();
            for (slot, comp) in [(0, a), (1, b)] {
                edges.edge_u[along.index()][slot].par_iter_mut().enumerate().for_each(|(idx, u)| {
                    let p = Point::Edge { along, at: tflip_grid::staggered_cell(s, idx) };
                    f(p.status(ctx, comp), u, (p, comp));
                });
            }
        }
    }
}
