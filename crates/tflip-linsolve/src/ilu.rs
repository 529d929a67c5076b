//! Incomplete factorizations on the matrix's own sparsity pattern.
use crate::csr::CsrMatrix;
use crate::error::SolveError;

/// ILU(0): `A ≈ L U` with `L` unit lower and `U` upper triangular on the pattern of `A`
/// (IKJ elimination in f64).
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
    cols: Vec<u32>,
    vals: Vec<f32>,
    inv_diag: Vec<f64>,
}

impl Ilu0 {
    pub fn new(a: &CsrMatrix) -> Result<Ilu0, SolveError> {
        let n = a.nrows;
        let mut lu = a.clone();
        let diag = diagonal_positions(a)?;
        let mut marker = vec![usize::MAX; n];
        for i in 0..n {
            let (start, end) = (lu.row_ptr[i], lu.row_ptr[i + 1]);
            for p in start..end {
                marker[lu.col_idx[p]] = p;
            }
            for p in start..end {
                let k = lu.col_idx[p];
                if k >= i {
                    break;
                }
                let pivot = lu.vals[diag[k]];
                let lik = lu.vals[p] / pivot;
                lu.vals[p] = lik;
                for q in diag[k] + 1..lu.row_ptr[k + 1] {
                    let m = marker[lu.col_idx[q]];
                    if m != usize::MAX {
                        lu.vals[m] -= lik * lu.vals[q];
                    }
                }
            }
            for p in start..end {
                marker[lu.col_idx[p]] = usize::MAX;
            }
            let d = lu.vals[diag[i]];
            if d == 0.0 || !d.is_finite() {
                return Err(SolveError::Factorization(format!("ILU(0) pivot {d} in row {i}")));
            }
        }
        if lu.nnz() >= u32::MAX as usize {
            return Err(SolveError::Dimension("ILU(0): more than 2³² non-zeros".into()));
        }
        let mut row_ptr = Vec::with_capacity(n + 1);
        let mut upper_start = Vec::with_capacity(n);
        let mut cols = Vec::with_capacity(lu.nnz() - n);
        let mut vals = Vec::with_capacity(lu.nnz() - n);
        let mut inv_diag = Vec::with_capacity(n);
        row_ptr.push(0);
        for i in 0..n {
            for p in lu.row_ptr[i]..lu.row_ptr[i + 1] {
                if p == diag[i] {
                    upper_start.push(cols.len() as u32);
                    inv_diag.push(1.0 / lu.vals[p]);
                } else {
                    cols.push(lu.col_idx[p] as u32);
                    vals.push(lu.vals[p] as f32);
                }
            }
            row_ptr.push(cols.len() as u32);
        }
        Ok(Ilu0 { n, row_ptr, upper_start, cols, vals, inv_diag })
    }

    /// `x ← U⁻¹ L⁻¹ x`.
    pub fn apply(&self, x: &mut [f64]) {
        for i in 0..self.n {
            let mut s = x[i];
            for p in self.row_ptr[i] as usize..self.upper_start[i] as usize {
                s -= self.vals[p] as f64 * x[self.cols[p] as usize];
            }
            x[i] = s;
        }
        for i in (0..self.n).rev() {
            let mut s = x[i];
            for p in self.upper_start[i] as usize..self.row_ptr[i + 1] as usize {
                s -= self.vals[p] as f64 * x[self.cols[p] as usize];
            }
            x[i] = s * self.inv_diag[i];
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

fn diagonal_positions(a: &CsrMatrix) -> Result<Vec<usize>, SolveError> {
    (0..a.nrows)
        .map(|i| {
            let (c, _) = a.row(i);
            c.binary_search(&i).map(|p| a.row_ptr[i] + p).map_err(|_| SolveError::Factorization(format!("row {i} has no diagonal entry")))
        })
        .collect()
}
