//! The stages of one step (thesis §3.4 and §4.3), each a small struct implementing
//! [`Stage`]. A scene builds the list it needs once ([`crate::Pipeline::new`]).
use crate::advection::{advect, Deflection};
use crate::cfl::{courant, grid_speed_bound, particle_speed_max, AdaptiveClock};
use crate::emitter::Emitter;
use crate::forces;
use crate::particles::{classify, classify_binned, sort_by_cell, sort_by_cell_in, SortScratch};
use crate::pipeline::{SimError, SimState, Stage};
use crate::surface::{self, EtaOtherwise};
use crate::transfer::{grid_to_particles, particles_to_grid};
use tflip_linsolve::LinearSolver;
use tflip_ops::OpContext;
use tflip_projection::{ProjectionBackend, ProjectionSettings};

/// Before step 1, with `time.adaptive`: this step's Δt from the CFL bound
/// ([`crate::cfl::AdaptiveClock`]), ending on the frame clock when the frame ends.
pub struct TimeStep(pub AdaptiveClock);
impl Stage for TimeStep {
    fn name(&self) -> &'static str {
        "time-step"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        let u0 = particle_speed_max(&s.particles);
        let (dt, end) = self.0.next(s.time, u0).map_err(|source| SimError::TimeStep { step: s.step, source })?;
        s.dt = dt;
        s.step_end = Some(end);
        Ok(())
    }
}

/// Step 1: insert particles from emitters.
pub struct Emit(pub Vec<Emitter>);
impl Stage for Emit {
    fn name(&self) -> &'static str {
        "emit"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        for e in &self.0 {
            let t1 = s.step_end.unwrap_or(s.time + s.dt);
            if e.active(s.time) && e.emit(&mut s.particles, &s.solids, s.step, s.time, t1) > 0 {
                s.bins = None;
            }
        }
        Ok(())
    }
}

/// Before step 2: order the particles by cell (stable counting sort), so the transfers walk
/// the grid cell by cell. The stage keeps the sort's working memory between steps
/// ([`SortScratch`]).
#[derive(Default)]
pub struct SortParticles(SortScratch);
impl Stage for SortParticles {
    fn name(&self) -> &'static str {
        "sort"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        s.bins = Some(sort_by_cell_in(&mut s.particles, &s.solids.dims, &mut self.0));
        Ok(())
    }
}

/// Step 2: particles → faces (and edges). Sorts first if the particles are not sorted.
pub struct ParticlesToGrid;
impl Stage for ParticlesToGrid {
    fn name(&self) -> &'static str {
        "p2g"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        let dims = s.solids.dims;
        let bins = match s.bins.take() {
            Some(b) => b,
            None => sort_by_cell(&mut s.particles, &dims),
        };
        s.vel = particles_to_grid(&dims, &s.particles, &bins, s.layout);
        s.bins = Some(bins);
        Ok(())
    }
}

/// Step 3: fluid where particles are.
pub struct Classify;
impl Stage for Classify {
    fn name(&self) -> &'static str {
        "classify"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        s.classes = match &s.bins {
            Some(bins) => classify_binned(&s.solids, &s.particles, bins),
            None => classify(&s.solids, &s.particles),
        };
        Ok(())
    }
}

/// Step 4: keep a copy of the grid velocities for FLIP.
pub struct SaveGrid(pub tflip_projection::SolidRest);
impl Stage for SaveGrid {
    fn name(&self) -> &'static str {
        "save-grid"
    }
    /// Solids to rest first ([`tflip_projection::SolidRest`]), so the FLIP difference
    /// `u_new − u_saved` is 0 in them, not minus what P2G spread into the walls.
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        self.0.apply(&OpContext::new(&s.classes, &s.tensors), &mut s.vel);
        s.saved.clone_from(&s.vel);
        Ok(())
    }
}

/// Step 5: gravity, m/s².
pub struct Gravity(pub [f64; 3]);
impl Stage for Gravity {
    fn name(&self) -> &'static str {
        "gravity"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        forces::gravity(&mut s.vel, s.dt, self.0);
        Ok(())
    }
}

/// Step 5: radial acceleration towards a point (§5.2.1), sampled once
/// ([`forces::SampledAcceleration`] of [`forces::radial_field`]).
pub struct Radial(pub forces::SampledAcceleration);
impl Stage for Radial {
    fn name(&self) -> &'static str {
        "radial-force"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        self.0.apply(&mut s.vel, s.dt);
        Ok(())
    }
}

/// The push on the top of the body (§5.1.4, newtons per face) as a pressure boundary
/// condition: just before the projection (after the surface condition, as the solve's own
/// Dirichlet values would be), the T-gradient of `force / h²` held in the empty cells above
/// the body's top surface is subtracted ([`forces::top_pressure`]).
pub struct TopPush {
    pub force: f64,
    pub projection: tflip_projection::StencilProjection,
    /// The gradient kernel's tables, built on the first step (they depend on the method and
    /// the cell size only).
    pub tables: Option<std::sync::Arc<tflip_ops::gradient::KernelTables>>,
}
impl Stage for TopPush {
    fn name(&self) -> &'static str {
        "top-push"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        let scale = s.dt / s.rho;
        let p: Vec<f64> = forces::top_pressure(&s.classes, self.force).into_iter().map(|v| v * scale).collect();
        let method = self.projection.method;
        let tables =
            self.tables.get_or_insert_with(|| std::sync::Arc::new(tflip_ops::gradient::KernelTables::new(method, s.classes.dims.h)));
        let kernel = tflip_ops::gradient::GradientKernel::with_tables(method, &OpContext::new(&s.classes, &s.tensors), tables.clone());
        self.projection.apply_boundary_pressure_with(&kernel, &p, &mut s.vel);
        Ok(())
    }
}

/// Step 5: the emitters' force inside their regions while active, each sampled once.
pub struct EmitterPush(pub Vec<(Emitter, forces::SampledAcceleration)>);
impl EmitterPush {
    pub fn new(emitters: Vec<Emitter>, dims: &tflip_grid::GridDims, layout: tflip_grid::Layout) -> Self {
        EmitterPush(
            emitters
                .into_iter()
                .map(|e| {
                    let a = forces::SampledAcceleration::new(dims, layout, |x| if e.contains(x) { e.acceleration } else { [0.0; 3] });
                    (e, a)
                })
                .collect(),
        )
    }
}
impl Stage for EmitterPush {
    fn name(&self) -> &'static str {
        "emitter-force"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        for (_, a) in self.0.iter().filter(|(e, _)| e.active(s.time)) {
            a.apply(&mut s.vel, s.dt);
        }
        Ok(())
    }
}

/// Step 5: the face method's η rule (eqs. 3.18–3.19).
pub struct FaceSurface(pub EtaOtherwise);
impl Stage for FaceSurface {
    fn name(&self) -> &'static str {
        "surface-eta"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        let ctx = OpContext::new(&s.classes, &s.tensors);
        surface::face_eta_rule(&ctx, &mut s.vel, self.0);
        Ok(())
    }
}

/// Step 5: the face + edge method's tensor rule (eq. 4.14).
pub struct TensorSurface;
impl Stage for TensorSurface {
    fn name(&self) -> &'static str {
        "surface-tensor"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        let ctx = OpContext::new(&s.classes, &s.tensors);
        surface::tensor_boundary_rule(&ctx, &mut s.vel);
        Ok(())
    }
}

/// Steps 6–8: assemble, solve, project. With `warm_start` each pressure solve starts from
/// the previous step's pressure. Afterwards the solids are put back at rest
/// ([`tflip_projection::SolidRest`]: the forces also accelerated the samples inside
/// them, which the projection leaves alone).
pub struct Project {
    pub backend: Box<dyn ProjectionBackend>,
    pub solid_rest: tflip_projection::SolidRest,
    pub solver: Box<dyn LinearSolver>,
    pub warm_start: bool,
}
impl Stage for Project {
    fn name(&self) -> &'static str {
        "projection"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        let settings = ProjectionSettings { dt: s.dt, rho: s.rho };
        let guess = if self.warm_start { s.projection.as_ref().map(|r| r.cell_p.as_slice()) } else { None };
        let r = self
            .backend
            .project_from(&s.classes, &s.tensors, &mut s.vel, settings, self.solver.as_ref(), guess)
            .map_err(|source| SimError::Projection { step: s.step, source })?;
        self.solid_rest.apply(&OpContext::new(&s.classes, &s.tensors), &mut s.vel);
        s.projection = Some(r);
        Ok(())
    }
}

/// Step 9: FLIP/PIC blend.
pub struct GridToParticles {
    pub alpha: f64,
}
impl Stage for GridToParticles {
    fn name(&self) -> &'static str {
        "g2p"
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        grid_to_particles(&mut s.particles, &s.vel, &s.saved, self.alpha);
        Ok(())
    }
}

/// Step 10: RK3 advection, with the tensor deflection when `deflection` is set. The Courant
/// number of the step on the projected grid ([`crate::cfl::courant`]) is recorded; with
/// `max_courant` (the adaptive step's CFL number) a step that would exceed it is advected in
/// the fewest equal sub-steps that do not.
pub struct Advect {
    pub deflection: Option<Deflection>,
    /// Use the general deflection code even where the tensors are the identity.
    pub general: bool,
    pub max_courant: Option<f64>,
}
impl Stage for Advect {
    fn name(&self) -> &'static str {
        if self.deflection.is_some() {
            "advect-tensor"
        } else {
            "advect"
        }
    }
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError> {
        let h = s.solids.dims.h;
        let u = grid_speed_bound(&s.vel);
        let d = self.deflection.as_ref().map_or(0.0, Deflection::gain_bound);
        let mut n: u32 = 1;
        if let Some(c) = self.max_courant {
            while courant(s.dt / n as f64, u, d, h) > c && n < MAX_SUBSTEPS {
                n += 1;
            }
        }
        let dt = if n == 1 { s.dt } else { s.dt / n as f64 };
        for _ in 0..n {
            advect(&mut s.particles, &s.vel, &s.solids, dt, self.deflection.as_ref(), self.general);
        }
        s.courant = courant(dt, u, d, h);
        s.advection_substeps = n;
        s.bins = None;
        Ok(())
    }
}

/// Most advection sub-steps of one step (a state needing more is far past any prediction;
/// the recorded Courant number then says so).
pub const MAX_SUBSTEPS: u32 = 1000;
