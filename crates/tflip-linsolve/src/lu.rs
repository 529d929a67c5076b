//! faer's sparse LU with partial pivoting, the direct reference solver.
use crate::csr::CsrMatrix;
use crate::error::{SolveError, SolveInfo};
use crate::LinearSolver;
use faer::prelude::*;
use faer::sparse::{SparseColMat, Triplet};

/// Relative residual above which a direct solve is reported as failed: a backward-stable
/// LU on these well-scaled Laplacians reaches ~1e-14; 1e-8 only catches a singular or
/// catastrophically ill-conditioned system.
pub const DIRECT_RESIDUAL_LIMIT: f64 = 1e-8;

/// Direct solve with `sp_lu` (COLAMD ordering). Memory and time grow fast with size
/// (notes: 64k unknowns factor in ~8 s); use it as a reference on small systems.
pub struct SparseLu;

impl LinearSolver for SparseLu {
    fn name(&self) -> &'static str {
        "sparse-lu"
    }
    fn solve(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        crate::check_inputs(a, b, x)?;
        let n = a.nrows;
        if n == 0 {
            return Ok(SolveInfo { iterations: 0, rel_residual: 0.0 });
        }
        let mut trip = Vec::with_capacity(a.nnz());
        for i in 0..n {
            let (c, v) = a.row(i);
            for (j, val) in c.iter().zip(v) {
                trip.push(Triplet::new(i, *j, *val));
            }
        }
        let m = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &trip).map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        let lu = m.sp_lu().map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        let rhs = Col::<f64>::from_fn(n, |i| b[i]);
        let sol = lu.solve(&rhs);
        for i in 0..n {
            x[i] = sol[i];
        }
        let rel = a.rel_residual(x, b);
        if !rel.is_finite() {
            return Err(SolveError::NonFinite { iteration: 0 });
        }
        if rel > DIRECT_RESIDUAL_LIMIT {
            return Err(SolveError::Factorization(format!(
                "LU residual {rel:.3e} > {DIRECT_RESIDUAL_LIMIT:e}: matrix singular or ill-conditioned"
            )));
        }
        Ok(SolveInfo { iterations: 0, rel_residual: rel })
    }
}

/// A sparse LU factorization kept for repeated solves with `A` and `Aᵀ` (the adjoint reuses
/// the factorization of the forward solve).
pub struct LuFactors {
    n: usize,
    lu: faer::sparse::linalg::solvers::Lu<usize, f64>,
}

impl LuFactors {
    pub fn new(a: &CsrMatrix) -> Result<LuFactors, SolveError> {
        if a.nrows != a.ncols {
            return Err(SolveError::Dimension(format!("matrix {}x{}", a.nrows, a.ncols)));
        }
        let mut trip = Vec::with_capacity(a.nnz());
        for i in 0..a.nrows {
            let (c, v) = a.row(i);
            for (j, val) in c.iter().zip(v) {
                trip.push(Triplet::new(i, *j, *val));
            }
        }
        let m = SparseColMat::<usize, f64>::try_new_from_triplets(a.nrows, a.nrows, &trip)
            .map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        let lu = m.sp_lu().map_err(|e| SolveError::Factorization(format!("{e:?}")))?;
        Ok(LuFactors { n: a.nrows, lu })
    }
    /// `A x = b`.
    pub fn solve(&self, b: &[f64]) -> Vec<f64> {
        let rhs = Col::<f64>::from_fn(self.n, |i| b[i]);
        let x = self.lu.solve(&rhs);
        (0..self.n).map(|i| x[i]).collect()
    }
    /// `Aᵀ x = b` with the same factors.
    pub fn solve_transpose(&self, b: &[f64]) -> Vec<f64> {
        let rhs = Col::<f64>::from_fn(self.n, |i| b[i]);
        let x = self.lu.solve_transpose(&rhs);
        (0..self.n).map(|i| x[i]).collect()
    }
}
