//! Anisotropic advection (eq. 3.20): Ralston's RK3 with the deflection `T̂û − û` as an
//! acceleration; plain RK3 without it.
//!
//! The deflection is evaluated as `Σ_i w_i (T_i − I) û` (trilinear over cell centres), which
//! equals `T̂û − û` and is exactly 0 where the 8 surrounding tensors are the identity, so
//! the cheap path there (skip it) gives identical bits.
//!
//! Boundaries (docs/deviations.md S5): a step is clamped to the grid, and a particle whose
//! new position lies in a solid cell keeps its old position.
use crate::kernel::Lattice;
use crate::particles::{cell_of, Particles};
use crate::transfer::sample_velocity;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use tflip_grid::{CellClass, CellClasses, StaggeredVelocity, TensorField};

/// `T − I` per cell (identity in solids), precomputed once: the tensor field is static.
pub struct Deflection {
    lattice: Lattice,
    t_minus_i: Vec<Matrix3<f64>>,
    is_identity: Vec<bool>,
}

impl Deflection {
    pub fn new(tensors: &TensorField, solids: &CellClasses) -> Self {
        let dims = tensors.dims;
        let t_minus_i: Vec<Matrix3<f64>> =
            dims.cells().map(|c| tensors.effective(solids, c) - Matrix3::identity()).collect();
        let is_identity = t_minus_i.iter().map(|m| m.iter().all(|v| *v == 0.0)).collect();
        Deflection { lattice: Lattice::cells(&dims), t_minus_i, is_identity }
    }
    /// `(T̂(x) − I) u`.
    #[inline]
    pub fn apply(&self, x: [f64; 3], u: [f64; 3], general: bool) -> [f64; 3] {
        let (idx, w) = self.lattice.stencil(x);
        if !general && (0..8).all(|n| w[n] == 0.0 || self.is_identity[idx[n]]) {
            return [0.0; 3];
        }
        let mut m = Matrix3::zeros();
        let mut ws = 0.0;
        for n in 0..8 {
            if w[n] != 0.0 {
                m += w[n] * self.t_minus_i[idx[n]];
                ws += w[n];
            }
        }
        let r = (m / ws) * Vector3::from(u);
        [r[0], r[1], r[2]]
    }
}

/// Advect all particles through `vel` for `dt`. `deflection = None` is the plain RK3.
/// `general` forces the general deflection code everywhere (for testing the cheap path).
pub fn advect(
    p: &mut Particles,
    vel: &StaggeredVelocity,
    solids: &CellClasses,
    dt: f64,
    deflection: Option<&Deflection>,
    general: bool,
) {
    let dims = solids.dims;
    let hi = [dims.nx, dims.ny, dims.nz].map(|n| n as f64 * dims.h);
    let margin = 1e-9 * dims.h;
    let k = |x: [f64; 3]| {
        let u = sample_velocity(vel, x);
        match deflection {
            None => u,
            Some(d) => {
                let du = d.apply(x, u, general);
                [u[0] + dt * du[0], u[1] + dt * du[1], u[2] + dt * du[2]]
            }
        }
    };
    let add = |x: [f64; 3], s: f64, v: [f64; 3]| [x[0] + s * v[0], x[1] + s * v[1], x[2] + s * v[2]];
    p.x.par_iter_mut().for_each(|x| {
        let x0 = *x;
        let k1 = k(x0);
        let k2 = k(add(x0, 0.5 * dt, k1));
        let k3 = k(add(x0, 0.75 * dt, k2));
        let mut x1 = [0, 1, 2].map(|d| x0[d] + dt * (2.0 / 9.0 * k1[d] + 3.0 / 9.0 * k2[d] + 4.0 / 9.0 * k3[d]));
        for d in 0..3 {
            x1[d] = x1[d].clamp(margin, hi[d] - margin);
        }
        if solids.get(cell_of(x1, dims.h)) != CellClass::Solid && x1.iter().all(|v| v.is_finite()) {
            *x = x1;
        }
    });
}
