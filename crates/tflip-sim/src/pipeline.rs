//! Simulation state, the stage trait, and the pipeline that runs and times the stages.
use crate::particles::{CellBins, Particles};
use serde::Serialize;
use std::fmt;
use std::time::Instant;
use tflip_grid::{CellClass, CellClasses, StaggeredVelocity, TensorField};
use tflip_projection::ProjectionReport;

/// Everything a step reads and writes (a clone continues bit for bit as the original: the
/// stages keep no physics between steps, as checkpoints rely on).
#[derive(Clone)]
pub struct SimState {
    /// Static solids (walls, obstacles); the rest is reclassified every step.
    pub solids: CellClasses,
    /// Current cell classes.
    pub classes: CellClasses,
    /// The static tensor field.
    pub tensors: TensorField,
    pub particles: Particles,
    /// Cell bins of `particles` while they are sorted and unmoved (set by the sort stage,
    /// cleared by every stage that moves or adds particles).
    pub bins: Option<CellBins>,
    /// Grid velocity (faces, and edges for the face + edge method).
    pub vel: StaggeredVelocity,
    /// Copy saved after P2G, for the FLIP update.
    pub saved: StaggeredVelocity,
    /// Time step, s; density, kg/m³.
    pub dt: f64,
    pub rho: f64,
    /// Mass of one particle, kg (ρ h³ / particles per cell).
    pub particle_mass: f64,
    pub step: u64,
    pub time: f64,
    /// End time of the current step when the adaptive step set it (`crate::stages::TimeStep`);
    /// without it a step ends at `step · dt`.
    pub step_end: Option<f64>,
    /// The last advection's Courant number ([`crate::cfl::courant`] on the projected grid,
    /// per advection sub-step) and its number of sub-steps.
    pub courant: f64,
    pub advection_substeps: u32,
    /// The last projection's report.
    pub projection: Option<ProjectionReport>,
    /// The velocity points the method stores.
    pub layout: tflip_grid::Layout,
}

impl SimState {
    pub fn new(
        solids: CellClasses,
        tensors: TensorField,
        particles: Particles,
        dt: f64,
        rho: f64,
        particles_per_cell: usize,
        layout: tflip_grid::Layout,
    ) -> Self {
        let dims = solids.dims;
        let classes = crate::particles::classify(&solids, &particles);
        SimState {
            classes,
            tensors,
            particles,
            bins: None,
            vel: StaggeredVelocity::zeros(dims, layout),
            saved: StaggeredVelocity::zeros(dims, layout),
            dt,
            rho,
            particle_mass: rho * dims.h.powi(3) / particles_per_cell.max(1) as f64,
            step: 0,
            time: 0.0,
            step_end: None,
            courant: 0.0,
            advection_substeps: 0,
            projection: None,
            layout,
            solids,
        }
    }
    pub fn fluid_cells(&self) -> usize {
        self.classes.count(CellClass::Fluid)
    }
}

/// Why a step failed.
#[derive(Clone, Debug, PartialEq)]
pub enum SimError {
    /// The projection failed; the typed error (a failed solve, bad settings) is the source.
    Projection {
        step: u64,
        source: tflip_projection::ProjectionError,
    },
    NonFinite {
        step: u64,
        what: &'static str,
    },
    /// The adaptive step would have to be shorter than `time.dt_min`.
    TimeStep {
        step: u64,
        source: crate::cfl::StepTooSmall,
    },
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Projection { step, source } => write!(f, "step {step}: projection failed: {source}"),
            SimError::NonFinite { step, what } => write!(f, "step {step}: non-finite {what}"),
            SimError::TimeStep { step, source: e } => write!(
                f,
                "step {step}: the CFL bound needs dt = {:.3e} s at a particle speed of {:.3e} m/s, below time.dt_min = {:.3e} s",
                e.needed, e.speed, e.dt_min
            ),
        }
    }
}
impl std::error::Error for SimError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            SimError::Projection { source, .. } => Some(source),
            SimError::NonFinite { .. } | SimError::TimeStep { .. } => None,
        }
    }
}

/// One stage of the step.
pub trait Stage: Send {
    fn name(&self) -> &'static str;
    fn run(&mut self, s: &mut SimState) -> Result<(), SimError>;
}

/// Accumulated time and call count of one stage.
#[derive(Clone, Debug, Default, Serialize)]
pub struct StageTiming {
    pub name: &'static str,
    pub calls: u64,
    pub seconds: f64,
}

/// Per-step numbers (one CSV row: `tflip-io::csv` writes the fields in this order, named
/// as serde names them).
#[derive(Clone, Debug, Default, Serialize)]
pub struct StepMetrics {
    pub step: u64,
    #[serde(rename = "time_s")]
    pub time: f64,
    pub particles: usize,
    pub fluid_cells: usize,
    pub div_before_max: f64,
    pub div_before_sum: f64,
    pub div_max: f64,
    pub div_sum: f64,
    pub solver_iterations: usize,
    pub solver_residual: f64,
    #[serde(rename = "kinetic_energy_j")]
    pub kinetic_energy: f64,
    /// This step's Δt, s.
    #[serde(rename = "dt_s")]
    pub dt: f64,
    /// Courant number of its advection (per sub-step) and the sub-steps it took.
    pub courant: f64,
    pub advection_substeps: u32,
    /// Seconds per stage this step, in pipeline order (columns `t_<stage>_s`).
    pub stage_seconds: Vec<f64>,
}

/// The stages a scene enables, built once, run in order every step.
pub struct Pipeline {
    stages: Vec<Box<dyn Stage>>,
    timings: Vec<StageTiming>,
}

impl Pipeline {
    pub fn new(stages: Vec<Box<dyn Stage>>) -> Self {
        let timings = stages.iter().map(|s| StageTiming { name: s.name(), ..Default::default() }).collect();
        Pipeline { stages, timings }
    }
    pub fn stage_names(&self) -> Vec<&'static str> {
        self.stages.iter().map(|s| s.name()).collect()
    }
    pub fn timings(&self) -> &[StageTiming] {
        &self.timings
    }
    /// Run the stages of the next step that come before the stage named `stop` (which is not
    /// run), leaving the state as that stage would see it. The step is not completed: use
    /// this only to inspect a state (e.g. export the system a projection would solve).
    pub fn run_until(&mut self, s: &mut SimState, stop: &str) -> Result<(), SimError> {
        for stage in self.stages.iter_mut().take_while(|st| st.name() != stop) {
            stage.run(s)?;
        }
        Ok(())
    }
    /// Run one step.
    pub fn step(&mut self, s: &mut SimState) -> Result<StepMetrics, SimError> {
        let mut secs = Vec::with_capacity(self.stages.len());
        for (stage, t) in self.stages.iter_mut().zip(self.timings.iter_mut()) {
            let t0 = Instant::now();
            stage.run(s)?;
            let dt = t0.elapsed().as_secs_f64();
            t.calls += 1;
            t.seconds += dt;
            secs.push(dt);
        }
        s.step += 1;
        s.time = s.step_end.take().unwrap_or(s.step as f64 * s.dt);
        let Some(kinetic_energy) = s.particles.finite_kinetic_energy(s.particle_mass) else {
            return Err(SimError::NonFinite { step: s.step, what: "particle position or velocity" });
        };
        if !kinetic_energy.is_finite() {
            return Err(SimError::NonFinite { step: s.step, what: "kinetic energy" });
        }
        let r = s.projection.as_ref();
        Ok(StepMetrics {
            step: s.step,
            time: s.time,
            dt: s.dt,
            courant: s.courant,
            advection_substeps: s.advection_substeps,
            particles: s.particles.len(),
            fluid_cells: s.fluid_cells(),
            div_before_max: r.map_or(0.0, |r| r.div_before.max_abs),
            div_before_sum: r.map_or(0.0, |r| r.div_before.sum_abs),
            div_max: r.map_or(0.0, |r| r.div_after.max_abs),
            div_sum: r.map_or(0.0, |r| r.div_after.sum_abs),
            solver_iterations: r.map_or(0, |r| r.solve.iterations),
            solver_residual: r.map_or(0.0, |r| r.solve.rel_residual),
            kinetic_energy,
            stage_seconds: secs,
        })
    }
}
