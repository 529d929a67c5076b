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
//! the cheap path there (skip it) gives identical bits. Where they are all isotropic (the
//! Table 1 "isotropic" scene everywhere) the lanes take the three equal diagonal sums and the
//! three `+0` off-diagonal ones once each, from one stored value per cell instead of six —
//! and in a group away from the walls the diagonal sum reads each pair of x-adjacent cells
//! as one slice, while the off-diagonal sums, of `w · (+0)` with finite weights, are +0
//! without being taken: the same sums, so the same bits
//! (`tests/simulation.rs::lane_kernels_are_the_one_particle_rk3_and_g2p` compares them with
//! the general one-point code in such a field).
//!
//! Boundaries (docs/deviations.md S5): a step is clamped to the grid, and a particle whose
//! new position lies in a solid cell keeps its old position.
use crate::particles::{cell_indices_nonneg, Particles};
use crate::transfer::{lane_group, VelocitySampler, PARTICLE_CHUNK};
use rayon::prelude::*;
use tflip_grid::lanes::{dispatch, Kernel};
use tflip_grid::{
    CellClass, CellClasses, GridDims, LaneStencil, Lanes, Lattice, PointStencil, Real, StaggeredVelocity, StencilGrid, TensorField, LANES,
};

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
    /// `T − I`'s diagonal entry per cell where the tensor is isotropic (the three diagonal
    /// entries equal and the off-diagonal ones `+0`), else NaN (never read there).
    isotropic: Vec<f64>,
    /// Cells whose 3×3×3 neighbourhood holds only isotropic tensors (in that sense): at a
    /// point in such a cell the weighted sums of the three diagonal entries are one sum, of
    /// [`Self::isotropic`], and those of the three off-diagonal ones one sum of `+0`s.
    isotropic_near: Vec<bool>,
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
        // Bitwise: the same diagonal bits, and off-diagonal entries that are `+0` (a `−0`
        // entry could change a sum's sign of zero).
        let is_isotropic =
            |m: &[f64; 6]| m[1].to_bits() == m[0].to_bits() && m[2].to_bits() == m[0].to_bits() && m[3..].iter().all(|v| v.to_bits() == 0);
        let isotropic: Vec<f64> = t_minus_i.iter().map(|m| if is_isotropic(m) { m[0] } else { f64::NAN }).collect();
        // Whether every in-grid cell of `c`'s 3×3×3 neighbourhood has `flag`.
        let near = |flag: &dyn Fn(usize) -> bool| -> Vec<bool> {
            dims.cells()
                .map(|c| {
                    let mut all = true;
                    for o in 0..27i64 {
                        let n = [c[0] + o % 3 - 1, c[1] + (o / 3) % 3 - 1, c[2] + o / 9 - 1];
                        if let Some(i) = dims.try_index(n) {
                            all &= flag(i);
                        }
                    }
                    all
                })
                .collect()
        };
        let quiet = near(&|i| identity[i]);
        let isotropic_near = near(&|i| is_isotropic(&t_minus_i[i]));
        Deflection {
            reading: Reading::Path,
            lattice: Lattice::cells(&dims),
            t_minus_i,
            quiet,
            isotropic,
            isotropic_near,
            gain_bound: gain_bound(tensors, solids),
        }
    }
    /// `D`, the bound on `‖T̂ − I‖₂` anywhere ([`crate::cfl`]).
    pub fn gain_bound(&self) -> f64 {
        self.gain_bound
    }
    /// `(T̂(x) − I) u` at the point of `st` (in cell `cell`). `general` skips the shortcut
    /// for identity neighbourhoods (for testing it). The one-point statement: the advection
    /// runs [`Self::apply_lanes`], which tests compare with this lane by lane.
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
        deflect(m, Some(st.inv_weight_sum_cells()), u)
    }
    /// [`Self::apply`] at every lane's point (`cells` their cells): each lane's bits are
    /// those of [`Self::apply`] there.
    #[inline(always)]
    pub fn apply_lanes(&self, st: &LaneStencil, cells: [usize; LANES], u: [Lanes; 3], general: bool) -> [Lanes; 3] {
        let quiet: [bool; LANES] = std::array::from_fn(|l| !general && self.quiet[cells[l]]);
        if quiet.iter().all(|q| *q) {
            return [Lanes::default(); 3];
        }
        let mut m = [Lanes::splat(0.0); 6];
        let (sx, sxy) = (self.lattice.shape[0], self.lattice.plane());
        if !general && cells.iter().all(|&c| self.isotropic_near[c]) {
            // Every lane's 8 samples isotropic: the three diagonal sums are the same sum (of
            // the same values in the same order), as are the three off-diagonal ones (of
            // `+0`s), so each is taken once, from one value per sample instead of six: the
            // bits of the general sums below.
            let (mut diag, mut off) = (Lanes::splat(0.0), Lanes::splat(0.0));
            if let Some(b) = st.interior_block(&self.lattice) {
                // An interior group: each run's two x-adjacent samples read as one slice per
                // lane (one bounds check for the pair), the weights those of the lane block
                // (the same samples and products in the same order, so the same bits). Its weights are finite (every
                // coordinate is, below 2^30 cells), so each `w · (+0)` is ±0 and a sum of
                // them from +0 stays +0: the off-diagonal sums are +0 without being taken.
                for kz in 0..2 {
                    for ky in 0..2 {
                        let w = b.run_weights_lanes(ky, kz);
                        let pair: [&[f64]; LANES] = std::array::from_fn(|l| &self.isotropic[b.run(l, ky, kz)..][..2]);
                        for (kx, w) in w.into_iter().enumerate() {
                            diag = diag + w * Lanes::from_fn(|l| pair[l][kx]);
                        }
                    }
                }
            } else {
                st.for_each_on::<1, 1, 1>(sx, sxy, |i, w| {
                    diag = diag + w * Lanes::from_fn(|l| self.isotropic[i[l]]);
                    off = off + w * Lanes::splat(0.0);
                });
            }
            m = [diag, diag, diag, off, off, off];
        } else {
            st.for_each_on::<1, 1, 1>(sx, sxy, |i, w| {
                let t = i.map(|i| &self.t_minus_i[i]);
                for k in 0..6 {
                    m[k] = m[k] + w * Lanes::from_fn(|l| t[l][k]);
                }
            });
        }
        // A quiet lane gets what `apply` returns there (the general code's sums are zeros,
        // but their sign could differ).
        deflect(m, st.inv_weight_sum_cells(), u).map(|d| Lanes::from_fn(|l| if quiet[l] { 0.0 } else { d.0[l] }))
    }
}

/// `(m · inv) u` (`inv` 1 when `None`) for the symmetric `m` stored as (xx, yy, zz, xy,
/// xz, yz): the deflection's last step, once for one point and for lanes.
#[inline(always)]
fn deflect<T: Real>(m: [T; 6], inv: Option<T>, u: [T; 3]) -> [T; 3] {
    // `None`: the inverse weight sum is exactly 1, and `v · 1 = v` exactly.
    let m = inv.map_or(m, |inv| m.map(|v| v * inv));
    [m[0] * u[0] + m[3] * u[1] + m[4] * u[2], m[3] * u[0] + m[1] * u[1] + m[5] * u[2], m[4] * u[0] + m[5] * u[1] + m[2] * u[2]]
}

/// Advect all particles through `vel` for `dt`. `deflection = None` is the plain RK3.
/// `general` forces the general deflection code everywhere (for testing the cheap paths).
///
/// The particles are advanced [`LANES`] at a time: each stage's stencils, samples and
/// deflections are computed lane by lane with each lane doing one particle's arithmetic
/// (so a particle's bits do not depend on its neighbours in the group, nor on the vector
/// width: `tests/simulation.rs::lane_kernels_are_the_one_particle_rk3_and_g2p`). On x86-64 CPUs with
/// AVX2 the same code is compiled a second time for them and chosen at run time.
pub fn advect(p: &mut Particles, vel: &StaggeredVelocity, solids: &CellClasses, dt: f64, deflection: Option<&Deflection>, general: bool) {
    let dims: GridDims = solids.dims;
    let rk3 = Rk3 {
        dims,
        grid: StencilGrid::new(&dims),
        sampler: VelocitySampler::new(vel),
        deflection,
        accelerate: deflection.is_some_and(|d| d.reading == Reading::Acceleration),
        general,
        solids,
        dt,
        hi: [dims.nx, dims.ny, dims.nz].map(|n| n as f64 * dims.h),
        margin: 1e-9 * dims.h,
    };
    p.x.par_chunks_mut(PARTICLE_CHUNK).zip(p.v.par_chunks_mut(PARTICLE_CHUNK)).for_each(|(xs, vs)| dispatch(Chunk { rk3: &rk3, xs, vs }));
}

/// One parallel task's particles (positions `xs`, velocities `vs`), as a lane kernel.
struct Chunk<'a, 'b> {
    rk3: &'a Rk3<'a>,
    xs: &'b mut [[f64; 3]],
    vs: &'b mut [[f64; 3]],
}

impl Kernel for Chunk<'_, '_> {
    #[inline(always)]
    fn run(self) {
        self.rk3.groups(self.xs, self.vs)
    }
}

/// One advection's constants: the RK3 step of a group of particles.
struct Rk3<'a> {
    dims: GridDims,
    grid: StencilGrid,
    sampler: VelocitySampler<'a>,
    deflection: Option<&'a Deflection>,
    accelerate: bool,
    general: bool,
    solids: &'a CellClasses,
    dt: f64,
    hi: [f64; 3],
    margin: f64,
}

impl Rk3<'_> {
    /// Every particle of `xs` (positions) and `vs` (velocities), [`LANES`] at a time; the
    /// last group is padded with copies of its last particle (their results are dropped).
    #[inline(always)]
    fn groups(&self, xs: &mut [[f64; 3]], vs: &mut [[f64; 3]]) {
        // One stencil for every stage of every group, filled in place (building a fresh
        // one per stage wrote its 800 bytes of defaults each time: 3 % of a profile).
        let mut st = self.grid.lane_stencil();
        for (xg, vg) in xs.chunks_mut(LANES).zip(vs.chunks_mut(LANES)) {
            self.step(xg, vg, &mut st);
        }
    }
    /// A stage: per lane, the velocity `k` (with the deflection) and the deflection's
    /// acceleration `a` at `x` (`st` the stencil to fill there).
    #[inline(always)]
    fn stage(&self, x: [Lanes; 3], st: &mut LaneStencil) -> ([Lanes; 3], [Lanes; 3]) {
        self.grid.at_lanes_in(x, st);
        let st = &*st;
        let u = self.sampler.at(st);
        match self.deflection {
            None => (u, [Lanes::default(); 3]),
            Some(d) => {
                let du = d.apply_lanes(st, st.cells(&self.dims), u, self.general);
                let dt = Lanes::splat(self.dt);
                ([u[0] + dt * du[0], u[1] + dt * du[1], u[2] + dt * du[2]], du)
            }
        }
    }
    /// Ralston's RK3 step of a group of up to [`LANES`] particles (positions `xg`,
    /// velocities `vg`): per lane, one particle's arithmetic.
    #[inline(always)]
    fn step(&self, xg: &mut [[f64; 3]], vg: &mut [[f64; 3]], st: &mut LaneStencil) {
        let (dt, s) = (self.dt, Lanes::splat);
        let add = |x: [Lanes; 3], h: f64, v: [Lanes; 3]| [0, 1, 2].map(|d| x[d] + s(h) * v[d]);
        let x0 = lane_group(xg);
        let (k1, a1) = self.stage(x0, st);
        let (k2, a2) = self.stage(add(x0, 0.5 * dt, k1), st);
        let (k3, a3) = self.stage(add(x0, 0.75 * dt, k2), st);
        let rk = |k1: Lanes, k2: Lanes, k3: Lanes| s(dt) * (s(2.0 / 9.0) * k1 + s(3.0 / 9.0) * k2 + s(4.0 / 9.0) * k3);
        if self.accelerate {
            let dv = [0, 1, 2].map(|d| rk(a1[d], a2[d], a3[d]));
            for (l, v) in vg.iter_mut().enumerate() {
                for d in 0..3 {
                    v[d] += dv[d].0[l];
                }
            }
        }
        let x1 = [0, 1, 2].map(|d| {
            let x1 = x0[d] + rk(k1[d], k2[d], k3[d]);
            Lanes::from_fn(|l| x1.0[l].clamp(self.margin, self.hi[d] - self.margin))
        });
        // Clamped, so no coordinate is negative (NaN stays NaN, and is refused below).
        let cells = cell_indices_nonneg(&self.dims, x1);
        for (l, x) in xg.iter_mut().enumerate() {
            let x1 = x1.map(|x1| x1.0[l]);
            let open = cells[l].is_some_and(|i| self.solids.classes[i] != CellClass::Solid);
            if open && x1.iter().all(|v| v.is_finite()) {
                *x = x1;
            }
        }
    }
}
