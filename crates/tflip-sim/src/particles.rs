//! Marker particles: positions (m) and velocities (m/s), kept ordered by cell.
//!
//! Storage is one array per attribute (positions, velocities), each point a `[f64; 3]`:
//! the transfers read a whole position and a whole velocity per particle, so this is the
//! split that matters for bandwidth (docs/architecture.md, "Particles").
//!
//! [`sort_by_cell`] is a stable counting sort by cell index (x fastest, z slowest): after it
//! the particles of a cell are contiguous, the cells follow the grid's storage order, and
//! [`CellBins`] says where each cell's particles start. Equal keys keep their order, so the
//! sorted order is a function of the previous order and the positions only.
use crate::rng::Rng;
use crate::transfer::{lane_group, PARTICLE_CHUNK};
use rayon::prelude::*;
use tflip_grid::lanes::{dispatch, Kernel};
use tflip_grid::{Cell, CellClass, CellClasses, GridDims, Lanes, LANES};

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    pub x: Vec<[f64; 3]>,
    pub v: Vec<[f64; 3]>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn push(&mut self, x: [f64; 3], v: [f64; 3]) {
        self.x.push(x);
        self.v.push(v);
    }
    /// `per_cell` particles in each listed cell, jittered uniformly inside the cell by a
    /// per-cell seeded stream (reproducible, independent of the listing order).
    pub fn seed_cells(&mut self, dims: &GridDims, cells: &[Cell], per_cell: usize, seed: u64, v: [f64; 3]) {
        for c in cells {
            let mut rng = Rng::stream(seed, dims.index(*c) as u64);
            for _ in 0..per_cell {
                let x = [0, 1, 2].map(|d| (c[d] as f64 + rng.uniform()) * dims.h);
                self.push(x, v);
            }
        }
    }
    /// Kinetic energy `Σ ½ m |v|²` with mass `m = ρ h³ / per_cell` per particle, J: summed
    /// per chunk of [`PARTICLE_CHUNK`] particles in order, then over the chunks in order
    /// from +0, so the same bits for any thread count.
    pub fn kinetic_energy(&self, mass: f64) -> f64 {
        let parts: Vec<f64> = self.v.par_chunks(PARTICLE_CHUNK).map(|v| chunk_energy(v, mass)).collect();
        parts.into_iter().fold(0.0, |e, p| e + p)
    }
    /// [`Self::kinetic_energy`] (the same bits) when every position and velocity component
    /// is finite, else `None`: one pass over the particles for the step's check and its
    /// energy. Each chunk's components are folded without branching (a vectorized test);
    /// whether all are finite does not depend on the order the chunks are tested in.
    pub fn finite_kinetic_energy(&self, mass: f64) -> Option<f64> {
        let finite = |c: &[[f64; 3]]| c.as_flattened().iter().fold(true, |a, v| a & v.is_finite());
        let parts: Vec<Option<f64>> = self
            .x
            .par_chunks(PARTICLE_CHUNK)
            .zip(self.v.par_chunks(PARTICLE_CHUNK))
            .map(|(x, v)| (finite(x) && finite(v)).then(|| chunk_energy(v, mass)))
            .collect();
        parts.into_iter().try_fold(0.0, |e, p| p.map(|p| e + p))
    }
}

/// One chunk's `Σ ½ m |v|²`, in order.
fn chunk_energy(v: &[[f64; 3]], mass: f64) -> f64 {
    v.iter().map(|v| 0.5 * mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])).sum()
}

/// The cell containing a position (may be outside the grid).
#[inline]
pub fn cell_of(x: [f64; 3], h: f64) -> Cell {
    x.map(|v| tflip_grid::layout::floor_i64(v / h))
}

/// The index of the cell containing a position, `None` outside the grid (the cell a
/// particle marks: [`classify`], [`classify_binned`], [`liquid_volume`]).
#[inline]
pub fn cell_index_of(dims: &GridDims, x: [f64; 3]) -> Option<usize> {
    dims.try_index(cell_of(x, dims.h))
}

/// [`cell_index_of`] of every lane's position, for positions with no negative coordinate
/// (NaN allowed): the advection's, clamped into the grid. Computed in the vector registers:
/// the same division, and for a quotient `q ≥ 0` the truncation `q as i32` is
/// [`floor_i64`](tflip_grid::layout::floor_i64) (NaN gives cell 0 in both; a quotient
/// beyond `i32::MAX` saturates, and lies outside the grid either way).
#[inline(always)]
pub fn cell_indices_nonneg(dims: &GridDims, x: [Lanes; 3]) -> [Option<usize>; LANES] {
    debug_assert!(x.iter().all(|x| x.0.iter().all(|v| !(*v < 0.0))), "cell_indices_nonneg: a negative coordinate");
    let c: [[i32; LANES]; 3] = std::array::from_fn(|d| std::array::from_fn(|l| (x[d].0[l] / dims.h) as i32));
    std::array::from_fn(|l| dims.try_index([0, 1, 2].map(|d| c[d][l] as i64)))
}

/// The liquid volume the particles stand for, m³: each cell holds `min(n, per_cell) / per_cell`
/// of its volume (n particles, `per_cell` at rest density). Constant while particles keep at
/// most their rest density; it falls where they crowd (the volume FLIP loses), and, unlike a
/// count of fluid cells, does not grow when a body spreads into thin layers.
pub fn liquid_volume(dims: &GridDims, particles: &Particles, per_cell: usize) -> f64 {
    let mut count = vec![0usize; dims.num_cells()];
    for x in &particles.x {
        if let Some(i) = cell_index_of(dims, *x) {
            count[i] += 1;
        }
    }
    let per = per_cell.max(1);
    // Sum whole cells (integers) first: the result does not depend on any order.
    count.iter().map(|&n| n.min(per)).sum::<usize>() as f64 / per as f64 * dims.h.powi(3)
}

/// Fluid where a particle is (and the cell is not solid), empty elsewhere, solid kept.
pub fn classify(solids: &CellClasses, particles: &Particles) -> CellClasses {
    let dims = solids.dims;
    let mut c = solids.clone();
    for v in c.classes.iter_mut() {
        if *v != CellClass::Solid {
            *v = CellClass::Empty;
        }
    }
    for x in &particles.x {
        if let Some(i) = cell_index_of(&dims, *x) {
            if c.classes[i] != CellClass::Solid {
                c.classes[i] = CellClass::Fluid;
            }
        }
    }
    c
}

/// The cell a particle is binned in: its cell, clamped into the grid.
#[inline]
pub fn bin_of(dims: &GridDims, x: [f64; 3]) -> usize {
    let n = dims.n();
    let c = cell_of(x, dims.h);
    let c = [0, 1, 2].map(|d| c[d].clamp(0, n[d] as i64 - 1));
    dims.index(c)
}

/// [`bin_of`] of every lane's position: the same bins, computed in the vector registers.
/// The quotient (the same division) is clamped to `[0, n − ½]` and truncated: in `[0, n)`
/// truncation is the floor; below 0 (−∞ too) the bin is 0 and from `n` on (+∞ too) `n − 1`,
/// as clamping the floor gives; NaN gives 0 (`max` takes the number), as `floor_i64` does.
#[inline(always)]
pub fn bins_of(dims: &GridDims, x: [Lanes; 3]) -> [usize; LANES] {
    let n = dims.n();
    let c: [[i32; LANES]; 3] =
        std::array::from_fn(|d| std::array::from_fn(|l| (x[d].0[l] / dims.h).max(0.0).min(n[d] as f64 - 0.5) as i32));
    std::array::from_fn(|l| dims.index([0, 1, 2].map(|d| c[d][l] as i64)))
}

/// One parallel task's sort keys ([`bins_of`]), as a lane kernel.
struct BinChunk<'a> {
    dims: &'a GridDims,
    keys: &'a mut [u32],
    xs: &'a [[f64; 3]],
}

impl Kernel for BinChunk<'_> {
    #[inline(always)]
    fn run(self) {
        for (k, xg) in self.keys.chunks_mut(LANES).zip(self.xs.chunks(LANES)) {
            let b = bins_of(self.dims, lane_group(xg));
            // Cell indices fit 32 bits (`sort_by_cell_in` checks the grid's cell count).
            k.iter_mut().zip(b).for_each(|(k, b)| *k = b as u32);
        }
    }
}

/// Where each cell's particles start in a particle array sorted by [`sort_by_cell`].
#[derive(Clone, Debug, PartialEq)]
pub struct CellBins {
    /// `start[c]..start[c + 1]` are the particles of cell `c` (length: cells + 1).
    pub start: Vec<usize>,
}

impl CellBins {
    /// Particles in the cells `c0..c1` (cell indices).
    #[inline]
    pub fn range(&self, c0: usize, c1: usize) -> std::ops::Range<usize> {
        self.start[c0]..self.start[c1]
    }
    pub fn total(&self) -> usize {
        *self.start.last().unwrap_or(&0)
    }
}

/// The sort's working memory, kept between steps by the stage that sorts
/// ([`crate::stages::SortParticles`]): the keys, and the arrays the particles are moved into
/// — after a sort they hold the previous order, whose memory the next sort writes into.
/// Allocating those two arrays afresh each step gave glibc's heap the chance to hand out
/// never-touched pages: on the pool (2 × 11.8 MB) whole runs of steps faulted in 5,761
/// pages each (read from `/proc/self/stat`), and those sorts took 10–15 ms instead of 3–5.
#[derive(Default)]
pub struct SortScratch {
    keys: Vec<u32>,
    spare: Particles,
}

/// Reorder `p` by cell (stable counting sort) and return the bins. Keys ([`bins_of`]) are
/// computed in parallel and counted serially; the particles are then moved to their sorted
/// places by tasks that each own a range of cells holding about equal numbers of them: a
/// task scans every key in order and moves its cells' particles, so each cell keeps its
/// particles in their old order, the stable sort's one result whatever the task count.
pub fn sort_by_cell(p: &mut Particles, dims: &GridDims) -> CellBins {
    sort_by_cell_in(p, dims, &mut SortScratch::default())
}

/// [`sort_by_cell`] in `scratch`'s memory (the same order and bins).
pub fn sort_by_cell_in(p: &mut Particles, dims: &GridDims, scratch: &mut SortScratch) -> CellBins {
    let n = p.len();
    let cells = dims.num_cells();
    // 32-bit keys: half the bytes each task's scan below reads.
    assert!(u32::try_from(cells).is_ok(), "sort: {cells} cells do not fit 32-bit keys");
    // Every key is written below, so the kept ones are not zeroed first: `resize` only
    // fills what the count grew by.
    let keys = &mut scratch.keys;
    keys.resize(n, 0);
    keys.par_chunks_mut(PARTICLE_CHUNK).zip(p.x.par_chunks(PARTICLE_CHUNK)).for_each(|(keys, xs)| dispatch(BinChunk { dims, keys, xs }));
    let mut start = vec![0usize; cells + 1];
    for &k in keys.iter() {
        start[k as usize + 1] += 1;
    }
    for c in 0..cells {
        start[c + 1] += start[c];
    }
    if keys.windows(2).all(|w| w[0] <= w[1]) {
        return CellBins { start };
    }
    // Task t owns the cells bounds[t]..bounds[t + 1] and the sorted places of their
    // particles, start[bounds[t]]..start[bounds[t + 1]].
    let tasks = rayon::current_num_threads().clamp(1, 16).min(n.div_ceil(PARTICLE_CHUNK));
    let mut bounds: Vec<usize> = (0..tasks).map(|t| start.partition_point(|&s| s < t * n / tasks).min(cells)).collect();
    bounds.push(cells);
    let (x, v) = (&mut scratch.spare.x, &mut scratch.spare.v);
    x.clear();
    v.clear();
    x.reserve(n);
    v.reserve(n);
    {
        let (mut xr, mut vr) = (&mut x.spare_capacity_mut()[..n], &mut v.spare_capacity_mut()[..n]);
        let mut jobs = Vec::with_capacity(tasks);
        for w in bounds.windows(2) {
            let len = start[w[1]] - start[w[0]];
            let (xa, xb) = std::mem::take(&mut xr).split_at_mut(len);
            let (va, vb) = std::mem::take(&mut vr).split_at_mut(len);
            (xr, vr) = (xb, vb);
            jobs.push((w[0]..w[1], xa, va));
        }
        let (keys, start, old) = (&*keys, &start, &*p);
        jobs.into_par_iter().for_each(|(own, xs, vs)| {
            let base = start[own.start];
            let mut next: Vec<usize> = start[own.clone()].iter().map(|s| s - base).collect();
            // `k ∈ own` as one unsigned compare: `k − lo` wraps above `hi − lo` below `lo`.
            let (lo, span) = (own.start as u32, (own.end - own.start) as u32);
            for (i, &k) in keys.iter().enumerate() {
                if k.wrapping_sub(lo) < span {
                    let j = &mut next[(k - lo) as usize];
                    xs[*j].write(old.x[i]);
                    vs[*j].write(old.v[i]);
                    *j += 1;
                }
            }
            // Every place written: each cell received exactly its count.
            assert!(next.iter().zip(&start[own.start + 1..=own.end]).all(|(j, s)| j + base == *s), "sort: a cell's count changed");
        });
    }
    // SAFETY: the tasks' ranges cover 0..n, and each task wrote every place of its range
    // (asserted: a cell's places are written in turn, exactly its count of them).
    unsafe {
        x.set_len(n);
        v.set_len(n);
    }
    // The sorted arrays become the particles'; the old ones the next sort's spare.
    std::mem::swap(&mut p.x, x);
    std::mem::swap(&mut p.v, v);
    CellBins { start }
}

/// [`classify`] of particles sorted by cell with `bins` their bins: the same classes, found
/// per cell in parallel (a cell is fluid when one of its particles lies inside the grid; a
/// particle outside is binned in the nearest cell but, as in `classify`, marks none).
pub fn classify_binned(solids: &CellClasses, particles: &Particles, bins: &CellBins) -> CellClasses {
    let dims = solids.dims;
    assert_eq!(bins.total(), particles.len(), "classify: cell bins do not match the particles");
    let mut c = solids.clone();
    c.classes.par_iter_mut().enumerate().for_each(|(i, v)| {
        if *v != CellClass::Solid {
            let inside = particles.x[bins.range(i, i + 1)].iter().any(|x| cell_index_of(&dims, *x).is_some());
            *v = if inside { CellClass::Fluid } else { CellClass::Empty };
        }
    });
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lane lookup finds [`cell_index_of`]'s cell for every position it accepts: on
    /// cell faces and the grid's far faces exactly, just below and above them, at 0, the
    /// clamp margin, beyond the grid, ∞ and NaN, on a grid whose `h` is not a power of 2.
    #[test]
    fn lane_cell_lookup_is_cell_index_of() {
        let dims = GridDims::new([7, 5, 3], 0.1);
        let n = dims.n();
        let mut coords = vec![0.0, 1e-9 * dims.h, f64::INFINITY, f64::NAN, 1e300, 3e9];
        for a in 0..3 {
            for k in 0..=n[a] + 1 {
                let x = k as f64 * dims.h;
                coords.extend([x, x.next_up(), x.next_down().max(0.0), x + 0.5 * dims.h]);
            }
        }
        let mut rng = crate::rng::Rng::new(7);
        let pick = |rng: &mut crate::rng::Rng| coords[(rng.uniform() * coords.len() as f64) as usize % coords.len()];
        for _ in 0..20_000 {
            let xs: [[f64; 3]; LANES] = std::array::from_fn(|_| [0; 3].map(|_| pick(&mut rng)));
            let got = cell_indices_nonneg(&dims, [0, 1, 2].map(|d| Lanes::from_fn(|l| xs[l][d])));
            for l in 0..LANES {
                assert_eq!(got[l], cell_index_of(&dims, xs[l]), "{:?}", xs[l]);
            }
        }
    }

    /// The sort is the stable sort by [`bin_of`] (Rust's `sort_by_key`) for any number of
    /// tasks: particles inside and outside the grid, crowded cells and empty ones, a sorted
    /// input (returned as it is) and a single particle.
    #[test]
    fn the_sort_is_the_stable_sort_by_bin_for_any_task_count() {
        let dims = GridDims::new([9, 4, 6], 0.25);
        let hi = [9.0, 4.0, 6.0].map(|n| n * dims.h);
        let mut rng = crate::rng::Rng::new(3);
        let mut p = Particles::default();
        for i in 0..30_000 {
            // A third crowd two cells; some lie outside.
            let x = if i % 3 == 0 { [0.3, 0.3 + 0.2 * rng.uniform(), 0.6] } else { hi.map(|h| (-0.1 + 1.2 * rng.uniform()) * h) };
            p.push(x, [i as f64, 0.0, -(i as f64)]);
        }
        for case in [p.clone(), Particles { x: p.x[..1].to_vec(), v: p.v[..1].to_vec() }] {
            let mut order: Vec<usize> = (0..case.len()).collect();
            order.sort_by_key(|&i| bin_of(&dims, case.x[i]));
            let want = Particles { x: order.iter().map(|&i| case.x[i]).collect(), v: order.iter().map(|&i| case.v[i]).collect() };
            for threads in [1, 2, 3, 7] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                let mut got = case.clone();
                let bins = pool.install(|| sort_by_cell(&mut got, &dims));
                assert!(got == want, "{threads} threads");
                assert_eq!(bins.total(), case.len());
                // Sorted already: the same particles back, and the same bins.
                let again = pool.install(|| sort_by_cell(&mut got, &dims));
                assert!(got == want && again == bins, "{threads} threads, sorted input");
            }
        }
    }

    /// One [`SortScratch`] kept across sorts, as the sort stage keeps it, gives the stable
    /// sort every time: particle counts that grow, shrink and grow past every earlier one,
    /// an input already sorted, a single particle, for 1 and 3 threads.
    #[test]
    fn a_kept_scratch_sorts_as_a_fresh_one() {
        let dims = GridDims::new([6, 5, 4], 0.5);
        let hi = [6.0, 5.0, 4.0].map(|n| n * dims.h);
        let mut rng = crate::rng::Rng::new(11);
        let mut make = |n: usize| {
            let mut p = Particles::default();
            for i in 0..n {
                p.push(hi.map(|h| (-0.05 + 1.1 * rng.uniform()) * h), [i as f64, 1.0, -(i as f64)]);
            }
            p
        };
        let cases = [make(20_000), make(700), make(45_000), make(1), make(9_000)];
        for threads in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut scratch = SortScratch::default();
            for (c, case) in cases.iter().enumerate() {
                let mut order: Vec<usize> = (0..case.len()).collect();
                order.sort_by_key(|&i| bin_of(&dims, case.x[i]));
                let want = Particles { x: order.iter().map(|&i| case.x[i]).collect(), v: order.iter().map(|&i| case.v[i]).collect() };
                let mut got = case.clone();
                for pass in 0..2 {
                    let bins = pool.install(|| sort_by_cell_in(&mut got, &dims, &mut scratch));
                    assert!(got == want, "case {c}, pass {pass}, {threads} threads");
                    assert_eq!(bins.total(), case.len());
                }
            }
        }
    }

    /// A grid of more cells than a `u32` counts (here exactly one more) is refused before
    /// any key is written: its keys would be truncated. (Grids up to that size are the
    /// other tests'; one at the limit would need a 32 GiB count array.)
    #[test]
    fn the_sort_refuses_a_grid_past_32_bit_keys() {
        let mut p = Particles::default();
        p.push([0.5, 0.5, 0.5], [0.0; 3]);
        let past = GridDims::new([1 << 16, 1 << 16, 1], 1.0);
        assert_eq!(past.num_cells(), u32::MAX as usize + 1);
        let refused = std::panic::catch_unwind(move || sort_by_cell(&mut p, &past)).unwrap_err();
        let message = refused.downcast_ref::<String>().expect("a formatted message");
        assert!(message.contains("4294967296 cells do not fit 32-bit keys"), "{message}");
    }

    /// The step's check: the kinetic energy (exact here: `½ · 2 · |(1, 2, 2)|² = 9` per
    /// particle, integers all the way) with the same bits as [`Particles::kinetic_energy`]
    /// for any thread count, and `None` as soon as one component of one position or velocity
    /// is NaN or infinite — in the first chunk, a middle one and the short last one.
    #[test]
    fn the_step_check_is_the_energy_or_none() {
        let n = 3 * PARTICLE_CHUNK + 17;
        let mut p = Particles::default();
        for i in 0..n {
            p.push([i as f64, 0.5, 0.25], [1.0, -2.0, 2.0]);
        }
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let (e, f) = pool.install(|| (p.kinetic_energy(2.0), p.finite_kinetic_energy(2.0)));
            assert_eq!(e, 9.0 * n as f64);
            assert_eq!(f.map(f64::to_bits), Some(e.to_bits()), "{threads} threads");
        }
        for i in [0, PARTICLE_CHUNK + 5, n - 1] {
            for (d, bad) in [(0, f64::NAN), (1, f64::INFINITY), (2, f64::NEG_INFINITY)] {
                for velocity in [false, true] {
                    let mut q = p.clone();
                    if velocity {
                        q.v[i][d] = bad;
                    } else {
                        q.x[i][d] = bad;
                    }
                    assert_eq!(q.finite_kinetic_energy(2.0), None, "particle {i}, axis {d}, {bad}, velocity {velocity}");
                }
            }
        }
    }

    /// The lane bins are [`bin_of`]'s for every position: on and beside cell faces, the
    /// grid's faces and beyond, negative (a cell below, far below, −∞), +∞ and NaN; on a
    /// grid with a 1-cell axis; and the sort's keys are them (its bins hold each particle).
    #[test]
    fn lane_bins_are_bin_of() {
        for n in [[7, 5, 3], [1, 4, 2]] {
            let dims = GridDims::new(n, 0.1);
            let mut coords = vec![f64::INFINITY, f64::NEG_INFINITY, f64::NAN, 1e300, -1e300, 3e9, -3e9, -0.0];
            for k in -2..=*n.iter().max().unwrap() as i64 + 1 {
                let x = k as f64 * dims.h;
                coords.extend([x, x.next_up(), x.next_down(), x + 0.5 * dims.h]);
            }
            let mut rng = crate::rng::Rng::new(11);
            let pick = |rng: &mut crate::rng::Rng| coords[(rng.uniform() * coords.len() as f64) as usize % coords.len()];
            let mut p = Particles::default();
            for _ in 0..20_000 {
                let xs: [[f64; 3]; LANES] = std::array::from_fn(|_| [0; 3].map(|_| pick(&mut rng)));
                let got = bins_of(&dims, [0, 1, 2].map(|d| Lanes::from_fn(|l| xs[l][d])));
                for l in 0..LANES {
                    assert_eq!(got[l], bin_of(&dims, xs[l]), "{n:?}: {:?}", xs[l]);
                    p.push(xs[l], [0.0; 3]);
                }
            }
            let bins = sort_by_cell(&mut p, &dims);
            for c in 0..dims.num_cells() {
                assert!(p.x[bins.range(c, c + 1)].iter().all(|x| bin_of(&dims, *x) == c), "{n:?}: cell {c}");
            }
        }
    }
}
