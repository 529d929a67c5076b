//! Anisotropic advection (eq. 3.20): Ralston's RK3 with the deflection `T̂û − û` as an
//! acceleration; plain RK3 without it.
//!
//! Two readings ([`Reading`], docs/deviations.md S16): as printed (`Path`), the deflection
//! enters only the three stage velocities, so it bends the path by ~Δt² (T − I) u a step and
//! never changes the particle's velocity; as the acceleration that §2.6, §3.3 and §5.1.2
//! describe (`Acceleration`), the particle's velocity also takes it, with the RK3 weights of
//! the stages: `u_p ← u_p + Δt Σ b_i (T̂ − I) û(x_i)`, b = (2/9, 3/9, 4/9).
//!
//! The deflection is evaluated as `Σ_i w_i (T_i − I) û` (trilinear over cell centres), which
//! equals `T̂û − û` and is exactly 0 where the 8 surrounding tensors are the identity, so
//! the cheap path there (skip it) gives identical bits.
//!
//! Boundaries (docs/deviations.md S5): a step is clamped to the grid, and a particle whose
//! new position lies in a solid cell keeps its old position.
use crate::particles::{cell_of, Particles};
use crate::transfer::{VelocitySampler, PARTICLE_CHUNK};
use rayon::prelude::*;
use tflip_grid::{CellClass, CellClasses, GridDims, Lattice, PointStencil, StaggeredVelocity, StencilGrid, TensorField};

/// How the deflection acts (scene key `effects.tensor_advection_reading`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reading {
    /// Eq. 3.20 as printed: the stage velocities only.
    Path,
    /// The stage velocities and, RK3-weighted, the particle's velocity.
    Acceleration,
}

impl<'de> serde::Deserialize<'de> for Reading {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

/// The one spelling of a reading, for scene files and the command line: `path`,
/// `acceleration`.
impl std::str::FromStr for Reading {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "path" => Ok(Reading::Path),
            "acceleration" => Ok(Reading::Acceleration),
            o => Err(format!("expected \"path\" or \"acceleration\", got '{o}'")),
        }
    }
}

/// `D = max_cells ‖T − I‖₂`, the largest |λ − 1| of the field (identity in solids): the bound
/// on the deflection's `‖T̂ − I‖₂` anywhere ([`crate::cfl`]).
pub fn gain_bound(tensors: &TensorField, solids: &CellClasses) -> f64 {
    tensors
        .dims
        .cells()
        .map(|c| tensors.effective(solids, c) - nalgebra::Matrix3::identity())
        .map(|m| m.symmetric_eigenvalues().iter().fold(0.0f64, |a, l| a.max(l.abs())))
        .fold(0.0, f64::max)
}

/// `T − I` per cell (identity in solids), precomputed once: the tensor field is static.
/// Stored as the 6 entries of the symmetric matrix (xx, yy, zz, xy, xz, yz).
pub struct Deflection {
    pub reading: Reading,
    lattice: Lattice,
    t_minus_i: Vec<[f64; 6]>,
    /// Cells whose 3×3×3 neighbourhood holds only identity tensors: any point in such a cell
    /// has `T̂ − I = 0` exactly (its 8 cell-centre samples lie in that neighbourhood).
    quiet: Vec<bool>,
    /// `D = max_cells ‖T − I‖₂` (the largest |λ − 1|): `‖T̂ − I‖₂ ≤ D` at any point.
    gain_bound: f64,
}

impl Deflection {
    pub fn new(tensors: &TensorField, solids: &CellClasses) -> Self {
        let dims = tensors.dims;
        let t_minus_i: Vec<[f64; 6]> = dims
            .cells()
            .map(|c| {
                let m = tensors.effective(solids, c);
                [m[(0, 0)] - 1.0, m[(1, 1)] - 1.0, m[(2, 2)] - 1.0, m[(0, 1)], m[(0, 2)], m[(1, 2)]]
            })
            .collect();
        let identity: Vec<bool> = t_minus_i.iter().map(|m| m.iter().all(|v| *v == 0.0)).collect();
        let quiet = dims
            .cells()
            .map(|c| {
                let mut all = true;
                for o in 0..27i64 {
                    let n = [c[0] + o % 3 - 1, c[1] + (o / 3) % 3 - 1, c[2] + o / 9 - 1];
                    if let Some(i) = dims.try_index(n) {
                        all &= identity[i];
                    }
                }
                all
            })
            .collect();
        Deflection { reading: Reading::Path, lattice: Lattice::cells(&dims), t_minus_i, quiet, gain_bound: gain_bound(tensors, solids) }
    }
    /// `D`, the bound on `‖T̂ − I‖₂` anywhere ([`crate::cfl`]).
    pub fn gain_bound(&self) -> f64 {
        self.gain_bound
    }
    /// `(T̂(x) − I) u` at the point of `st` (in cell `cell`). `general` skips the shortcut
    /// for identity neighbourhoods (for testing it).
    #[inline]
    pub fn apply(&self, st: &PointStencil, cell: usize, u: [f64; 3], general: bool) -> [f64; 3] {
        if !general && self.quiet[cell] {
            return [0.0; 3];
        }
        let mut m = [0.0; 6];
        let (sx, sxy) = (self.lattice.shape[0], self.lattice.plane());
        st.for_each_on::<1, 1, 1>(sx, sxy, |i, w| {
            let t = &self.t_minus_i[i];
            for k in 0..6 {
                m[k] += w * t[k];
            }
        });
        let inv = st.inv_weight_sum_cells();
        for v in m.iter_mut() {
            *v *= inv;
        }
        [m[0] * u[0] + m[3] * u[1] + m[4] * u[2], m[3] * u[0] + m[1] * u[1] + m[5] * u[2], m[4] * u[0] + m[5] * u[1] + m[2] * u[2]]
    }
}

/// Advect all particles through `vel` for `dt`. `deflection = None` is the plain RK3.
/// `general` forces the general deflection code everywhere (for testing the cheap path).
pub fn advect(p: &mut Particles, vel: &StaggeredVelocity, solids: &CellClasses, dt: f64, deflection: Option<&Deflection>, general: bool) {
    let dims: GridDims = solids.dims;
    let hi = [dims.nx, dims.ny, dims.nz].map(|n| n as f64 * dims.h);
    let margin = 1e-9 * dims.h;
    let sampler = VelocitySampler::new(vel);
    let grid = StencilGrid::new(&dims);
    // A stage: the velocity k (with the deflection) and the deflection's acceleration a.
    let k = |x: [f64; 3]| {
        let st = grid.at(x);
        let u = sampler.at(&st);
        match deflection {
            None => (u, [0.0; 3]),
            Some(d) => {
                let du = d.apply(&st, st.cell(&dims), u, general);
                ([u[0] + dt * du[0], u[1] + dt * du[1], u[2] + dt * du[2]], du)
            }
        }
    };
    let accelerate = deflection.is_some_and(|d| d.reading == Reading::Acceleration);
    let add = |x: [f64; 3], s: f64, v: [f64; 3]| [x[0] + s * v[0], x[1] + s * v[1], x[2] + s * v[2]];
    p.x.par_chunks_mut(PARTICLE_CHUNK).zip(p.v.par_chunks_mut(PARTICLE_CHUNK)).for_each(|(xs, vs)| {
        for (x, v) in xs.iter_mut().zip(vs.iter_mut()) {
            let x0 = *x;
            let (k1, a1) = k(x0);
            let (k2, a2) = k(add(x0, 0.5 * dt, k1));
            let (k3, a3) = k(add(x0, 0.75 * dt, k2));
            if accelerate {
                for d in 0..3 {
                    v[d] += dt * (2.0 / 9.0 * a1[d] + 3.0 / 9.0 * a2[d] + 4.0 / 9.0 * a3[d]);
                }
            }
            let mut x1 = [0, 1, 2].map(|d| x0[d] + dt * (2.0 / 9.0 * k1[d] + 3.0 / 9.0 * k2[d] + 4.0 / 9.0 * k3[d]));
            for d in 0..3 {
                x1[d] = x1[d].clamp(margin, hi[d] - margin);
            }
            if solids.get(cell_of(x1, dims.h)) != CellClass::Solid && x1.iter().all(|v| v.is_finite()) {
                *x = x1;
            }
        }
    });
}
