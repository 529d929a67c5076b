//! Divergence fields and their summaries.
use rayon::prelude::*;
use serde::Serialize;
use tflip_grid::layout::{velocity_components, Storage};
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

/// Set every Neumann component to the solid velocity (0: solids are static, thesis §5). This
/// is the projection's own boundary rule (the `N` of the explicit operators).
pub fn neumann_to_solid(method: Method, ctx: &OpContext, vel: &mut StaggeredVelocity) {
    for_each_component(method, ctx, vel, |st, u, _| {
        if st == ComponentStatus::Neumann {
            *u = 0.0;
        }
    });
}

/// The simulator's static solids (METHOD.md: "solid faces and edges are static"): every
/// Neumann component, and every component with a solid incident cell and no fluid one (inside
/// a wall, or on a solid's face towards air), is set to the solid velocity 0, within one cell
/// of the fluid — everything P2G writes and G2P reads around it (docs/deviations.md S11).
/// Without the second part, gravity accumulates in the samples inside walls and G2P hands it
/// to the particles next to them: a column of water at rest does not stay at rest.
pub fn solids_at_rest(method: Method, ctx: &OpContext, vel: &mut StaggeredVelocity) {
    visit_components(method, ctx, vel, 1, |st, u, (point, _)| {
        let in_solid = || {
            let (cells, n) = point.incident();
            cells[..n].iter().any(|&c| ctx.classes.get(c) == CellClass::Solid)
        };
        if st == ComponentStatus::Neumann || (st == ComponentStatus::Inactive && in_solid()) {
            *u = 0.0;
        }
    });
}

/// Visit every stored component that can touch a fluid cell (inside the fluid cells'
/// bounding box, [`tflip_grid::Lattice::touching`]) with its point, status and a mutable
/// reference, in parallel over z-planes. Components outside are `Inactive` and not visited.
pub(crate) fn for_each_component(
    method: Method,
    ctx: &OpContext,
    vel: &mut StaggeredVelocity,
    f: impl Fn(ComponentStatus, &mut f64, (Point, Axis)) + Sync,
) {
    visit_components(method, ctx, vel, 0, f)
}

/// [`for_each_component`] over the fluid's bounding box widened by `margin` cells.
fn visit_components(
    method: Method,
    ctx: &OpContext,
    vel: &mut StaggeredVelocity,
    margin: i64,
    f: impl Fn(ComponentStatus, &mut f64, (Point, Axis)) + Sync,
) {
    let Some((lo, hi)) = ctx.classes.bounding_box(CellClass::Fluid) else { return };
    let (lo, hi) = (lo.map(|v| v - margin), hi.map(|v| v + margin));
    let dims = ctx.dims;
    for c in velocity_components(&dims, method.uses_edges() && vel.edges.is_some()) {
        let Some([bx, by, bz]) = c.lattice.touching(lo, hi) else { continue };
        let (sx, plane) = (c.lattice.shape[0], c.lattice.plane());
        let point = |at: tflip_grid::Cell| match c.storage {
            Storage::Face(axis) => Point::Face { axis, at },
            Storage::Edge { along, .. } => Point::Edge { along, at },
        };
        vel.component_mut(c.storage).par_chunks_mut(plane).enumerate().skip(bz.start).take(bz.len()).for_each(
            |(z, values)| {
                for y in by.clone() {
                    for x in bx.clone() {
                        let p = point([x as i64, y as i64, z as i64]);
                        f(p.status(ctx, c.comp), &mut values[x + sx * y], (p, c.comp));
                    }
                }
            },
        );
    }
}
