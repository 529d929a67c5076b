use std::fmt;

/// What a successful solve reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveInfo {
    /// Krylov iterations (0 for direct solvers).
    pub iterations: usize,
    /// True relative residual `‖b − Ax‖₂ / ‖b‖₂` of the returned `x` (0 if `b = 0`).
    pub rel_residual: f64,
}

/// Why a solve failed.
#[derive(Clone, Debug, PartialEq)]
pub enum SolveError {
    /// Stopped at the iteration cap above the tolerance.
    NoConvergence { iterations: usize, rel_residual: f64, rel_tol: f64 },
    /// A Krylov scalar vanished (BiCGSTAB ρ or ω, CG `pᵀAp ≤ 0`).
    Breakdown { iteration: usize, reason: &'static str },
    /// NaN or infinity appeared.
    NonFinite { iteration: usize },
    /// Incomplete or direct factorization failed (zero pivot, singular matrix).
    Factorization(String),
    /// Shapes of the matrix and the vectors do not fit.
    Dimension(String),
}

impl fmt::Display for SolveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SolveError::NoConvergence { iterations, rel_residual, rel_tol } => {
                write!(f, "no convergence after {iterations} iterations: relative residual {rel_residual:.3e} > tolerance {rel_tol:.1e}")
            }
            SolveError::Breakdown { iteration, reason } => write!(f, "breakdown at iteration {iteration}: {reason}"),
            SolveError::NonFinite { iteration } => write!(f, "non-finite values at iteration {iteration}"),
            SolveError::Factorization(m) => write!(f, "factorization failed: {m}"),
            SolveError::Dimension(m) => write!(f, "dimension mismatch: {m}"),
        }
    }
}
impl std::error::Error for SolveError {}
