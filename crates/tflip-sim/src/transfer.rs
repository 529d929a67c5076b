//! Particle ↔ grid transfers.
//!
//! * P2G (eq. 2.44, and 4.15 for edges): each stored component is the hat-kernel weighted
//!   average of the particles' velocity component (0 where no particle contributes).
//! * G2P (eq. 2.50 as the text describes it, METHOD.md §2):
//!   `u_p ← (1−α)(u_p + û_new − û_saved) + α û_new`.
//! * Velocity at a point: trilinear from the face lattice of each component; for the face +
//!   edge layout the mean of the face lattice and the two edge lattices that store the
//!   component (docs/deviations.md S1), with corners the mean of those and the corner
//!   lattice (S19).
//!
//! Every point is sampled through one [`PointStencil`]: its per-axis weights are computed
//! once and serve all lattices ([`VelocitySampler`]); G2P and the three RK3 stage velocities
//! use the same kernel.
//!
//! P2G walks particles sorted by cell ([`crate::particles::sort_by_cell`]) in blocks of two
//! cell z-planes. A particle in cell plane `k` touches sample planes `k − 1 ..= k + 1` on
//! every lattice, so block `b` (cell planes `2b, 2b + 1`) writes sample planes
//! `2b − 1 ..= 2b + 2` only: blocks of equal parity write disjoint plane ranges. Only the
//! blocks from the first to the last holding particles are walked, and only the sample planes
//! they write are accumulated and divided out (every other sample gets no contribution, so
//! it is 0 as before). The even
//! blocks run in parallel, then the odd ones; inside a block particles are accumulated in
//! sorted order. Where that evens the threads' loads (`plan_parts`), a block is split by
//! sample rows between threads: the part owning rows `y0..y1` walks the block's particles
//! of cell rows `y0 − 1 ..= y1`, in sorted order, and writes only its own rows. Each sample
//! therefore receives its contributions in an order fixed by the particle order alone —
//! the same bits for any thread count, and no atomics
//! (`tests/simulation.rs::p2g_is_the_one_particle_accumulation` restates that order). The
//! particles of a task are taken [`LANES`] at a time: one [`LaneStencil`] gives the group's
//! weights (lane by lane, each particle's own bits), then each particle adds its samples, in
//! lane order; an interior group adds each run of two x-adjacent samples' sums at once
//! ([`tflip_grid::InteriorBlock`]). (The split
//! replaced one by lattices, which recomputed every particle's stencil per group: pool P2G
//! 17.9 / 16.8 → 16.1 / 15.1 ms, face + edge 5.3 scene 2.67 → 2.51 ms.)
use crate::particles::{CellBins, Particles};
use rayon::prelude::*;
use tflip_grid::lanes::{dispatch, Kernel};
use tflip_grid::layout::{velocity_components, ComponentLattice, Lattice, LatticeValues, Layout, Storage};
use tflip_grid::{Axis, GridDims, LaneStencil, Lanes, PointStencil, Real, StaggeredVelocity, Stencil, StencilGrid, LANES};

/// One accumulation lattice of P2G: the lattice and up to two of the components it stores
/// (one for a face lattice, two for an edge lattice; the corner lattice's three are two jobs,
/// each summing the same weights), with the positions of those components in the layout's
/// component list.
struct Job {
    lattice: Lattice,
    comps: Vec<(Axis, usize)>,
}

fn jobs(comps: &[ComponentLattice]) -> Vec<Job> {
    let mut jobs: Vec<Job> = Vec::new();
    for (k, c) in comps.iter().enumerate() {
        match jobs.iter_mut().find(|j| j.lattice == c.lattice && j.comps.len() < 2) {
            Some(j) => j.comps.push((c.comp, k)),
            None => jobs.push(Job { lattice: c.lattice, comps: vec![(c.comp, k)] }),
        }
    }
    jobs
}

/// Split `v` (planes of `plane` samples) into the sample-plane ranges `ranges` (disjoint,
/// increasing, half-open).
fn split_planes<'a, T>(mut v: &'a mut [T], plane: usize, ranges: &[(usize, usize)]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(ranges.len());
    let mut at = 0;
    for &(z0, z1) in ranges {
        let (_, rest) = v.split_at_mut((z0 - at) * plane);
        let (chunk, rest) = rest.split_at_mut((z1 - z0) * plane);
        out.push(chunk);
        v = rest;
        at = z1;
    }
    out
}

/// How many parts each of a P2G pass's `blocks` is split into on `threads` threads, given
/// `loads(k, parts)`: the particles each part of block `k` walks when it is split into
/// `parts` (a part walks its own rows and the cell row on either side, so a split costs
/// particles; [`particles_to_grid`] may make fewer parts than asked where the rows run out).
///
/// From one part per block, the block holding the largest task is split into one more part
/// as long as that shortens the pass's makespan: the largest load of a thread when the tasks
/// are dealt largest first, each to the least loaded thread — how the pass's list hands them
/// out (on threads of equal speed). One thread: no split. The parts change only which task
/// writes which sample rows, never a sum's order, so the plan changes no bit. It replaced a
/// rule that split a block into parts ∝ its share of the pass's particles (on 2 threads only
/// a block with 3/8 of them or more), which left the dam's passes of three blocks whole, two
/// on one thread; here one of them is split on most steps (dam P2G, 2 threads, minimum of
/// 5–6 alternated `bench-step` rounds: 4.22 → 3.80, 3.12 → 2.61, 4.38 → 3.39 ms; the other
/// face scenes unchanged).
fn plan_parts(blocks: usize, threads: usize, loads: impl Fn(usize, usize) -> Vec<usize>) -> Vec<usize> {
    let mut parts = vec![1; blocks];
    if threads <= 1 {
        return parts;
    }
    let mut per: Vec<Vec<usize>> = (0..blocks).map(|k| loads(k, 1)).collect();
    let makespan = |per: &[Vec<usize>]| {
        let mut tasks: Vec<usize> = per.iter().flatten().copied().collect();
        tasks.sort_unstable_by(|a, b| b.cmp(a));
        let mut thread = vec![0usize; threads];
        for t in tasks {
            *thread.iter_mut().min().expect("threads > 1") += t;
        }
        thread.into_iter().max().unwrap_or(0)
    };
    let mut best = makespan(&per);
    // The block of the largest task (the first such block).
    while let Some(k) = (0..blocks).rev().max_by_key(|&k| per[k].iter().max().copied().unwrap_or(0)) {
        let trial = loads(k, parts[k] + 1);
        if trial.len() <= per[k].len() {
            break; // no row left to split at
        }
        let kept = std::mem::replace(&mut per[k], trial);
        let m = makespan(&per);
        if m >= best {
            per[k] = kept;
            break;
        }
        best = m;
        parts[k] += 1;
    }
    parts
}

/// One job's accumulator planes for one block: per sample `W` sums (the weights, then the
/// weighted components: `W` is 2 on a face lattice, 3 on an edge lattice), written by the
/// block's row parts at once (each part writes only its own sample rows), so it is a pointer
/// and a length in `f64`s, never a `&mut` slice two tasks could hold.
#[derive(Clone, Copy)]
struct Slab {
    ptr: *mut f64,
    len: usize,
}

// SAFETY: a slab is shared only by the row parts of one block, which write disjoint samples
// (see `particles_to_grid`); slabs of different blocks of one pass are disjoint plane ranges.
unsafe impl Send for Slab {}
unsafe impl Sync for Slab {}

/// Add the weights of one group's particles (lanes `0..count`, in lane order) on `lattice`
/// to their samples in `a` (sample `idx` at `a[W (idx − off) ..][..W]`, `W = N + 1`): per
/// particle the weight, then the weighted components `c` (one or two), samples of weight 0
/// skipped. With `CLIP`, only the samples whose y index lies in `rows` are written (the
/// others get weight 0, so are skipped). Each particle's weights and products are those of
/// its own [`PointStencil::block`]: the same bits as one particle at a time.
///
/// An interior group ([`LaneStencil::interior_block`]) adds each run of two x-adjacent
/// samples' `2W` sums at once. There a sample of weight 0 (a point exactly on a sample
/// plane) is added `+0` instead of skipped: an accumulator starts at `+0` and never becomes
/// `−0` (a sum of two values is `−0` only if both are), and `s + (+0)` is `s` for every other
/// `s`, so the bits are those of the skip; the product is taken only for a weight other than
/// 0, as the skip takes it. Only a clipped row is not written at all (another task owns it).
/// With `FINITE` (every component of the group finite, checked by the caller) the products
/// are taken for every weight: a weight of 0 times a finite value is `±0`, which leaves an
/// accumulator's bits as `+0` does, so only a group with a non-finite component needs the
/// test per sum.
///
/// # Safety
/// No other thread reads or writes the samples this call writes while it runs (the slab's
/// memory stays allocated).
#[inline(always)]
unsafe fn accumulate<const N: usize, const W: usize, const CLIP: bool, const FINITE: bool>(
    st: &LaneStencil,
    lattice: &Lattice,
    a: Slab,
    off: usize,
    c: [Lanes; N],
    rows: &std::ops::Range<usize>,
    count: usize,
) {
    const { assert!(W == N + 1) };
    if let Some(b) = st.interior_block(lattice) {
        for l in 0..count {
            // One bounds check for the block (this is P2G's innermost loop): every run
            // below lies in `b.first(l) ..= b.last(l)`.
            let first = b.first(l);
            assert!(first >= off && W * (b.last(l) + 1 - off) <= a.len, "P2G: a block outside its slab");
            // Per sum of a run: its factor after the weight (1 for the weight, the component
            // for a weighted component; `w · 1` is `w`).
            let factor: [[f64; W]; 2] = [0; 2].map(|_| std::array::from_fn(|t| if t == 0 { 1.0 } else { c[t - 1].0[l] }));
            let (r0, r1) = (rows.start, rows.end);
            for kz in 0..2 {
                for ky in 0..2 {
                    if CLIP && !(r0..r1).contains(&b.y(l, ky)) {
                        continue;
                    }
                    // The run's two weights, as the lane block computes them.
                    let rw = b.run_weights(l, ky, kz);
                    let mut add = [[0.0; W]; 2];
                    for kx in 0..2 {
                        for t in 0..W {
                            let w = rw[kx];
                            add[kx][t] = if FINITE || w != 0.0 { w * factor[kx][t] } else { 0.0 };
                        }
                    }
                    // SAFETY: the run's two samples lie in the block (see above), so in the
                    // slab; the caller guarantees no other thread touches them.
                    let run = unsafe { &mut *(a.ptr.add(W * (b.run(l, ky, kz) - off)) as *mut [[f64; W]; 2]) };
                    for kx in 0..2 {
                        for t in 0..W {
                            run[kx][t] += add[kx][t];
                        }
                    }
                }
            }
        }
        return;
    }
    let b = if CLIP { st.block_in_rows(lattice, rows) } else { st.block(lattice) };
    let w = b.weights();
    let wc: [[Lanes; 8]; N] = std::array::from_fn(|k| w.map(|w| w * c[k]));
    for l in 0..count {
        let first = b.first(l);
        assert!(first >= off && W * (b.last(l) + 1 - off) <= a.len, "P2G: a block outside its slab");
        let base = unsafe { a.ptr.add(W * (first - off)) };
        for (s, o) in b.offsets(l).into_iter().enumerate() {
            if w[s].0[l] != 0.0 {
                // SAFETY: `first + o ∈ first ..= b.last(l)` (a block's samples, see
                // `LaneBlock`), so it lies in the slab (asserted above); the caller
                // guarantees no other thread touches this sample.
                let acc = unsafe { &mut *(base.add(W * o) as *mut [f64; W]) };
                acc[0] += w[s].0[l];
                for k in 0..N {
                    acc[1 + k] += wc[k][s].0[l];
                }
            }
        }
    }
}

/// One P2G task's particle loop, as a lane kernel: the particles `ranges` (in order, each
/// range in groups of [`LANES`]) accumulated on the task's jobs.
struct P2gTask<'a> {
    grid: StencilGrid,
    p: &'a Particles,
    ranges: &'a [std::ops::Range<usize>],
    kernels: &'a [(Lattice, usize, [usize; 2], bool, Slab)],
    rows: std::ops::Range<usize>,
    clip: bool,
}

impl Kernel for P2gTask<'_> {
    #[inline(always)]
    fn run(self) {
        let rows = &self.rows;
        // One stencil, filled in place per group (`StencilGrid::at_lanes_in`).
        let mut st = self.grid.lane_stencil();
        for r in self.ranges {
            for g in r.clone().step_by(LANES) {
                let count = LANES.min(r.end - g);
                self.grid.at_lanes_in(lane_group(&self.p.x[g..g + count]), &mut st);
                let st = &st;
                let v = lane_group(&self.p.v[g..g + count]);
                // The padding lanes copy the last particle, so they add nothing new here.
                let finite = v.iter().all(|c| c.0.iter().all(|x| x.is_finite()));
                for &(lattice, off, c, two, slab) in self.kernels {
                    // SAFETY: this task writes the samples of its block's slabs in its rows
                    // only (`clip`; an unsplit block's one task writes all of them): no
                    // other task of the pass touches them.
                    unsafe {
                        let (one, both) = ([v[c[0]]], [v[c[0]], v[c[1]]]);
                        match (two, self.clip, finite) {
                            (true, true, true) => accumulate::<2, 3, true, true>(st, &lattice, slab, off, both, rows, count),
                            (true, true, false) => accumulate::<2, 3, true, false>(st, &lattice, slab, off, both, rows, count),
                            (true, false, true) => accumulate::<2, 3, false, true>(st, &lattice, slab, off, both, rows, count),
                            (true, false, false) => accumulate::<2, 3, false, false>(st, &lattice, slab, off, both, rows, count),
                            (false, true, true) => accumulate::<1, 2, true, true>(st, &lattice, slab, off, one, rows, count),
                            (false, true, false) => accumulate::<1, 2, true, false>(st, &lattice, slab, off, one, rows, count),
                            (false, false, true) => accumulate::<1, 2, false, true>(st, &lattice, slab, off, one, rows, count),
                            (false, false, false) => accumulate::<1, 2, false, false>(st, &lattice, slab, off, one, rows, count),
                        }
                    }
                }
            }
        }
    }
}

/// Particles to the points of `layout`. `p` must be sorted by cell with
/// `bins` its bins.
pub fn particles_to_grid(dims: &GridDims, p: &Particles, bins: &CellBins, layout: Layout) -> StaggeredVelocity {
    assert_eq!(bins.total(), p.len(), "P2G: cell bins do not match the particles (sort them first)");
    let comps = velocity_components(dims, layout);
    let jobs = jobs(&comps);
    let mut out = StaggeredVelocity::zeros(*dims, layout);
    let [nx, ny, nz] = dims.n();
    // The particles of block `b` (cell planes 2b, 2b + 1).
    let block_particles = |b: usize| bins.range(2 * b * nx * ny, (2 * b + 2).min(nz) * nx * ny);
    // Only the blocks holding particles, and on each lattice only the sample planes they
    // touch, are accumulated (the rest of the output stays 0, as it would with no
    // contribution): a liquid resting on the floor fills a few of the planes.
    let held: Vec<usize> = (0..nz.div_ceil(2)).filter(|&b| !block_particles(b).is_empty()).collect();
    let (Some(&first_block), Some(&last_block)) = (held.first(), held.last()) else { return out };
    // The sample planes `lo..hi` block `b` writes on a lattice of `planes` planes (see the
    // module docs), and those all the blocks `first_block..=last_block` write.
    let block_planes = |b: usize, planes: usize| ((2 * b).saturating_sub(1), (2 * b + 3).min(planes));
    let span = |planes: usize| (block_planes(first_block, planes).0, block_planes(last_block, planes).1);
    // Per job, `W = 1 + components` sums per sample.
    let width = |j: &Job| 1 + j.comps.len();
    let mut acc: Vec<Vec<f64>> = jobs
        .iter()
        .map(|j| {
            let (lo, hi) = span(j.lattice.shape[2]);
            vec![0.0; width(j) * (hi - lo) * j.lattice.plane()]
        })
        .collect();
    let threads = rayon::current_num_threads();
    let grid = StencilGrid::new(dims);
    let plane_cells = nx * ny;
    for parity in 0..2 {
        let ids: Vec<usize> = (first_block..=last_block).filter(|b| b % 2 == parity).collect();
        // Per block, its plane range of every job's accumulator.
        let mut slabs: Vec<Vec<Slab>> = ids.iter().map(|_| Vec::with_capacity(jobs.len())).collect();
        for (job, a) in jobs.iter().zip(acc.iter_mut()) {
            let planes = job.lattice.shape[2];
            // Relative to the accumulator's first plane.
            let (lo, _) = span(planes);
            let ranges: Vec<(usize, usize)> = ids
                .iter()
                .map(|&b| {
                    let (z0, z1) = block_planes(b, planes);
                    (z0 - lo, z1 - lo)
                })
                .collect();
            for (slab, chunk) in slabs.iter_mut().zip(split_planes(a, width(job) * job.lattice.plane(), &ranges)) {
                slab.push(Slab { ptr: chunk.as_mut_ptr(), len: chunk.len() });
            }
        }
        // Tasks: a block's sample rows in `parts` ranges, so that a pass's blocks share the
        // threads evenly. A part owning sample rows `y0..y1` walks the block's particles in
        // cell rows `y0 − 1 ..= y1` (a particle in cell row j touches sample rows j − 1 ..= j + 1
        // on every lattice), in sorted order, and writes only its own rows: every sample still
        // receives its contributions from the block's particles in sorted order, so the bits
        // do not depend on the parts (`plan_parts` chooses how many).
        //
        // The particles of cell rows `rows.start − 1 ..= rows.end` of each of block `b`'s
        // planes, in order (all of them for an unsplit block): what a task walks.
        let task_ranges = |b: usize, rows: &std::ops::Range<usize>| -> Vec<std::ops::Range<usize>> {
            let (c0, c1) = (rows.start.saturating_sub(1), rows.end.saturating_add(1).min(ny));
            (2 * b..(2 * b + 2).min(nz)).map(|z| bins.range(z * plane_cells + c0 * nx, z * plane_cells + c1 * nx)).collect()
        };
        // Block `b` in `parts` parts: their sample rows, bounded at equal shares of the
        // block's particles (both planes together); one part is the whole block, unclipped.
        let split = |b: usize, parts: usize| -> Vec<std::ops::Range<usize>> {
            if parts == 1 {
                return std::iter::once(0..usize::MAX).collect();
            }
            let count = block_particles(b).len();
            let planes = 2 * b..(2 * b + 2).min(nz);
            let below = |y: usize| planes.clone().map(|z| bins.range(z * plane_cells, z * plane_cells + y * nx).len()).sum::<usize>();
            let mut bounds = vec![0];
            for part in 1..parts {
                let want = part * count / parts;
                let y = (1..ny).find(|&y| below(y) >= want).unwrap_or(ny);
                if y > *bounds.last().unwrap() && y < ny {
                    bounds.push(y);
                }
            }
            (0..bounds.len()).map(|i| bounds[i]..bounds.get(i + 1).copied().unwrap_or(usize::MAX)).collect()
        };
        let walked = |b: usize, rows: &std::ops::Range<usize>| task_ranges(b, rows).iter().map(|r| r.len()).sum::<usize>();
        let parts = plan_parts(ids.len(), threads, |k, parts| split(ids[k], parts).iter().map(|rows| walked(ids[k], rows)).collect());
        let tasks: Vec<(usize, std::ops::Range<usize>, bool, usize)> = ids
            .iter()
            .enumerate()
            .flat_map(|(k, &b)| {
                let rows = split(b, parts[k]);
                let clip = rows.len() > 1;
                rows.into_iter().map(move |r| (b, r, clip, k))
            })
            .collect();
        // The tasks are taken largest first (by particle count) from one shared list by one
        // worker per thread, each taking the next when it is done (list scheduling; the
        // atomic is the list's integer cursor, no sum goes through it): the tasks write
        // disjoint samples, so which thread runs which changes nothing in the bits. Handed to
        // rayon one by one (`with_max_len(1)`), its halving put a pass's two large parts on
        // one thread and the two small ones on the other (pool, 2 threads: 168k against 104k
        // particles in one pass). Fixed queues per thread balanced the counts but not a
        // thread the machine slows (the dam's P2G lost 3 %). Median P2G of 5 alternated
        // `bench-step` runs: pool 12.98 → 11.90 ms, isotropic 9.42 → 8.58, cube 5.56 → 4.88,
        // dam 3.68 → 3.81.
        let ranges: Vec<Vec<std::ops::Range<usize>>> = tasks.iter().map(|(b, rows, _, _)| task_ranges(*b, rows)).collect();
        let load: Vec<usize> = ranges.iter().map(|r| r.iter().map(|r| r.len()).sum()).collect();
        let mut order: Vec<usize> = (0..tasks.len()).collect();
        order.sort_by_key(|&t| std::cmp::Reverse(load[t]));
        let next = std::sync::atomic::AtomicUsize::new(0);
        let slabs = &slabs;
        let run = |t: usize| {
            let (b, ref rows, clip, k) = tasks[t];
            // The task's jobs as the particle loop reads them: plain values (lattice, first
            // sample of the slab, the velocity components summed), no lookups per particle.
            let kernels: Vec<(Lattice, usize, [usize; 2], bool, Slab)> = jobs
                .iter()
                .zip(&slabs[k])
                .map(|(j, &slab)| {
                    let c = [j.comps[0].0.index(), j.comps.get(1).map_or(0, |c| c.0.index())];
                    (j.lattice, block_planes(b, j.lattice.shape[2]).0 * j.lattice.plane(), c, j.comps.len() == 2, slab)
                })
                .collect();
            dispatch(P2gTask { grid, p, ranges: &ranges[t], kernels: &kernels, rows: rows.clone(), clip });
        };
        (0..threads.min(tasks.len())).into_par_iter().with_max_len(1).for_each(|_| loop {
            let t = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            let Some(&t) = order.get(t) else { break };
            run(t);
        });
    }
    for (job, a) in jobs.iter().zip(&acc) {
        let (lo, hi) = span(job.lattice.shape[2]);
        for (s, &(_, k)) in job.comps.iter().enumerate() {
            let dst = &mut out.component_mut(comps[k].storage)[lo * job.lattice.plane()..hi * job.lattice.plane()];
            dst.par_iter_mut().zip(a.par_chunks_exact(width(job))).for_each(|(u, r)| {
                *u = if r[0] > 0.0 { r[1 + s] / r[0] } else { 0.0 };
            });
        }
    }
    out
}

/// One stored array a [`VelocitySampler`] reads.
#[derive(Clone, Copy, Default)]
struct Part<'a>(LatticeValues<'a>);

impl Part<'_> {
    /// The interpolation at `st` (a point or a group) on a lattice with offsets
    /// `(HX, HY, HZ)`.
    ///
    /// # Safety
    /// The part is the `(HX, HY, HZ)` lattice of the grid `st` was built for
    /// ([`PointStencil::interpolate_on_unchecked`]); [`VelocitySampler::new`] checks the
    /// lattices once and [`VelocitySampler::at`] the stencil's grid once per point or group.
    #[inline(always)]
    unsafe fn at<const HX: usize, const HY: usize, const HZ: usize, S: Stencil>(&self, st: &S) -> S::Value {
        unsafe { st.interpolate_on_unchecked::<HX, HY, HZ>(self.0) }
    }
}

/// Samples a staggered velocity (any layout) at points, one [`PointStencil`] per point shared
/// by all lattices. Each lattice's offsets are fixed by its kind (faces normal to `a`: ½ off
/// `a`; edges along `a`: ½ on `a`; corners: none), so the kernel names them at compile time.
pub struct VelocitySampler<'a> {
    dims: GridDims,
    layout: Layout,
    /// Faces normal to x, y, z.
    faces: [Part<'a>; 3],
    /// Edges in storage order: along x (components y, z), along y (x, z), along z (x, y).
    edges: [Part<'a>; 6],
    /// Corners, components x, y, z.
    corners: [Part<'a>; 3],
}

impl<'a> VelocitySampler<'a> {
    pub fn new(vel: &'a StaggeredVelocity) -> Self {
        let dims = vel.faces.dims;
        let layout = vel.layout();
        let mut s = VelocitySampler { dims, layout, faces: Default::default(), edges: Default::default(), corners: Default::default() };
        for c in velocity_components(&dims, layout) {
            let part = Part(LatticeValues::new(&c.lattice, vel.component(c.storage)));
            match c.storage {
                Storage::Face(a) => s.faces[a.index()] = part,
                Storage::Edge { along, slot } => s.edges[2 * along.index() + slot] = part,
                Storage::Corner(a) => s.corners[a.index()] = part,
            }
            // The offsets the kernel assumes for this kind of point.
            let expect = match c.storage {
                Storage::Face(a) => [0, 1, 2].map(|d| d != a.index()),
                Storage::Edge { along, .. } => [0, 1, 2].map(|d| d == along.index()),
                Storage::Corner(_) => [false; 3],
            };
            assert_eq!(c.lattice.half, expect, "velocity sampler: lattice offsets of {:?}", c.storage);
            // The shape `at`'s unchecked interpolations rely on (the grid's lattice).
            assert_eq!(part.0.shape(), Lattice::shape_on(dims.n(), expect), "velocity sampler: lattice shape of {:?}", c.storage);
        }
        s
    }
    pub fn dims(&self) -> &GridDims {
        &self.dims
    }
    /// Velocity at the point of `st` (m/s), or at each point of a group ([`LaneStencil`]):
    /// per component the face interpolation, or the mean of the face, the two edge and
    /// (27-point) the corner interpolations, summed in that order.
    ///
    /// Panics if `st` was built for another grid.
    #[inline(always)]
    pub fn at<S: Stencil>(&self, st: &S) -> [S::Value; 3] {
        // Compared axis by axis: the stencil was just stored, and the whole-array compare
        // loaded it as one 16-byte vector from its three 8-byte stores, which cannot be
        // store-forwarded (the profile's hottest instruction in advection and G2P sat just
        // after that load; no change in wall time was measurable on this machine).
        let (g, n) = (st.grid(), self.dims.n());
        assert!(g[0] == n[0] && g[1] == n[1] && g[2] == n[2], "velocity sampler: a point stencil of a {g:?} grid on a {n:?} one");
        // SAFETY (every `at` below): each part is the lattice of `self.dims` with the offsets
        // named (checked in `new`), and `st` was built for that grid (checked above).
        let [fx, fy, fz] = &self.faces;
        let u = unsafe { [fx.at::<0, 1, 1, S>(st), fy.at::<1, 0, 1, S>(st), fz.at::<1, 1, 0, S>(st)] };
        if self.layout == Layout::Faces {
            return u;
        }
        let e = &self.edges;
        let mut s = unsafe {
            [
                u[0] + e[2].at::<0, 1, 0, S>(st) + e[4].at::<0, 0, 1, S>(st),
                u[1] + e[0].at::<1, 0, 0, S>(st) + e[5].at::<0, 0, 1, S>(st),
                u[2] + e[1].at::<1, 0, 0, S>(st) + e[3].at::<0, 1, 0, S>(st),
            ]
        };
        // The mean is a multiply: a division here was the loop's longest latency.
        let inv = if self.layout == Layout::FacesEdgesCorners {
            for (a, c) in self.corners.iter().enumerate() {
                s[a] = s[a] + unsafe { c.at::<0, 0, 0, S>(st) };
            }
            0.25
        } else {
            1.0 / 3.0
        };
        s.map(|v| v * S::Value::splat(inv))
    }
}

/// Velocity at a point (m/s).
pub fn sample_velocity(vel: &StaggeredVelocity, x: [f64; 3]) -> [f64; 3] {
    let s = VelocitySampler::new(vel);
    s.at(&PointStencil::new(&vel.faces.dims, x))
}

/// Particles per parallel task of the per-particle loops.
pub const PARTICLE_CHUNK: usize = 2048;

/// FLIP/PIC update of the particle velocities from the new and the saved grid.
///
/// Interpolation is linear, so `(1−α)(u_p + I û_new − I û_saved) + α I û_new` is computed as
/// `(1−α) u_p + I w` with the one grid `w = û_new − (1−α) û_saved`: one interpolation per
/// particle instead of two (equal up to rounding; `tests/transfers.rs` checks both limits).
pub fn grid_to_particles(p: &mut Particles, new: &StaggeredVelocity, saved: &StaggeredVelocity, alpha: f64) {
    let dims = new.faces.dims;
    assert!(saved.layout() >= new.layout(), "G2P: the saved grid ({:?}) lacks points of the new one ({:?})", saved.layout(), new.layout());
    let mut w = StaggeredVelocity::zeros(dims, new.layout());
    for c in velocity_components(&dims, new.layout()) {
        let (n, old) = (new.component(c.storage), saved.component(c.storage));
        w.component_mut(c.storage).par_iter_mut().zip(n.par_iter().zip(old.par_iter())).for_each(|(u, (n, o))| *u = n - (1.0 - alpha) * o);
    }
    let (sampler, grid) = (VelocitySampler::new(&w), StencilGrid::new(&dims));
    p.v.par_chunks_mut(PARTICLE_CHUNK)
        .zip(p.x.par_chunks(PARTICLE_CHUNK))
        .for_each(|(vs, xs)| dispatch(G2pChunk { sampler: &sampler, grid, alpha, vs, xs }));
}

/// One parallel task's particles for G2P, as a lane kernel: [`LANES`] particles at a time,
/// each lane with its particle's bits.
struct G2pChunk<'a, 'b> {
    sampler: &'a VelocitySampler<'a>,
    grid: StencilGrid,
    alpha: f64,
    vs: &'b mut [[f64; 3]],
    xs: &'b [[f64; 3]],
}

impl Kernel for G2pChunk<'_, '_> {
    #[inline(always)]
    fn run(self) {
        // One stencil per task, filled in place (as in P2G and the advection).
        let mut st = self.grid.lane_stencil();
        for (vg, xg) in self.vs.chunks_mut(LANES).zip(self.xs.chunks(LANES)) {
            self.grid.at_lanes_in(lane_group(xg), &mut st);
            let iw = self.sampler.at(&st);
            for (l, v) in vg.iter_mut().enumerate() {
                for d in 0..3 {
                    v[d] = (1.0 - self.alpha) * v[d] + iw[d].0[l];
                }
            }
        }
    }
}

/// The group of up to [`LANES`] particles' vectors `g`, one [`Lanes`] per axis: the missing
/// lanes repeat the last particle (their results are dropped).
#[inline(always)]
pub(crate) fn lane_group(g: &[[f64; 3]]) -> [Lanes; 3] {
    let last = g.len() - 1;
    [0, 1, 2].map(|d| Lanes::from_fn(|l| g[l.min(last)][d]))
}

#[cfg(test)]
mod tests {
    use super::plan_parts;

    /// Blocks of `rows[k]` cell rows of 100 particles each; a part of `p` walks its share of
    /// the rows and, split, the row on either side (as a P2G part does).
    fn rows_model(rows: &[usize]) -> impl Fn(usize, usize) -> Vec<usize> + '_ {
        move |k, p| {
            let r = rows[k];
            let p = p.min(r);
            let extra = if p > 1 { 2 } else { 0 };
            (0..p).map(|i| 100 * ((i + 1) * r / p - i * r / p + extra)).collect()
        }
    }

    /// Three equal blocks on two threads: whole, one thread takes two (makespan 2000); one
    /// of them in two parts of 7 walked rows gives 1700, and a second split 2100, so exactly
    /// one block is split. Four equal blocks already share two threads evenly: none is.
    #[test]
    fn a_pass_is_split_where_that_evens_the_threads() {
        assert_eq!(plan_parts(3, 2, rows_model(&[10, 10, 10])), vec![2, 1, 1]);
        assert_eq!(plan_parts(4, 2, rows_model(&[10, 10, 10, 10])), vec![1, 1, 1, 1]);
        // One block holding the pass: split until the extra rows cost more than they even.
        assert_eq!(plan_parts(1, 2, rows_model(&[10])), vec![2]);
        // One thread: nothing to even.
        assert_eq!(plan_parts(3, 1, rows_model(&[10, 10, 10])), vec![1, 1, 1]);
        // A block of one row cannot be split.
        assert_eq!(plan_parts(1, 2, rows_model(&[1])), vec![1]);
    }
}
