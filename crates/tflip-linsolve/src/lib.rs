//! Sparse matrices and linear solvers for the T-Poisson systems.
//!
//! Every solver implements [`LinearSolver`] and is selected by [`SolverKind`]; each returns
//! a [`SolveInfo`] (iterations, *true* final relative residual `‖b − Ax‖₂ / ‖b‖₂`) or a
//! typed [`SolveError`] — an iterative solver that stops above its tolerance reports
//! `NoConvergence`, never a silent wrong answer.
//!
//! Reductions (dot products, norms) use fixed-size chunks summed in order, so results are
//! bitwise identical for any rayon thread count.
pub mod amg;
mod csr;
mod error;
mod ilu;
mod kernels;
mod krylov;
mod lu;
mod reference;

pub use amg::Amg;
pub use csr::CsrMatrix;
pub use error::{SolveError, SolveInfo};
pub use ilu::{Ic0, Ilu0, MILU_SAFEGUARD, MILU_TAU};
pub use kernels::{dot, norm2};
pub use krylov::{Bicgstab, BicgstabPreconditioner, Pcg, PcgPreconditioner};
pub use lu::{LuFactors, SparseLu};
pub use reference::ReferenceChecked;

use serde::{Deserialize, Serialize};

/// Tolerance and iteration limit of an iterative solve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverParams {
    /// Target relative residual `‖b − Ax‖₂ / ‖b‖₂`.
    pub rel_tol: f64,
    /// Iteration cap (ignored by direct solvers).
    pub max_iters: usize,
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams { rel_tol: 1e-10, max_iters: 2000 }
    }
}

/// A solver of `A x = b` for square sparse `A`.
pub trait LinearSolver: Send + Sync {
    fn name(&self) -> &'static str;
    /// Solve into `x` (its input is ignored; solves start from zero).
    fn solve(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError>;
    /// Solve into `x` starting from the guess held in `x` (a warm start). Iterative solvers
    /// use it and stop on the same true-residual test; the default ignores it.
    fn solve_from_guess(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        self.solve(a, b, x)
    }
}

/// The registered solvers. One spelling everywhere ([`SolverKind::name`], parsed by
/// `FromStr`; serde goes through the same two).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SolverKind {
    /// BiCGSTAB with ILU(0) right preconditioning (the thesis's choice; any matrix).
    BicgstabIlu0,
    /// BiCGSTAB with modified ILU(0) (MILU(0), Gustafsson 1978): the fill-in ILU(0) drops
    /// moved to the diagonal; any matrix. The scenes' default (docs/deviations.md S20).
    BicgstabMilu0,
    /// faer's sparse LU with partial pivoting (direct reference; small systems).
    SparseLu,
    /// Conjugate gradients with IC(0) (symmetric positive definite systems only).
    PcgIc0,
    /// Conjugate gradients with Jacobi (symmetric positive definite systems only).
    PcgJacobi,
    /// Conjugate gradients with MILU(0), which for a symmetric matrix is MIC(0) (symmetric
    /// positive definite systems only).
    PcgMilu0,
    /// BiCGSTAB with one smoothed-aggregation AMG V-cycle per preconditioner application
    /// (any matrix with a positive diagonal).
    BicgstabAmg,
    /// Conjugate gradients with a smoothed-aggregation AMG V-cycle (symmetric positive
    /// definite systems only).
    PcgAmg,
}

impl SolverKind {
    pub const ALL: [SolverKind; 8] = [
        SolverKind::BicgstabIlu0,
        SolverKind::BicgstabMilu0,
        SolverKind::SparseLu,
        SolverKind::PcgIc0,
        SolverKind::PcgJacobi,
        SolverKind::PcgMilu0,
        SolverKind::BicgstabAmg,
        SolverKind::PcgAmg,
    ];
    pub fn build(self, params: SolverParams) -> Box<dyn LinearSolver> {
        match self {
            SolverKind::BicgstabIlu0 => Box::new(Bicgstab { params, precond: BicgstabPreconditioner::Ilu0 }),
            SolverKind::BicgstabMilu0 => Box::new(Bicgstab { params, precond: BicgstabPreconditioner::Milu0 }),
            SolverKind::BicgstabAmg => Box::new(Bicgstab { params, precond: BicgstabPreconditioner::Amg }),
            SolverKind::PcgAmg => Box::new(Pcg { params, precond: PcgPreconditioner::Amg }),
            SolverKind::SparseLu => Box::new(SparseLu),
            SolverKind::PcgIc0 => Box::new(Pcg { params, precond: PcgPreconditioner::Ic0 }),
            SolverKind::PcgJacobi => Box::new(Pcg { params, precond: PcgPreconditioner::Jacobi }),
            SolverKind::PcgMilu0 => Box::new(Pcg { params, precond: PcgPreconditioner::Milu0 }),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::BicgstabIlu0 => "bicgstab-ilu0",
            SolverKind::BicgstabMilu0 => "bicgstab-milu0",
            SolverKind::SparseLu => "sparse-lu",
            SolverKind::PcgIc0 => "pcg-ic0",
            SolverKind::PcgJacobi => "pcg-jacobi",
            SolverKind::PcgMilu0 => "pcg-milu0",
            SolverKind::BicgstabAmg => "bicgstab-amg",
            SolverKind::PcgAmg => "pcg-amg",
        }
    }
    /// Whether the solver's preconditioner is the AMG hierarchy ([`Amg`]).
    pub fn uses_amg(self) -> bool {
        matches!(self, SolverKind::BicgstabAmg | SolverKind::PcgAmg)
    }
    /// Whether the solver requires a symmetric positive definite matrix.
    pub fn needs_spd(self) -> bool {
        matches!(self, SolverKind::PcgIc0 | SolverKind::PcgJacobi | SolverKind::PcgMilu0 | SolverKind::PcgAmg)
    }
}

impl Serialize for SolverKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for SolverKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

impl std::str::FromStr for SolverKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        SolverKind::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| {
            format!(
                "unknown solver '{s}' (expected bicgstab-ilu0, bicgstab-milu0, bicgstab-amg, sparse-lu, pcg-ic0, pcg-jacobi, pcg-milu0 or pcg-amg)"
            )
        })
    }
}

/// Shapes fit and the right-hand side is finite: the checks every solver starts with.
pub(crate) fn check_inputs(a: &CsrMatrix, b: &[f64], x: &[f64]) -> Result<(), SolveError> {
    if a.nrows != a.ncols || b.len() != a.nrows || x.len() != a.nrows {
        return Err(SolveError::Dimension(format!("matrix {}x{}, rhs {}, x {}", a.nrows, a.ncols, b.len(), x.len())));
    }
    if !kernels::all_finite(b) || !kernels::all_finite(&a.vals) {
        return Err(SolveError::NonFinite { iteration: 0 });
    }
    Ok(())
}

/// A shared solver (so a caller can keep a handle, e.g. to a [`ReferenceChecked`]).
impl<T: LinearSolver> LinearSolver for std::sync::Arc<T> {
    fn name(&self) -> &'static str {
        (**self).name()
    }
    fn solve(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        (**self).solve(a, b, x)
    }
    fn solve_from_guess(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        (**self).solve_from_guess(a, b, x)
    }
}

/// The residual `b − A x` of a guess, or `None` (start from zero) when the guess is not
/// finite; `x` is zeroed in that case.
pub(crate) fn initial_residual(a: &CsrMatrix, b: &[f64], x: &mut [f64], warm: bool) -> Vec<f64> {
    if !warm || !kernels::all_finite(x) {
        x.iter_mut().for_each(|v| *v = 0.0);
        return b.to_vec();
    }
    let mut r = vec![0.0; b.len()];
    a.mul_vec(x, &mut r);
    for (ri, bi) in r.iter_mut().zip(b) {
        *ri = bi - *ri;
    }
    r
}

/// The unit tests' 7-point Laplacian on an `m³` box with Dirichlet walls (an M-matrix),
/// `x` fastest.
#[cfg(test)]
pub(crate) fn poisson(m: usize) -> CsrMatrix {
    let idx = |i: usize, j: usize, k: usize| (k * m + j) * m + i;
    let mut rows = Vec::new();
    for k in 0..m {
        for j in 0..m {
            for i in 0..m {
                let mut r = vec![(idx(i, j, k), 6.0)];
                let mut nb = |c: Option<usize>| r.extend(c.map(|c| (c, -1.0)));
                nb(i.checked_sub(1).map(|i| idx(i, j, k)));
                nb((i + 1 < m).then(|| idx(i + 1, j, k)));
                nb(j.checked_sub(1).map(|j| idx(i, j, k)));
                nb((j + 1 < m).then(|| idx(i, j + 1, k)));
                nb(k.checked_sub(1).map(|k| idx(i, j, k)));
                nb((k + 1 < m).then(|| idx(i, j, k + 1)));
                rows.push(r);
            }
        }
    }
    CsrMatrix::from_rows(m * m * m, rows)
}

/// The unit tests' xorshift64 stream (Marsaglia 2003): each call gives the next state.
#[cfg(test)]
pub(crate) fn xorshift(seed: u64) -> impl FnMut() -> u64 {
    let mut state = seed;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A built solver reports its kind's spelling (what benchmark tables and errors print).
    #[test]
    fn every_built_solver_is_named_as_its_kind() {
        for k in SolverKind::ALL {
            assert_eq!(k.build(SolverParams::default()).name(), k.name());
        }
    }
}
