//! From a validated scene to a simulation: state and the pipeline of enabled stages.
use crate::config::{CellBox, Scene};
use crate::fields::build_tensor_field;
use tflip_grid::{Cell, CellClass, CellClasses, GridDims};
use tflip_ops::Method;
use tflip_sim::advection::Deflection;
use tflip_sim::cfl::AdaptiveClock;
use tflip_sim::emitter::Emitter;
use tflip_sim::particles::Particles;
use tflip_sim::stages::*;
use tflip_sim::{Pipeline, SimState, Stage};

/// A ready-to-run simulation.
pub struct Simulation {
    pub scene: Scene,
    pub state: SimState,
    pub pipeline: Pipeline,
}

fn inside(b: &CellBox, c: Cell) -> bool {
    (0..3).all(|d| c[d] >= b.min[d] && c[d] < b.max[d])
}

/// Static solids: walls (if enabled) and the `solids` boxes.
pub fn solid_cells(scene: &Scene) -> CellClasses {
    let dims = GridDims::new(scene.grid.size, scene.grid.h);
    let mut c =
        if scene.grid.walls { CellClasses::closed_box(dims, CellClass::Empty) } else { CellClasses::filled(dims, CellClass::Empty) };
    for cell in dims.cells().collect::<Vec<_>>() {
        if scene.solids.iter().any(|b| inside(b, cell)) {
            c.set(cell, CellClass::Solid);
        }
    }
    c
}

/// Cells of the initial fluid blocks that are not solid, in index order.
pub fn initial_fluid_cells(scene: &Scene) -> Vec<Cell> {
    let solids = solid_cells(scene);
    let dims = solids.dims;
    dims.cells().filter(|c| !solids.is_solid(*c) && scene.fluid.blocks.iter().any(|b| inside(b, *c))).collect()
}

/// Build the state and the stage list. Only enabled effects become stages.
pub fn build(scene: Scene) -> Simulation {
    let solver = scene.projection.solver.build(scene.projection.solver_params);
    build_with_solver(scene, solver)
}

/// [`build`] with a given pressure solver instead of the scene's.
pub fn build_with_solver(scene: Scene, solver: Box<dyn tflip_linsolve::LinearSolver>) -> Simulation {
    let solids = solid_cells(&scene);
    let dims = solids.dims;
    let tensors = build_tensor_field(&scene);
    let mut particles = Particles::default();
    particles.seed_cells(&dims, &initial_fluid_cells(&scene), scene.fluid.particles_per_cell, scene.fluid.seed, [0.0; 3]);
    let method = scene.projection.method;
    let state =
        SimState::new(solids, tensors, particles, scene.time.dt, scene.fluid.density, scene.fluid.particles_per_cell, method.layout());
    let emitters: Vec<Emitter> = scene
        .emitters
        .iter()
        .enumerate()
        .map(|(i, e)| Emitter {
            min: e.region.min.map(|v| v as f64 * scene.grid.h),
            max: e.region.max.map(|v| v as f64 * scene.grid.h),
            rate: e.rate,
            start: e.start,
            end: e.end,
            velocity: e.velocity,
            acceleration: e.force.map(|f| f / (scene.fluid.density * scene.grid.h.powi(3))),
            seed: scene.fluid.seed.wrapping_add(1000 + i as u64),
        })
        .collect();
    let deflection = scene.effects.tensor_advection.then(|| {
        let mut d = Deflection::new(&state.tensors, &state.solids);
        d.reading = scene.effects.tensor_advection_reading;
        d
    });
    let mut stages: Vec<Box<dyn Stage>> = Vec::new();
    if let Some(a) = scene.time.adaptive {
        stages.push(Box::new(TimeStep(AdaptiveClock {
            fps: scene.time.fps,
            dt_max: scene.time.dt,
            dt_min: a.dt_min,
            cfl: a.cfl,
            deflection: deflection.as_ref().map_or(0.0, Deflection::gain_bound),
            acceleration: largest_acceleration(&scene, &emitters),
            h: scene.grid.h,
        })));
    }
    if !emitters.is_empty() {
        stages.push(Box::new(Emit(emitters.clone())));
    }
    stages.push(Box::new(SortParticles::default()));
    stages.push(Box::new(ParticlesToGrid));
    stages.push(Box::new(Classify));
    let solid_rest = || tflip_projection::SolidRest::new(method, &state.solids);
    stages.push(Box::new(SaveGrid(solid_rest())));
    if let Some(g) = scene.effects.gravity {
        stages.push(Box::new(Gravity(g)));
    }
    if let Some(r) = &scene.effects.radial {
        let field = tflip_sim::forces::radial_field(r.centre.map(|v| v * scene.grid.h), r.strength);
        stages.push(Box::new(Radial(tflip_sim::forces::SampledAcceleration::new(&state.solids.dims, state.layout, field))));
    }
    if emitters.iter().any(|e| e.acceleration != [0.0; 3]) {
        stages.push(Box::new(EmitterPush::new(emitters, &state.solids.dims, state.layout)));
    }
    if scene.effects.surface_condition {
        match method {
            Method::Face(_) => stages.push(Box::new(FaceSurface(scene.effects.eta_otherwise))),
            // Eq. 4.14, the chapter-4 rule, for every chapter-4 style method.
            _ => stages.push(Box::new(TensorSurface)),
        }
    }
    if let Some(force) = scene.effects.top_push {
        stages.push(Box::new(TopPush { force, projection: tflip_projection::StencilProjection { method }, tables: None }));
    }
    stages.push(Box::new(Project {
        backend: tflip_projection::backend(method),
        solid_rest: solid_rest(),
        solver,
        warm_start: scene.projection.warm_start,
    }));
    stages.push(Box::new(GridToParticles { alpha: scene.fluid.alpha }));
    let max_courant = scene.time.adaptive.map(|a| a.cfl);
    stages.push(Box::new(Advect { deflection, general: false, max_courant }));
    Simulation { scene, state, pipeline: Pipeline::new(stages) }
}

/// `A` of the adaptive step's prediction: the largest acceleration the scene applies, m/s²
/// (gravity, plus the radial force's strength and the largest emitter force, which can act
/// at the same point).
fn largest_acceleration(scene: &Scene, emitters: &[Emitter]) -> f64 {
    let norm = |a: [f64; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    scene.effects.gravity.map_or(0.0, norm)
        + scene.effects.radial.as_ref().map_or(0.0, |r| r.strength.abs())
        + emitters.iter().map(|e| norm(e.acceleration)).fold(0.0, f64::max)
}
