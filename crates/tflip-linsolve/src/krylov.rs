//! Preconditioned Krylov solvers with deterministic reductions.
use crate::amg::Amg;
use crate::csr::{CsrMatrix, Operator};
use crate::error::{SolveError, SolveInfo};
use crate::ilu::{Ic0, Ilu0};
use crate::kernels::{all_finite, axpy, dot, dot2, norm2, zip3};
use crate::{check_inputs, initial_residual};
use crate::{LinearSolver, SolverKind, SolverParams};

/// Preconditioner of [`Bicgstab`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BicgstabPreconditioner {
    Ilu0,
    /// Modified ILU(0) ([`Ilu0::modified`]): the dropped fill-in moved to the diagonal.
    Milu0,
    /// One smoothed-aggregation V-cycle ([`Amg`]).
    Amg,
}

/// BiCGSTAB (van der Vorst 1992) with ILU(0), MILU(0) or AMG right preconditioning.
///
/// Converged means the recurrence residual reached the tolerance *and* the true residual
/// `‖b − Ax‖/‖b‖` does too; if only the first holds the iteration restarts from the true
/// residual (within the same iteration budget).
pub struct Bicgstab {
    pub params: SolverParams,
    pub precond: BicgstabPreconditioner,
}

impl LinearSolver for Bicgstab {
    fn name(&self) -> &'static str {
        // The spelling is SolverKind's (one place).
        match self.precond {
            BicgstabPreconditioner::Ilu0 => SolverKind::BicgstabIlu0,
            BicgstabPreconditioner::Milu0 => SolverKind::BicgstabMilu0,
            BicgstabPreconditioner::Amg => SolverKind::BicgstabAmg,
        }
        .name()
    }
    fn solve(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        self.run(a, b, x, false)
    }
    fn solve_from_guess(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        self.run(a, b, x, true)
    }
}

impl Bicgstab {
    fn run(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64], warm: bool) -> Result<SolveInfo, SolveError> {
        check_inputs(a, b, x)?;
        let n = a.nrows;
        let nb = norm2(b);
        if nb == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return Ok(SolveInfo { iterations: 0, rel_residual: 0.0 });
        }
        let mut m = match self.precond {
            BicgstabPreconditioner::Ilu0 => Prec::Ilu0(Ilu0::new(a)?),
            BicgstabPreconditioner::Milu0 => Prec::Ilu0(Ilu0::modified(a)?),
            BicgstabPreconditioner::Amg => Prec::Amg(Box::new(Amg::new(a)?)),
        };
        let tol = self.params.rel_tol;
        // The iterations' products through 32-bit indices (the same bits, fewer bytes); an
        // AMG preconditioner's finest level already holds that copy.
        let op = m.operator().unwrap_or_else(|| Operator::new(a));
        let mut it = 0;
        let mut r = initial_residual(a, b, x, warm);
        let (mut p, mut v, mut y, mut s, mut z, mut t) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        loop {
            // (Re)start from the current true residual r.
            let r_hat = r.clone();
            let (mut rho, mut alpha, mut omega) = (1.0f64, 1.0f64, 1.0f64);
            p.iter_mut().for_each(|e| *e = 0.0);
            v.iter_mut().for_each(|e| *e = 0.0);
            // ‖r‖² and (r̂, r) of the current r in one pass ([`dot2`]: the bits of the two
            // dots); the second is the next iteration's ρ.
            let (rr, mut rho_next) = dot2(&r, &r, &r_hat);
            let mut rel = rr.sqrt() / nb;
            while rel > tol && it < self.params.max_iters {
                it += 1;
                let rho_new = rho_next;
                if rho_new == 0.0 {
                    return Err(SolveError::Breakdown { iteration: it, reason: "rho = (r̂, r) = 0" });
                }
                let beta = (rho_new / rho) * (alpha / omega);
                rho = rho_new;
                zip3(&mut p, &r, &v, |p, r, v| r + beta * (p - omega * v));
                m.apply(&p, &mut y);
                op.mul_vec(&y, &mut v);
                let rv = dot(&r_hat, &v);
                if rv == 0.0 {
                    return Err(SolveError::Breakdown { iteration: it, reason: "(r̂, A M⁻¹ p) = 0" });
                }
                alpha = rho / rv;
                zip3(&mut s, &r, &v, |_, r, v| r - alpha * v);
                axpy(alpha, &y, x);
                let ns = norm2(&s);
                if ns / nb <= tol {
                    r.copy_from_slice(&s);
                    break;
                }
                m.apply(&s, &mut z);
                op.mul_vec(&z, &mut t);
                let (tt, ts) = dot2(&t, &t, &s);
                if tt == 0.0 {
                    return Err(SolveError::Breakdown { iteration: it, reason: "(t, t) = 0" });
                }
                omega = ts / tt;
                if omega == 0.0 {
                    return Err(SolveError::Breakdown { iteration: it, reason: "omega = 0" });
                }
                axpy(omega, &z, x);
                zip3(&mut r, &s, &t, |_, s, t| s - omega * t);
                let rr;
                (rr, rho_next) = dot2(&r, &r, &r_hat);
                rel = rr.sqrt() / nb;
                if !rel.is_finite() {
                    return Err(SolveError::NonFinite { iteration: it });
                }
            }
            let true_rel = a.rel_residual(x, b);
            if !true_rel.is_finite() || !all_finite(x) {
                return Err(SolveError::NonFinite { iteration: it });
            }
            if true_rel <= tol {
                return Ok(SolveInfo { iterations: it, rel_residual: true_rel });
            }
            if it >= self.params.max_iters {
                return Err(SolveError::NoConvergence { iterations: it, rel_residual: true_rel, rel_tol: tol });
            }
            // Recurrence and true residual drifted apart: restart from the true one.
            op.mul_vec(x, &mut r);
            for i in 0..n {
                r[i] = b[i] - r[i];
            }
        }
    }
}

/// Preconditioner of [`Pcg`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PcgPreconditioner {
    Ic0,
    /// MILU(0) ([`Ilu0::modified`]): for a symmetric matrix the elimination gives `L D Lᵀ`
    /// (the modified pivots are `D`), i.e. MIC(0), up to the f32 rounding of the stored
    /// factors.
    Milu0,
    Jacobi,
    /// One smoothed-aggregation V-cycle ([`Amg`]; symmetric for a symmetric matrix).
    Amg,
}

/// Preconditioned conjugate gradients for symmetric positive definite matrices, restarted
/// from the true residual when the recurrence drifts below the tolerance alone. A matrix
/// that is not SPD either breaks down (`pᵀAp ≤ 0`, a failed IC(0) pivot) or fails the final
/// true-residual check; it never returns an unconverged `x` as a success.
pub struct Pcg {
    pub params: SolverParams,
    pub precond: PcgPreconditioner,
}

enum Prec<'a> {
    Ic0(Ic0),
    Ilu0(Ilu0),
    Jacobi(Vec<f64>),
    Amg(Box<Amg<'a>>),
}

impl<'a> Prec<'a> {
    /// The compact system matrix an AMG preconditioner shares (see [`Amg::fine_operator`]).
    fn operator(&self) -> Option<Operator<'a>> {
        match self {
            Prec::Amg(m) => m.fine_operator(),
            _ => None,
        }
    }
    /// `z = M⁻¹ r`.
    fn apply(&mut self, r: &[f64], z: &mut [f64]) {
        match self {
            Prec::Ic0(m) => {
                z.copy_from_slice(r);
                m.apply(z);
            }
            Prec::Ilu0(m) => {
                z.copy_from_slice(r);
                m.apply(z);
            }
            Prec::Amg(m) => m.apply(r, z),
            Prec::Jacobi(inv) => {
                for i in 0..r.len() {
                    z[i] = r[i] * inv[i];
                }
            }
        }
    }
}

impl LinearSolver for Pcg {
    fn name(&self) -> &'static str {
        match self.precond {
            PcgPreconditioner::Ic0 => SolverKind::PcgIc0,
            PcgPreconditioner::Milu0 => SolverKind::PcgMilu0,
            PcgPreconditioner::Jacobi => SolverKind::PcgJacobi,
            PcgPreconditioner::Amg => SolverKind::PcgAmg,
        }
        .name()
    }
    fn solve(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        self.run(a, b, x, false)
    }
    fn solve_from_guess(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        self.run(a, b, x, true)
    }
}

impl Pcg {
    fn run(&self, a: &CsrMatrix, b: &[f64], x: &mut [f64], warm: bool) -> Result<SolveInfo, SolveError> {
        check_inputs(a, b, x)?;
        let n = a.nrows;
        let nb = norm2(b);
        if nb == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return Ok(SolveInfo { iterations: 0, rel_residual: 0.0 });
        }
        let mut prec = match self.precond {
            PcgPreconditioner::Ic0 => Prec::Ic0(Ic0::new(a)?),
            PcgPreconditioner::Milu0 => Prec::Ilu0(Ilu0::modified(a)?),
            PcgPreconditioner::Amg => Prec::Amg(Box::new(Amg::new(a)?)),
            PcgPreconditioner::Jacobi => {
                let d = a.diagonal();
                if let Some(i) = d.iter().position(|v| !(*v > 0.0)) {
                    return Err(SolveError::Factorization(format!("Jacobi: diagonal entry {} in row {i} is not positive", d[i])));
                }
                Prec::Jacobi(d.iter().map(|v| 1.0 / v).collect())
            }
        };
        let tol = self.params.rel_tol;
        // The iterations' products through 32-bit indices (the same bits, fewer bytes); an
        // AMG preconditioner's finest level already holds that copy.
        let op = prec.operator().unwrap_or_else(|| Operator::new(a));
        let mut r = initial_residual(a, b, x, warm);
        let mut z = vec![0.0; n];
        let mut p = vec![0.0; n];
        let mut q = vec![0.0; n];
        let mut it = 0;
        loop {
            // (Re)start from the current true residual r.
            prec.apply(&r, &mut z);
            p.copy_from_slice(&z);
            let mut rz = dot(&r, &z);
            let mut rel = norm2(&r) / nb;
            while rel > tol && it < self.params.max_iters {
                it += 1;
                op.mul_vec(&p, &mut q);
                let pq = dot(&p, &q);
                if !(pq > 0.0) {
                    return Err(SolveError::Breakdown { iteration: it, reason: "pᵀAp ≤ 0: matrix not positive definite" });
                }
                let alpha = rz / pq;
                axpy(alpha, &p, x);
                axpy(-alpha, &q, &mut r);
                rel = norm2(&r) / nb;
                if !rel.is_finite() {
                    return Err(SolveError::NonFinite { iteration: it });
                }
                prec.apply(&r, &mut z);
                let rz_new = dot(&r, &z);
                let beta = rz_new / rz;
                rz = rz_new;
                zip3(&mut p, &z, &z, |p, z, _| z + beta * p);
            }
            let true_rel = a.rel_residual(x, b);
            if !true_rel.is_finite() {
                return Err(SolveError::NonFinite { iteration: it });
            }
            if true_rel <= tol {
                return Ok(SolveInfo { iterations: it, rel_residual: true_rel });
            }
            if it >= self.params.max_iters {
                return Err(SolveError::NoConvergence { iterations: it, rel_residual: true_rel, rel_tol: tol });
            }
            op.mul_vec(x, &mut r);
            for i in 0..n {
                r[i] = b[i] - r[i];
            }
        }
    }
}
