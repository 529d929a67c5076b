//! The particle ↔ grid transfers against their definitions, evaluated independently of the
//! simulator's kernels: eq. 2.44 (and 4.15) summed directly over every particle–sample pair
//! with the hat kernel `Π_d max(0, 1 − |x_d − s_d|/h)`, linear fields reproduced exactly by
//! G2P, the cell sort keeping every particle, and the same bits for any thread count.
mod common;
use common::Rng;
use tflip::grid::{Axis, GridDims, Layout, PointStencil, StaggeredVelocity};
use tflip::sim::particles::{bin_of, sort_by_cell, Particles};
use tflip::sim::transfer::{grid_to_particles, particles_to_grid, sample_velocity, VelocitySampler};

fn random_particles(dims: &GridDims, n: usize, seed: u64) -> Particles {
    let mut rng = Rng::new(seed);
    let ext = dims.n().map(|v| v as f64 * dims.h);
    let mut p = Particles::default();
    for _ in 0..n {
        let x = [0, 1, 2].map(|d| rng.range(0.0, ext[d]));
        let v = [rng.range(-1.0, 1.0), rng.range(-2.0, 2.0), rng.range(-0.5, 3.0)];
        p.push(x, v);
    }
    p
}

/// Every layout: faces, faces + edges, faces + edges + corners.
const LAYOUTS: [Layout; 3] = [Layout::Faces, Layout::FacesEdges, Layout::FacesEdgesCorners];

/// Position of stored sample `idx` of component `comp` on a face, edge or corner lattice,
/// written out from the layout's description (README / fields.rs), not from code; the flag is
/// true off the face lattices.
fn sample_positions(dims: &GridDims, layout: Layout) -> Vec<(Axis, Vec<[f64; 3]>, bool)> {
    let n = dims.n();
    let h = dims.h;
    let grid = |half: [bool; 3]| {
        let shape = [0, 1, 2].map(|d| n[d] + usize::from(!half[d]));
        let mut out = Vec::new();
        for k in 0..shape[2] {
            for j in 0..shape[1] {
                for i in 0..shape[0] {
                    let c = [i, j, k];
                    out.push([0, 1, 2].map(|d| (c[d] as f64 + if half[d] { 0.5 } else { 0.0 }) * h));
                }
            }
        }
        out
    };
    let mut v = Vec::new();
    for a in Axis::ALL {
        let mut half = [true; 3];
        half[a.index()] = false;
        v.push((a, grid(half), false));
    }
    if layout.has_edges() {
        for e in Axis::ALL {
            let mut half = [false; 3];
            half[e.index()] = true;
            let (a, b) = e.others();
            v.push((a, grid(half), true));
            v.push((b, grid(half), true));
        }
    }
    if layout.has_corners() {
        // Cell vertices (i h, j h, k h), all three components.
        for a in Axis::ALL {
            v.push((a, grid([false; 3]), true));
        }
    }
    v
}

fn stored(vel: &StaggeredVelocity, layout: Layout) -> Vec<&Vec<f64>> {
    let mut out: Vec<&Vec<f64>> = vel.faces.face_u.iter().collect();
    if layout.has_edges() {
        let e = vel.edges.as_ref().unwrap();
        for along in 0..3 {
            out.push(&e.edge_u[along][0]);
            out.push(&e.edge_u[along][1]);
        }
    }
    if layout.has_corners() {
        out.extend(vel.corners.as_ref().unwrap().iter());
    }
    out
}

/// P2G of `p` against eq. 2.44 summed over every particle–sample pair; returns the number
/// of samples checked to round-off (those with a weight sum above 1e-6).
fn check_hat_kernel_average(dims: &GridDims, p: &mut Particles, layout: Layout) -> usize {
    let bins = sort_by_cell(p, dims);
    let vel = particles_to_grid(dims, p, &bins, layout);
    let mut checked = 0;
    for ((comp, pos, _), got) in sample_positions(dims, layout).iter().zip(stored(&vel, layout)) {
        assert_eq!(pos.len(), got.len(), "layout size");
        for (s, g) in pos.iter().zip(got) {
            let (mut num, mut den) = (0.0, 0.0);
            for (x, v) in p.x.iter().zip(&p.v) {
                let w: f64 = (0..3).map(|d| (1.0 - (x[d] - s[d]).abs() / dims.h).max(0.0)).product();
                num += w * v[comp.index()];
                den += w;
            }
            if den > 1e-6 {
                let want = num / den;
                assert!((g - want).abs() <= 1e-12 * (1.0 + want.abs()), "{layout:?} {comp:?} at {s:?}: {g} vs {want}");
                checked += 1;
            } else {
                // Weights at round-off level (particles a cell side away, or none): the ratio
                // is round-off over round-off, so only its kind is checked: 0 or a convex
                // combination of the particles within a cell side (plus round-off).
                let near = |x: &[f64; 3]| (0..3).all(|d| (x[d] - s[d]).abs() <= dims.h * (1.0 + 1e-9));
                let vs: Vec<f64> = p.x.iter().zip(&p.v).filter(|(x, _)| near(x)).map(|(_, v)| v[comp.index()]).collect();
                let (lo, hi) = vs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
                assert!(*g == 0.0 || (lo - 1e-12 <= *g && *g <= hi + 1e-12), "{layout:?} {comp:?} at {s:?}: {g} outside [{lo}, {hi}]");
            }
        }
    }
    checked
}

#[test]
fn p2g_is_the_hat_kernel_average_of_eq_2_44() {
    let dims = GridDims::new([5, 4, 6], 0.5);
    for layout in LAYOUTS {
        let mut p = random_particles(&dims, 700, 3);
        let checked = check_hat_kernel_average(&dims, &mut p, layout);
        assert!(checked > 300, "the test must hit weighted samples ({checked})");
    }
}

/// Particles filling only some cell planes (P2G accumulates only the planes they touch):
/// every sample is still the hat-kernel average, and 0 where no particle reaches — for slabs
/// at the floor, at the top, starting on an even and on an odd plane, one plane thick.
#[test]
fn p2g_is_the_hat_kernel_average_for_particles_in_a_few_planes() {
    let dims = GridDims::new([4, 3, 10], 0.5);
    let ext = dims.n().map(|v| v as f64 * dims.h);
    let mut rng = Rng::new(29);
    for (z0, z1) in [(3, 5), (0, 1), (8, 10), (4, 5), (5, 6), (2, 7)] {
        for layout in LAYOUTS {
            let mut p = Particles::default();
            for _ in 0..300 {
                let x = [rng.range(0.0, ext[0]), rng.range(0.0, ext[1]), rng.range(z0 as f64 * dims.h, z1 as f64 * dims.h)];
                p.push(x, [rng.range(-1.0, 1.0), rng.range(-2.0, 2.0), rng.range(-0.5, 3.0)]);
            }
            let checked = check_hat_kernel_average(&dims, &mut p, layout);
            assert!(checked > 50, "planes {z0}..{z1}, {layout:?}: the test must hit weighted samples ({checked})");
        }
    }
}

/// Particles on cell walls (`k h` and one ulp either side, where the bin's `x / h` and the
/// stencil's `x · (1/h)` can floor to neighbouring cells) and up to a cell outside the grid,
/// where the clamped bins and the clamped stencil meet. Samples whose weights are all at
/// round-off level are checked for what they can be (0 or a convex combination).
#[test]
fn p2g_is_the_hat_kernel_average_for_particles_on_cell_walls_and_outside() {
    // h = 0.1: walls where the two floors differ exist (not for every h: none at h = 0.3).
    let dims = GridDims::new([4, 3, 5], 0.1);
    let n = dims.n();
    let mut rng = Rng::new(17);
    let mut split = 0;
    for layout in LAYOUTS {
        let mut p = Particles::default();
        for _ in 0..600 {
            let x = [0, 1, 2].map(|d| {
                let k = (rng.range(-1.0, n[d] as f64 + 1.0)).floor();
                let wall = k * dims.h;
                match (rng.range(0.0, 3.0)) as u32 {
                    0 => wall,
                    1 => f64::from_bits(wall.to_bits() + 1),
                    _ => wall - 1e-17_f64.max(wall.abs() * f64::EPSILON),
                }
            });
            split += (0..3).filter(|&d| (x[d] / dims.h).floor() != (x[d] * (1.0 / dims.h)).floor()).count();
            p.push(x, [rng.range(-1.0, 1.0), rng.range(-2.0, 2.0), rng.range(-0.5, 3.0)]);
        }
        let checked = check_hat_kernel_average(&dims, &mut p, layout);
        assert!(checked > 100, "the test must hit weighted samples ({checked})");
    }
    assert!(split > 20, "positions where x / h and x · (1/h) round apart must occur ({split})");
}

#[test]
fn p2g_of_a_uniform_velocity_is_that_velocity_wherever_weighted() {
    let dims = GridDims::new([7, 6, 5], 0.2);
    let mut p = random_particles(&dims, 2000, 9);
    let u = [0.3, -1.7, 2.25];
    p.v.iter_mut().for_each(|v| *v = u);
    let bins = sort_by_cell(&mut p, &dims);
    for layout in LAYOUTS {
        let vel = particles_to_grid(&dims, &p, &bins, layout);
        for ((comp, _, _), got) in sample_positions(&dims, layout).iter().zip(stored(&vel, layout)) {
            for g in got {
                assert!(*g == 0.0 || (g - u[comp.index()]).abs() < 1e-14, "{layout:?}, {comp:?}: {g}");
            }
        }
    }
}

/// P2G of a linear particle field: exact at every sample whose whole kernel support holds
/// particles on a lattice symmetric about it (2 × 2 × 2 per cell at ¼ and ¾), and, with the
/// seeding's jitter (8 uniform particles per cell), off by |∇u| times the distance from the
/// sample to the weighted centroid of its particles: below 0.3 h here (0.17 h measured for
/// this seed; a kernel displaced by h/2 gives 0.5 h) — both layouts.
#[test]
fn p2g_of_a_linear_field_is_exact_on_a_symmetric_lattice_and_bounded_with_jitter() {
    let dims = GridDims::new([6, 7, 5], 0.25);
    let h = dims.h;
    let lin = |x: [f64; 3]| [0.5 + 2.0 * x[0] - x[1] + 0.25 * x[2], -1.0 + 0.5 * x[0] + 3.0 * x[2], 2.0 - x[0] + 1.5 * x[1] - 0.75 * x[2]];
    // |∇u_c| of each component.
    let grad = [(4.0f64 + 1.0 + 0.0625).sqrt(), (0.25f64 + 9.0).sqrt(), (1.0f64 + 2.25 + 0.5625).sqrt()];
    let n = dims.n();
    let mut lattice = Particles::default();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                for o in 0..8 {
                    let f = |bit: usize| if o >> bit & 1 == 0 { 0.25 } else { 0.75 };
                    let x = [(i as f64 + f(0)) * h, (j as f64 + f(1)) * h, (k as f64 + f(2)) * h];
                    lattice.push(x, lin(x));
                }
            }
        }
    }
    let mut jitter = Particles::default();
    let mut rng = Rng::new(17);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                for _ in 0..8 {
                    let x =
                        [(i as f64 + rng.range(0.0, 1.0)) * h, (j as f64 + rng.range(0.0, 1.0)) * h, (k as f64 + rng.range(0.0, 1.0)) * h];
                    jitter.push(x, lin(x));
                }
            }
        }
    }
    for layout in LAYOUTS {
        for (name, mut p) in [("lattice", lattice.clone()), ("jitter", jitter.clone())] {
            let bins = sort_by_cell(&mut p, &dims);
            let vel = particles_to_grid(&dims, &p, &bins, layout);
            let mut checked = 0;
            let mut worst = 0.0f64;
            for ((comp, pos, _), got) in sample_positions(&dims, layout).iter().zip(stored(&vel, layout)) {
                for (s, g) in pos.iter().zip(got) {
                    // Samples whose support [s − h, s + h]³ lies inside the particles' domain.
                    if !(0..3).all(|d| s[d] >= h - 1e-12 && s[d] <= n[d] as f64 * h - h + 1e-12) {
                        continue;
                    }
                    let err = (g - lin(*s)[comp.index()]).abs();
                    worst = worst.max(err);
                    checked += 1;
                    if name == "lattice" {
                        assert!(err < 1e-12, "{layout:?}, {comp:?} at {s:?}: {g} vs {}", lin(*s)[comp.index()]);
                    } else {
                        let bound = 0.3 * grad[comp.index()] * h;
                        assert!(err < bound, "{layout:?}, {comp:?} at {s:?}: error {err} ≥ 0.3 |∇u| h = {bound}");
                    }
                }
            }
            assert!(checked > 100, "{checked} samples checked");
            eprintln!("P2G of a linear field, {name}, {layout:?}: worst error {worst:.2e} over {checked} samples");
        }
    }
}

#[test]
fn g2p_reproduces_a_linear_field_at_every_interior_particle() {
    let dims = GridDims::new([6, 5, 7], 0.25);
    let f = |x: [f64; 3], a: Axis| match a {
        Axis::X => 0.5 + 2.0 * x[0] - x[1] + 0.25 * x[2],
        Axis::Y => -1.0 + 0.5 * x[0] + 3.0 * x[2],
        Axis::Z => 2.0 - x[0] + 1.5 * x[1] - 0.75 * x[2],
    };
    for layout in LAYOUTS {
        let vel = StaggeredVelocity::from_fn(dims, layout, f);
        let mut p = random_particles(&dims, 3000, 5);
        // Keep particles where every lattice's 8 samples exist (½ h from the walls).
        p = {
            let mut q = Particles::default();
            let ext = dims.n().map(|v| v as f64 * dims.h);
            for (x, v) in p.x.iter().zip(&p.v) {
                if (0..3).all(|d| x[d] > 0.5 * dims.h && x[d] < ext[d] - 0.5 * dims.h) {
                    q.push(*x, *v);
                }
            }
            q
        };
        let saved = StaggeredVelocity::zeros(dims, layout);
        let mut pic = p.clone();
        grid_to_particles(&mut pic, &vel, &saved, 1.0);
        let mut flip = p.clone();
        grid_to_particles(&mut flip, &vel, &vel, 0.0);
        for i in 0..p.len() {
            for a in Axis::ALL {
                let want = f(p.x[i], a);
                assert!((pic.v[i][a.index()] - want).abs() < 1e-12, "PIC {a:?} at {:?}", p.x[i]);
                assert!((sample_velocity(&vel, p.x[i])[a.index()] - want).abs() < 1e-12);
            }
            // FLIP with an unchanged grid keeps the particle's own velocity.
            for d in 0..3 {
                assert!((flip.v[i][d] - p.v[i][d]).abs() < 1e-14);
            }
        }
        assert!(p.len() > 1000);
    }
}

#[test]
fn sort_keeps_every_particle_and_orders_by_cell() {
    let dims = GridDims::new([9, 8, 7], 0.1);
    let p0 = random_particles(&dims, 5000, 11);
    let mut p = p0.clone();
    let bins = sort_by_cell(&mut p, &dims);
    assert_eq!(bins.total(), p.len());
    let key = |x: &[f64; 3], v: &[f64; 3]| [x, v].map(|a| a.map(f64::to_bits));
    let mut a: Vec<_> = p0.x.iter().zip(&p0.v).map(|(x, v)| key(x, v)).collect();
    let mut b: Vec<_> = p.x.iter().zip(&p.v).map(|(x, v)| key(x, v)).collect();
    a.sort();
    b.sort();
    assert_eq!(a, b, "the sort lost, duplicated or changed a particle");
    for c in 0..dims.num_cells() {
        for i in bins.range(c, c + 1) {
            assert_eq!(bin_of(&dims, p.x[i]), c, "particle {i} is not in its bin");
        }
    }
    // Stable: particles of one cell keep their earlier relative order.
    let mut again = p.clone();
    let bins2 = sort_by_cell(&mut again, &dims);
    assert_eq!(again, p);
    assert_eq!(bins2, bins);
}

/// Stable: the particles of a cell keep their earlier relative order (each carries its
/// original index in its velocity).
#[test]
fn sort_is_stable() {
    let dims = GridDims::new([5, 4, 3], 0.2);
    let mut p = random_particles(&dims, 3000, 5);
    for (i, v) in p.v.iter_mut().enumerate() {
        v[0] = i as f64;
    }
    let bins = sort_by_cell(&mut p, &dims);
    for c in 0..dims.num_cells() {
        let r = bins.range(c, c + 1);
        assert!(r.len() > 10, "cells must hold several particles");
        assert!(p.v[r].windows(2).all(|w| w[0][0] < w[1][0]), "cell {c}: order changed");
    }
}

/// The classification from the cell bins is the per-particle one, with particles outside
/// the grid (binned in the nearest cell, marking none) and solid cells.
#[test]
fn classify_from_bins_equals_classify() {
    use tflip::grid::{CellClass, CellClasses};
    use tflip::sim::particles::{classify, classify_binned};
    let dims = GridDims::new([7, 6, 5], 0.1);
    let mut rng = Rng::new(8);
    let mut p = Particles::default();
    let ext = dims.n().map(|v| v as f64 * dims.h);
    for _ in 0..120 {
        // A fifth of them up to two cells outside the grid on some axis.
        let x = [0, 1, 2].map(|d| rng.range(-0.2 * ext[d], 1.2 * ext[d]));
        p.push(x, [0.0; 3]);
    }
    let mut solids = CellClasses::filled(dims, CellClass::Empty);
    for c in dims.cells().filter(|c| (c[0] + 2 * c[1] + c[2]) % 7 == 0) {
        solids.set(c, CellClass::Solid);
    }
    let bins = sort_by_cell(&mut p, &dims);
    let want = classify(&solids, &p);
    let got = classify_binned(&solids, &p, &bins);
    assert_eq!(got.classes, want.classes);
    let fluid = want.classes.iter().filter(|c| **c == CellClass::Fluid).count();
    let outside = p.x.iter().filter(|x| (0..3).any(|d| x[d] < 0.0 || x[d] >= ext[d])).count();
    assert!(fluid > 20 && outside > 20, "the test must see fluid cells ({fluid}) and particles outside ({outside})");
}

/// P2G runs blocks of two cell planes, and splits a block's sample rows between threads when
/// that block holds more than its share of a pass's particles. Particles spread over the
/// grid (no split) and a flat layer in the bottom two planes (one block: 2, 3 and 5 row parts
/// on 2, 3 and 5 threads, none on 1) must give the same bits for any thread count.
#[test]
fn p2g_and_g2p_give_the_same_bits_for_1_2_and_3_threads() {
    let dims = GridDims::new([12, 10, 11], 0.3);
    for flat in [false, true] {
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
                let mut p = random_particles(&dims, 20_000, 21);
                if flat {
                    p.x.iter_mut().for_each(|x| x[2] *= 2.0 / 11.0);
                }
                let bins = sort_by_cell(&mut p, &dims);
                let vel = particles_to_grid(&dims, &p, &bins, Layout::FacesEdges);
                let saved = StaggeredVelocity::from_fn(dims, Layout::FacesEdges, |x, a| x[a.index()].sin());
                grid_to_particles(&mut p, &vel, &saved, 0.05);
                let mut bits: Vec<u64> = stored(&vel, Layout::FacesEdges).iter().flat_map(|v| v.iter().map(|x| x.to_bits())).collect();
                bits.extend(p.v.iter().flatten().map(|x| x.to_bits()));
                bits
            })
        };
        let one = run(1);
        assert_eq!(one, run(2), "flat = {flat}");
        assert_eq!(one, run(3), "flat = {flat}");
        assert_eq!(one, run(5), "flat = {flat}");
    }
}

/// G2P reads the saved grid at every point of the new one: a saved grid without them is
/// refused with a message, not a failed look-up.
#[test]
#[should_panic(expected = "the saved grid (Faces) lacks points of the new one (FacesEdges)")]
fn g2p_refuses_a_saved_grid_without_the_new_grids_points() {
    let dims = GridDims::new([3, 3, 3], 0.5);
    let mut p = random_particles(&dims, 10, 1);
    let new = StaggeredVelocity::zeros(dims, Layout::FacesEdges);
    let saved = StaggeredVelocity::zeros(dims, Layout::Faces);
    grid_to_particles(&mut p, &new, &saved, 0.05);
}

/// The sampler interpolates its lattices without a bounds check per lattice; what makes
/// that sound is the one check per point that the stencil was built for the sampler's grid.
/// A stencil of a larger grid (whose indices run past the sampler's lattices) is refused.
#[test]
#[should_panic(expected = "velocity sampler: a point stencil of a [6, 3, 3] grid on a [3, 3, 3] one")]
fn sampler_refuses_a_stencil_of_another_grid() {
    let dims = GridDims::new([3, 3, 3], 0.5);
    let vel = StaggeredVelocity::zeros(dims, Layout::FacesEdges);
    let sampler = VelocitySampler::new(&vel);
    let other = GridDims::new([6, 3, 3], 0.5);
    sampler.at(&PointStencil::new(&other, [2.9, 0.7, 0.7]));
}
