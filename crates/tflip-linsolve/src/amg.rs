//! Smoothed-aggregation algebraic multigrid (Vaněk, Mandel & Brezina 1996), as a
//! preconditioner: one V(1,1) cycle per application.
//!
//! Setup, per level, from the assembled matrix only (so every method's stencil is
//! respected):
//! 1. strength of connection. On the finest level (the assembled matrix) `i ~ j` when
//!    `−a_ij ≥ θ √(a_ii a_jj)` in row `i` or `j`, θ = 0.08; couplings across a
//!    λ = 1e-2 … 1e-5 layer are that much weaker than along it, so aggregates do not cross
//!    the layer (the coarsening follows the anisotropy instead of a smoother having to). On
//!    the coarse (Galerkin) levels `−a_ij ≥ 0.15 max_k (−a_ik)` (the classical measure):
//!    with the first measure there, PCG's iterations grew with the grid on the isotropic
//!    and rotated-linear systems (17, 21, 32 at 12³, 24³, 48³), with every attracting
//!    coupling strong they grew on the planar ones (18, 71, 82 for λ = 1e-3); the row-max
//!    measure stays flat on all of them for θ = 0.15–0.2 (0.1 fails the planar, 0.25 the
//!    rotated-linear ones; `tests/solvers.rs::amg_iterations_stay_nearly_flat_as_the_grid_is_refined`).
//!    Positive off-diagonals (repelling couplings of the anisotropic stencils, e.g. the
//!    face + edge z-face weight −0.27 for λ = (1, 1, 0.1)) are never strong. Each point's
//!    strongest coupling is kept, so points of the coarse operators, whose couplings spread
//!    over ~30 neighbours, do not become singleton aggregates;
//! 2. standard aggregation (three greedy passes in index order: new aggregates of a point
//!    and its free strong neighbours, leftovers join a neighbouring aggregate, the rest form
//!    aggregates of their own) — deterministic;
//! 3. tentative prolongator `T` (1 on a point's aggregate), smoothed by one damped Jacobi
//!    step with the filtered matrix (strong couplings kept, weak ones lumped into the
//!    diagonal): `P = (I − ω D_F⁻¹ A_F) T`, `ω = 4/(3 ρ̂)`, `ρ̂` a power-iteration
//!    estimate of `ρ(D_F⁻¹ A_F)` (10 steps from a fixed start vector, in `f32` through the
//!    cycle's copy of `A_F`: rotated face + edge 64³ setup 0.294–0.339 → 0.262–0.303 s, the
//!    same iterations and printed residuals on the three 64³ systems). Filtering keeps `P` on the
//!    strong graph and the coarse operators sparse (complexity ≈ 1.4 instead of ≈ 3); with
//!    no weak coupling (the 7-point isotropic matrix) it is the matrix itself, not a copy;
//! 4. Galerkin coarse operator `A_c = Pᵀ A P`;
//!
//! until at most 400 unknowns remain (solved by dense LU with partial pivoting) or the
//! coarsening stalls. Smoother: Chebyshev polynomial of degree 2 in `D⁻¹A` on
//! `[ρ_G/8, ρ_G]`, `ρ_G` the Gershgorin bound of `ρ(D⁻¹A)` (a power-iteration estimate
//! can fall short of the spectrum, and the polynomial then amplifies what lies above), the
//! same before and after the coarse correction, so for a symmetric matrix the cycle is a
//! symmetric operator (usable in PCG). The lower end [`CHEBYSHEV_LOWER`]: the smoother only
//! has to damp what the smoothed-aggregation coarse space does not represent, and a
//! narrower interval damps that harder. `ρ_G/30` (PyAMG's fraction, but there of a tight
//! estimate; `ρ_G` exceeds `ρ(D⁻¹A)`, 2.53 against ≈ 1.89 on the rotated 64³ finest level)
//! took, with PCG on the three exported 64³ systems (isotropic, planar face + edge, rotated
//! face + edge), 18 / 17 / 19 iterations; `ρ_G/8` takes 13 / 14 / 16 (BiCGSTAB 11 / 11 / 12
//! → 8 / 8 / 9), and on the refinement test's 48³ systems 17 → 11 (isotropic), 18 → 12
//! (planar λ = 1e-3), 22 → 18 (1e-5), 21 → 20 (rotated λ = 1e-2). Lower ends `ρ_G/6` …
//! `ρ_G/10` do as well within two iterations either way; `/4` and `/12` trade an iteration
//! here and there (rotated 64³ 17 with `/4`; 48³ isotropic 12 and planar 1e-5 16 with `/12`)
//! (`tests/solvers.rs::amg_iterations_stay_nearly_flat_as_the_grid_is_refined`).
//!
//! The cycle runs in `f32` (the setup in `f64`, but for the power iteration above): each
//! level's matrices are kept as `csr::CycleMatrix` copies (`f32` values, rows summed in
//! `f64` as four interleaved partial sums, so that with AVX2 they vectorize), its vectors
//! and inverse diagonal are `f32`, and every update is computed in `f64` and rounded once;
//! the coarsest LU solves in `f64`. A preconditioner only has to be a fixed operator close
//! to `A⁻¹`, and the Krylov iteration around it (in `f64`, with the `f64` matrix) still
//! reaches 1e-10: on the exported 64³ systems with the same iterations (18 / 17 / 19 with
//! PCG, then on `[ρ_G/30, ρ_G]`) and the same printed residuals as the `f64` cycle. ILU(0)
//! and MILU(0) already store their off-diagonal factors in `f32`.
//! What it gains (64³, `bench-system --repeat`, alternated with the `f64` cycle): the sum
//! of the cycles' times in one PCG solve, isotropic 160–222 → 124–151 ms, rotated face + edge
//! 337–416 → 225–310 ms.
//!
//! Every product is row-parallel with each row summed in a fixed order, and the setup is
//! serial where it is greedy: the preconditioner is bitwise the same for any thread count.
//! The cycle works in vectors allocated once with the hierarchy, and fuses each product with
//! the update that follows it (`x + P x_c`, `b − A x`, `r − A d`). Where a level's `A P` (a
//! by-product of its Galerkin operator) has fewer entries than `A` — the face + edge
//! matrices' finest level (rotated 64³: 3.6M against 6.1M), the first coarse level of every
//! exported 64³ system — it is
//! kept, and the residual after the coarse correction is `res − (A P) x_c` instead of
//! `b − A x`: equal but for round-off, over fewer entries (64³ pcg-amg, 3 alternated runs:
//! rotated 0.628–0.683 → 0.598–0.664 s, planar 0.425–0.477 → 0.397–0.436 s, the same
//! iterations).
use crate::csr::{CsrMatrix, CycleMatrix, Operator};
use crate::error::SolveError;
use rayon::prelude::*;
use std::borrow::Cow;

/// Strength of connection on the finest level (the assembled matrix): `−a_ij ≥ θ √(a_ii a_jj)`.
pub const THETA: f64 = 0.08;
/// Strength of connection on the coarse (Galerkin) levels: `−a_ij ≥ θ max_k (−a_ik)`.
pub const THETA_COARSE: f64 = 0.15;
/// The Chebyshev smoother's interval is `[ρ_G / CHEBYSHEV_LOWER, ρ_G]` (see the module doc).
pub const CHEBYSHEV_LOWER: f64 = 8.0;
/// Largest system solved directly at the coarsest level.
pub const MAX_COARSE: usize = 400;
const MAX_LEVELS: usize = 16;
const POWER_ITERATIONS: usize = 10;
const CHEBYSHEV_DEGREE: usize = 2;

struct Level {
    /// The level's matrix, its prolongator from the next coarser level and its transpose,
    /// kept only for the cycle's products, in `f32` (`csr::CycleMatrix`).
    a: CycleMatrix,
    inv_diag: Vec<f32>,
    /// Chebyshev interval `[lo, hi]` for the spectrum of `D⁻¹A`.
    lo: f64,
    hi: f64,
    p: CycleMatrix,
    r: CycleMatrix,
    /// `A P`, kept when it has fewer entries than `A`: the residual after the coarse
    /// correction `x ← x + P x_c` is then `res − (A P) x_c` (`res` the residual before it),
    /// a product over `A P`'s entries instead of `A`'s.
    ap: Option<CycleMatrix>,
}

/// The coarsest level: a dense LU factorization (row-major, pivots).
struct DenseLu {
    n: usize,
    lu: Vec<f64>,
    piv: Vec<usize>,
}

impl DenseLu {
    fn new(a: &CsrMatrix) -> Result<Self, SolveError> {
        let n = a.nrows;
        let mut lu = vec![0.0; n * n];
        for i in 0..n {
            let (c, v) = a.row(i);
            for (j, x) in c.iter().zip(v) {
                lu[i * n + j] = *x;
            }
        }
        let scale = crate::kernels::max_abs(&lu);
        let mut piv = vec![0; n];
        for k in 0..n {
            let p = (k..n).max_by(|&x, &y| lu[x * n + k].abs().total_cmp(&lu[y * n + k].abs())).unwrap();
            if !(lu[p * n + k].abs() > 1e-14 * scale) {
                return Err(SolveError::Factorization(format!("AMG coarsest level ({n} unknowns) is singular at pivot {k}")));
            }
            piv[k] = p;
            if p != k {
                for j in 0..n {
                    lu.swap(k * n + j, p * n + j);
                }
            }
            let d = lu[k * n + k];
            for i in k + 1..n {
                let l = lu[i * n + k] / d;
                lu[i * n + k] = l;
                if l != 0.0 {
                    for j in k + 1..n {
                        lu[i * n + j] -= l * lu[k * n + j];
                    }
                }
            }
        }
        Ok(DenseLu { n, lu, piv })
    }
    fn solve(&self, b: &[f64], x: &mut [f64]) {
        let n = self.n;
        x.copy_from_slice(b);
        for k in 0..n {
            x.swap(k, self.piv[k]);
        }
        for i in 0..n {
            let mut s = x[i];
            for j in 0..i {
                s -= self.lu[i * n + j] * x[j];
            }
            x[i] = s;
        }
        for i in (0..n).rev() {
            let mut s = x[i];
            for j in i + 1..n {
                s -= self.lu[i * n + j] * x[j];
            }
            x[i] = s / self.lu[i * n + i];
        }
    }
}

/// A smoothed-aggregation hierarchy of one matrix, with the cycle's work vectors.
pub struct Amg<'a> {
    levels: Vec<Level>,
    /// The finest level's matrix in `f64` with 32-bit indices (its values borrowed from the
    /// matrix the hierarchy was built from): what the Krylov iteration around the cycle
    /// multiplies by ([`Amg::fine_operator`]).
    fine: Option<Operator<'a>>,
    coarse_a: CsrMatrix,
    coarse: Coarsest,
    work: Vec<Work>,
    /// The cycle's right-hand side and result on the finest level, in `f32`.
    b32: Vec<f32>,
    x32: Vec<f32>,
    /// The hierarchy is built from `c A` (`c` a power of two, see [`Amg::new`]): a result
    /// of it times `c` is one of `A`'s.
    c: f64,
}

/// The coarsest level: its LU and the `f64` vectors its solve works in.
struct Coarsest {
    lu: DenseLu,
    b: Vec<f64>,
    x: Vec<f64>,
}

impl Coarsest {
    fn solve(&mut self, b: &[f32], x: &mut [f32]) {
        convert(b, &mut self.b, |v| v as f64);
        self.lu.solve(&self.b, &mut self.x);
        convert(&self.x, x, |v| v as f32);
    }
}

/// One level's vectors for the cycle: its residual, the smoother's direction, and the next
/// coarser level's right-hand side and solution.
struct Work {
    res: Vec<f32>,
    d: Vec<f32>,
    bc: Vec<f32>,
    xc: Vec<f32>,
}

/// When a coupling is strong (only attracting, i.e. negative, couplings ever are: a
/// positive off-diagonal is a repelling coupling that constant interpolation must not
/// bridge).
#[derive(Clone, Copy, Debug)]
enum Strength {
    /// `−a_ij ≥ θ √(a_ii a_jj)` (Vaněk, Mandel & Brezina 1996).
    Scaled(f64),
    /// `−a_ij ≥ θ max_k≠i (−a_ik)` (the classical, Ruge–Stüben measure).
    RowMax(f64),
}

/// The symmetrized strong-connection graph of `a` (a pattern: row `i` lists the strong
/// neighbours of `i`, sorted; the values are unused); each point's strongest negative
/// coupling always counts, so no point with a negative coupling is left without a strong
/// neighbour.
fn strength(a: &CsrMatrix, diag: &[f64], criterion: Strength) -> CsrMatrix {
    let n = a.nrows;
    let within_a = |rows: std::ops::Range<usize>| a.row_ptr[rows.end] - a.row_ptr[rows.start];
    let one_sided = CsrMatrix::par_build(
        n,
        n,
        within_a,
        || (),
        |_, i, cols, vals| {
            let (c, v) = a.row(i);
            let off = || c.iter().zip(v).filter(|(j, x)| **j != i && **x < 0.0);
            let start = cols.len();
            let max = match criterion {
                Strength::RowMax(_) => off().map(|(_, x)| -x).fold(0.0, f64::max),
                Strength::Scaled(_) => 0.0,
            };
            for (j, x) in off() {
                let strong = match criterion {
                    // Squared: no root or division per entry.
                    Strength::Scaled(theta) => x * x >= theta * theta * (diag[i] * diag[*j]).abs(),
                    Strength::RowMax(theta) => -x >= theta * max,
                };
                if strong {
                    cols.push(*j);
                    vals.push(1.0);
                }
            }
            if cols.len() > start {
                return;
            }
            // None strong: the strongest negative coupling, −a_ij / √(a_ii a_jj) largest.
            let rel = |j: usize, x: f64| -x / (diag[i] * diag[j]).abs().sqrt();
            let best = off().fold(None, |b: Option<(f64, usize)>, (j, x)| {
                let r = rel(*j, *x);
                if b.is_none_or(|(br, _)| r > br) {
                    Some((r, *j))
                } else {
                    b
                }
            });
            if let Some((_, j)) = best {
                cols.push(j);
                vals.push(1.0);
            }
        },
    );
    symmetrize(one_sided)
}

/// `g + gᵀ` as a pattern: i ~ j if either row says so.
fn symmetrize(one_sided: CsrMatrix) -> CsrMatrix {
    let n = one_sided.nrows;
    // Already symmetric (on the finest level of every exported 64³ system, where the scaled
    // measure is symmetric and every point has a strong coupling): the union is the graph.
    // A pattern is symmetric when each of its entries (i, j) has its mirror (j, i), found
    // by a binary search in row j's sorted columns: no transpose to build and compare (which
    // was half of the finest level's strength step on the isotropic 64³ system).
    let mirrored = |i: usize| one_sided.row(i).0.iter().all(|&j| one_sided.row(j).0.binary_search(&i).is_ok());
    if (0..n).into_par_iter().with_min_len(1024).all(mirrored) {
        return one_sided;
    }
    let other = one_sided.transpose();
    let union = |rows: std::ops::Range<usize>| {
        let len = |m: &CsrMatrix| m.row_ptr[rows.end] - m.row_ptr[rows.start];
        len(&one_sided) + len(&other)
    };
    CsrMatrix::par_build(
        n,
        n,
        union,
        || (),
        |_, i, cols, vals| {
            let (p, q) = (one_sided.row(i).0, other.row(i).0);
            let (mut x, mut y) = (0, 0);
            while x < p.len() || y < q.len() {
                let j = match (p.get(x), q.get(y)) {
                    (Some(&u), Some(&w)) => u.min(w),
                    (Some(&u), None) => u,
                    (None, Some(&w)) => w,
                    (None, None) => unreachable!(),
                };
                x += usize::from(p.get(x) == Some(&j));
                y += usize::from(q.get(y) == Some(&j));
                cols.push(j);
                vals.push(1.0);
            }
        },
    )
}

/// `a` restricted to the diagonal and the strong couplings; each row's weak couplings are
/// added to its diagonal (row sums are kept) — unless that would leave the diagonal below
/// half its value (rows with large positive, i.e. repelling, couplings, as in the face
/// method's matrices), where the diagonal is kept as it is. `a`'s diagonal is stored (the
/// hierarchy checked it is positive).
fn filter<'a>(a: &'a CsrMatrix, strong: &CsrMatrix) -> Cow<'a, CsrMatrix> {
    // Nothing weak (every off-diagonal entry strong, as in the 7-point isotropic matrix): no
    // coupling to lump, so the filtered matrix is `a`'s entries, and `a` itself is used.
    let all_strong = (0..a.nrows).into_par_iter().with_min_len(1024).all(|i| a.row(i).0.iter().filter(|&&j| j != i).eq(strong.row(i).0));
    if all_strong {
        return Cow::Borrowed(a);
    }
    Cow::Owned(lump(a, strong))
}

/// [`filter`]'s matrix, built.
fn lump(a: &CsrMatrix, strong: &CsrMatrix) -> CsrMatrix {
    let within_a = |rows: std::ops::Range<usize>| a.row_ptr[rows.end] - a.row_ptr[rows.start];
    CsrMatrix::par_build(
        a.nrows,
        a.ncols,
        within_a,
        || (),
        |_, i, cols, vals| {
            let (c, v) = a.row(i);
            let s = strong.row(i).0;
            // Whether an off-diagonal entry is strong: a walk along both sorted lists (the
            // row's columns are visited in increasing order, so `k` only moves forward).
            let in_strong = |k: &mut usize, j: usize| {
                while *k < s.len() && s[*k] < j {
                    *k += 1;
                }
                *k < s.len() && s[*k] == j
            };
            let (mut lumped, mut d, mut k) = (0.0, 0.0, 0);
            for (j, x) in c.iter().zip(v) {
                if *j == i {
                    d = *x;
                } else if !in_strong(&mut k, *j) {
                    lumped += x;
                }
            }
            let d = if d + lumped >= 0.5 * d { d + lumped } else { d };
            let mut k = 0;
            for (j, x) in c.iter().zip(v) {
                if *j == i || in_strong(&mut k, *j) {
                    cols.push(*j);
                    vals.push(if *j == i { d } else { *x });
                }
            }
        },
    )
}

/// Standard aggregation of the strong graph `s`: the aggregate of every point (all points
/// are aggregated).
fn aggregate(s: &CsrMatrix) -> (Vec<usize>, usize) {
    const FREE: usize = usize::MAX;
    let n = s.nrows;
    let nb = |i: usize| s.row(i).0;
    let mut agg = vec![FREE; n];
    let mut next = 0;
    // Pass 1: a point whose strong neighbours are all free seeds an aggregate with them.
    for i in 0..n {
        if agg[i] == FREE && !nb(i).is_empty() && nb(i).iter().all(|&j| agg[j] == FREE) {
            agg[i] = next;
            for &j in nb(i) {
                agg[j] = next;
            }
            next += 1;
        }
    }
    // Pass 2: leftovers join the aggregate of a strong neighbour from pass 1.
    let after1 = agg.clone();
    for i in 0..n {
        if agg[i] == FREE {
            if let Some(&j) = nb(i).iter().find(|&&j| after1[j] != FREE) {
                agg[i] = after1[j];
            }
        }
    }
    // Pass 3: the rest form aggregates with their free strong neighbours (or alone).
    for i in 0..n {
        if agg[i] == FREE {
            agg[i] = next;
            for &j in nb(i) {
                if agg[j] == FREE {
                    agg[j] = next;
                }
            }
            next += 1;
        }
    }
    (agg, next)
}

/// Power-iteration estimate of `ρ(D⁻¹A)` from a fixed start vector, through the level's
/// `f32` copy (the cycle's, [`CycleMatrix`]): an estimate for `ω` needs no more digits, and
/// its products cost what the cycle's do.
fn spectral_radius(a: &CycleMatrix, inv_diag: &[f64]) -> f64 {
    let n = a.nrows();
    let mut v: Vec<f32> = (0..n).map(|i| (1.0 + ((i as u64).wrapping_mul(2654435761) % 1000) as f64 / 1000.0) as f32).collect();
    let mut w = vec![0.0f32; n];
    let mut rho = 0.0;
    for _ in 0..POWER_ITERATIONS {
        let nv = crate::norm2(&v);
        if nv == 0.0 {
            break;
        }
        crate::kernels::map_in_place(&mut v, |x| (x as f64 / nv) as f32);
        // (A v)_i d_i, the product and the scaling in one pass.
        a.mul_update(&v, &mut w, |i, _, s| (s * inv_diag[i]) as f32);
        rho = crate::norm2(&w);
        std::mem::swap(&mut v, &mut w);
    }
    rho
}

/// `max_i Σ_j |a_ij| / a_ii`, an upper bound of the spectral radius of `D⁻¹A`.
fn gershgorin(a: &CsrMatrix, inv_diag: &[f64]) -> f64 {
    // Each row's sum in its order; the maximum is exact in any order, so the parallel
    // reduction gives the serial one's bits.
    let row = |i: usize| a.row(i).1.iter().map(|v| v.abs()).sum::<f64>() * inv_diag[i];
    (0..a.nrows).into_par_iter().with_min_len(1024).map(row).reduce(|| 0.0, f64::max)
}

fn inverse_diagonal(a: &CsrMatrix) -> Result<Vec<f64>, SolveError> {
    a.diagonal()
        .iter()
        .enumerate()
        .map(|(i, d)| {
            if *d > 0.0 && d.is_finite() {
                Ok(1.0 / d)
            } else {
                Err(SolveError::Factorization(format!("AMG: diagonal entry {d} in row {i} is not positive")))
            }
        })
        .collect()
}

impl<'a> Amg<'a> {
    /// Build the hierarchy of `a` (square, positive diagonal).
    pub fn new(a: &'a CsrMatrix) -> Result<Amg<'a>, SolveError> {
        let mut levels = Vec::new();
        // The cycle's copies are `f32`, which spans 1e-38 … 3e38: a matrix whose largest
        // entry lies outside 2^±32 has its hierarchy built from `c A` instead, `c` the power
        // of two that brings that entry to [0.5, 2), and `apply` multiplies its results by
        // `c`. Every step of the setup and the cycle commutes with a power-of-two scaling
        // (the strength, filter and Chebyshev bounds are ratios; rounding is exact under
        // it), so wherever the unscaled computation stays in range this changes no bit; it
        // keeps the entries in `f32`'s range
        // (`tests/solvers.rs::amg_solves_a_system_at_any_scale`). Otherwise the finest level
        // is read from `a` (its product keeps a compact copy), not cloned.
        let m = crate::kernels::max_abs(&a.vals);
        let c = if (2f64.powi(-32)..=2f64.powi(32)).contains(&m) { 1.0 } else { power_of_two_scale(m).0 };
        let mut cur = if c == 1.0 {
            Cow::Borrowed(a)
        } else {
            let vals = a.vals.iter().map(|v| v * c).collect();
            Cow::Owned(CsrMatrix { nrows: a.nrows, ncols: a.ncols, row_ptr: a.row_ptr.clone(), col_idx: a.col_idx.clone(), vals })
        };
        while cur.nrows > MAX_COARSE && levels.len() < MAX_LEVELS {
            let inv_diag = inverse_diagonal(&cur)?;
            let diag: Vec<f64> = inv_diag.iter().map(|v| 1.0 / v).collect();
            let criterion = if levels.is_empty() { Strength::Scaled(THETA) } else { Strength::RowMax(THETA_COARSE) };
            let strong = strength(&cur, &diag, criterion);
            let (agg, nc) = aggregate(&strong);
            if nc as f64 > 0.9 * cur.nrows as f64 || nc == 0 {
                break; // coarsening stalled: this level becomes the coarsest
            }
            // P = (I − ω D_F⁻¹ A_F) T with the filtered matrix A_F: strong couplings kept,
            // weak ones lumped into the diagonal (Vaněk, Mandel & Brezina 1996), so P only
            // spreads along strong connections and the coarse operators stay sparse.
            let filtered = filter(&cur, &strong);
            // The level's `f32` copy for the cycle, made here for the power iteration when the
            // filtered matrix is the level's own.
            let a_cycle = cycle_matrix(&cur)?;
            let (inv_diag_f, rho) = match &filtered {
                Cow::Borrowed(_) => (Cow::Borrowed(&inv_diag[..]), spectral_radius(&a_cycle, &inv_diag)),
                Cow::Owned(f) => {
                    let inv = inverse_diagonal(f)?;
                    let rho = spectral_radius(&cycle_matrix(f)?, &inv);
                    (Cow::Owned(inv), rho)
                }
            };
            let omega = 4.0 / (3.0 * rho);
            let t = CsrMatrix { nrows: cur.nrows, ncols: nc, row_ptr: (0..=cur.nrows).collect(), col_idx: agg, vals: vec![1.0; cur.nrows] };
            // P = S T with S = I − ω D_F⁻¹ A_F, its entries made as the product reads them.
            let p = filtered.product_map(&t, |i, k, x| {
                let delta = if k == i { 1.0 } else { 0.0 };
                delta - omega * inv_diag_f[i] * x
            });
            // Freed before the level's largest products, whose results and blocks then reuse
            // this memory (the CLI keeps freed memory, `crates/tflip-cli/src/memory.rs`)
            // instead of faulting in fresh pages: on the rotated 64³ system `A P` faulted
            // 17–19k pages per build with them alive, 2.3–7k without.
            drop((t, inv_diag_f, filtered, strong, diag));
            let r = p.transpose();
            let ap = cur.product(&p);
            let coarse = r.product(&ap);
            // The smoother's interval must contain the spectrum: a power-iteration estimate
            // can fall short of it (and Chebyshev then amplifies what lies above), so the
            // upper end is the Gershgorin bound max_i Σ_j |a_ij| / a_ii ≥ ρ(D⁻¹A).
            let hi = gershgorin(&cur, &inv_diag);
            levels.push(Level {
                a: a_cycle,
                inv_diag: inv_diag.iter().map(|&v| v as f32).collect(),
                lo: hi / CHEBYSHEV_LOWER,
                hi,
                p: cycle_matrix(&p)?,
                r: cycle_matrix(&r)?,
                ap: if ap.nnz() < cur.nnz() { Some(cycle_matrix(&ap)?) } else { None },
            });
            cur = Cow::Owned(coarse);
        }
        // A stalled coarsening leaves more than MAX_COARSE unknowns for the dense LU; beyond
        // 3 × MAX_COARSE (a ~2 GFlop factorization) that is refused rather than run.
        if cur.nrows > 3 * MAX_COARSE {
            return Err(SolveError::Factorization(format!(
                "AMG: coarsening stalled with {} unknowns (no strong connections to aggregate)",
                cur.nrows
            )));
        }
        let nc = cur.nrows;
        let coarse = Coarsest { lu: DenseLu::new(&cur)?, b: vec![0.0; nc], x: vec![0.0; nc] };
        let work = levels
            .iter()
            .map(|l| {
                let (n, nc) = (l.a.nrows(), l.r.nrows());
                Work { res: vec![0.0; n], d: vec![0.0; n], bc: vec![0.0; nc], xc: vec![0.0; nc] }
            })
            .collect();
        // With a level to cycle on: `a` with 32-bit indices (its values borrowed) for the
        // Krylov iteration, and the cycle's finest vectors.
        let fine = (!levels.is_empty()).then(|| Operator::new(a));
        let n32 = if levels.is_empty() { 0 } else { a.nrows };
        Ok(Amg { levels, fine, coarse_a: cur.into_owned(), coarse, work, b32: vec![0.0; n32], x32: vec![0.0; n32], c })
    }

    /// The product by the matrix the hierarchy was built from, through the finest level's
    /// operator (the same bits as `Operator::new` of that matrix, without narrowing its
    /// indices a second time); `None` for a matrix solved by the dense LU alone.
    pub fn fine_operator(&self) -> Option<Operator<'a>> {
        self.fine.clone()
    }

    /// Unknowns per level, finest first (the last is the dense coarsest level).
    pub fn sizes(&self) -> Vec<usize> {
        self.levels.iter().map(|l| l.a.nrows()).chain([self.coarse_a.nrows]).collect()
    }

    /// `z ≈ A⁻¹ r`: one V(1,1) cycle from zero, in `f32` (`r` rounded, the result widened;
    /// see the module doc); a matrix small enough for the dense LU alone is solved in `f64`.
    pub fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        if self.levels.is_empty() {
            self.coarse.lu.solve(r, z);
            if self.c != 1.0 {
                crate::kernels::map_in_place(z, |v| v * self.c);
            }
            return;
        }
        // `f32` spans 1e-38 … 3e38 where `f64` spans 1e-308 … 1e308: `r` enters the cycle
        // scaled by a power of two that brings its largest entry to [0.5, 2), and the result
        // leaves it scaled back. The cycle is linear and a power-of-two scaling is exact, so
        // this changes no bit where `r` already fits, and lets any `r` fit
        // (`tests/solvers.rs::amg_solves_a_system_at_any_scale`).
        let (up, down) = power_of_two_scale(crate::kernels::max_abs(r));
        convert(r, &mut self.b32, |v| (v * up) as f32);
        cycle(&self.levels, &mut self.coarse, &mut self.work, &self.b32, &mut self.x32);
        // Times `down`, then `c` (the hierarchy's scale, 1 for most matrices): each exact.
        convert(&self.x32, z, |v| v as f64 * down * self.c);
    }
}

/// `(2^k, 2^−k)` with `2^k m` in `[0.5, 2)` for a finite positive `m` (k clamped to ±1000, so
/// both stay normal `f64` numbers); `(1, 1)` for 0 or a non-finite `m` (nothing to scale,
/// or a NaN/∞ the Krylov iteration reports).
fn power_of_two_scale(m: f64) -> (f64, f64) {
    if !(m > 0.0 && m.is_finite()) {
        return (1.0, 1.0);
    }
    let k = (-m.log2().floor()).clamp(-1000.0, 1000.0) as i32;
    (2f64.powi(k), 2f64.powi(-k))
}

/// A level's matrix for the cycle, refused past 32-bit indices (over 4·10⁹ entries).
fn cycle_matrix(a: &CsrMatrix) -> Result<CycleMatrix, SolveError> {
    CycleMatrix::new(a).ok_or_else(|| {
        SolveError::Factorization(format!("AMG: a level with {} entries and {} columns exceeds 32-bit indices", a.nnz(), a.ncols))
    })
}

/// `to_i = f(from_i)`, in parallel chunks for a long vector.
fn convert<A: Copy + Sync, B: Send>(from: &[A], to: &mut [B], f: impl Fn(A) -> B + Sync) {
    use crate::kernels::{CHUNK, SERIAL_MAX};
    let run = |to: &mut [B], from: &[A]| to.iter_mut().zip(from).for_each(|(t, v)| *t = f(*v));
    if from.len() <= SERIAL_MAX {
        return run(to, from);
    }
    to.par_chunks_mut(CHUNK).zip(from.par_chunks(CHUNK)).for_each(|(t, v)| run(t, v));
}

/// The V-cycle on `levels` (finest first) for `A x = b`, from `x = 0`.
fn cycle(levels: &[Level], coarse: &mut Coarsest, work: &mut [Work], b: &[f32], x: &mut [f32]) {
    let (Some(lev), Some((w, coarser))) = (levels.first(), work.split_first_mut()) else {
        coarse.solve(b, x);
        return;
    };
    w.res.copy_from_slice(b);
    chebyshev(lev, x, w, true, true);
    // w.res = b − A x after the smoother; restrict it, solve the coarse problem, correct
    // (each update in f64, rounded once).
    lev.r.mul_update(&w.res, &mut w.bc, |_, _, s| s as f32);
    cycle(&levels[1..], coarse, coarser, &w.bc, &mut w.xc);
    lev.p.mul_update(&w.xc, x, |_, x, s| (x as f64 + s) as f32);
    match &lev.ap {
        Some(ap) => ap.mul_update(&w.xc, &mut w.res, |_, r, s| (r as f64 - s) as f32),
        None => lev.a.mul_update(x, &mut w.res, |i, _, s| (b[i] as f64 - s) as f32),
    }
    chebyshev(lev, x, w, false, false);
}

/// Chebyshev smoothing of `A x = b` (Saad, Alg. 12.1, preconditioned by `D⁻¹`) with
/// `w.res = b − A x` on entry (`x` is overwritten when `from_zero`); on exit `x` is smoothed
/// and, if `want_residual`, `w.res` is its residual.
fn chebyshev(lev: &Level, x: &mut [f32], w: &mut Work, from_zero: bool, want_residual: bool) {
    let theta = 0.5 * (lev.hi + lev.lo);
    let delta = 0.5 * (lev.hi - lev.lo);
    let sigma = theta / delta;
    let mut rho = 1.0 / sigma;
    // The first direction d = D⁻¹ res / θ, then d ← c1 d + c2 D⁻¹ res; each is added to x.
    let (mut c1, mut c2) = (0.0, 1.0 / theta);
    for k in 0..CHEBYSHEV_DEGREE {
        step(&mut w.d, x, &w.res, &lev.inv_diag, c1, c2, from_zero && k == 0);
        if k + 1 == CHEBYSHEV_DEGREE && !want_residual {
            break;
        }
        lev.a.mul_update(&w.d, &mut w.res, |_, r, s| (r as f64 - s) as f32);
        let rho_new = 1.0 / (2.0 * sigma - rho);
        (c1, c2) = (rho_new * rho, 2.0 * rho_new / delta);
        rho = rho_new;
    }
}

/// `d ← c1 d + c2 m ∘ res` and `x ← x + d` (`x ← d` when `overwrite`), in one pass; each
/// entry in `f64`, rounded once.
fn step(d: &mut [f32], x: &mut [f32], res: &[f32], m: &[f32], c1: f64, c2: f64, overwrite: bool) {
    let f = |d: &mut [f32], x: &mut [f32], res: &[f32], m: &[f32]| {
        for i in 0..d.len() {
            let mr = m[i] as f64 * res[i] as f64;
            let di = if c1 == 0.0 { c2 * mr } else { c1 * d[i] as f64 + c2 * mr };
            d[i] = di as f32;
            x[i] = if overwrite { di as f32 } else { (x[i] as f64 + di) as f32 };
        }
    };
    use crate::kernels::{CHUNK, SERIAL_MAX};
    if d.len() <= SERIAL_MAX {
        return f(d, x, res, m);
    }
    d.par_chunks_mut(CHUNK)
        .zip(x.par_chunks_mut(CHUNK))
        .zip(res.par_chunks(CHUNK).zip(m.par_chunks(CHUNK)))
        .for_each(|((d, x), (res, m))| f(d, x, res, m));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poisson;

    /// `symmetrize` is the union of a graph and its transpose (as sorted, deduplicated
    /// lists of both directions' edges), for a graph that is already symmetric (returned as it
    /// is) and for one that is not (merged).
    #[test]
    fn symmetrize_is_the_union_with_the_transpose() {
        let pattern = |g: &CsrMatrix| {
            let mut rows = vec![Vec::new(); g.nrows];
            for i in 0..g.nrows {
                for &j in g.row(i).0 {
                    rows[i].push(j);
                    rows[j].push(i);
                }
            }
            rows.iter_mut().for_each(|r| {
                r.sort_unstable();
                r.dedup();
            });
            rows
        };
        let rows_of = |g: &CsrMatrix| (0..g.nrows).map(|i| g.row(i).0.to_vec()).collect::<Vec<_>>();
        let lap = poisson(5);
        let one_sided = |keep: &dyn Fn(usize, usize) -> bool| {
            let rows =
                (0..lap.nrows).map(|i| lap.row(i).0.iter().filter(|&&j| j != i && keep(i, j)).map(|&j| (j, 1.0)).collect()).collect();
            CsrMatrix::from_rows(lap.nrows, rows)
        };
        let symmetric = one_sided(&|_, _| true);
        let lopsided = one_sided(&|i, j| j > i || i % 3 == 0);
        assert_ne!(rows_of(&lopsided), pattern(&lopsided), "the test graph must be unsymmetric");
        // Symmetric but for one edge's mirror (7 and 8 are x-neighbours).
        let almost = one_sided(&|i, j| !(i == 8 && j == 7));
        assert_ne!(rows_of(&almost), pattern(&almost), "the test graph must be unsymmetric");
        for g in [symmetric, lopsided, almost] {
            let s = symmetrize(g.clone());
            assert_eq!(rows_of(&s), pattern(&g));
            assert!(s.vals.iter().all(|v| *v == 1.0));
        }
    }

    /// The power iteration against the analytic spectral radius of `D⁻¹A` for the 7-point
    /// Dirichlet Laplacian on m³ points, `1 + cos(π / (m + 1))`: `D⁻¹A = A / 6` is symmetric,
    /// so `‖D⁻¹A v‖ ≤ ρ ‖v‖` and the estimate can only fall short of it (here by the start
    /// vector's slow convergence: ten steps from the fixed start reach 1.646 of 1.901 at
    /// m = 6 and 1.642 of 1.997 at m = 40), never exceed it beyond the `f32` rounding.
    #[test]
    fn the_power_iteration_estimates_the_laplacians_spectral_radius() {
        for m in [6, 40] {
            let a = poisson(m);
            let inv = inverse_diagonal(&a).unwrap();
            let est = spectral_radius(&CycleMatrix::new(&a).unwrap(), &inv);
            let rho = 1.0 + (std::f64::consts::PI / (m + 1) as f64).cos();
            assert!(est <= rho * (1.0 + 1e-6), "m = {m}: the estimate {est} exceeds ρ = {rho}");
            assert!(est >= 0.8 * rho, "m = {m}: the estimate {est} is far below ρ = {rho}");
        }
    }

    /// The residual after the coarse correction taken through the kept `A P` is the one
    /// through `A` to round-off: the cycle is the same operator either way (on a 24³
    /// Laplacian, whose first coarse level's `A P` has fewer entries than its matrix). The
    /// cycle is in `f32`, so the two differ by its rounding (measured 1.5e-7 of the largest
    /// entry), not the `f64` cycle's 1e-12; a kept `A P` scaled by 0.999 moves it by 1.4e-4.
    #[test]
    fn the_cycle_through_a_p_is_the_cycle_through_a() {
        let a = poisson(24);
        let mut amg = Amg::new(&a).unwrap();
        assert!(amg.levels.iter().any(|l| l.ap.is_some()), "the test needs a level that keeps A P");
        let r: Vec<f64> = (0..a.nrows).map(|i| ((i * 7919) % 101) as f64 / 101.0 - 0.5).collect();
        let (mut z_ap, mut z_a) = (vec![0.0; a.nrows], vec![0.0; a.nrows]);
        amg.apply(&r, &mut z_ap);
        amg.levels.iter_mut().for_each(|l| l.ap = None);
        amg.apply(&r, &mut z_a);
        let diff = z_ap.iter().zip(&z_a).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let scale = z_a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(diff <= 1e-5 * scale, "cycle through A P differs by {diff:e} (scale {scale:e})");
    }

    /// Where every off-diagonal coupling is strong the filtered matrix is the matrix itself
    /// (borrowed, not built) and it equals the one the lumping builds; where some are weak it
    /// is the built one (weak couplings of a stretched Laplacian: z couplings 0.01 of x's).
    #[test]
    fn the_filter_is_the_matrix_itself_only_when_nothing_is_weak() {
        let a = poisson(6);
        let diag = a.diagonal();
        let strong = strength(&a, &diag, Strength::Scaled(THETA));
        let f = filter(&a, &strong);
        assert!(matches!(f, Cow::Borrowed(_)));
        assert_eq!(*f, lump(&a, &strong));
        assert_eq!(*f, a);
        let mut stretched = a.clone();
        let n = 6;
        for i in 0..stretched.nrows {
            for p in stretched.row_ptr[i]..stretched.row_ptr[i + 1] {
                let j = stretched.col_idx[p];
                if j != i && j.abs_diff(i) == n * n {
                    stretched.vals[p] = -0.01;
                }
            }
        }
        let diag = stretched.diagonal();
        let strong = strength(&stretched, &diag, Strength::Scaled(THETA));
        let f = filter(&stretched, &strong);
        assert!(matches!(f, Cow::Owned(_)));
        assert_eq!(*f, lump(&stretched, &strong));
        assert!(f.nnz() < stretched.nnz());
    }
}
