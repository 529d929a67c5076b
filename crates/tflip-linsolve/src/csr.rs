//! Compressed sparse row matrices with sorted column indices.
use rayon::prelude::*;

/// A square or rectangular CSR matrix; columns sorted and unique within each row.
#[derive(Clone, Debug, PartialEq)]
pub struct CsrMatrix {
    pub nrows: usize,
    pub ncols: usize,
    pub row_ptr: Vec<usize>,
    pub col_idx: Vec<usize>,
    pub vals: Vec<f64>,
}

/// Rows per parallel task of the sparse matrix–vector product.
const SPMV_ROWS: usize = 1024;

/// Matrices with more stored entries than this are multiplied, checked and copied in
/// parallel; smaller ones on the calling thread (waking the pool costs more than the work).
const PARALLEL_NNZ: usize = 8 * crate::kernels::SERIAL_MAX;

/// A raw pointer handed to parallel tasks that write disjoint positions through it.
#[derive(Clone, Copy)]
struct Shared<T>(*mut T);
// SAFETY: only used for writes to disjoint positions (each user says why they are).
unsafe impl<T> Send for Shared<T> {}
unsafe impl<T> Sync for Shared<T> {}
impl<T> Shared<T> {
    /// The pointer (a method, so closures capture the `Sync` wrapper, not its field).
    fn get(self) -> *mut T {
        self.0
    }
}

/// A CSR matrix stored for the product only, with `u32` column indices and row starts: 12
/// bytes per stored entry where [`CsrMatrix`] moves 16, and the product is memory-bound. Built
/// once per solve (or per AMG level); its product sums each row in the same order as
/// [`CsrMatrix::mul_vec`], so the results are the same bits. The values are the matrix's own,
/// borrowed: only the indices are narrowed (copying the values took 2.7–3.3 ms per solve of
/// the rotated 64³ face + edge system, 49 MB of them, timed alone).
#[derive(Clone, Debug)]
pub struct SpmvMatrix<'a> {
    nrows: usize,
    ncols: usize,
    row_ptr: Vec<u32>,
    col_idx: Vec<u32>,
    vals: &'a [f64],
}

impl<'a> SpmvMatrix<'a> {
    /// `None` when an index does not fit in 32 bits (then use the matrix itself).
    ///
    /// Panics if `a` is not a valid CSR matrix (row starts from 0 to the entry count, never
    /// decreasing; every column below `ncols`): the product reads `x` and the entries
    /// unchecked on that guarantee.
    pub fn new(a: &'a CsrMatrix) -> Option<SpmvMatrix<'a>> {
        let (row_ptr, col_idx) = narrow_indices(a, "SpmvMatrix")?;
        Some(SpmvMatrix { nrows: a.nrows, ncols: a.ncols, row_ptr, col_idx, vals: &a.vals })
    }
    /// `y_i ← f(i, y_i, (A x)_i)`, each row summed in [`CsrMatrix::mul_vec`]'s order: the fused
    /// update has the bits of the product followed by the elementwise `f`.
    pub fn mul_update(&self, x: &[f64], y: &mut [f64], f: impl Fn(usize, f64, f64) -> f64 + Sync) {
        assert_eq!(x.len(), self.ncols);
        assert_eq!(y.len(), self.nrows);
        let row = |i: usize| {
            let r = self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize;
            let mut s = 0.0;
            for (cj, vj) in self.col_idx[r.clone()].iter().zip(&self.vals[r]) {
                // SAFETY: every column is below `ncols` (checked in `new`; the fields are
                // private and never changed) and `x.len() == ncols` (asserted above): the
                // solvers' innermost loop, checked once per matrix instead of per entry.
                s += vj * unsafe { *x.get_unchecked(*cj as usize) };
            }
            s
        };
        update_rows(self.vals.len(), y, row, f);
    }
}

/// `a`'s row starts and columns as `u32` (`None` when they do not fit), after checking that
/// `a` is valid CSR (panics naming `who` if not): the compact copies read `x` and their
/// entries unchecked on it. In parallel for a large matrix (a Krylov solve and an AMG's
/// finest level each copy it once per solve; on the rotated 64³ system the level's copies
/// and Gershgorin bound were 15 % of the finest level's setup); plain copies, so the same
/// values either way.
fn narrow_indices(a: &CsrMatrix, who: &str) -> Option<(Vec<u32>, Vec<u32>)> {
    if a.nnz() > u32::MAX as usize || a.ncols > u32::MAX as usize {
        return None;
    }
    a.check(who);
    let big = a.nnz() > PARALLEL_NNZ;
    Some((map_entries(&a.row_ptr, big, |&c| c as u32), map_entries(&a.col_idx, big, |&c| c as u32)))
}

/// `v` mapped entry by entry into a new vector, in parallel chunks when `parallel` (an
/// elementwise map: the same values either way).
fn map_entries<A: Sync, B: Send>(v: &[A], parallel: bool, f: impl Fn(&A) -> B + Sync + Send) -> Vec<B> {
    if parallel {
        v.par_iter().with_min_len(crate::kernels::CHUNK).map(f).collect()
    } else {
        v.iter().map(f).collect()
    }
}

/// The AMG cycle's copy of a matrix: `f32` values and `u32` indices, 8 bytes per entry.
///
/// A preconditioner's products need not be the plain product's bits, so this one is laid
/// out for speed: each row is summed in `f64` as four partial sums, the `k`-th taking the
/// row's entries `4m + k` (its first `4 ⌊len/4⌋`), folded as `(s₀ + s₁) + (s₂ + s₃)`, and
/// then the remaining `len mod 4` entries in order. With AVX2 (chosen at run time through
/// [`tflip_grid::lanes::dispatch`]) a group of four is one load of columns, one of values
/// and one gather; the baseline build does the same IEEE operations in the same order, so
/// both give the same bits, as do any thread counts (rows in fixed blocks). 64³ stencils of
/// 7, 18.5 and 26 entries per row (`f64` compact product against this, min of 15 rounds):
/// 0.83 → 0.66, 1.83 → 1.29 and 2.40 → 1.67 ms; `f32` values alone, or the four sums alone,
/// gained nothing (presumably the row loop's three loads per entry bounded it, not the
/// bytes nor the chain of additions; not verified beyond these timings).
#[derive(Clone, Debug)]
pub struct CycleMatrix {
    nrows: usize,
    ncols: usize,
    row_ptr: Vec<u32>,
    col_idx: Vec<u32>,
    vals: Vec<f32>,
}

impl CycleMatrix {
    /// `None` when an index does not fit in 32 bits. Each entry is rounded to `f32`.
    ///
    /// Panics if `a` is not a valid CSR matrix (the product reads `x` unchecked on it).
    pub fn new(a: &CsrMatrix) -> Option<CycleMatrix> {
        let (row_ptr, col_idx) = narrow_indices(a, "CycleMatrix")?;
        let vals = map_entries(&a.vals, a.nnz() > PARALLEL_NNZ, |&v| v as f32);
        Some(CycleMatrix { nrows: a.nrows, ncols: a.ncols, row_ptr, col_idx, vals })
    }
    pub fn nrows(&self) -> usize {
        self.nrows
    }
    /// Row `i`'s sum `Σ_j a_ij x_j` in the order of the type's doc.
    #[inline(always)]
    fn row_sum(&self, i: usize, x: &[f32]) -> f64 {
        let r = self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize;
        let (c, v) = (&self.col_idx[r.clone()], &self.vals[r]);
        // SAFETY (both reads of `x`): every column is below `ncols` (checked in `new`; the
        // fields are private and never changed) and `x.len() == ncols` (asserted by the
        // caller, `mul_update`).
        let at = |j: u32| unsafe { *x.get_unchecked(j as usize) } as f64;
        let (mut cc, mut vv) = (c.chunks_exact(4), v.chunks_exact(4));
        let mut acc = [0.0f64; 4];
        for (c4, v4) in (&mut cc).zip(&mut vv) {
            for k in 0..4 {
                acc[k] += v4[k] as f64 * at(c4[k]);
            }
        }
        let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
        for (&j, &a) in cc.remainder().iter().zip(vv.remainder()) {
            s += a as f64 * at(j);
        }
        s
    }
    /// `y_i ← f(i, y_i, (A x)_i)` (the row sums in `f64`, `f` rounds its result).
    pub fn mul_update(&self, x: &[f32], y: &mut [f32], f: impl Fn(usize, f32, f64) -> f32 + Sync) {
        assert_eq!(x.len(), self.ncols);
        assert_eq!(y.len(), self.nrows);
        let block = |blk: usize, yc: &mut [f32]| {
            let base = blk * SPMV_ROWS;
            let mut sums = [0.0f64; SPMV_ROWS];
            let out = &mut sums[..yc.len()];
            tflip_grid::lanes::dispatch(RowSums { m: self, x, first: base, out });
            for (k, (yk, s)) in yc.iter_mut().zip(out.iter()).enumerate() {
                *yk = f(base + k, *yk, *s);
            }
        };
        if self.vals.len() <= PARALLEL_NNZ {
            y.chunks_mut(SPMV_ROWS).enumerate().for_each(|(blk, yc)| block(blk, yc));
        } else {
            y.par_chunks_mut(SPMV_ROWS).enumerate().for_each(|(blk, yc)| block(blk, yc));
        }
    }
}

/// The sums of rows `first..first + out.len()` of a [`CycleMatrix`], as a lane kernel (so
/// that [`tflip_grid::lanes::dispatch`] compiles the row loop for AVX2).
struct RowSums<'a> {
    m: &'a CycleMatrix,
    x: &'a [f32],
    first: usize,
    out: &'a mut [f64],
}

impl tflip_grid::lanes::Kernel for RowSums<'_> {
    #[inline(always)]
    fn run(self) {
        for (k, o) in self.out.iter_mut().enumerate() {
            *o = self.m.row_sum(self.first + k, self.x);
        }
    }
}

/// `y_i ← f(i, y_i, row(i))` over fixed row blocks, in parallel when the matrix has enough
/// entries to pay for waking the pool (elementwise per row: deterministic).
fn update_rows(nnz: usize, y: &mut [f64], row: impl Fn(usize) -> f64 + Sync, f: impl Fn(usize, f64, f64) -> f64 + Sync) {
    if nnz <= PARALLEL_NNZ {
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = f(i, *yi, row(i));
        }
        return;
    }
    y.par_chunks_mut(SPMV_ROWS).enumerate().for_each(|(blk, yc)| {
        for (k, yi) in yc.iter_mut().enumerate() {
            let i = blk * SPMV_ROWS + k;
            *yi = f(i, *yi, row(i));
        }
    });
}

/// The product of a matrix through [`SpmvMatrix`] when its indices fit, else through the
/// matrix itself: what the solvers' iterations multiply by. Either way it borrows the
/// matrix; a clone is another handle on the same narrowed indices (an AMG's finest level and
/// the Krylov iteration around it multiply through one).
#[derive(Clone)]
pub enum Operator<'a> {
    Compact(std::sync::Arc<SpmvMatrix<'a>>),
    Plain(&'a CsrMatrix),
}

impl<'a> Operator<'a> {
    pub fn new(a: &'a CsrMatrix) -> Self {
        SpmvMatrix::new(a).map_or(Operator::Plain(a), |m| Operator::Compact(m.into()))
    }
    pub fn nrows(&self) -> usize {
        match self {
            Operator::Compact(m) => m.nrows,
            Operator::Plain(a) => a.nrows,
        }
    }
    #[inline]
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        self.mul_update(x, y, |_, _, s| s);
    }
    /// `y_i ← f(i, y_i, (A x)_i)` in one pass (e.g. a residual `b_i − (A x)_i` or `y_i + (A x)_i`).
    #[inline]
    pub fn mul_update(&self, x: &[f64], y: &mut [f64], f: impl Fn(usize, f64, f64) -> f64 + Sync) {
        match self {
            Operator::Compact(m) => m.mul_update(x, y, f),
            Operator::Plain(a) => a.mul_update(x, y, f),
        }
    }
}

impl CsrMatrix {
    /// Build from per-row `(col, val)` lists; entries are sorted and duplicates summed.
    pub fn from_rows(ncols: usize, rows: Vec<Vec<(usize, f64)>>) -> CsrMatrix {
        let nrows = rows.len();
        let mut row_ptr = Vec::with_capacity(nrows + 1);
        let mut col_idx = Vec::new();
        let mut vals = Vec::new();
        row_ptr.push(0);
        for mut r in rows {
            r.sort_by_key(|e| e.0);
            for (c, v) in r {
                assert!(c < ncols, "column {c} out of range {ncols}");
                if col_idx.len() > *row_ptr.last().unwrap() && *col_idx.last().unwrap() == c {
                    *vals.last_mut().unwrap() += v;
                } else {
                    col_idx.push(c);
                    vals.push(v);
                }
            }
            row_ptr.push(col_idx.len());
        }
        CsrMatrix { nrows, ncols, row_ptr, col_idx, vals }
    }

    pub fn nnz(&self) -> usize {
        self.vals.len()
    }

    /// Panics (naming `who`) unless the matrix is valid CSR: row starts from 0 to the entry
    /// count, never decreasing, and every column below `ncols` (checked in parallel for a
    /// large matrix). The kernels that read entries and vectors unchecked rely on this.
    pub fn check(&self, who: &str) {
        assert!(
            self.row_ptr.len() == self.nrows + 1
                && self.row_ptr[0] == 0
                && self.row_ptr.windows(2).all(|w| w[0] <= w[1])
                && self.row_ptr[self.nrows] == self.vals.len()
                && self.col_idx.len() == self.vals.len(),
            "{who}: the row starts of a CSR matrix do not run from 0 to its entry count"
        );
        let ncols = self.ncols;
        let cols_ok = if self.nnz() > PARALLEL_NNZ {
            self.col_idx.par_chunks(crate::kernels::CHUNK).all(|ch| ch.iter().all(|&c| c < ncols))
        } else {
            self.col_idx.iter().all(|&c| c < ncols)
        };
        assert!(cols_ok, "{who}: a column index is not below {ncols}");
    }

    /// The sparse product `A B` (Gustavson: row `i` of the result accumulates `a_ik` times
    /// row `k` of `B`, over `k` in row `i`'s order, each row's sums in that fixed order; rows
    /// in parallel, so the result does not depend on the thread count).
    pub fn product(&self, b: &CsrMatrix) -> CsrMatrix {
        self.product_map(b, |_, _, x| x)
    }

    /// `A' B` with `a'_ik = f(i, k, a_ik)` on `A`'s pattern, computed as `A' B` would be
    /// once `A'` is stored (the same bits), without storing it.
    pub fn product_map(&self, b: &CsrMatrix, f: impl Fn(usize, usize, f64) -> f64 + Sync) -> CsrMatrix {
        let a = self;
        assert_eq!(a.ncols, b.nrows, "product: {} × {} times {} × {}", a.nrows, a.ncols, b.nrows, b.ncols);
        a.check("product");
        b.check("product");
        // The marker holds the last row that touched a column (u32: half the scratch of a
        // usize marker; `u32::MAX` is no row).
        assert!(a.nrows < u32::MAX as usize, "product: {} rows do not fit the 32-bit marker", a.nrows);
        // Scratch per rayon job; a row marks the columns it touches with its own index, so
        // nothing an earlier row left behind is read. `touched` lists the row's columns in
        // the order first touched (at most `b.ncols` of them).
        let init = || (vec![u32::MAX; b.ncols], vec![0.0; b.ncols], vec![0usize; b.ncols]);
        // Row i of A B has at most Σ_k |row k of B| entries over the k of row i of A.
        let bound = |rows: std::ops::Range<usize>| {
            a.col_idx[a.row_ptr[rows.start]..a.row_ptr[rows.end]].iter().map(|&k| b.row_ptr[k + 1] - b.row_ptr[k]).sum()
        };
        CsrMatrix::par_build(a.nrows, b.ncols, bound, init, |(marker, acc, touched), i, cols, vals| {
            let mark = i as u32;
            // The loop reads and writes through raw pointers taken once per row: with slice
            // accesses (unchecked) and `touched.push`, LLVM reloaded the slices' pointers for
            // every product, and the finest level's `A P` and `Pᵀ(AP)` took ~15 % longer
            // (rotated 64³ system: 110–128 → 95–112 ms and 45–62 → 32–47 ms).
            let (a_col, a_val, b_ptr, b_col, b_val) =
                (a.col_idx.as_ptr(), a.vals.as_ptr(), b.row_ptr.as_ptr(), b.col_idx.as_ptr(), b.vals.as_ptr());
            let (mp, sp, tp) = (marker.as_mut_ptr(), acc.as_mut_ptr(), touched.as_mut_ptr());
            let mut nt = 0usize;
            for p in a.row_ptr[i]..a.row_ptr[i + 1] {
                // SAFETY (every unchecked read below): both matrices passed `check`, so
                // `p < a.nnz()`, `k < a.ncols = b.nrows` (`b.row_ptr` has `k + 1`), the row
                // starts of `b` lie within its entries, and `j < b.ncols`, the length of
                // `marker`, `acc` and `touched` (a row touches each column at most once).
                unsafe {
                    let (k, raw) = (*a_col.add(p), *a_val.add(p));
                    let x = f(i, k, raw);
                    let (lo, hi) = (*b_ptr.add(k), *b_ptr.add(k + 1));
                    for q in lo..hi {
                        let (j, y) = (*b_col.add(q), *b_val.add(q));
                        if *mp.add(j) != mark {
                            *mp.add(j) = mark;
                            // `0 + x y`, not `x y`: the sum from +0 (a −0 product gives +0).
                            *sp.add(j) = 0.0 + x * y;
                            *tp.add(nt) = j;
                            nt += 1;
                        } else {
                            *sp.add(j) += x * y;
                        }
                    }
                }
            }
            let touched = &mut touched[..nt];
            touched.sort_unstable();
            cols.extend_from_slice(touched);
            vals.extend(touched.iter().map(|&j| acc[j]));
        })
    }

    /// Entries of row `i` as `(columns, values)`.
    #[inline]
    pub fn row(&self, i: usize) -> (&[usize], &[f64]) {
        let r = self.row_ptr[i]..self.row_ptr[i + 1];
        (&self.col_idx[r.clone()], &self.vals[r])
    }

    /// Entry `(i, j)`, 0 when not stored.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (c, v) = self.row(i);
        c.binary_search(&j).map_or(0.0, |p| v[p])
    }

    /// `y = A x`, parallel over fixed row blocks (each row summed serially: deterministic).
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        self.mul_update(x, y, |_, _, s| s);
    }

    /// `y_i ← f(i, y_i, (A x)_i)`, each row summed as in [`CsrMatrix::mul_vec`].
    pub fn mul_update(&self, x: &[f64], y: &mut [f64], f: impl Fn(usize, f64, f64) -> f64 + Sync) {
        assert_eq!(x.len(), self.ncols);
        assert_eq!(y.len(), self.nrows);
        let row = |i: usize| {
            let (c, v) = self.row(i);
            let mut s = 0.0;
            for (cj, vj) in c.iter().zip(v) {
                s += vj * x[*cj];
            }
            s
        };
        update_rows(self.nnz(), y, row, f);
    }

    /// A matrix built row by row in parallel: `row(scratch, i, cols, vals)` appends row
    /// `i`'s entries (columns sorted and unique); `scratch` comes from `init`, one per rayon
    /// job, and a row must not depend on what earlier rows left in it. `capacity(rows)`
    /// bounds the entries of a block of rows (reserved up front, and what the block did not
    /// use returned once it is built, so a loose bound costs address space, not memory).
    /// Rows go in fixed blocks concatenated in order, so the result does not depend on the
    /// thread count.
    pub fn par_build<S>(
        nrows: usize,
        ncols: usize,
        capacity: impl Fn(std::ops::Range<usize>) -> usize + Sync,
        init: impl Fn() -> S + Sync + Send,
        row: impl Fn(&mut S, usize, &mut Vec<usize>, &mut Vec<f64>) + Sync,
    ) -> CsrMatrix {
        Self::par_build_in(4096, nrows, ncols, capacity, init, row)
    }

    /// [`Self::par_build`] in blocks of `block` rows (fewer rows per block where each row
    /// costs much, so that a small matrix still spreads over the threads; the result is the
    /// same for any block size).
    pub fn par_build_in<S>(
        block: usize,
        nrows: usize,
        ncols: usize,
        capacity: impl Fn(std::ops::Range<usize>) -> usize + Sync,
        init: impl Fn() -> S + Sync + Send,
        row: impl Fn(&mut S, usize, &mut Vec<usize>, &mut Vec<f64>) + Sync,
    ) -> CsrMatrix {
        assert!(block > 0, "par_build: blocks of at least one row");
        // A block's row ends (relative to the block), columns and values.
        type Block = (Vec<usize>, Vec<usize>, Vec<f64>);
        let blocks: Vec<Block> = (0..nrows.div_ceil(block))
            .into_par_iter()
            .map_init(init, |scratch, blk| {
                let rows = blk * block..((blk + 1) * block).min(nrows);
                let cap = capacity(rows.clone());
                let (mut ends, mut cols, mut vals) = (Vec::with_capacity(rows.len()), Vec::with_capacity(cap), Vec::with_capacity(cap));
                for i in rows {
                    row(scratch, i, &mut cols, &mut vals);
                    ends.push(cols.len());
                }
                // A loose bound leaves most of the block's reservation unwritten: returned
                // (in place) before the next block is reserved, it is where that one goes, so
                // the blocks pack into fewer pages (rotated 64³ system, the finest level's
                // `A P`, whose bound is 7.7× its entries: 2.6–7k page faults → 0.6–3.6k,
                // 63–82 → 56–71 ms, three alternated runs of 3–6 builds).
                cols.shrink_to_fit();
                vals.shrink_to_fit();
                (ends, cols, vals)
            })
            .collect();
        // Each block is copied into its own part of the result, in parallel when large (the
        // serial copy and the first touch of the result's pages were a few percent of the
        // AMG setup).
        let nnz: usize = blocks.iter().map(|b| b.1.len()).sum();
        let mut row_ptr = Vec::with_capacity(nrows + 1);
        row_ptr.push(0);
        for (ends, _, _) in &blocks {
            let base = *row_ptr.last().unwrap();
            row_ptr.extend(ends.iter().map(|e| base + e));
        }
        let (mut col_idx, mut vals) = (vec![0usize; nnz], vec![0.0; nnz]);
        let mut parts: Vec<(&mut [usize], &mut [f64], Block)> = Vec::with_capacity(blocks.len());
        let (mut c_rest, mut v_rest) = (col_idx.as_mut_slice(), vals.as_mut_slice());
        for b in blocks {
            let (c, cr) = std::mem::take(&mut c_rest).split_at_mut(b.1.len());
            let (v, vr) = std::mem::take(&mut v_rest).split_at_mut(b.1.len());
            parts.push((c, v, b));
            (c_rest, v_rest) = (cr, vr);
        }
        let copy = |(c, v, (_, bc, bv)): (&mut [usize], &mut [f64], Block)| {
            c.copy_from_slice(&bc);
            v.copy_from_slice(&bv);
        };
        if nnz > PARALLEL_NNZ {
            parts.into_par_iter().for_each(copy);
        } else {
            parts.into_iter().for_each(copy);
        }
        debug_assert!((0..nrows).all(|i| col_idx[row_ptr[i]..row_ptr[i + 1]].windows(2).all(|w| w[0] < w[1])));
        debug_assert!(col_idx.iter().all(|&c| c < ncols));
        CsrMatrix { nrows, ncols, row_ptr, col_idx, vals }
    }

    /// The transpose (a counting sort by column: each transposed row comes out sorted). A
    /// large matrix is counted and scattered in parallel over fixed row ranges: range `c`'s
    /// entries of column `j` go after those of the ranges before it, so every entry lands
    /// where the serial sort puts it and the result is the same for any thread count (on
    /// the rotated 64³ system the serial sort of the strength graph was a third of the
    /// finest level's strength step).
    pub fn transpose(&self) -> CsrMatrix {
        let (nrows, ncols, nnz) = (self.nrows, self.ncols, self.nnz());
        self.check("transpose");
        let parts = if nnz > PARALLEL_NNZ { 2 * rayon::current_num_threads() } else { 1 };
        let bounds: Vec<usize> = (0..=parts).map(|c| c * nrows / parts).collect();
        let entries = |c: usize| self.row_ptr[bounds[c]]..self.row_ptr[bounds[c + 1]];
        // next[c][j]: where range c's next entry of column j goes (its count first).
        let count = |c: usize| {
            let mut k = vec![0usize; ncols];
            self.col_idx[entries(c)].iter().for_each(|&j| k[j] += 1);
            k
        };
        let mut next: Vec<Vec<usize>> = if parts > 1 { (0..parts).into_par_iter().map(count).collect() } else { vec![count(0)] };
        let mut row_ptr = Vec::with_capacity(ncols + 1);
        let mut at = 0;
        row_ptr.push(0);
        for j in 0..ncols {
            for k in next.iter_mut() {
                let c = k[j];
                k[j] = at;
                at += c;
            }
            row_ptr.push(at);
        }
        let (mut col_idx, mut vals) = (vec![0usize; nnz], vec![0.0; nnz]);
        let (cp, vp) = (Shared(col_idx.as_mut_ptr()), Shared(vals.as_mut_ptr()));
        let scatter = |c: usize, k: &mut Vec<usize>| {
            for i in bounds[c]..bounds[c + 1] {
                let (cols, v) = self.row(i);
                for (j, x) in cols.iter().zip(v) {
                    let q = k[*j];
                    k[*j] += 1;
                    // SAFETY: the positions of the ranges' entries of one column are disjoint
                    // (range c's count of column j starts where the ranges before it end), so
                    // no two writes share a position; each is below nnz (`at` ends at nnz).
                    unsafe {
                        *cp.get().add(q) = i;
                        *vp.get().add(q) = *x;
                    }
                }
            }
        };
        if parts > 1 {
            next.par_iter_mut().enumerate().for_each(|(c, k)| scatter(c, k));
        } else {
            scatter(0, &mut next[0]);
        }
        CsrMatrix { nrows: ncols, ncols: nrows, row_ptr, col_idx, vals }
    }

    /// `max |a_ij − a_ji| / max |a_ij|` (0 for a symmetric matrix, including the pattern).
    pub fn asymmetry(&self) -> f64 {
        let scale = crate::kernels::max_abs(&self.vals);
        if scale == 0.0 {
            return 0.0;
        }
        let mut worst: f64 = 0.0;
        for i in 0..self.nrows {
            let (c, v) = self.row(i);
            for (j, x) in c.iter().zip(v) {
                worst = worst.max((x - self.get(*j, i)).abs());
            }
        }
        worst / scale
    }

    /// Diagonal entries (0 where not stored).
    pub fn diagonal(&self) -> Vec<f64> {
        if self.nnz() > PARALLEL_NNZ {
            return (0..self.nrows).into_par_iter().with_min_len(1024).map(|i| self.get(i, i)).collect();
        }
        (0..self.nrows).map(|i| self.get(i, i)).collect()
    }

    /// `‖b − A x‖₂ / ‖b‖₂` (the plain residual norm when `b = 0`).
    pub fn rel_residual(&self, x: &[f64], b: &[f64]) -> f64 {
        let mut r = vec![0.0; self.nrows];
        self.mul_vec(x, &mut r);
        for (ri, bi) in r.iter_mut().zip(b) {
            *ri = bi - *ri;
        }
        let nb = crate::norm2(b);
        let nr = crate::norm2(&r);
        if nb > 0.0 {
            nr / nb
        } else {
            nr
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The compact product gives the bits of the plain one, on the serial path (small) and
    /// the parallel one (over `PARALLEL_NNZ` entries), rectangular included.
    #[test]
    fn the_compact_product_has_the_plain_bits() {
        let mut next = crate::xorshift(0x9e3779b97f4a7c15);
        for (nrows, ncols, per_row) in [(50, 37, 5), (40_000, 39_000, 9)] {
            let rows: Vec<Vec<(usize, f64)>> = (0..nrows)
                .map(|_| (0..per_row).map(|_| ((next() % ncols as u64) as usize, (next() % 2001) as f64 / 1000.0 - 1.0)).collect())
                .collect();
            let a = CsrMatrix::from_rows(ncols, rows);
            let x: Vec<f64> = (0..ncols).map(|_| (next() % 1000) as f64 / 7.0).collect();
            let (mut y0, mut y1) = (vec![0.0; nrows], vec![0.0; nrows]);
            a.mul_vec(&x, &mut y0);
            Operator::new(&a).mul_vec(&x, &mut y1);
            assert!(matches!(Operator::new(&a), Operator::Compact(_)));
            assert!(y0.iter().zip(&y1).all(|(p, q)| p.to_bits() == q.to_bits()), "{nrows} × {ncols}");
        }
    }

    /// The compact product reads `x` unchecked: a matrix with a column past `ncols` (the
    /// fields are public) is refused when the compact copy is made, not read out of bounds.
    #[test]
    #[should_panic(expected = "a column index is not below")]
    fn a_column_past_the_matrix_is_refused_before_the_unchecked_product() {
        let mut a = CsrMatrix::from_rows(3, vec![vec![(0, 1.0)], vec![(1, 1.0), (2, 1.0)], vec![(2, 1.0)]]);
        a.col_idx[2] = 3;
        let _ = SpmvMatrix::new(&a);
    }

    /// The same refusal on the parallel check (over `PARALLEL_NNZ` entries), the bad column
    /// in the last entry.
    #[test]
    #[should_panic(expected = "a column index is not below")]
    fn a_column_past_a_large_matrix_is_refused_before_the_unchecked_product() {
        let n = PARALLEL_NNZ / 3 + 10;
        let mut a = CsrMatrix::from_rows(n, (0..n).map(|i| vec![(i, 2.0), ((i + 1) % n, -1.0), ((i + 7) % n, -0.5)]).collect());
        assert!(a.nnz() > PARALLEL_NNZ);
        let last = a.nnz() - 1;
        a.col_idx[last] = n;
        let _ = SpmvMatrix::new(&a);
    }

    #[test]
    #[should_panic(expected = "row starts of a CSR matrix")]
    fn row_starts_past_the_entries_are_refused_before_the_unchecked_product() {
        let mut a = CsrMatrix::from_rows(3, vec![vec![(0, 1.0)], vec![(1, 1.0)], vec![(2, 1.0)]]);
        a.row_ptr[3] = 4;
        let _ = SpmvMatrix::new(&a);
    }

    fn random_matrix(nrows: usize, ncols: usize, per_row: usize, seed: u64) -> CsrMatrix {
        let mut next = crate::xorshift(seed);
        let rows: Vec<Vec<(usize, f64)>> = (0..nrows)
            .map(|_| (0..per_row).map(|_| ((next() % ncols as u64) as usize, (next() % 2001) as f64 / 1000.0 - 1.0)).collect())
            .collect();
        CsrMatrix::from_rows(ncols, rows)
    }

    /// The counting-sort transpose is the matrix of the swapped triplets (built by
    /// `from_rows`, which sorts), rectangular and with empty rows and columns; over
    /// PARALLEL_NNZ entries (counted and scattered in parallel ranges) for 1, 2 and 3 threads.
    #[test]
    fn transpose_is_the_matrix_of_the_swapped_entries() {
        for (nrows, ncols, per_row) in [(1, 1, 1), (7, 30, 2), (300, 120, 6), (40_000, 9_000, 9)] {
            let a = random_matrix(nrows, ncols, per_row, 0x2545f4914f6cdd1d);
            let mut swapped = vec![Vec::new(); ncols];
            for i in 0..nrows {
                let (c, v) = a.row(i);
                c.iter().zip(v).for_each(|(j, x)| swapped[*j].push((i, *x)));
            }
            let expected = CsrMatrix::from_rows(nrows, swapped);
            for t in [1, 2, 3] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
                assert_eq!(pool.install(|| a.transpose()), expected, "{nrows} × {ncols}, {t} threads");
            }
        }
        assert!(random_matrix(40_000, 9_000, 9, 0x2545f4914f6cdd1d).nnz() > PARALLEL_NNZ);
    }

    /// A parallel build gives `from_rows`'s matrix, the same for 1 and 2 threads, with the
    /// capacity reserved from the exact bound or not at all (the vectors then grow).
    #[test]
    fn par_build_is_from_rows_for_any_thread_count() {
        // Over PARALLEL_NNZ entries: the blocks are copied into the result in parallel.
        let a = random_matrix(40_000, 5_000, 7, 0x9e3779b97f4a7c15);
        assert!(a.nnz() > PARALLEL_NNZ);
        let copy = |reserve: bool| {
            CsrMatrix::par_build(
                a.nrows,
                a.ncols,
                |r: std::ops::Range<usize>| if reserve { a.row_ptr[r.end] - a.row_ptr[r.start] } else { 0 },
                || (),
                |_, i, cols, vals| {
                    let (c, v) = a.row(i);
                    cols.extend_from_slice(c);
                    vals.extend_from_slice(v);
                },
            )
        };
        for t in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
            assert_eq!(pool.install(|| copy(true)), a, "{t} threads");
            assert_eq!(pool.install(|| copy(false)), a, "{t} threads, nothing reserved");
        }
        // Other block sizes (the assembly's small blocks; one row each; one block for all).
        for block in [1, 7, 256, a.nrows] {
            let c = CsrMatrix::par_build_in(
                block,
                a.nrows,
                a.ncols,
                |_| 0,
                || (),
                |_, i, cols, vals| {
                    let (c, v) = a.row(i);
                    cols.extend_from_slice(c);
                    vals.extend_from_slice(v);
                },
            );
            assert_eq!(c, a, "blocks of {block} rows");
        }
    }

    /// The sparse product is the dense one, bit for bit: a dense triple loop adds `a_ik b_kj`
    /// into `(i, j)` over increasing `k`, the order the product sums each entry in. The
    /// pattern is the entries some `a_ik b_kj` reaches, sorted (an independent count from
    /// the dense loop). Small (serial) and over PARALLEL_NNZ entries (parallel copy), 1 and 2
    /// threads.
    #[test]
    fn the_sparse_product_is_the_dense_one() {
        // The last: rows of the product touching every one of its 3 columns (the list of
        // a row's columns full, with products still to add).
        for (n, m, l, per_row) in [(30, 20, 25, 3), (45_000, 3_000, 2_000, 4), (200, 50, 3, 6)] {
            let a = random_matrix(n, m, per_row, 0x51_7cc1_b727_220a);
            let b = random_matrix(m, l, 2, 0x2545_f491_4f6c_dd1d);
            let c = a.product(&b);
            if n > 1000 {
                assert!(c.nnz() > PARALLEL_NNZ);
            }
            if l == 3 {
                assert!((0..n).any(|i| c.row(i).0.len() == l), "no row touches every column");
            }
            let mut row = vec![0.0; l];
            let mut hit = vec![false; l];
            for i in 0..n {
                row.iter_mut().for_each(|v| *v = 0.0);
                hit.iter_mut().for_each(|h| *h = false);
                let (ac, av) = a.row(i);
                for (k, x) in ac.iter().zip(av) {
                    let (bc, bv) = b.row(*k);
                    for (j, y) in bc.iter().zip(bv) {
                        row[*j] += x * y;
                        hit[*j] = true;
                    }
                }
                let (cc, cv) = c.row(i);
                let want: Vec<usize> = (0..l).filter(|&j| hit[j]).collect();
                assert_eq!(cc, &want[..], "row {i}'s pattern");
                assert!(cc.iter().zip(cv).all(|(j, v)| v.to_bits() == row[*j].to_bits()), "row {i}'s values");
            }
            for t in [1, 2] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
                assert_eq!(pool.install(|| a.product(&b)), c, "{t} threads");
            }
        }
    }

    /// `product_map` is the product of the stored mapped matrix, bit for bit.
    #[test]
    fn product_map_is_the_product_of_the_mapped_matrix() {
        let a = random_matrix(500, 300, 6, 7);
        let b = random_matrix(300, 200, 3, 11);
        let f = |i: usize, k: usize, x: f64| if i == k { 1.0 - 0.7 * x } else { -0.3 * x * (1 + i % 5) as f64 };
        let mut mapped = a.clone();
        for i in 0..a.nrows {
            for p in a.row_ptr[i]..a.row_ptr[i + 1] {
                mapped.vals[p] = f(i, a.col_idx[p], a.vals[p]);
            }
        }
        assert_eq!(a.product_map(&b, f), mapped.product(&b));
    }

    /// The product reads its operands unchecked: a column past `ncols` is refused first.
    #[test]
    #[should_panic(expected = "product: a column index is not below")]
    fn a_column_past_a_factor_is_refused_before_the_unchecked_product() {
        let a = random_matrix(20, 10, 3, 3);
        let mut b = random_matrix(10, 8, 2, 5);
        b.col_idx[4] = 8;
        let _ = a.product(&b);
    }

    /// The cycle's product is the product of the `f32`-rounded entries and vector, summed in
    /// its documented order: against that order spelled out per row in `f64` (bit for bit,
    /// rows of 0 to 11 entries, so every remainder length occurs), and within f32 rounding
    /// of the exact `f64` product; the AVX2 build where it runs gives the baseline's bits.
    #[test]
    fn the_cycle_product_sums_each_row_in_its_documented_order() {
        let mut next = crate::xorshift(0x5eed);
        let (nrows, ncols) = (60_000, 17_000);
        let rows: Vec<Vec<(usize, f64)>> = (0..nrows)
            .map(|_| {
                let len = (next() % 12) as usize;
                (0..len).map(|_| ((next() % ncols as u64) as usize, (next() % 2001) as f64 / 1000.0 - 1.0 + 1e-7)).collect()
            })
            .collect();
        let a = CsrMatrix::from_rows(ncols, rows);
        assert!(a.nnz() > PARALLEL_NNZ, "the test must take the parallel path");
        let x: Vec<f32> = (0..ncols).map(|_| ((next() % 4001) as f64 / 1000.0 - 2.0) as f32 + 1e-4).collect();
        let m = CycleMatrix::new(&a).unwrap();
        let mut y = vec![0.5f32; nrows];
        m.mul_update(&x, &mut y, |i, y, s| (y as f64 + s + i as f64) as f32);
        // The row sums (f64) of the baseline build and of the one `dispatch` picks.
        use tflip_grid::lanes::Kernel;
        let mut base = vec![0.0f64; nrows];
        RowSums { m: &m, x: &x, first: 0, out: &mut base }.run();
        let mut auto = vec![0.0f64; nrows];
        tflip_grid::lanes::dispatch(RowSums { m: &m, x: &x, first: 0, out: &mut auto });
        let mut worst = 0.0f64;
        for i in 0..nrows {
            let (c, v) = a.row(i);
            let t: Vec<f64> = c.iter().zip(v).map(|(&j, &v)| (v as f32) as f64 * x[j] as f64).collect();
            let full = t.len() / 4 * 4;
            let part = |k: usize| (k..full).step_by(4).fold(0.0, |s, q| s + t[q]);
            let s = t[full..].iter().fold((part(0) + part(1)) + (part(2) + part(3)), |s, v| s + v);
            assert_eq!(base[i].to_bits(), s.to_bits(), "row {i}");
            assert_eq!(auto[i].to_bits(), s.to_bits(), "row {i}: the AVX2 build's sum");
            assert_eq!(y[i].to_bits(), ((0.5 + s + i as f64) as f32).to_bits(), "row {i}");
            let exact: f64 = c.iter().zip(v).map(|(&j, &v)| v * x[j] as f64).sum();
            let scale: f64 = c.iter().zip(v).map(|(&j, &v)| (v * x[j] as f64).abs()).sum();
            worst = worst.max((s - exact).abs() / scale.max(1e-300));
        }
        assert!(worst < 1e-6, "f32 entries moved a row sum by {worst:e} of its scale");
    }

    /// The fused update is the product followed by the elementwise function, bit for bit.
    #[test]
    fn mul_update_is_the_product_then_the_update() {
        let a = random_matrix(40_000, 39_000, 9, 0x1234_5678_9abc_def1);
        let x: Vec<f64> = (0..a.ncols).map(|i| (i % 97) as f64 / 13.0 - 3.0).collect();
        let b: Vec<f64> = (0..a.nrows).map(|i| (i % 31) as f64 / 7.0).collect();
        let mut ax = vec![0.0; a.nrows];
        a.mul_vec(&x, &mut ax);
        for op in [Operator::new(&a), Operator::Plain(&a)] {
            let mut r = vec![f64::NAN; a.nrows];
            op.mul_update(&x, &mut r, |i, _, s| b[i] - s);
            assert!(r.iter().zip(&ax).zip(&b).all(|((r, s), b)| r.to_bits() == (b - s).to_bits()));
        }
    }
}
