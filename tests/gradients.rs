//! Point operators and boundary rules (docs/deviations.md D3, D5, D7).
mod common;
use tflip::grid::{Axis, CellClass, CellClasses, GridDims, TensorField};
use tflip::ops::gradient::raw_gradient;
use tflip::ops::mask::{cell_mask, fold_boundary, Offset27, CENTRE};
use tflip::ops::{ComponentStatus, Method, OpContext, Point};

fn fluid_box(n: usize) -> CellClasses {
    CellClasses::filled(GridDims::new([n; 3], 1.0), CellClass::Fluid)
}

/// D3: the tangential part of the face gradient (eq. 3.13) of p = y is 1 under the mean
/// (÷4h, as in eq. 4.2) and 2 under the printed ÷2h.
#[test]
fn tangential_face_gradient_readings() {
    let classes = fluid_box(5);
    let field = TensorField::identity(classes.dims);
    let ctx = OpContext::new(&classes, &field);
    let face = Point::Face { axis: Axis::X, at: [2, 2, 2] };
    let p = |c: [i64; 3]| c[1] as f64;
    for (method, want) in [(Method::FaceEdge, 1.0), (Method::FACE, 1.0), (Method::FACE_LITERAL, 2.0)] {
        let g = raw_gradient(method, &ctx, &face);
        assert_eq!(g[1].eval(p), want, "{method}");
        assert_eq!(g[0].eval(p), 0.0, "{method}");
    }
    // The isotropic method has no tangential part at all.
    assert!(raw_gradient(Method::Isotropic, &ctx, &face)[1].is_empty());
}

/// D5: edge Neumann per eqs. 4.10–4.11, for every solid configuration of the 4 cells.
#[test]
fn edge_neumann_configurations() {
    // Edge along z at the corner shared by (1,1), (2,1), (1,2), (2,2) in the xy plane.
    let edge = Point::Edge { along: Axis::Z, at: [2, 2, 1] };
    let ([c00, c10, c01, c11, ..], _) = edge.incident();
    for mask in 0u32..16 {
        let mut classes = fluid_box(4);
        let cells = [c00, c10, c01, c11];
        let solid: Vec<bool> = (0..4).map(|b| mask >> b & 1 == 1).collect();
        for (c, s) in cells.iter().zip(&solid) {
            if *s {
                classes.set(*c, CellClass::Solid);
            }
        }
        let field = TensorField::identity(classes.dims);
        let ctx = OpContext::new(&classes, &field);
        let [s00, s10, s01, s11] = [solid[0], solid[1], solid[2], solid[3]];
        let any_fluid = solid.iter().any(|s| !s);
        let want = |neumann: bool| match (any_fluid, neumann) {
            (false, _) => ComponentStatus::Inactive,
            (true, true) => ComponentStatus::Neumann,
            (true, false) => ComponentStatus::Free,
        };
        // x: (c1 or c2) and (c3 or c4) solid, with c1 = c00, c2 = c10, c3 = c01, c4 = c11.
        assert_eq!(edge.status(&ctx, Axis::X), want((s00 || s10) && (s01 || s11)), "x, solids {solid:?}");
        assert_eq!(edge.status(&ctx, Axis::Y), want((s00 || s01) && (s10 || s11)), "y, solids {solid:?}");
    }
}

/// The 27-point method's corners (docs/deviations.md S19), all 256 solid configurations of
/// the 8 incident cells: a component is Neumann exactly when its gradient has no term (every
/// pair across the corner along it has a solid cell), so no flux is dropped and no free
/// component is left without a gradient; and on a linear pressure p = x + 2y + 3z every
/// component with at least one open pair is exact.
#[test]
fn corner_neumann_is_where_the_gradient_vanishes() {
    let corner = Point::Corner { at: [2, 2, 2] };
    let (cells, n) = corner.incident();
    assert_eq!(n, 8);
    for mask in 0u32..256 {
        let mut classes = fluid_box(4);
        for (b, c) in cells.iter().enumerate() {
            if mask >> b & 1 == 1 {
                classes.set(*c, CellClass::Solid);
            }
        }
        let field = TensorField::identity(classes.dims);
        let ctx = OpContext::new(&classes, &field);
        let g = raw_gradient(Method::FaceEdgeCorner, &ctx, &corner);
        for d in Axis::ALL {
            let status = corner.status(&ctx, d);
            if mask == 255 {
                assert_eq!(status, ComponentStatus::Inactive);
                continue;
            }
            let empty = g[d.index()].iter().all(|(_, w)| w == 0.0);
            assert_eq!(status == ComponentStatus::Neumann, empty, "solids {mask:08b}, component {d:?}: {status:?}");
            if !empty {
                let p = |c: [i64; 3]| c[0] as f64 + 2.0 * c[1] as f64 + 3.0 * c[2] as f64;
                let v = g[d.index()].eval(p);
                assert!((v - (1 + d.index()) as f64).abs() < 1e-14, "solids {mask:08b}, component {d:?}: {v}");
            }
        }
    }
}

/// D7: the face method folds a solid neighbour's weight into the centre, which for T = I is
/// the classical Neumann row (centre −5 next to one wall); the consistent methods give the
/// same row from the Neumann face itself.
#[test]
fn wall_rows_are_classical_for_identity() {
    let mut classes = fluid_box(5);
    classes.set([3, 2, 2], CellClass::Solid);
    let field = TensorField::identity(classes.dims);
    let ctx = OpContext::new(&classes, &field);
    let c = [2, 2, 2];
    for method in [Method::FACE, Method::FacesOnly, Method::Isotropic] {
        let m = fold_boundary(&cell_mask(method, &ctx, c), &ctx, c);
        assert!((m[CENTRE] + 5.0).abs() < 1e-14, "{method}: centre {}", m[CENTRE]);
        assert_eq!(m[Offset27::of([1, 0, 0]).index()], 0.0, "{method}");
        assert!((m[Offset27::of([-1, 0, 0]).index()] - 1.0).abs() < 1e-14, "{method}");
        assert!(m.iter().sum::<f64>().abs() < 1e-13, "{method}: Neumann row must annihilate constants");
    }
}

/// Every method: the four defaults, the 27-point method and the face method's literal reading.
fn every_method() -> Vec<Method> {
    let mut methods = Method::ALL_DEFAULT.to_vec();
    methods.push(Method::FaceEdgeCorner);
    methods.push(Method::FACE_LITERAL);
    methods
}

/// Every sample of a lattice: its index and coordinates, in storage order.
fn every_sample(l: &tflip::grid::layout::Lattice) -> impl Iterator<Item = (usize, [i64; 3])> + '_ {
    l.samples_in(std::array::from_fn(|d| 0..l.shape[d]))
}

/// Random classes (fluid, empty, solid) and random SPD tensors on a small grid.
fn random_world(seed: u64) -> (CellClasses, TensorField) {
    random_world_in([5, 4, 6], seed, fluid_solid_empty(0.5, 0.75))
}

/// The class of a uniform draw `r`: `first.0` below `first.1`, `second.0` below `second.1`
/// (cumulative), empty above.
fn class_of_draw(first: (CellClass, f64), second: (CellClass, f64)) -> impl Fn(f64) -> CellClass {
    move |r| {
        if r < first.1 {
            first.0
        } else if r < second.1 {
            second.0
        } else {
            CellClass::Empty
        }
    }
}

/// Fluid below `fluid`, solid below `solid`, else empty.
fn fluid_solid_empty(fluid: f64, solid: f64) -> impl Fn(f64) -> CellClass {
    class_of_draw((CellClass::Fluid, fluid), (CellClass::Solid, solid))
}

/// Solid below `solid`, fluid below `fluid`, else empty.
fn solid_fluid_empty(solid: f64, fluid: f64) -> impl Fn(f64) -> CellClass {
    class_of_draw((CellClass::Solid, solid), (CellClass::Fluid, fluid))
}

/// Random SPD tensors on a grid of `n` cells (h = 0.5), each cell's class `class(r)` of a
/// uniform draw `r`.
fn random_world_in(n: [usize; 3], seed: u64, class: impl Fn(f64) -> CellClass) -> (CellClasses, TensorField) {
    let dims = GridDims::new(n, 0.5);
    let mut rng = common::Rng::new(seed);
    let mut classes = CellClasses::filled(dims, CellClass::Empty);
    let mut field = TensorField::identity(dims);
    for c in dims.cells().collect::<Vec<_>>() {
        classes.set(c, class(rng.uniform()));
        field.set(c, rng.spd(1e-3, 3.0));
    }
    (classes, field)
}

/// `t_gradient_values`, each point's components sharing the raw gradients, is bit for bit
/// the sum of `t_gradient_each`'s terms (what the update subtracted before it): every
/// method, every point of its layout, every choice of wanted components.
#[test]
fn point_gradient_values_are_the_summed_terms() {
    use tflip::grid::layout::velocity_points;
    use tflip::ops::gradient::{t_gradient_each, t_gradient_values};
    for seed in 0..3 {
        let (classes, field) = random_world(seed);
        let ctx = OpContext::new(&classes, &field);
        let p: Vec<f64> = (0..classes.dims.num_cells()).map(|i| ((i * 7919) % 101) as f64 / 13.0 - 3.0).collect();
        let q = |c: [i64; 3]| classes.dims.try_index(c).map_or(0.0, |i| if classes.classes[i] == CellClass::Fluid { p[i] } else { 0.0 });
        for method in every_method() {
            for pl in velocity_points(&classes.dims, method.layout()) {
                let comps: Vec<Axis> = pl.components.iter().map(|c| c.comp).collect();
                for (_, at) in every_sample(&pl.lattice) {
                    let point = Point::of_sample(pl.components[0].storage, at);
                    for pattern in 1u32..1 << comps.len() {
                        let wanted = [0, 1, 2].map(|k| pattern >> k & 1 == 1);
                        let got = t_gradient_values(method, &ctx, &point, &comps, wanted, q);
                        for (k, comp) in comps.iter().enumerate() {
                            let mut want = 0.0;
                            if wanted[k] {
                                t_gradient_each(method, &ctx, &point, *comp, &mut |c, w| want += w * q(c));
                            }
                            assert_eq!(got[k].to_bits(), want.to_bits(), "{method} {point:?} {comp:?} wanted {wanted:?}");
                        }
                    }
                }
            }
        }
    }
}

/// A fluid cell's mask before folding reads the solid cells of its block but not which of
/// the others are fluid and which empty (the mask cache keys it by tensors and solids only,
/// and folds each row's classes in afterwards): every method, every fluid cell of random
/// grids, the mask bit for bit the same after the other non-solid cells are re-drawn
/// between fluid and empty.
#[test]
fn unfolded_masks_do_not_read_fluid_or_empty() {
    for seed in 0..4 {
        let (classes, field) = random_world(30 + seed);
        let mut rng = common::Rng::new(40 + seed);
        let mut redrawn = classes.clone();
        for c in redrawn.classes.iter_mut().filter(|c| **c != CellClass::Solid) {
            *c = if rng.uniform() < 0.5 { CellClass::Fluid } else { CellClass::Empty };
        }
        let (ctx, ctx2) = (OpContext::new(&classes, &field), OpContext::new(&redrawn, &field));
        for method in every_method() {
            for c in classes.dims.cells().filter(|c| classes.get(*c) == CellClass::Fluid) {
                let mut with_centre = redrawn.clone();
                with_centre.set(c, CellClass::Fluid);
                let ctx2 = if redrawn.get(c) == CellClass::Fluid { ctx2 } else { OpContext::new(&with_centre, &field) };
                let (a, b) = (cell_mask(method, &ctx, c), cell_mask(method, &ctx2, c));
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{method} cell {c:?}");
            }
        }
    }
}

/// The velocity update's fast path, `GradientKernel`: it serves exactly the points whose
/// `at` cell lies inside the grid with no solid cell inside the grid in its 3×3×3
/// neighbourhood (on the grid's border too, where the cells past it are solid), and there
/// gives `Point::statuses` and `t_gradient_values` on the free components bit for bit — for
/// every method, pressures held in fluid cells (the update) and in empty ones (the surface
/// pressure), on grids with a few solid cells scattered through them; it calls a point far
/// from solids exactly when that neighbourhood is also inside the grid.
#[test]
fn the_gradient_kernel_is_the_general_update() {
    use tflip::grid::layout::velocity_points;
    use tflip::ops::gradient::{t_gradient_values, GradientKernel, KernelTables};
    for seed in 0..3 {
        // A few solid cells scattered through fluid and empty ones.
        let (classes, field) = random_world_in([9, 8, 10], 100 + seed, solid_fluid_empty(0.015, 0.6));
        let dims = classes.dims;
        let mut rng = common::Rng::new(200 + seed);
        let ctx = OpContext::new(&classes, &field);
        let p: Vec<f64> = (0..dims.num_cells()).map(|_| rng.uniform() * 4.0 - 2.0).collect();
        let no_solid_inside = |at: [i64; 3]| {
            dims.try_index(at).is_some()
                && Offset27::all().all(|o| dims.try_index(o.cell(at)).is_none_or(|i| classes.classes[i] != CellClass::Solid))
        };
        let clear = |at: [i64; 3]| {
            let n = dims.n();
            (0..3).all(|d| at[d] >= 1 && at[d] + 2 <= n[d] as i64) && Offset27::all().all(|o| classes.get(o.cell(at)) != CellClass::Solid)
        };
        for method in every_method() {
            let kernel = GradientKernel::new(method, &ctx);
            // The simulator's kernels read tables built once for every border position.
            let shared = GradientKernel::with_tables(method, &ctx, std::sync::Arc::new(KernelTables::new(method, dims.h)));
            let (mut served, mut on_border, mut points) = (0, 0, 0);
            for held in [CellClass::Fluid, CellClass::Empty] {
                let q = |c: [i64; 3]| dims.try_index(c).map_or(0.0, |i| if classes.classes[i] == held { p[i] } else { 0.0 });
                for pl in velocity_points(&dims, method.layout()) {
                    let comps: Vec<Axis> = pl.components.iter().map(|c| c.comp).collect();
                    for (_, at) in every_sample(&pl.lattice) {
                        let point = Point::of_sample(pl.components[0].storage, at);
                        let got = kernel.values(&point, &comps, held, &p);
                        let bits = |v: &Option<([ComponentStatus; 3], [f64; 3])>| v.map(|(s, g)| (s, g.map(f64::to_bits)));
                        assert_eq!(bits(&shared.values(&point, &comps, held, &p)), bits(&got), "{method} {point:?}: shared tables");
                        assert_eq!(shared.far_from_solids(&point), kernel.far_from_solids(&point), "{method} {point:?}");
                        points += 1;
                        assert_eq!(got.is_some(), no_solid_inside(at), "{method} {point:?}: served");
                        assert_eq!(kernel.far_from_solids(&point), clear(at), "{method} {point:?}");
                        let Some((statuses, g)) = got else { continue };
                        served += 1;
                        on_border += usize::from(!clear(at));
                        assert_eq!(statuses, point.statuses(&ctx), "{method} {point:?}");
                        let free = statuses.map(|s| s == ComponentStatus::Free);
                        let want =
                            if free.iter().any(|f| *f) { t_gradient_values(method, &ctx, &point, &comps, free, q) } else { [0.0; 3] };
                        assert_eq!(g.map(f64::to_bits), want.map(f64::to_bits), "{method} {point:?} held in {held:?}");
                    }
                }
            }
            // The kernel is exercised: a good share of the points is served.
            assert!(served * 5 > points, "{method}: {served} of {points} points served");
            // Border points among them (the grid is 8–10 cells wide: most layers touch it).
            assert!(on_border * 3 > served, "{method}: {on_border} of {served} served points on the border");
        }
    }
}

/// Kernels built on one set of tables over a sequence of grids (the tables keep the border
/// codes of the last grid and solid cells) serve the points and give the values of a kernel
/// built afresh on each: the same solids again (the kept codes), other solids on the same
/// grid, another grid with the same cell size.
#[test]
fn kernels_sharing_tables_follow_the_solids_they_are_built_on() {
    use tflip::grid::layout::velocity_points;
    use tflip::ops::gradient::{GradientKernel, KernelTables};
    let worlds = [
        random_world_in([9, 8, 10], 500, solid_fluid_empty(0.02, 0.6)),
        random_world_in([9, 8, 10], 500, solid_fluid_empty(0.02, 0.6)),
        random_world_in([9, 8, 10], 501, solid_fluid_empty(0.03, 0.6)),
        random_world_in([9, 8, 10], 502, solid_fluid_empty(0.0, 0.6)),
        random_world_in([7, 9, 8], 503, solid_fluid_empty(0.02, 0.6)),
    ];
    for method in every_method() {
        let tables = std::sync::Arc::new(KernelTables::new(method, 0.5));
        for (w, (classes, field)) in worlds.iter().enumerate() {
            let dims = classes.dims;
            let ctx = OpContext::new(classes, field);
            let p: Vec<f64> = (0..dims.num_cells()).map(|i| (i % 17) as f64 * 0.3 - 2.0).collect();
            let shared = GradientKernel::with_tables(method, &ctx, tables.clone());
            let fresh = GradientKernel::new(method, &ctx);
            let mut served = 0;
            for pl in velocity_points(&dims, method.layout()) {
                let comps: Vec<Axis> = pl.components.iter().map(|c| c.comp).collect();
                for (_, at) in every_sample(&pl.lattice) {
                    let point = Point::of_sample(pl.components[0].storage, at);
                    let bits = |v: Option<([ComponentStatus; 3], [f64; 3])>| v.map(|(s, g)| (s, g.map(f64::to_bits)));
                    let want = bits(fresh.values(&point, &comps, CellClass::Fluid, &p));
                    served += usize::from(want.is_some());
                    assert_eq!(bits(shared.values(&point, &comps, CellClass::Fluid, &p)), want, "{method}, world {w}, {point:?}");
                    assert_eq!(shared.far_from_solids(&point), fresh.far_from_solids(&point), "{method}, world {w}, {point:?}");
                }
            }
            assert!(served > 0, "{method}, world {w}: no point served");
        }
    }
}

/// `for_each_point` visits every point with a fluid incident cell exactly once (and no point
/// twice), in its row ranges of the fluid cells.
#[test]
fn the_point_walk_visits_every_point_touching_fluid_once() {
    use tflip::grid::layout::{velocity_components, Layout};
    use tflip::grid::StaggeredVelocity;
    for seed in 0..4 {
        let (mut classes, field) = random_world(10 + seed);
        if seed == 3 {
            // Sparse fluid: a few cells only, so most rows have none.
            for c in classes.classes.iter_mut().filter(|c| **c == CellClass::Fluid).skip(3) {
                *c = CellClass::Empty;
            }
        }
        let ctx = OpContext::new(&classes, &field);
        for layout in [Layout::Faces, Layout::FacesEdges, Layout::FacesEdgesCorners] {
            let mut vel = StaggeredVelocity::zeros(classes.dims, layout);
            tflip::projection::for_each_point(layout, &ctx, &mut vel, |_, _, u| u.iter_mut().for_each(|v| *v += 1.0));
            for c in velocity_components(&classes.dims, layout) {
                for (i, at) in every_sample(&c.lattice) {
                    let point = Point::of_sample(c.storage, at);
                    let (cells, n) = point.incident();
                    let touches = cells[..n].iter().any(|x| classes.get(*x) == CellClass::Fluid);
                    let visits = vel.component(c.storage)[i];
                    assert!(
                        visits <= 1.0 && (!touches || visits == 1.0),
                        "{layout:?} {point:?}: {visits} visits, touches fluid: {touches}"
                    );
                }
            }
        }
    }
}

/// The boundary pressure (the top push's: values held in a few empty cells, +0 in the rest)
/// subtracts exactly the general update at every point of the layout, bit for bit, though
/// it visits only the points next to the cells whose value is not +0: every method, a few
/// solid cells among fluid and empty ones, a velocity with ±0 and NaN entries (a point whose
/// gradient is skipped must keep them as the update leaves them).
#[test]
fn the_boundary_pressure_is_the_general_update_at_every_point() {
    use tflip::grid::layout::velocity_points;
    use tflip::grid::StaggeredVelocity;
    use tflip::ops::gradient::t_gradient_values;
    for seed in 0..3 {
        let (classes, field) = random_world_in([9, 8, 10], 300 + seed, solid_fluid_empty(0.03, 0.55));
        let dims = classes.dims;
        let ctx = OpContext::new(&classes, &field);
        let mut rng = common::Rng::new(400 + seed);
        // A few held values (a tenth of the empty cells; one −0, which counts as held too), +0
        // elsewhere; fluid cells' values are not read.
        let p: Vec<f64> = (0..dims.num_cells())
            .map(|i| match (classes.classes[i], rng.uniform()) {
                (CellClass::Fluid, r) => r * 7.0 - 3.0,
                (CellClass::Empty, r) if r < 0.1 => r * 40.0 - 1.0,
                (CellClass::Empty, r) if r < 0.11 => -0.0,
                _ => 0.0,
            })
            .collect();
        let held = |c: [i64; 3]| dims.try_index(c).map_or(0.0, |i| if classes.classes[i] == CellClass::Empty { p[i] } else { 0.0 });
        for method in every_method() {
            let layout = method.layout();
            let mut start = StaggeredVelocity::zeros(dims, layout);
            for pl in velocity_points(&dims, layout) {
                for c in &pl.components {
                    for u in start.component_mut(c.storage).iter_mut() {
                        let r = rng.uniform();
                        *u = if r < 0.1 {
                            -0.0
                        } else if r < 0.2 {
                            0.0
                        } else if r < 0.21 {
                            f64::NAN
                        } else {
                            r * 2.0 - 1.0
                        };
                    }
                }
            }
            // The general update at every point of every lattice.
            let mut want = start.clone();
            let (mut changed, mut zeros_kept) = (0, 0);
            for pl in velocity_points(&dims, layout) {
                let comps: Vec<Axis> = pl.components.iter().map(|c| c.comp).collect();
                for (idx, at) in every_sample(&pl.lattice) {
                    let point = Point::of_sample(pl.components[0].storage, at);
                    let free = point.statuses(&ctx).map(|s| s == ComponentStatus::Free);
                    if !free.iter().any(|f| *f) {
                        continue;
                    }
                    let g = t_gradient_values(method, &ctx, &point, &comps, free, held);
                    for (k, c) in pl.components.iter().enumerate().filter(|(k, _)| free[*k]) {
                        let u = &mut want.component_mut(c.storage)[idx];
                        changed += usize::from(g[k] != 0.0);
                        zeros_kept += usize::from(*u == 0.0 && g[k] == 0.0);
                        *u -= g[k];
                    }
                }
            }
            let mut got = start.clone();
            tflip::projection::StencilProjection { method }.apply_boundary_pressure(&ctx, &p, &mut got);
            for pl in velocity_points(&dims, layout) {
                for c in &pl.components {
                    let (g, w) = (got.component(c.storage), want.component(c.storage));
                    let first = g.iter().zip(w).position(|(g, w)| g.to_bits() != w.to_bits());
                    assert!(first.is_none(), "{method} {:?}: sample {first:?} differs", c.storage);
                }
            }
            // Both kinds of point are there: ones the push moves, and free ones it leaves.
            assert!(changed > 20 && zeros_kept > 20, "{method}: {changed} moved, {zeros_kept} free ±0 kept");
        }
    }
}

/// `Point::statuses` is `Point::status` of each of the point's own components, in their
/// order, and `Inactive` past their count, at every point of every lattice of random worlds
/// (interior, border, solid, fluid and empty neighbourhoods).
#[test]
fn statuses_are_each_components_status() {
    use tflip::grid::layout::{velocity_components, Layout};
    for seed in 0..3 {
        let (classes, field) = random_world(20 + seed);
        let ctx = OpContext::new(&classes, &field);
        let mut seen = [0usize; 3];
        for c in velocity_components(&classes.dims, Layout::FacesEdgesCorners) {
            for (_, at) in every_sample(&c.lattice) {
                let point = Point::of_sample(c.storage, at);
                let (comps, n) = point.components();
                let got = point.statuses(&ctx);
                for k in 0..3 {
                    let want = if k < n { point.status(&ctx, comps[k]) } else { ComponentStatus::Inactive };
                    assert_eq!(got[k], want, "{point:?} component {k}");
                }
                for st in &got[..n] {
                    seen[*st as usize] += 1;
                }
            }
        }
        assert!(seen.iter().all(|&s| s > 0), "world {seed}: every status occurs ({seen:?})");
    }
}

/// The divergence kernel (each cell's surface terms translated from the origin cell) is bit
/// for bit `divergence` at every cell — interior and border, fluid or not — for every
/// method, on velocities with every stored component random, and on a velocity lacking the
/// method's edges (where both read those as 0).
#[test]
fn the_translated_divergence_kernel_is_the_divergence() {
    use tflip::grid::layout::{velocity_components, Layout};
    use tflip::grid::StaggeredVelocity;
    use tflip::ops::divergence::{divergence, DivergenceKernel};
    for seed in 0..3 {
        let (classes, field) = random_world(seed);
        let ctx = OpContext::new(&classes, &field);
        let dims = classes.dims;
        let mut rng = common::Rng::new(100 + seed);
        for method in every_method() {
            for layout in [method.layout(), Layout::FacesEdgesCorners, Layout::Faces] {
                let mut vel = StaggeredVelocity::zeros(dims, layout);
                for c in velocity_components(&dims, layout) {
                    for u in vel.component_mut(c.storage) {
                        *u = rng.uniform() * 4.0 - 2.0;
                    }
                }
                let kernel = DivergenceKernel::new(method, &vel);
                for c in dims.cells() {
                    let (got, want) = (kernel.at(&ctx, c), divergence(method, &ctx, &vel, c));
                    assert_eq!(got.to_bits(), want.to_bits(), "{method} on {layout:?} at {c:?}: {got} vs {want}");
                }
            }
        }
    }
}

/// S11 as a rule on each sample, evaluated here from the point's incident cells and its
/// status: `SolidRest::apply` sets a sample to rest exactly when it has a solid incident
/// cell and either no fluid one or a Neumann status; every other sample keeps its value.
/// Every method, random classes with many solids.
#[test]
fn solid_rest_is_the_rule_on_every_sample() {
    use tflip::grid::layout::velocity_components;
    use tflip::grid::StaggeredVelocity;
    for seed in 0..4 {
        let (classes, field) = random_world_in([6, 5, 7], 40 + seed, fluid_solid_empty(0.45, 0.75));
        let mut solids = classes.clone();
        solids.classes.iter_mut().filter(|c| **c != CellClass::Solid).for_each(|c| *c = CellClass::Empty);
        let ctx = OpContext::new(&classes, &field);
        for method in every_method() {
            let layout = method.layout();
            let mut vel = StaggeredVelocity::from_fn(classes.dims, layout, |x, a| 1.0 + x[0] + 2.0 * x[1] + 3.0 * x[2] + a.index() as f64);
            let before = vel.clone();
            tflip::projection::SolidRest::new(method, &solids).apply(&ctx, &mut vel);
            let (mut rested, mut kept_by_solid) = (0, 0);
            for c in velocity_components(&classes.dims, layout) {
                for (idx, at) in every_sample(&c.lattice) {
                    let p = Point::of_sample(c.storage, at);
                    let (cells, n) = p.incident();
                    let has = |k: CellClass| cells[..n].iter().any(|x| classes.get(*x) == k);
                    let rest = has(CellClass::Solid) && (!has(CellClass::Fluid) || p.status(&ctx, c.comp) == ComponentStatus::Neumann);
                    let (got, was) = (vel.component(c.storage)[idx], before.component(c.storage)[idx]);
                    let want = if rest { 0.0 } else { was };
                    assert_eq!(got, want, "{method:?} seed {seed}: {p:?} component {:?}", c.comp);
                    rested += rest as usize;
                    kept_by_solid += (!rest && has(CellClass::Solid)) as usize;
                }
            }
            // A face by a solid is Neumann once fluid touches it; an edge can stay free.
            let free_expected = if layout.has_edges() { 5 } else { 0 };
            assert!(
                rested > 20 && kept_by_solid >= free_expected,
                "{method:?}: the worlds must rest samples ({rested}) and keep free ones by solids ({kept_by_solid})"
            );
        }
    }
}
