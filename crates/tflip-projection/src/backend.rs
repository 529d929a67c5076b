//! The projection backends.
use crate::assembly::{assemble, assemble_cached, MaskCache, TPoissonSystem};
use crate::boundary::{for_each_point_touching, neumann_to_solid_with};
use crate::stats::{divergence_field, DivergenceStats};
use serde::Serialize;
use std::fmt;
use std::sync::Arc;
use std::sync::Mutex;
use std::time::Instant;
use tflip_grid::{CellClass, CellClasses, RowExtents, StaggeredVelocity, TensorField};
use tflip_linsolve::{LinearSolver, SolveError, SolveInfo};
use tflip_ops::gradient::{t_gradient_values, GradientKernel, KernelTables};
use tflip_ops::{ComponentStatus, Method, OpContext};

/// Physical parameters of one projection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProjectionSettings {
    /// Time step, s (> 0).
    pub dt: f64,
    /// Density, kg/m³ (> 0).
    pub rho: f64,
}

/// Wall-clock seconds of the three phases.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Timings {
    pub assembly_s: f64,
    pub solve_s: f64,
    pub update_s: f64,
}

/// What a projection did.
#[derive(Clone, Debug)]
pub struct ProjectionReport {
    pub method: Method,
    /// Pressure per cell, Pa (0 in non-fluid cells), cell-index order.
    pub cell_p: Vec<f64>,
    /// The method's own divergence (eq. 3.10 or 4.12) before and after, over fluid cells.
    pub div_before: DivergenceStats,
    pub div_after: DivergenceStats,
    pub solve: SolveInfo,
    pub num_unknowns: usize,
    pub nnz: usize,
    pub timings: Timings,
}

impl ProjectionReport {
    /// The report of a projection restored from a checkpoint: only the pressure (the next
    /// solve's warm start) is kept; the statistics of that past solve are zero.
    pub fn restored(method: Method, cell_p: Vec<f64>) -> Self {
        let zero = DivergenceStats { max_abs: 0.0, sum_abs: 0.0 };
        ProjectionReport {
            method,
            cell_p,
            div_before: zero,
            div_after: zero,
            solve: SolveInfo { iterations: 0, rel_residual: 0.0 },
            num_unknowns: 0,
            nnz: 0,
            timings: Timings::default(),
        }
    }
}

/// Why a projection failed.
#[derive(Clone, Debug, PartialEq)]
pub enum ProjectionError {
    InvalidSettings(String),
    /// The velocity layout does not match the method (edges missing for face + edge).
    Layout(String),
    Solve(SolveError),
}

impl fmt::Display for ProjectionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ProjectionError::InvalidSettings(m) => write!(f, "invalid projection settings: {m}"),
            ProjectionError::Layout(m) => write!(f, "velocity layout: {m}"),
            ProjectionError::Solve(e) => write!(f, "pressure solve failed: {e}"),
        }
    }
}
impl std::error::Error for ProjectionError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ProjectionError::Solve(e) => Some(e),
            _ => None,
        }
    }
}

/// A pressure projection: make `vel` (T-)divergence-free on the fluid cells.
pub trait ProjectionBackend: Send + Sync {
    fn method(&self) -> Method;
    /// Project `vel` in place.
    fn project(
        &self,
        classes: &CellClasses,
        tensors: &TensorField,
        vel: &mut StaggeredVelocity,
        settings: ProjectionSettings,
        solver: &dyn LinearSolver,
    ) -> Result<ProjectionReport, ProjectionError> {
        self.project_from(classes, tensors, vel, settings, solver, None)
    }
    /// [`Self::project`], the pressure solve starting from `guess` (Pa per cell, cell-index
    /// order, e.g. the previous step's [`ProjectionReport::cell_p`]; cells that were not
    /// fluid start from 0).
    fn project_from(
        &self,
        classes: &CellClasses,
        tensors: &TensorField,
        vel: &mut StaggeredVelocity,
        settings: ProjectionSettings,
        solver: &dyn LinearSolver,
        guess: Option<&[f64]>,
    ) -> Result<ProjectionReport, ProjectionError>;
}

/// The backend of `method`, keeping a [`MaskCache`] across projections. Every method of
/// [`Method`] has one (they differ only in the operator definitions of `tflip-ops`); a
/// method with another kind of solve would implement [`ProjectionBackend`] and be returned
/// here.
pub fn backend(method: Method) -> Box<dyn ProjectionBackend> {
    Box::new(CachedProjection::new(method))
}

/// The backend of every stencil method: assemble with [`assemble`], solve, subtract the
/// method's T-gradient on free components. All four methods share it; they differ only in
/// the operator definitions of `tflip-ops`.
pub struct StencilProjection {
    pub method: Method,
}

impl StencilProjection {
    /// Subtract `∇_T p̃` (p̃ = Δt p / ρ per cell) on every free component.
    pub fn apply_gradient(&self, ctx: &OpContext, p_tilde: &[f64], vel: &mut StaggeredVelocity) {
        self.subtract_gradient(ctx, CellClass::Fluid, p_tilde, vel);
    }

    /// Subtract `∇_T p̃` of a pressure held in *empty* cells (a Dirichlet value p̃ = Δt p / ρ
    /// there; fluid cells count as 0) on every free component. Before a projection this is
    /// the non-homogeneous Dirichlet condition: the solve then finds the fluid pressure with
    /// `p = p_D` in those empty cells (the update is linear in p), through the same T-gradient
    /// the update uses.
    pub fn apply_boundary_pressure(&self, ctx: &OpContext, p_tilde_empty: &[f64], vel: &mut StaggeredVelocity) {
        self.subtract_gradient(ctx, CellClass::Empty, p_tilde_empty, vel);
    }

    /// [`Self::apply_boundary_pressure`] through a kernel the caller built (on tables it
    /// keeps, [`GradientKernel::with_tables`]).
    pub fn apply_boundary_pressure_with(&self, kernel: &GradientKernel, p_tilde_empty: &[f64], vel: &mut StaggeredVelocity) {
        self.subtract_gradient_with(kernel, CellClass::Empty, p_tilde_empty, vel);
    }

    /// `u ← u − ∇_T q` on every free component, `q` the values of `p_tilde` in the cells of
    /// class `held` (0 elsewhere): the T-gradient of [`t_gradient_values`], each point's
    /// components together ([`GradientKernel::values`] where it serves the point).
    fn subtract_gradient(&self, ctx: &OpContext, held: CellClass, p_tilde: &[f64], vel: &mut StaggeredVelocity) {
        self.subtract_gradient_with(&GradientKernel::new(self.method, ctx), held, p_tilde, vel)
    }

    /// [`Self::subtract_gradient`] on the context of `kernel`, built by the caller.
    fn subtract_gradient_with(&self, kernel: &GradientKernel, held: CellClass, p_tilde: &[f64], vel: &mut StaggeredVelocity) {
        let ctx = kernel.context();
        let (dims, method) = (ctx.dims, self.method);
        assert_eq!(p_tilde.len(), dims.num_cells(), "one pressure value per cell");
        let q = |c: tflip_grid::Cell| match dims.try_index(c) {
            Some(i) if ctx.classes.classes[i] == held => p_tilde[i],
            _ => 0.0,
        };
        // The points to visit. Fluid values (the projection's pressure): every point with a
        // fluid incident cell, the only ones that can be free. Others (the boundary pressure
        // of the top push, held in one layer of empty cells above the body): only the points
        // whose gradient reads a value that is not +0 — a term reads an incident cell or one
        // next to it along an axis (`raw_gradient_each`), so those points touch the 3×3×3
        // blocks around the cells holding such a value. Anywhere else every term is `t w · (+0)`
        // with `t w` finite (a tensor entry times a weight ~1/h: at most ~1e18 within the
        // scene limits, eigenvalues ≤ 1e12 and h ≥ 1e-6; a product overflowing to ∞ would
        // make the general update's term NaN), each sum stays the +0 it starts from, and
        // `u − (+0)` is `u`, bit for bit (−0 included): not visiting a point leaves what the
        // update would.
        let rows = if held == CellClass::Fluid {
            ctx.classes.row_extents(CellClass::Fluid)
        } else {
            let holds = |i: usize| ctx.classes.classes[i] == held && p_tilde[i].to_bits() != 0;
            let cells: Vec<bool> = (0..dims.num_cells()).map(holds).collect();
            RowExtents::of(&dims, &cells, |h| *h).dilated()
        };
        for_each_point_touching(method.layout(), ctx, &rows, vel, |point, comps, u| {
            let (free, g) = match kernel.values(&point, comps, held, p_tilde) {
                Some((statuses, g)) => (statuses.map(|st| st == ComponentStatus::Free), g),
                None => {
                    let free = point.statuses(ctx).map(|st| st == ComponentStatus::Free);
                    if !free.iter().any(|f| *f) {
                        return;
                    }
                    (free, t_gradient_values(method, ctx, &point, comps, free, q))
                }
            };
            for (k, u) in u.iter_mut().enumerate() {
                if free[k] {
                    *u -= g[k];
                }
            }
        });
    }

    /// Assemble only (for inspection and benchmarks).
    pub fn system(&self, ctx: &OpContext) -> TPoissonSystem {
        assemble(self.method, ctx)
    }
}

impl StencilProjection {
    /// The projection, the system assembled by `assemble` (one of the assemblies of
    /// [`crate::assembly`], all giving the same matrix).
    #[allow(clippy::too_many_arguments)]
    fn project_with(
        &self,
        classes: &CellClasses,
        tensors: &TensorField,
        vel: &mut StaggeredVelocity,
        s: ProjectionSettings,
        solver: &dyn LinearSolver,
        guess: Option<&[f64]>,
        tables: Option<Arc<KernelTables>>,
        assemble: impl FnOnce(&OpContext) -> TPoissonSystem,
    ) -> Result<ProjectionReport, ProjectionError> {
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !positive(s.dt) || !positive(s.rho) {
            return Err(ProjectionError::InvalidSettings(format!("dt = {}, rho = {} must be positive", s.dt, s.rho)));
        }
        if vel.layout() < self.method.layout() {
            return Err(ProjectionError::Layout(format!(
                "{} needs a {:?} velocity, got {:?}",
                self.method,
                self.method.layout(),
                vel.layout()
            )));
        }
        if vel.faces.dims.n() != classes.dims.n() {
            return Err(ProjectionError::Layout("velocity and cell grids differ".into()));
        }
        let ctx = OpContext::new(classes, tensors);
        let method = self.method;
        let t0 = Instant::now();
        let kernel = match tables {
            Some(t) => GradientKernel::with_tables(method, &ctx, t),
            None => GradientKernel::new(method, &ctx),
        };
        neumann_to_solid_with(&kernel, method, vel);
        let sys = assemble(&ctx);
        let t1 = Instant::now();
        let d = divergence_field(method, &ctx, vel);
        let div_before = DivergenceStats::of(&d);
        let b: Vec<f64> = d.iter().map(|v| -v).collect();
        let mut x = vec![0.0; sys.num_unknowns()];
        let solve = match guess {
            Some(g) if g.len() == ctx.dims.num_cells() => {
                let to_tilde = s.dt / s.rho;
                for (u, &c) in sys.unknown_cell.iter().enumerate() {
                    x[u] = g[c] * to_tilde;
                }
                solver.solve_from_guess(&sys.matrix, &b, &mut x)
            }
            Some(g) => {
                return Err(ProjectionError::Layout(format!("pressure guess has {} values for {} cells", g.len(), ctx.dims.num_cells())))
            }
            None => solver.solve(&sys.matrix, &b, &mut x),
        }
        .map_err(ProjectionError::Solve)?;
        let t2 = Instant::now();
        let mut p_tilde = vec![0.0; ctx.dims.num_cells()];
        for (u, &c) in sys.unknown_cell.iter().enumerate() {
            p_tilde[c] = x[u];
        }
        self.subtract_gradient_with(&kernel, CellClass::Fluid, &p_tilde, vel);
        let div_after = DivergenceStats::of(&divergence_field(method, &ctx, vel));
        let t3 = Instant::now();
        let scale = s.rho / s.dt;
        Ok(ProjectionReport {
            method,
            cell_p: p_tilde.iter().map(|v| v * scale).collect(),
            div_before,
            div_after,
            solve,
            num_unknowns: sys.num_unknowns(),
            nnz: sys.matrix.nnz(),
            timings: Timings { assembly_s: (t1 - t0).as_secs_f64(), solve_s: (t2 - t1).as_secs_f64(), update_s: (t3 - t2).as_secs_f64() },
        })
    }
}

impl ProjectionBackend for StencilProjection {
    fn method(&self) -> Method {
        self.method
    }
    fn project_from(
        &self,
        classes: &CellClasses,
        tensors: &TensorField,
        vel: &mut StaggeredVelocity,
        s: ProjectionSettings,
        solver: &dyn LinearSolver,
        guess: Option<&[f64]>,
    ) -> Result<ProjectionReport, ProjectionError> {
        self.project_with(classes, tensors, vel, s, solver, guess, None, |ctx| assemble(self.method, ctx))
    }
}

/// [`StencilProjection`] assembling through a [`MaskCache`] kept between projections: the
/// same projection bit for bit, the masks of unchanged neighbourhoods reused (the
/// simulator's backend; the tensor field is static there).
pub struct CachedProjection {
    pub inner: StencilProjection,
    cache: Mutex<MaskCache>,
    /// The gradient kernel's tables for the cell size of the last projection (they depend
    /// on the method and the cell size only).
    tables: Mutex<Option<Arc<KernelTables>>>,
}

impl CachedProjection {
    pub fn new(method: Method) -> Self {
        CachedProjection { inner: StencilProjection { method }, cache: Mutex::new(MaskCache::new(method)), tables: Mutex::new(None) }
    }
    /// The kernel tables for cell size `h`, built on first use (and again if `h` changes).
    fn tables(&self, h: f64) -> Arc<KernelTables> {
        let mut t = self.tables.lock().unwrap_or_else(|e| e.into_inner());
        match &*t {
            Some(k) if k.h().to_bits() == h.to_bits() => k.clone(),
            _ => t.insert(Arc::new(KernelTables::new(self.inner.method, h))).clone(),
        }
    }
}

impl ProjectionBackend for CachedProjection {
    fn method(&self) -> Method {
        self.inner.method
    }
    fn project_from(
        &self,
        classes: &CellClasses,
        tensors: &TensorField,
        vel: &mut StaggeredVelocity,
        s: ProjectionSettings,
        solver: &dyn LinearSolver,
        guess: Option<&[f64]>,
    ) -> Result<ProjectionReport, ProjectionError> {
        // A poisoned lock only means another projection panicked mid-assembly; the cache
        // holds only complete masks (inserted after they are computed), so it stays valid.
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        let method = self.inner.method;
        let tables = self.tables(classes.dims.h);
        self.inner.project_with(classes, tensors, vel, s, solver, guess, Some(tables), |ctx| assemble_cached(method, ctx, &mut cache))
    }
}
