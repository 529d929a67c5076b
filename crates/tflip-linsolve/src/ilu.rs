//! Incomplete factorizations on the matrix's own sparsity pattern.
use crate::csr::CsrMatrix;
use crate::error::SolveError;
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// ILU(0): `A ≈ L U` with `L` unit lower and `U` upper triangular on the pattern of `A`
/// (IKJ elimination in f64) — or MILU(0) ([`Ilu0::modified`]), the same with the dropped
/// fill-in moved to the diagonal.
///
/// The factors are stored compactly for the triangular solves: u32 column indices,
/// f32 off-diagonal values, f64 inverse pivots. The preconditioner only has to approximate
/// `A⁻¹`; the Krylov solver works with the exact f64 matrix and checks the true residual, so
/// this changes iteration counts at most, never the accuracy of an accepted solution.
///
/// Each solve visits the rows level by level (`Sweep`), not in index order: in index order
/// every row waits for the one before it (its x-neighbour), so the solve is one chain of
/// dependent multiplies and subtractions through all the rows; within a level no row
/// depends on another, and the core computes many rows at once. Every row is computed
/// with the same operations in the same order from the same, final, values, so the result
/// is the same bits as the solve in index order (`tests::apply_is_the_two_triangular_solves`).
/// A level of at least 4,096 entries (`SPLIT_ENTRIES`: the 64³ boxes' middle levels; none
/// of the simulator's 30³–64³ scenes' systems has one) is cut between the threads of the
/// rayon pool, each part computed by one thread once the levels before it are done: still each
/// row from the same final values by the same operations, so the same bits for any thread
/// count (`tests::split_sweeps_are_the_serial_ones_for_any_thread_count`).
#[derive(Clone, Debug)]
pub struct Ilu0 {
    /// The forward solve with `L`'s strictly lower part.
    lower: Sweep<f32>,
    /// The backward solve with `U`'s strictly upper part and the inverse pivots.
    upper: Sweep<f32>,
}

/// One triangular solve as the order it computes the rows in: by level, a row's level one
/// more than the highest of the rows it reads (0 for a row that reads none), and in index
/// order within a level. Row `rows[k]` is computed `k`-th, from its off-diagonal entries
/// `entries[ptr[k]..ptr[k + 1]]` (column, value; subtracted in that order) and, unless `op`
/// is [`Last::None`], its pivot's factor or divisor `diag[k]`. ILU(0)'s factors are `f32`
/// ([`Ilu0`]), IC(0)'s `f64` ([`Ic0`]).
#[derive(Clone, Debug)]
struct Sweep<V> {
    rows: Vec<u32>,
    ptr: Vec<u32>,
    entries: Vec<(u32, V)>,
    op: Last,
    diag: Vec<f64>,
    /// Where each level's rows start in `rows` (and, last, `rows.len()`).
    level_start: Vec<u32>,
    /// The largest level's entries plus rows (what [`SPLIT_ENTRIES`] is compared with).
    max_level_work: usize,
}

/// A level is split between threads when its rows hold at least this many entries (each
/// row counting one more, for its own value): split from 1,024–2,048 on, small boxes
/// measured no gain or a loss, the 64³ ones the same gain as from 4,096, which keeps every
/// scene's system serial (docs/performance-log.md, "2026-12-25, session 40").
const SPLIT_ENTRIES: usize = 4096;

/// A run of rows `lo..hi` (positions in the sweep's order) that one thread computes in
/// order, after the first `gate` chunks of the plan are done: a part of a split level, or a
/// run of whole levels that are not split.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Chunk {
    lo: usize,
    hi: usize,
    gate: usize,
}

/// `x` for the threads of a split sweep: each writes only the rows of its chunks, and reads
/// only rows of earlier levels, which the plan's gates order before it.
struct SharedX(*mut f64);
// SAFETY: see `Sweep::run_with`: writes are to disjoint rows, and every read of a row
// written by another thread happens after that thread's release of the chunk (the gates).
unsafe impl Sync for SharedX {}

/// A sweep row's last operation, after its subtractions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Last {
    /// None (a unit triangle).
    None,
    /// Times the row's `diag` (an inverse pivot).
    Mul,
    /// Divided by the row's `diag` (a pivot).
    Div,
}

impl<V: Copy + Into<f64> + Sync> Sweep<V> {
    /// The sweep over the rows `order` yields (index order for a lower triangle, reverse
    /// index order for an upper one), row `i` reading the entries `all[of(i)]` and, unless
    /// `op` is [`Last::None`], the value `diag(i)`: each row's level from the levels of the
    /// rows it reads, which `order` visits first (the callers check that every entry's column
    /// lies on the side `order` has already visited, and below 2³²).
    fn new(
        n: usize,
        order: impl Iterator<Item = usize> + Clone,
        of: impl Fn(usize) -> std::ops::Range<usize>,
        all: &[(u32, V)],
        op: Last,
        diag: impl Fn(usize) -> f64,
    ) -> Sweep<V> {
        let mut level = vec![0u32; n];
        for i in order.clone() {
            level[i] = all[of(i)].iter().map(|&(c, _)| level[c as usize] + 1).max().unwrap_or(0);
        }
        // A counting sort by level, stable in `order`'s order.
        let levels = level.iter().max().map_or(0, |m| *m as usize + 1);
        let mut start = vec![0usize; levels + 1];
        for &l in &level {
            start[l as usize + 1] += 1;
        }
        for l in 0..levels {
            start[l + 1] += start[l];
        }
        let level_start: Vec<u32> = start.iter().map(|&k| k as u32).collect();
        let mut rows = vec![0u32; n];
        for i in order {
            let l = level[i] as usize;
            rows[start[l]] = i as u32;
            start[l] += 1;
        }
        let mut ptr = Vec::with_capacity(n + 1);
        let mut entries = Vec::with_capacity(all.len());
        ptr.push(0);
        for &i in &rows {
            entries.extend_from_slice(&all[of(i as usize)]);
            ptr.push(entries.len() as u32);
        }
        let diag = if op == Last::None { Vec::new() } else { rows.iter().map(|&i| diag(i as usize)).collect() };
        let mut sweep = Sweep { rows, ptr, entries, op, diag, level_start, max_level_work: 0 };
        sweep.max_level_work = sweep.level_start.windows(2).map(|l| sweep.level_work(l[0] as usize, l[1] as usize)).max().unwrap_or(0);
        sweep
    }

    /// The entries plus rows of the rows at positions `a..b` of the sweep's order.
    fn level_work(&self, a: usize, b: usize) -> usize {
        (self.ptr[b] - self.ptr[a]) as usize + (b - a)
    }

    /// `x_i ← (x_i − Σ_j v_ij x_j)`, then times or divided by `d_i` ([`Last`]), for the rows in
    /// the sweep's order; on the threads of the current rayon pool where its levels are large
    /// enough to split ([`SPLIT_ENTRIES`]).
    fn run(&self, x: &mut [f64]) {
        self.run_split(x, rayon::current_num_threads(), SPLIT_ENTRIES)
    }

    /// [`Self::run`] with each level of at least `split` entries cut into `threads` parts.
    fn run_split(&self, x: &mut [f64], threads: usize, split: usize) {
        // SAFETY (the three reads of `diag`): for `Mul` and `Div`, `diag` has an entry per
        // row of the sweep (made in `Sweep::new`).
        match self.op {
            Last::None => self.run_with(x, threads, split, |s, _| s),
            Last::Mul => self.run_with(x, threads, split, |s, k| s * unsafe { *self.diag.get_unchecked(k) }),
            Last::Div => self.run_with(x, threads, split, |s, k| s / unsafe { *self.diag.get_unchecked(k) }),
        }
    }

    /// The chunks the rows are computed in, in the sweep's order. A level of at least
    /// `split` entries is cut into up to `threads` parts of about equal entries (of at least
    /// `split / 2` each), each gated on everything before the level; a run of consecutive
    /// smaller levels is one chunk, gated on everything before it. One chunk means the sweep
    /// runs on one thread.
    fn plan(&self, threads: usize, split: usize) -> Vec<Chunk> {
        let mut chunks = Vec::new();
        let mut run: Option<usize> = None;
        for l in self.level_start.windows(2) {
            let (a, b) = (l[0] as usize, l[1] as usize);
            let w = self.level_work(a, b);
            if threads < 2 || w < split {
                run.get_or_insert(a);
                continue;
            }
            if let Some(lo) = run.take() {
                chunks.push(Chunk { lo, hi: a, gate: chunks.len() });
            }
            let gate = chunks.len();
            // One part per thread, but none below half the split size (many threads on a
            // level just over it would each get a few rows and mostly wait).
            let parts = threads.min(w / (split / 2).max(1)).min(b - a);
            let mut lo = a;
            for p in 1..=parts {
                // The first row at which the level's work reaches p / parts of it.
                let hi = if p == parts { b } else { first_at_least(a, b, |k| self.level_work(a, k) * parts >= w * p) };
                if hi > lo {
                    chunks.push(Chunk { lo, hi, gate });
                    lo = hi;
                }
            }
        }
        if let Some(lo) = run {
            chunks.push(Chunk { lo, hi: self.rows.len(), gate: chunks.len() });
        }
        chunks
    }

    #[inline(always)]
    fn run_with(&self, x: &mut [f64], threads: usize, split: usize, last: impl Fn(f64, usize) -> f64 + Sync) {
        assert_eq!(x.len(), self.rows.len(), "a triangular sweep of {} rows on a vector of {}", self.rows.len(), x.len());
        let x = SharedX(x.as_mut_ptr());
        let plan = if threads > 1 && self.max_level_work >= split { self.plan(threads, split) } else { Vec::new() };
        if plan.len() <= 1 {
            // SAFETY: one thread computes every row.
            unsafe { self.rows_of(&x, 0..self.rows.len(), &last) };
            return;
        }
        // Chunks are claimed in plan order; a chunk's rows are computed once the chunks
        // before its gate are done (`done` counts finished chunks: until it first reaches a
        // gate, only chunks before that gate can have finished). A thread finishes every
        // chunk it claims before it claims another, so the earliest unfinished chunk always
        // progresses: one thread alone (the other busy elsewhere) computes the whole sweep.
        // One claiming loop per thread, as P2G runs its tasks (`tflip-sim` transfer.rs).
        let (next, done) = (AtomicUsize::new(0), AtomicUsize::new(0));
        (0..threads).into_par_iter().with_max_len(1).for_each(|_| loop {
            let c = next.fetch_add(1, Ordering::Relaxed);
            let Some(&Chunk { lo, hi, gate }) = plan.get(c) else { break };
            let mut spins = 0u32;
            while done.load(Ordering::Acquire) < gate {
                spins += 1;
                if spins < 1 << 14 {
                    std::hint::spin_loop();
                } else {
                    std::thread::yield_now();
                }
            }
            // SAFETY: the chunk's rows are written by this thread only; the rows they read
            // are in earlier levels, finished by the chunks before the gate (acquired above).
            unsafe { self.rows_of(&x, lo..hi, &last) };
            done.fetch_add(1, Ordering::Release);
        });
    }

    /// Rows `ks` of the sweep's order, in order.
    ///
    /// # Safety
    /// `x` points to `rows.len()` values; no other thread writes the rows `ks` names or
    /// touches them while this runs, and the rows they read are final.
    #[inline(always)]
    unsafe fn rows_of(&self, x: &SharedX, ks: std::ops::Range<usize>, last: &impl Fn(f64, usize) -> f64) {
        // SAFETY: every row is below n = x.len() (`rows` is a permutation of 0..n, made in
        // `Sweep::new`; asserted by the caller), so is every column (checked by the callers
        // before the sweeps are made), and `ptr` lies within `entries` (made with it); the
        // fields are private and never changed. This is the solves' innermost loop.
        unsafe {
            let x = x.0;
            for k in ks {
                let i = *self.rows.get_unchecked(k) as usize;
                let (lo, hi) = (*self.ptr.get_unchecked(k) as usize, *self.ptr.get_unchecked(k + 1) as usize);
                let mut s = *x.add(i);
                for &(c, v) in self.entries.get_unchecked(lo..hi) {
                    s -= v.into() * *x.add(c as usize);
                }
                *x.add(i) = last(s, k);
            }
        }
    }
}

/// The first `k` in `a..b` with `reached(k)` (`b` if none), `reached` false then true.
fn first_at_least(mut a: usize, mut b: usize, reached: impl Fn(usize) -> bool) -> usize {
    while a < b {
        let m = a + (b - a) / 2;
        if reached(m) {
            b = m;
        } else {
            a = m + 1;
        }
    }
    a
}

/// MILU(0)'s share of the dropped fill-in moved to the pivot (Gustafsson 1978 moves all of
/// it; Bridson's MIC(0) for fluids 0.97). Measured (docs/deviations.md S20): on the
/// simulator's systems the counts are flat over τ = 0.85–0.99, but on a strongly anisotropic
/// face + edge system (uniform planar λ3 = 1e-3, 24³) τ = 0.97 needs 303 BiCGSTAB iterations
/// against ILU(0)'s 199 while τ = 0.9 needs 134; 0.9 is never worse than ILU(0) on any
/// system tried.
pub const MILU_TAU: f64 = 0.9;
/// A modified pivot below this fraction of the unmodified one is not used: that row keeps
/// its ILU(0) pivot (the face method's matrices have positive off-diagonals, where the
/// dropped fill can cancel the pivot).
pub const MILU_SAFEGUARD: f64 = 0.25;

impl Ilu0 {
    pub fn new(a: &CsrMatrix) -> Result<Ilu0, SolveError> {
        Self::compact(a, eliminate(a, 0.0)?)
    }

    /// MILU(0) (Gustafsson 1978): each row's fill-in that ILU(0) drops (the products
    /// `l_ik u_kj` at columns outside the pattern) is subtracted, times [`MILU_TAU`], from the
    /// row's pivot, so that `L U` keeps `A`'s row sums (exactly for τ = 1) — the smooth error
    /// modes ILU(0) resolves worst. For an M-matrix this lowers the preconditioned condition
    /// number from O(h⁻²) to O(h⁻¹). A modified pivot below [`MILU_SAFEGUARD`] of the
    /// unmodified one is not used.
    pub fn modified(a: &CsrMatrix) -> Result<Ilu0, SolveError> {
        Self::compact(a, eliminate(a, MILU_TAU)?)
    }

    fn compact(a: &CsrMatrix, (lu, diag): (CsrMatrix, Vec<usize>)) -> Result<Ilu0, SolveError> {
        let n = a.nrows;
        if lu.nnz() >= u32::MAX as usize || n >= u32::MAX as usize {
            return Err(SolveError::Dimension("ILU(0): more than 2³² rows or non-zeros".into()));
        }
        // What the sweeps read unchecked: the lower part of row i is columns below i, the
        // upper part columns above i and below n, so every row a sweep reads comes earlier in
        // its order (index order forward, reverse index order backward) and so in a lower
        // level.
        let ok = diag.len() == n
            && (0..n).all(|i| {
                let (lo, d, hi) = (lu.row_ptr[i], diag[i], lu.row_ptr[i + 1]);
                lo <= d
                    && d < hi
                    && lu.col_idx[d] == i
                    && lu.col_idx[lo..d].iter().all(|&c| c < i)
                    && lu.col_idx[d + 1..hi].iter().all(|&c| c > i && c < n)
            });
        if !ok {
            return Err(SolveError::Factorization("ILU(0): a row without a diagonal or with unsorted columns".into()));
        }
        let entries: Vec<(u32, f32)> = lu.col_idx.iter().zip(&lu.vals).map(|(&c, &v)| (c as u32, v as f32)).collect();
        let lower = Sweep::new(n, 0..n, |i| lu.row_ptr[i]..diag[i], &entries, Last::None, |_| 1.0);
        let upper = Sweep::new(n, (0..n).rev(), |i| diag[i] + 1..lu.row_ptr[i + 1], &entries, Last::Mul, |i| 1.0 / lu.vals[diag[i]]);
        Ok(Ilu0 { lower, upper })
    }

    /// `x ← U⁻¹ L⁻¹ x`.
    pub fn apply(&self, x: &mut [f64]) {
        let n = self.lower.rows.len();
        assert_eq!(x.len(), n, "ILU(0): a vector of {} for {n} rows", x.len());
        self.lower.run(x);
        self.upper.run(x);
    }
}

/// IC(0): `A ≈ L Lᵀ` on the lower pattern of a symmetric positive definite `A`.
///
/// The two solves are sweeps in level order, as [`Ilu0`]'s (`Sweep`), with `f64` factors:
/// forward `L`'s rows, backward the rows of `Lᵀ` with their entries in decreasing column
/// order — the subtractions the column-oriented backward solve makes into `x_j`, in the
/// order it makes them (rows `i > j` from the last), so the same bits
/// (`tests::ic0_apply_is_the_two_triangular_solves`).
#[derive(Clone, Debug)]
pub struct Ic0 {
    /// `L y = x`: each row's strictly lower entries, divided by its pivot.
    lower: Sweep<f64>,
    /// `Lᵀ x = y`: each row of `Lᵀ`'s strictly upper entries (`l_ij`, `i > j`, from the
    /// largest `i`), divided by its pivot.
    upper: Sweep<f64>,
}

impl Ic0 {
    pub fn new(a: &CsrMatrix) -> Result<Ic0, SolveError> {
        let n = a.nrows;
        let rows: Vec<Vec<(usize, f64)>> = (0..n)
            .map(|i| {
                let (c, v) = a.row(i);
                c.iter().zip(v).filter(|(j, _)| **j <= i).map(|(j, x)| (*j, *x)).collect()
            })
            .collect();
        let mut l = CsrMatrix::from_rows(n, rows);
        let mut marker = vec![usize::MAX; n];
        for i in 0..n {
            let (start, end) = (l.row_ptr[i], l.row_ptr[i + 1]);
            if end == start || l.col_idx[end - 1] != i {
                return Err(SolveError::Factorization(format!("IC(0): row {i} has no diagonal")));
            }
            for p in start..end {
                marker[l.col_idx[p]] = p;
            }
            for p in start..end - 1 {
                let k = l.col_idx[p];
                // l_ik = (a_ik − Σ_{j<k} l_ij l_kj) / l_kk
                let (ks, ke) = (l.row_ptr[k], l.row_ptr[k + 1]);
                let mut s = l.vals[p];
                for q in ks..ke - 1 {
                    let m = marker[l.col_idx[q]];
                    if m != usize::MAX && m < p {
                        s -= l.vals[m] * l.vals[q];
                    }
                }
                l.vals[p] = s / l.vals[ke - 1];
            }
            let mut d = l.vals[end - 1];
            for p in start..end - 1 {
                d -= l.vals[p] * l.vals[p];
            }
            for p in start..end {
                marker[l.col_idx[p]] = usize::MAX;
            }
            if !(d > 0.0) {
                return Err(SolveError::Factorization(format!(
                    "IC(0) pivot {d:.3e} in row {i}: matrix not positive definite (or IC(0) breakdown)"
                )));
            }
            l.vals[end - 1] = d.sqrt();
        }
        Self::sweeps(&l)
    }

    /// The two sweeps of the factor `l` (lower triangle, each row's pivot its last entry;
    /// columns below the row, as `new` builds it).
    fn sweeps(l: &CsrMatrix) -> Result<Ic0, SolveError> {
        let n = l.nrows;
        if l.nnz() >= u32::MAX as usize {
            return Err(SolveError::Dimension("IC(0): more than 2³² non-zeros".into()));
        }
        let pivot = |i: usize| l.vals[l.row_ptr[i + 1] - 1];
        let entries: Vec<(u32, f64)> = l.col_idx.iter().zip(&l.vals).map(|(&c, &v)| (c as u32, v)).collect();
        let lower = Sweep::new(n, 0..n, |i| l.row_ptr[i]..l.row_ptr[i + 1] - 1, &entries, Last::Div, pivot);
        // `Lᵀ` by rows ([`CsrMatrix::transpose`]: row j holds (i, l_ij) for i ≥ j, in
        // increasing i), each row reversed: its entries from the largest i, the pivot last.
        let lt = l.transpose();
        let mut transposed = Vec::with_capacity(lt.nnz());
        for j in 0..n {
            let (c, v) = lt.row(j);
            transposed.extend(c.iter().zip(v).rev().map(|(&i, &x)| (i as u32, x)));
        }
        let upper = Sweep::new(n, (0..n).rev(), |j| lt.row_ptr[j]..lt.row_ptr[j + 1] - 1, &transposed, Last::Div, pivot);
        Ok(Ic0 { lower, upper })
    }

    /// `x ← L⁻ᵀ L⁻¹ x`.
    pub fn apply(&self, x: &mut [f64]) {
        let n = self.lower.rows.len();
        assert_eq!(x.len(), n, "IC(0): a vector of {} for {n} rows", x.len());
        self.lower.run(x);
        self.upper.run(x);
    }
}

/// The IKJ elimination on `a`'s pattern: `L` (unit, strictly lower part) and `U` in one
/// matrix, with the position of each row's diagonal. `tau` > 0 moves that share of the
/// dropped fill-in to the pivot (MILU(0), [`Ilu0::modified`]); 0 is ILU(0).
fn eliminate(a: &CsrMatrix, tau: f64) -> Result<(CsrMatrix, Vec<usize>), SolveError> {
    let n = a.nrows;
    let mut lu = a.clone();
    let diag = diagonal_positions(a)?;
    let mut marker = vec![usize::MAX; n];
    for i in 0..n {
        let (start, end) = (lu.row_ptr[i], lu.row_ptr[i + 1]);
        for p in start..end {
            marker[lu.col_idx[p]] = p;
        }
        let mut dropped = 0.0;
        // Rows above i (done) and row i onwards: row k < i is read while row i is updated.
        let (done, row) = lu.vals.split_at_mut(start);
        for p in start..end {
            let k = lu.col_idx[p];
            if k >= i {
                break;
            }
            let lik = row[p - start] / done[diag[k]];
            row[p - start] = lik;
            let upper = diag[k] + 1..lu.row_ptr[k + 1];
            for (&c, &ukc) in lu.col_idx[upper.clone()].iter().zip(&done[upper]) {
                let m = marker[c];
                if m != usize::MAX {
                    row[m - start] -= lik * ukc;
                } else {
                    dropped += lik * ukc;
                }
            }
        }
        for p in start..end {
            marker[lu.col_idx[p]] = usize::MAX;
        }
        if tau != 0.0 {
            let (plain, modified) = (lu.vals[diag[i]], lu.vals[diag[i]] - tau * dropped);
            if modified.abs() >= MILU_SAFEGUARD * plain.abs() {
                lu.vals[diag[i]] = modified;
            }
        }
        let d = lu.vals[diag[i]];
        if d == 0.0 || !d.is_finite() {
            let name = if tau != 0.0 { "MILU(0)" } else { "ILU(0)" };
            return Err(SolveError::Factorization(format!("{name} pivot {d} in row {i}")));
        }
    }
    Ok((lu, diag))
}

fn diagonal_positions(a: &CsrMatrix) -> Result<Vec<usize>, SolveError> {
    (0..a.nrows)
        .map(|i| {
            let (c, _) = a.row(i);
            c.binary_search(&i).map(|p| a.row_ptr[i] + p).map_err(|_| SolveError::Factorization(format!("row {i} has no diagonal entry")))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poisson;

    /// `(L U) 1` from the elimination's f64 factors.
    fn lu_row_sums((lu, diag): &(CsrMatrix, Vec<usize>)) -> Vec<f64> {
        let n = lu.nrows;
        let u1: Vec<f64> = (0..n).map(|i| lu.vals[diag[i]..lu.row_ptr[i + 1]].iter().sum()).collect();
        (0..n).map(|i| u1[i] + (lu.row_ptr[i]..diag[i]).map(|p| lu.vals[p] * u1[lu.col_idx[p]]).sum::<f64>()).collect()
    }

    /// The 7-point Laplacian on a 5³ box with every third x-coupling cut (both ways): an SPD
    /// matrix whose rows without their i − 1 or i + 1 entry lie between rows that have them.
    fn cut_laplacian() -> CsrMatrix {
        let full = poisson(5);
        let rows: Vec<Vec<(usize, f64)>> = (0..full.nrows)
            .map(|i| {
                let (c, v) = full.row(i);
                let cut = |j: usize| (i.max(j) % 3 == 0) && i.abs_diff(j) == 1;
                c.iter().zip(v).filter(|(j, _)| !cut(**j)).map(|(j, x)| (*j, *x)).collect()
            })
            .collect();
        CsrMatrix::from_rows(full.ncols, rows)
    }

    /// `apply` is the forward solve with the unit lower factor, then the backward solve with
    /// the upper one, as textbook loops over the stored factors (rows in index order, each
    /// row's entries in column order): the same bits, though the sweeps visit the rows level
    /// by level (on this matrix, rows that store their i ± 1 neighbour and rows that do not,
    /// the levels are not the index order).
    #[test]
    fn apply_is_the_two_triangular_solves() {
        let a = cut_laplacian();
        let n = a.nrows;
        let has = |i: usize, j: usize| a.row(i).0.contains(&j);
        assert!((1..n).any(|i| has(i, i - 1)) && (1..n).any(|i| !has(i, i - 1)));
        for tau in [0.0, MILU_TAU] {
            let (lu, diag) = eliminate(&a, tau).unwrap();
            let m = Ilu0::compact(&a, (lu.clone(), diag.clone())).unwrap();
            // Neither sweep visits the rows in (reverse) index order.
            assert!(m.lower.rows.windows(2).any(|w| w[0] > w[1]) && m.upper.rows.windows(2).any(|w| w[0] < w[1]));
            let b: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
            let mut want = b.clone();
            // The factors as stored: off-diagonal values in f32, inverse pivots in f64.
            let stored = |p: usize| lu.vals[p] as f32 as f64;
            for i in 0..n {
                for p in lu.row_ptr[i]..diag[i] {
                    want[i] -= stored(p) * want[lu.col_idx[p]];
                }
            }
            for i in (0..n).rev() {
                for p in diag[i] + 1..lu.row_ptr[i + 1] {
                    want[i] -= stored(p) * want[lu.col_idx[p]];
                }
                want[i] *= 1.0 / lu.vals[diag[i]];
            }
            let mut got = b.clone();
            m.apply(&mut got);
            assert!(got.iter().zip(&want).all(|(g, w)| g.to_bits() == w.to_bits()), "τ = {tau}");
        }
    }

    /// IC(0)'s `apply` is the textbook solves with its factor: forward by rows, backward by
    /// columns (each `x_i`, once final, subtracted from the rows above it), in index order:
    /// the same bits, though both sweeps visit the rows level by level (not in index order,
    /// checked).
    #[test]
    fn ic0_apply_is_the_two_triangular_solves() {
        let a = cut_laplacian();
        let n = a.nrows;
        let m = Ic0::new(&a).unwrap();
        assert!(m.lower.rows.windows(2).any(|w| w[0] > w[1]) && m.upper.rows.windows(2).any(|w| w[0] < w[1]));
        // The factor as `Ic0::new` computes it, read back from the forward sweep: row i's
        // entries and pivot.
        let mut lrow: Vec<(Vec<(usize, f64)>, f64)> = vec![(Vec::new(), 0.0); n];
        for (k, &i) in m.lower.rows.iter().enumerate() {
            let e = &m.lower.entries[m.lower.ptr[k] as usize..m.lower.ptr[k + 1] as usize];
            lrow[i as usize] = (e.iter().map(|&(c, v)| (c as usize, v)).collect(), m.lower.diag[k]);
        }
        let b: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
        let mut want = b.clone();
        for i in 0..n {
            let mut v = want[i];
            for &(c, l) in &lrow[i].0 {
                v -= l * want[c];
            }
            want[i] = v / lrow[i].1;
        }
        for i in (0..n).rev() {
            want[i] /= lrow[i].1;
            let xi = want[i];
            for &(c, l) in &lrow[i].0 {
                want[c] -= l * xi;
            }
        }
        let mut got = b.clone();
        m.apply(&mut got);
        assert!(got.iter().zip(&want).all(|(g, w)| g.to_bits() == w.to_bits()));
    }

    /// A plan's chunks cover the sweep's rows once, in order, and every row a chunk's row
    /// reads is computed before it: earlier in the same chunk, or in a chunk before the
    /// chunk's gate (what the other threads are waited for). Returns how many levels the
    /// plan splits.
    fn check_plan<V: Copy + Into<f64> + Sync>(sweep: &Sweep<V>, threads: usize, split: usize) -> usize {
        let plan = sweep.plan(threads, split);
        let n = sweep.rows.len();
        let mut pos = vec![0; n];
        for (k, &i) in sweep.rows.iter().enumerate() {
            pos[i as usize] = k;
        }
        let mut chunk_of = vec![usize::MAX; n];
        let mut next = 0;
        for (c, ch) in plan.iter().enumerate() {
            assert!(ch.lo == next && ch.hi > ch.lo && ch.gate <= c, "chunk {c}: {ch:?} after row {next}");
            chunk_of[ch.lo..ch.hi].iter_mut().for_each(|o| *o = c);
            next = ch.hi;
        }
        assert_eq!(next, n, "the plan covers every row");
        for (c, ch) in plan.iter().enumerate() {
            for k in ch.lo..ch.hi {
                for &(col, _) in &sweep.entries[sweep.ptr[k] as usize..sweep.ptr[k + 1] as usize] {
                    let (kc, cc) = (pos[col as usize], chunk_of[pos[col as usize]]);
                    assert!(cc < ch.gate || (cc == c && kc < k), "row {k} of chunk {c} reads row {kc} of chunk {cc}");
                }
            }
        }
        plan.windows(2).filter(|w| w[0].gate == w[1].gate).map(|w| w[1].gate).collect::<std::collections::BTreeSet<_>>().len()
    }

    /// Sweeps with their levels cut between threads give the serial sweeps' bits, for 2 and
    /// 3 threads: with every level split (a cut to one entry) on the small box, and at the
    /// default size on a 48³ Poisson matrix, whose middle levels are that large; so do
    /// `apply`'s in pools of 1, 2 and 3 threads.
    #[test]
    fn split_sweeps_are_the_serial_ones_for_any_thread_count() {
        fn same(x: &[f64], y: &[f64]) -> bool {
            x.iter().zip(y).all(|(u, v)| u.to_bits() == v.to_bits())
        }
        fn check<V: Copy + Into<f64> + Sync>(name: &str, sweep: &Sweep<V>, b: &[f64], pool: &rayon::ThreadPool, split: usize) {
            let threads = pool.current_num_threads();
            let levels = check_plan(sweep, threads, split);
            assert!(levels > 0, "{name}, {} rows, split at {split}: no level is split", b.len());
            let mut want = b.to_vec();
            sweep.run_split(&mut want, 1, usize::MAX);
            let mut got = b.to_vec();
            pool.install(|| sweep.run_split(&mut got, threads, split));
            assert!(same(&got, &want), "{name}, {} rows, {threads} threads, split at {split}", b.len());
        }
        for (a, splits) in [(cut_laplacian(), vec![1, 16, 40]), (poisson(48), vec![SPLIT_ENTRIES])] {
            let n = a.nrows;
            let b: Vec<f64> = (0..n).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
            let ilu = Ilu0::modified(&a).unwrap();
            let ic = Ic0::new(&a).unwrap();
            let pools: Vec<rayon::ThreadPool> = (1..=3).map(|t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap()).collect();
            for pool in &pools[1..] {
                for &split in &splits {
                    check("ILU lower", &ilu.lower, &b, pool, split);
                    check("ILU upper", &ilu.upper, &b, pool, split);
                    check("IC lower", &ic.lower, &b, pool, split);
                    check("IC upper", &ic.upper, &b, pool, split);
                }
            }
            let applied: Vec<(Vec<f64>, Vec<f64>)> = pools
                .iter()
                .map(|pool| {
                    let (mut x, mut y) = (b.clone(), b.clone());
                    pool.install(|| {
                        ilu.apply(&mut x);
                        ic.apply(&mut y);
                    });
                    (x, y)
                })
                .collect();
            for (t, (x, y)) in applied.iter().enumerate().skip(1) {
                assert!(same(x, &applied[0].0) && same(y, &applied[0].1), "apply, {n} rows, {} threads", t + 1);
            }
        }
    }

    /// With many threads a split level gets no more parts than it has halves of the split
    /// size (a 48³ Poisson matrix's 53 middle levels hold 4,096–6,840 entries: 2–3 parts for 64
    /// threads, not 64).
    #[test]
    fn a_level_is_cut_into_no_more_parts_than_it_has_half_splits() {
        let m = Ilu0::modified(&poisson(48)).unwrap();
        let plan = m.lower.plan(64, SPLIT_ENTRIES);
        let mut parts = std::collections::BTreeMap::<usize, (usize, usize)>::new();
        for c in &plan {
            let e = parts.entry(c.gate).or_default();
            e.0 += 1;
            e.1 += m.lower.level_work(c.lo, c.hi);
        }
        let split: Vec<_> = parts.values().filter(|(n, _)| *n > 1).collect();
        assert!(!split.is_empty());
        for (n, work) in split {
            assert!(*n <= work / (SPLIT_ENTRIES / 2), "{n} parts of a level of {work}");
        }
    }

    /// MILU(0)'s defining property: with all the dropped fill moved to the pivot (τ = 1),
    /// `L U` has `A`'s row sums; ILU(0), which drops it, does not.
    #[test]
    fn milu_keeps_the_row_sums_that_ilu_drops() {
        let a = poisson(6);
        let mut a1 = vec![0.0; a.nrows];
        a.mul_vec(&vec![1.0; a.nrows], &mut a1);
        let worst = |f: &(CsrMatrix, Vec<usize>)| lu_row_sums(f).iter().zip(&a1).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let milu = worst(&eliminate(&a, 1.0).unwrap());
        let ilu = worst(&eliminate(&a, 0.0).unwrap());
        assert!(milu < 1e-12, "MILU(0) row sums off by {milu:e}");
        assert!(ilu > 0.01, "ILU(0) row sums off by only {ilu:e}");
    }

    /// The triangular solves read `x` unchecked: factors with a column off their triangle
    /// (in the lower part at or right of the diagonal, or past the last row) are a typed
    /// error when the preconditioner is built, never an out-of-bounds read.
    #[test]
    fn factors_off_the_triangles_are_refused_before_the_unchecked_solves() {
        let a = poisson(3);
        assert!(Ilu0::compact(&a, eliminate(&a, 0.0).unwrap()).is_ok());
        for (row, bad_col) in [(4, 26), (4, 27), (20, 1000)] {
            let (mut lu, diag) = eliminate(&a, 0.0).unwrap();
            // Row 4's first entry is in its lower part; row 20's last in its upper part.
            let p = if row == 4 { lu.row_ptr[row] } else { lu.row_ptr[row + 1] - 1 };
            lu.col_idx[p] = bad_col;
            let out = Ilu0::compact(&a, (lu, diag));
            assert!(matches!(out, Err(SolveError::Factorization(_))), "row {row}, column {bad_col}: {:?}", out.map(|_| ()));
        }
    }

    /// The safeguard: a row whose dropped fill would all but cancel its pivot keeps the
    /// ILU(0) pivot instead of a near-zero one.
    #[test]
    fn milu_keeps_the_plain_pivot_where_the_modified_one_would_vanish() {
        // Row 2 = (1, 0, 1) eliminates with l_20 = 1; row 0's u_01 = c lands at (2, 1),
        // outside row 2's pattern: dropped fill c, modified pivot 1 − τ c.
        let pivot = |c: f64| {
            let rows = vec![vec![(0, 1.0), (1, c), (2, 0.0)], vec![(1, 1.0)], vec![(0, 1.0), (2, 1.0)]];
            let (lu, diag) = eliminate(&CsrMatrix::from_rows(3, rows), MILU_TAU).unwrap();
            lu.vals[diag[2]]
        };
        assert_eq!(pivot(0.5), 1.0 - MILU_TAU * 0.5, "0.515 ≥ 0.25 of the plain pivot: used");
        assert_eq!(pivot(0.9), 1.0, "0.127 < 0.25 of the plain pivot: not used");
    }
}
