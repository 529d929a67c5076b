//! Incomplete factorizations on the matrix's own sparsity pattern.
use crate::csr::CsrMatrix;
use crate::error::SolveError;

/// ILU(0): `A ≈ L U` with `L` unit lower and `U` upper triangular on the pattern of `A`
/// (IKJ elimination in f64) — or MILU(0) ([`Ilu0::modified`]), the same with the dropped
/// fill-in moved to the diagonal.
///
/// The factors are stored compactly for the triangular solves, which are serial and
/// memory-bound: u32 column indices, f32 off-diagonal values, f64 inverse pivots. The
/// preconditioner only has to approximate `A⁻¹`; the Krylov solver works with the exact
/// f64 matrix and checks the true residual, so this changes iteration counts at most, never
/// the accuracy of an accepted solution.
#[derive(Clone, Debug)]
pub struct Ilu0 {
    n: usize,
    /// Strictly lower part of each row, then strictly upper part.
    row_ptr: Vec<u32>,
    /// Position where the upper part of each row starts.
    upper_start: Vec<u32>,
    /// (column, value) of each off-diagonal entry, side by side: one slice walked per row.
    entries: Vec<(u32, f32)>,
    inv_diag: Vec<f64>,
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
        if lu.nnz() >= u32::MAX as usize {
            return Err(SolveError::Dimension("ILU(0): more than 2³² non-zeros".into()));
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut upper_start = Vec::with_capacity(n);
        let mut entries = Vec::with_capacity(lu.nnz() - n);
        let mut inv_diag = Vec::with_capacity(n);
        row_ptr.push(0);
        for i in 0..n {
            for p in lu.row_ptr[i]..lu.row_ptr[i + 1] {
                if p == diag[i] {
                    upper_start.push(entries.len() as u32);
                    inv_diag.push(1.0 / lu.vals[p]);
                } else {
                    entries.push((lu.col_idx[p] as u32, lu.vals[p] as f32));
                }
            }
            row_ptr.push(entries.len() as u32);
        }
        // What `apply` reads unchecked: the lower part of row i is columns below i, the upper
        // part columns above i and below n, and the row slices lie inside `entries`.
        let ok = upper_start.len() == n
            && (0..n).all(|i| {
                let (lo, mid, hi) = (row_ptr[i] as usize, upper_start[i] as usize, row_ptr[i + 1] as usize);
                lo <= mid
                    && mid <= hi
                    && entries[lo..mid].iter().all(|&(c, _)| (c as usize) < i)
                    && entries[mid..hi].iter().all(|&(c, _)| (c as usize) > i && (c as usize) < n)
            });
        if !ok {
            return Err(SolveError::Factorization("ILU(0): a row without a diagonal or with unsorted columns".into()));
        }
        Ok(Ilu0 { n, row_ptr, upper_start, entries, inv_diag })
    }

    /// `x ← U⁻¹ L⁻¹ x`.
    pub fn apply(&self, x: &mut [f64]) {
        assert_eq!(x.len(), self.n, "ILU(0): a vector of {} for {} rows", x.len(), self.n);
        // SAFETY (both solves): every column is below n = x.len() (checked in `compact`; the
        // fields are private and never changed). The solves are serial and this is their
        // innermost loop.
        let at = |x: &[f64], c: u32| unsafe { *x.get_unchecked(c as usize) };
        // The solves are one dependency chain through the neighbour in x (row i needs row
        // i − 1 forward, i + 1 backward). That neighbour's value is the one the loop just
        // computed, so it is taken from a register (`prev`) instead of reloaded from the
        // store just made (a store-to-load forward on the chain; the dam's BiCGSTAB+MILU(0)
        // solve went from 8.3 to 7.6 ms per step). The same products and subtractions in the
        // same order: the same bits.
        let mut prev = 0.0;
        for i in 0..self.n {
            let mut s = x[i];
            let lower = &self.entries[self.row_ptr[i] as usize..self.upper_start[i] as usize];
            // Columns increase along the row: row i − 1, when stored, is the last entry.
            let (rest, last) = match lower.split_last() {
                Some((&(c, v), rest)) if i > 0 && c as usize == i - 1 => (rest, Some(v)),
                _ => (lower, None),
            };
            for &(c, v) in rest {
                s -= v as f64 * at(x, c);
            }
            if let Some(v) = last {
                s -= v as f64 * prev;
            }
            x[i] = s;
            prev = s;
        }
        for i in (0..self.n).rev() {
            let mut s = x[i];
            let upper = &self.entries[self.upper_start[i] as usize..self.row_ptr[i + 1] as usize];
            // Row i + 1, when stored, is the first entry.
            let rest = match upper.split_first() {
                Some((&(c, v), rest)) if c as usize == i + 1 => {
                    s -= v as f64 * prev;
                    rest
                }
                _ => upper,
            };
            for &(c, v) in rest {
                s -= v as f64 * at(x, c);
            }
            s *= self.inv_diag[i];
            x[i] = s;
            prev = s;
        }
    }
}

/// IC(0): `A ≈ L Lᵀ` on the lower pattern of a symmetric positive definite `A`.
#[derive(Clone, Debug)]
pub struct Ic0 {
    /// Lower triangle including the diagonal (last entry of each row).
    l: CsrMatrix,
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
        Ok(Ic0 { l })
    }

    /// `x ← L⁻ᵀ L⁻¹ x`.
    pub fn apply(&self, x: &mut [f64]) {
        let l = &self.l;
        let n = l.nrows;
        for i in 0..n {
            let (s, e) = (l.row_ptr[i], l.row_ptr[i + 1]);
            let mut v = x[i];
            for p in s..e - 1 {
                v -= l.vals[p] * x[l.col_idx[p]];
            }
            x[i] = v / l.vals[e - 1];
        }
        for i in (0..n).rev() {
            let (s, e) = (l.row_ptr[i], l.row_ptr[i + 1]);
            x[i] /= l.vals[e - 1];
            let xi = x[i];
            for p in s..e - 1 {
                x[l.col_idx[p]] -= l.vals[p] * xi;
            }
        }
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

    /// `apply` is the forward solve with the unit lower factor, then the backward solve with
    /// the upper one, as textbook loops over the stored factors (each row's entries in column
    /// order, every value read from `x`): the same bits, on rows that store their i ± 1
    /// neighbour and rows that do not (the fast path takes that neighbour from a register).
    #[test]
    fn apply_is_the_two_triangular_solves() {
        // The 7-point Laplacian with every third x-coupling cut (both ways): rows without
        // their i − 1 or i + 1 entry between rows that have them.
        let full = poisson(5);
        let rows: Vec<Vec<(usize, f64)>> = (0..full.nrows)
            .map(|i| {
                let (c, v) = full.row(i);
                let cut = |j: usize| (i.max(j) % 3 == 0) && i.abs_diff(j) == 1;
                c.iter().zip(v).filter(|(j, _)| !cut(**j)).map(|(j, x)| (*j, *x)).collect()
            })
            .collect();
        let a = CsrMatrix::from_rows(full.ncols, rows);
        let n = a.nrows;
        let has = |i: usize, j: usize| a.row(i).0.contains(&j);
        assert!((1..n).any(|i| has(i, i - 1)) && (1..n).any(|i| !has(i, i - 1)));
        for tau in [0.0, MILU_TAU] {
            let (lu, diag) = eliminate(&a, tau).unwrap();
            let m = Ilu0::compact(&a, (lu.clone(), diag.clone())).unwrap();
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
