//! The projection's boundary rules on the stored velocity: Neumann components set to the
//! solids' velocity, the simulator's static solids put at rest, and the walk over every
//! point that can touch fluid (the update and the surface rules use it).
use rayon::prelude::*;
use tflip_grid::layout::{velocity_components, velocity_points, Layout, Storage};
use tflip_grid::{Axis, CellClass, RowExtents, StaggeredVelocity};
use tflip_ops::gradient::GradientKernel;
use tflip_ops::{ComponentStatus, Method, OpContext, Point};

/// Set every Neumann component to the solid velocity (0: solids are static, thesis §5). This
/// is the projection's own boundary rule (the `N` of the explicit operators).
pub fn neumann_to_solid(method: Method, ctx: &OpContext, vel: &mut StaggeredVelocity) {
    neumann_to_solid_with(&GradientKernel::new(method, ctx), method, vel)
}

/// [`neumann_to_solid`] on the context of `kernel`, built by the caller: it skips the
/// points with no solid cell near them ([`GradientKernel::far_from_solids`]; none of their
/// components can be Neumann).
pub(crate) fn neumann_to_solid_with(kernel: &GradientKernel, method: Method, vel: &mut StaggeredVelocity) {
    let ctx = kernel.context();
    for_each_point(method.layout(), ctx, vel, |point, _, u| {
        if kernel.far_from_solids(&point) {
            return;
        }
        for (u, st) in u.iter_mut().zip(point.statuses(ctx)) {
            if st == ComponentStatus::Neumann {
                *u = 0.0;
            }
        }
    });
}

/// The simulator's static solids (METHOD.md: "solid faces and edges are static"): every
/// Neumann component, and every component with a solid incident cell and no fluid one (inside
/// a wall, or on a solid's face towards air), is set to the solid velocity 0
/// (docs/deviations.md S11). Without the second part, gravity accumulates in the samples
/// inside walls and G2P hands it to the particles next to them: a column of water at rest
/// does not stay at rest. The samples with a solid incident cell are found once (solids are
/// static); each step only their status is evaluated.
/// The static solids with every other cell fluid (to ask a point's Neumann status).
struct SolidsAndFluid<'a>(&'a tflip_grid::CellClasses, nalgebra::Matrix3<f64>);
impl tflip_ops::CellView for SolidsAndFluid<'_> {
    fn h(&self) -> f64 {
        self.0.dims.h
    }
    fn class(&self, c: tflip_grid::Cell) -> CellClass {
        match self.0.get(c) {
            CellClass::Solid => CellClass::Solid,
            _ => CellClass::Fluid,
        }
    }
    fn tensor(&self, _: tflip_grid::Cell) -> &nalgebra::Matrix3<f64> {
        &self.1 // the status reads no tensor
    }
}

pub struct SolidRest {
    /// Per stored component: the samples with a solid incident cell, as the samples set to
    /// rest whatever the classes (no non-solid incident cell, or Neumann once fluid touches
    /// them) and those whose rest depends on whether a fluid cell touches them.
    samples: Vec<(Storage, Vec<usize>, Vec<SolidSample>)>,
}

/// A sample with a solid incident cell that is not Neumann once fluid touches it: its index
/// and its non-solid incident cells (at most 7).
struct SolidSample {
    idx: usize,
    open: [usize; 8],
    n_open: u8,
}

impl SolidRest {
    /// For the components `method` stores and projects ([`Method::layout`]).
    pub fn new(method: Method, solids: &tflip_grid::CellClasses) -> Self {
        let dims = solids.dims;
        let samples = velocity_components(&dims, method.layout())
            .into_iter()
            .map(|c| {
                let full = [0..c.lattice.shape[0], 0..c.lattice.shape[1], 0..c.lattice.shape[2]];
                let list = c
                    .lattice
                    .samples_in(full)
                    .filter_map(|(idx, at)| {
                        let p = Point::of_sample(c.storage, at);
                        let (cells, n) = p.incident();
                        let solid = |x: &tflip_grid::Cell| solids.get(*x) == CellClass::Solid;
                        if !cells[..n].iter().any(solid) {
                            return None;
                        }
                        let mut open = [0; 8];
                        let mut n_open = 0;
                        for x in cells[..n].iter().filter(|x| !solid(x)) {
                            open[n_open] = dims.index(*x);
                            n_open += 1;
                        }
                        // The status the projection gives it once fluid touches it (Neumann
                        // depends on the solids only): every non-solid cell seen as fluid.
                        let neumann = n_open > 0
                            && p.status(&SolidsAndFluid(solids, nalgebra::Matrix3::identity()), c.comp) == ComponentStatus::Neumann;
                        // `apply` zeroes a sample with no fluid incident cell or a Neumann one:
                        // with no open cell, or Neumann, that holds at every step.
                        Some((n_open == 0 || neumann, SolidSample { idx, open, n_open: n_open as u8 }))
                    })
                    .collect::<Vec<(bool, SolidSample)>>();
                let (always, checked): (Vec<_>, Vec<_>) = list.into_iter().partition(|(always, _)| *always);
                (c.storage, always.into_iter().map(|(_, s)| s.idx).collect(), checked.into_iter().map(|(_, s)| s).collect())
            })
            .collect();
        SolidRest { samples }
    }

    /// Put the solids at rest in `vel` for the current classes.
    pub fn apply(&self, ctx: &OpContext, vel: &mut StaggeredVelocity) {
        let classes = &ctx.classes.classes;
        for (storage, always, list) in &self.samples {
            let values = vel.component_mut(*storage);
            for &i in always {
                values[i] = 0.0;
            }
            for s in list {
                let fluid = s.open[..s.n_open as usize].iter().any(|&i| classes[i] == CellClass::Fluid);
                // Inactive (no fluid): the solid's velocity (the Neumann samples are all in
                // `always`). Free edges keep theirs.
                if !fluid {
                    values[s.idx] = 0.0;
                }
            }
        }
    }
}

/// Visit every point of `layout` (faces; edges; corners) with a fluid incident cell, and
/// only those — per sample row, the runs of samples touching the fluid runs of the cell rows
/// incident to it ([`tflip_grid::Lattice::runs_touching`]) — with its stored components
/// (`comps`, storage order) and their values (`u`, written back after `f`), in parallel over
/// z-planes. Each point is visited at most once and sees only its own values, so the result
/// does not depend on the thread count. Points not visited are `Inactive`. (A walk over each
/// row's span from its first to its last fluid cell visited 34 points per fluid cell on
/// parameters_a, whose splashes leave a few fluid cells far apart in many rows; every
/// caller's rule leaves a point without a fluid incident cell as it is, so visiting the
/// points of fluid runs alone changes no bit.)
pub fn for_each_point(layout: Layout, ctx: &OpContext, vel: &mut StaggeredVelocity, f: impl Fn(Point, &[Axis], &mut [f64]) + Sync) {
    for_each_point_touching(layout, ctx, &ctx.classes.row_extents(CellClass::Fluid), vel, f)
}

/// [`for_each_point`] over the points that touch a cell of `rows` (per sample row, the
/// samples touching the runs of `rows` in the cell rows incident to it) instead of a fluid
/// cell.
pub fn for_each_point_touching(
    layout: Layout,
    ctx: &OpContext,
    rows: &RowExtents,
    vel: &mut StaggeredVelocity,
    f: impl Fn(Point, &[Axis], &mut [f64]) + Sync,
) {
    let Some((lo, hi)) = rows.bounding_box() else { return };
    for pl in velocity_points(&ctx.dims, layout.min(vel.layout())) {
        let Some([_, by, bz]) = pl.lattice.touching(lo, hi) else { continue };
        let (sx, plane) = (pl.lattice.shape[0], pl.lattice.plane());
        let comps: Vec<Axis> = pl.components.iter().map(|c| c.comp).collect();
        let storage = pl.components[0].storage;
        // The order the callers' per-point rules (`Point::statuses`) give the components in.
        let (own, n) = Point::of_sample(storage, [0; 3]).components();
        assert_eq!(comps, own[..n], "point walk: component order of {storage:?}");
        // Per z-plane of the box: that plane of each component's array.
        let mut planes: Vec<Vec<&mut [f64]>> = bz.clone().map(|_| Vec::with_capacity(comps.len())).collect();
        for array in vel.point_arrays_mut(&pl) {
            for (z, chunk) in array.chunks_mut(plane).enumerate().skip(bz.start).take(bz.len()) {
                planes[z - bz.start].push(chunk);
            }
        }
        planes.into_par_iter().enumerate().for_each(|(dz, mut values)| {
            let z = bz.start + dz;
            let mut u = [0.0; 3];
            let u = &mut u[..comps.len()];
            let mut runs = Vec::new();
            for y in by.clone() {
                pl.lattice.runs_touching(rows, y, z, &mut runs);
                for x in runs.iter().flat_map(|r| r.clone()) {
                    let i = x + sx * y;
                    for (k, v) in values.iter().enumerate() {
                        u[k] = v[i];
                    }
                    f(Point::of_sample(storage, [x as i64, y as i64, z as i64]), &comps, u);
                    for (k, v) in values.iter_mut().enumerate() {
                        v[i] = u[k];
                    }
                }
            }
        });
    }
}
