//! A solver wrapper that also solves each system with the direct LU and records how far
//! the wrapped solver's answer is from it (for accuracy-versus-time sweeps).
use crate::csr::CsrMatrix;
use crate::error::{SolveError, SolveInfo};
use crate::lu::SparseLu;
use crate::LinearSolver;
use std::sync::Mutex;

pub struct ReferenceChecked {
    pub inner: Box<dyn LinearSolver>,
    /// `‖x − x_LU‖₂ / ‖x_LU‖₂` of every solve so far.
    pub distances: Mutex<Vec<f64>>,
    /// Seconds spent in the reference LU solves (not the wrapped solver's cost).
    pub reference_seconds: Mutex<f64>,
}

impl ReferenceChecked {
    pub fn new(inner: Box<dyn LinearSolver>) -> Self {
        ReferenceChecked { inner, distances: Mutex::new(Vec::new()), reference_seconds: Mutex::new(0.0) }
    }
    pub fn take(&self) -> Vec<f64> {
        std::mem::take(&mut self.distances.lock().unwrap())
    }
}

impl LinearSolver for ReferenceChecked {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn solve(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        self.check(a, b, x, false)
    }
    fn solve_from_guess(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        self.check(a, b, x, true)
    }
}

impl ReferenceChecked {
    fn check(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64], warm: bool) -> Result<SolveInfo, SolveError> {
        let info = if warm { self.inner.solve_from_guess(a, b, x)? } else { self.inner.solve(a, b, x)? };
        let t0 = std::time::Instant::now();
        let mut r = vec![0.0; x.len()];
        SparseLu.solve(a, b, &mut r)?;
        *self.reference_seconds.lock().unwrap() += t0.elapsed().as_secs_f64();
        let num: f64 = x.iter().zip(&r).map(|(p, q)| (p - q) * (p - q)).sum::<f64>().sqrt();
        let den: f64 = r.iter().map(|q| q * q).sum::<f64>().sqrt();
        self.distances.lock().unwrap().push(if den > 0.0 { num / den } else { num });
        Ok(info)
    }
}
