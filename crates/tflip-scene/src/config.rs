//! The scene file schema (what a TOML scene may say) and its validated form.
use crate::SceneError;
use serde::Deserialize;
use tflip_grid::{Tensor, TensorError};
use tflip_linsolve::{SolverKind, SolverParams};
use tflip_ops::Method;
use tflip_sim::advection::Reading;
use tflip_sim::surface::EtaOtherwise;

/// Cell index range `[min, max)` per axis.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CellBox {
    pub min: [i64; 3],
    pub max: [i64; 3],
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub grid: GridSection,
    pub time: TimeSection,
    pub fluid: FluidSection,
    pub projection: ProjectionSection,
    #[serde(default)]
    pub effects: EffectsSection,
    #[serde(default)]
    pub solids: Vec<CellBox>,
    #[serde(default)]
    pub emitters: Vec<EmitterSection>,
    #[serde(default)]
    pub tensors: Vec<TensorRule>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSection {
    /// Cells per axis.
    pub size: [usize; 3],
    /// Cell side, m.
    #[serde(default = "one")]
    pub h: f64,
    /// Mark the outermost layer of cells solid (the domain walls).
    #[serde(default = "yes")]
    pub walls: bool,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSection {
    /// Fixed time step, s (with `adaptive`, the largest step).
    pub dt: f64,
    /// Frames per second of output (30 in the thesis).
    #[serde(default = "thirty")]
    pub fps: f64,
    /// Number of frames (600 = 20 s in the thesis).
    pub frames: usize,
    /// Choose each step's Δt from the anisotropic CFL bound (docs/deviations.md S18).
    #[serde(default)]
    pub adaptive: bool,
    /// Courant number of the adaptive step: cells a particle may cross per advection step.
    pub cfl: Option<f64>,
    /// Smallest adaptive step, s; a state that needs less stops the run with an error.
    pub dt_min: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSection {
    #[serde(default = "twenty")]
    pub particles_per_cell: usize,
    #[serde(default = "one_u64")]
    pub seed: u64,
    /// kg/m³.
    #[serde(default = "one")]
    pub density: f64,
    /// PIC fraction α of eq. 2.50.
    #[serde(default = "alpha")]
    pub alpha: f64,
    /// Initial fluid blocks (cells).
    #[serde(default)]
    pub blocks: Vec<CellBox>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProjectionSection {
    /// face-edge, faces-only, face, face-literal or isotropic.
    pub method: Method,
    #[serde(default = "bicgstab")]
    pub solver: SolverKind,
    #[serde(default = "tol")]
    pub tolerance: f64,
    #[serde(default = "iters")]
    pub max_iterations: usize,
    /// Start each pressure solve from the previous step's pressure.
    #[serde(default = "yes")]
    pub warm_start: bool,
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EffectsSection {
    /// m/s²; absent = no gravity.
    pub gravity: Option<[f64; 3]>,
    /// Apply the method's fluid–empty surface condition (η rule or T u).
    #[serde(default)]
    pub surface_condition: bool,
    /// Face method, u·n ≤ 0: "unchanged" (default) or "zero" (literal).
    pub eta_otherwise: Option<EtaOtherwise>,
    /// Deflection `T u − u` in the advection (eq. 3.20).
    #[serde(default)]
    pub tensor_advection: bool,
    /// "acceleration" (default: the particle velocity takes the deflection too, as §2.6 and
    /// §5.1.2 describe) or "path" (eq. 3.20 as printed, the stage velocities only):
    /// docs/deviations.md S16.
    pub tensor_advection_reading: Option<Reading>,
    pub radial: Option<RadialSection>,
    /// Push on the top surface of the body, newtons per face: a pressure F / h² above it
    /// (§5.1.4, docs/deviations.md S4).
    pub top_push: Option<f64>,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RadialSection {
    /// Centre, in cell units (cell (i,j,k) spans [i, i+1)).
    pub centre: [f64; 3],
    /// m/s² towards the centre.
    pub strength: f64,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmitterSection {
    pub region: CellBox,
    /// Particles per second.
    pub rate: f64,
    #[serde(default)]
    pub start: f64,
    pub end: f64,
    #[serde(default)]
    pub velocity: [f64; 3],
    /// Force per cell inside the region while active, N.
    #[serde(default)]
    pub force: [f64; 3],
}

/// A tensor: eigen-decomposition or isotropic gain.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TensorSpec {
    pub eigenvalues: Option<[f64; 3]>,
    pub e1: Option<[f64; 3]>,
    pub e2: Option<[f64; 3]>,
    pub isotropic: Option<f64>,
}

/// One rule of the tensor field; rules apply in order, later ones overwrite.
#[derive(Clone, Debug, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TensorRule {
    Uniform {
        tensor: TensorSpec,
        #[serde(default)]
        region: Region,
    },
    Box {
        min: [i64; 3],
        max: [i64; 3],
        tensor: TensorSpec,
        #[serde(default)]
        region: Region,
    },
    Layer {
        axis: LayerAxis,
        index: i64,
        tensor: TensorSpec,
        #[serde(default)]
        region: Region,
    },
    /// §5.1.3, eq. 5.1: planar tensors (λ1 = λ2 = 1, λ3) on the paraboloid, e3 = its normal.
    Paraboloid { lambda3: f64 },
    /// §5.2.2: linear tensors around the vertical axis through `centre` (cells), e1 tangent,
    /// e2 radial, e3 = z, for `k_min ≤ k ≤ k_max`.
    Circular {
        centre: [f64; 2],
        k_min: i64,
        k_max: i64,
        eigenvalues: [f64; 3],
        #[serde(default)]
        region: Region,
    },
    /// §5.1.4: isotropic `background` for `k_min ≤ k ≤ k_max`, crossed by `count` straight
    /// tubes of isotropic 1 with `radius` (cells), polar angles in [angle_min, angle_max]
    /// degrees from z, placed by `seed`.
    Tubes { k_min: i64, k_max: i64, background: f64, count: usize, radius: f64, angle_min: f64, angle_max: f64, seed: u64 },
}

fn one() -> f64 {
    1.0
}
fn one_u64() -> u64 {
    1
}
fn yes() -> bool {
    true
}
/// The adaptive step's Courant number when the scene gives none: a particle crosses at most
/// one cell per advection step.
pub const DEFAULT_CFL: f64 = 1.0;

fn thirty() -> f64 {
    30.0
}
fn twenty() -> usize {
    20
}
fn alpha() -> f64 {
    0.05
}
fn bicgstab() -> SolverKind {
    SolverKind::BicgstabMilu0
}
fn tol() -> f64 {
    1e-10
}
fn iters() -> usize {
    2000
}

/// A region restriction of a tensor rule: `"all"` (the default) or `"j<=i"`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
pub enum Region {
    #[default]
    #[serde(rename = "all")]
    All,
    /// `j ≤ i` (§5.2.3, §5.3).
    #[serde(rename = "j<=i")]
    JLeI,
}

/// The axis a `layer` rule is normal to: `"x"`, `"y"` or `"z"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LayerAxis {
    X,
    Y,
    Z,
}

/// A validated tensor rule.
#[derive(Clone, Debug)]
pub enum Rule {
    Box { min: [i64; 3], max: [i64; 3], tensor: Tensor, region: Region },
    Paraboloid { lambda3: f64 },
    Circular { centre: [f64; 2], k_min: i64, k_max: i64, eigenvalues: [f64; 3], region: Region },
    Tubes { k_min: i64, k_max: i64, background: Tensor, count: usize, radius: f64, angles: [f64; 2], seed: u64 },
}

/// A validated scene: everything a run needs, in typed form.
#[derive(Clone, Debug)]
pub struct Scene {
    pub file: String,
    pub name: String,
    pub description: String,
    pub grid: GridConfig,
    pub time: TimeConfig,
    pub fluid: FluidConfig,
    pub solids: Vec<CellBox>,
    pub projection: ProjectionConfig,
    pub effects: EffectsConfig,
    pub emitters: Vec<EmitterSection>,
    pub rules: Vec<Rule>,
}

/// `[grid]`, validated.
#[derive(Clone, Debug)]
pub struct GridConfig {
    pub size: [usize; 3],
    /// Cell size, m.
    pub h: f64,
    pub walls: bool,
}

/// `[time]`, validated.
#[derive(Clone, Debug)]
pub struct TimeConfig {
    /// Step, s (the largest step when `adaptive` is set).
    pub dt: f64,
    /// Frames per second of the output clock.
    pub fps: f64,
    pub frames: usize,
    /// The adaptive step, when the scene asks for it.
    pub adaptive: Option<AdaptiveStep>,
}

/// `time.adaptive = true`: every step's Δt from the CFL bound, frames still on the clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdaptiveStep {
    /// Courant number (cells per advection step).
    pub cfl: f64,
    /// Smallest step, s.
    pub dt_min: f64,
}

/// `[fluid]`, validated.
#[derive(Clone, Debug)]
pub struct FluidConfig {
    pub particles_per_cell: usize,
    pub seed: u64,
    /// kg/m³.
    pub density: f64,
    /// PIC fraction of the FLIP/PIC blend.
    pub alpha: f64,
    pub blocks: Vec<CellBox>,
}

/// `[projection]`, validated.
#[derive(Clone, Debug)]
pub struct ProjectionConfig {
    pub method: Method,
    pub solver: SolverKind,
    pub solver_params: SolverParams,
    /// Solves start from the previous step's pressure.
    pub warm_start: bool,
}

/// `[effects]`, validated: what the step runs besides the projection.
#[derive(Clone, Debug)]
pub struct EffectsConfig {
    pub gravity: Option<[f64; 3]>,
    pub surface_condition: bool,
    pub eta_otherwise: EtaOtherwise,
    pub tensor_advection: bool,
    pub tensor_advection_reading: Reading,
    pub radial: Option<RadialSection>,
    pub top_push: Option<f64>,
}

impl Scene {
    /// Frames are on the output clock (docs/deviations.md S6): frame `n` is written after the
    /// first step whose end time reaches `n / fps`, i.e. after step `⌈n / (fps Δt)⌉` (at
    /// least `n`, so every frame has a step when Δt exceeds the frame interval).
    pub fn frame_step(&self, n: usize) -> u64 {
        let exact = n as f64 / (self.time.fps * self.time.dt);
        // A relative slack of 1e-9 absorbs the rounding of n / (fps Δt) (3 / 0.3 = 10.000…02).
        ((exact * (1.0 - 1e-9)).ceil() as u64).max(n as u64)
    }
    /// Whether frame `n` is complete after `step` steps ending at `time` s. With a fixed Δt,
    /// after step [`Self::frame_step`]; with the adaptive step, once the clock reaches
    /// `n / fps` (the adaptive step lands every frame exactly on it:
    /// `tflip_sim::cfl::AdaptiveClock`).
    pub fn frame_reached(&self, n: usize, step: u64, time: f64) -> bool {
        match self.time.adaptive {
            None => step >= self.frame_step(n),
            Some(_) => time >= tflip_sim::cfl::frame_time(n as u64, self.time.fps),
        }
    }
    /// The most steps any frame takes: `⌈1 / (fps Δt)⌉`, at least 1 (with the adaptive
    /// step, the most at its largest Δt).
    pub fn steps_per_frame(&self) -> usize {
        ((1.0 / (self.time.fps * self.time.dt) * (1.0 - 1e-9)).ceil() as usize).max(1)
    }
    /// What a run of `frames` frames needs (overflow-safe; nothing is allocated).
    pub fn resources(&self, frames: usize) -> Resources {
        let cells = self.grid.size.iter().map(|&v| v as u128).product::<u128>();
        let ppc = self.fluid.particles_per_cell as u128;
        let blocks: u128 =
            self.fluid.blocks.iter().map(|b| (0..3).map(|d| (b.max[d] - b.min[d]).max(0) as u128).product::<u128>() * ppc).sum();
        let steps = self.frame_step(frames) as u128;
        let t_run = steps as f64 * self.time.dt;
        let emitted: f64 = self.emitters.iter().map(|e| ((e.end.min(t_run) - e.start).max(0.0) * e.rate).ceil() + 1.0).sum();
        let emitted = if emitted.is_finite() && emitted < 1e30 { emitted as u128 } else { u128::MAX / 4 };
        let particles = blocks.saturating_add(emitted);
        let bytes = cells
            .saturating_mul(limits::BYTES_PER_CELL as u128)
            .saturating_add(particles.saturating_mul(limits::BYTES_PER_PARTICLE as u128));
        let c = |v: u128| v.min(u64::MAX as u128) as u64;
        Resources { cells: c(cells), particles: c(particles), steps: c(steps), bytes: c(bytes) }
    }

    /// Refuse a run of `frames` frames that needs more steps than [`limits::TOTAL_STEPS`] or
    /// more memory than [`memory_limit`] (the estimate and the limit are in the error).
    pub fn check_run(&self, frames: usize) -> Result<Resources, SceneError> {
        let v = V { file: &self.file };
        if frames == 0 || frames > limits::FRAMES {
            return Err(v.err("time.frames", format!("expected 1 to {} frames, got {frames}", limits::FRAMES)));
        }
        let r = self.resources(frames);
        if r.steps > limits::TOTAL_STEPS {
            return Err(v.err(
                "time.frames",
                format!(
                    "{frames} frames of up to {} steps are {} steps; expected at most {}",
                    self.steps_per_frame(),
                    r.steps,
                    limits::TOTAL_STEPS
                ),
            ));
        }
        let limit = memory_limit();
        if r.bytes > limit {
            let cell_bytes = r.cells as u128 * limits::BYTES_PER_CELL as u128;
            let key = if cell_bytes * 2 >= r.bytes as u128 {
                "grid.size"
            } else if self.emitters.is_empty() {
                "fluid.particles_per_cell"
            } else {
                "emitters"
            };
            return Err(v.err(
                key,
                format!(
                    "the run needs about {:.3e} bytes ({} cells × {} B + up to {} particles × {} B), this machine has {:.3e} available",
                    r.bytes as f64,
                    r.cells,
                    limits::BYTES_PER_CELL,
                    r.particles,
                    limits::BYTES_PER_PARTICLE,
                    limit as f64
                ),
            ));
        }
        Ok(r)
    }

    /// Cells in the initial fluid blocks (without solids), times particles per cell.
    pub fn initial_particles(&self) -> usize {
        crate::build::initial_fluid_cells(self).len() * self.fluid.particles_per_cell
    }
}

/// The ranges a scene must fall in. Every bound is stated in the error that enforces it;
/// they keep runs finite, their numbers representable and their memory known before anything
/// is allocated (README "Limits every scene must respect").
pub mod limits {
    /// Cell side, m.
    pub const H: (f64, f64) = (1e-6, 1e3);
    /// Time step, s.
    pub const DT: (f64, f64) = (1e-9, 10.0);
    /// Courant number of the adaptive step.
    pub const CFL: (f64, f64) = (1e-3, 10.0);
    /// Output frames per second.
    pub const FPS: (f64, f64) = (1e-3, 1e4);
    /// kg/m³.
    pub const DENSITY: (f64, f64) = (1e-6, 1e9);
    /// Largest magnitude of an acceleration component, m/s²: gravity, the radial force, and
    /// the accelerations that the top push and emitter forces (N) come to, F / (ρ h³).
    pub const ACCELERATION: f64 = 1e5;
    /// Largest emitter velocity component, m/s.
    pub const SPEED: f64 = 1e4;
    /// Tensor eigenvalues and gains.
    pub const EIGENVALUE: (f64, f64) = (1e-12, 1e12);
    /// Positions given in cells (radial and circular centres), largest magnitude.
    pub const COORDINATE: f64 = 1e6;
    pub const CELLS_PER_AXIS: usize = 1 << 16;
    pub const PARTICLES_PER_CELL: usize = 1000;
    /// Particles per second of one emitter.
    pub const EMITTER_RATE: f64 = 1e9;
    pub const TUBES: usize = 10_000;
    pub const FRAMES: usize = 1_000_000;
    pub const STEPS_PER_FRAME: usize = 100_000;
    pub const TOTAL_STEPS: u64 = 100_000_000;
    pub const MAX_ITERATIONS: usize = 1_000_000;
    /// The memory model of a run: bytes per grid cell (cell classes, tensor, deflection,
    /// velocities and their FLIP copy, transfer accumulators, and the pressure system with its
    /// preconditioner and Krylov vectors as if every cell were fluid) and per particle
    /// (position, velocity, sort buffers and keys).
    pub const BYTES_PER_CELL: u64 = 1536;
    pub const BYTES_PER_PARTICLE: u64 = 128;
    /// Name of the scene: one path component (it names the output folder).
    pub const NAME_CHARS: usize = 100;
}

/// Memory this machine can give a run, bytes: `TFLIP_MEMORY_LIMIT` if set, else
/// `MemAvailable` of /proc/meminfo, else 8 GiB.
pub fn memory_limit() -> u64 {
    if let Some(v) = std::env::var("TFLIP_MEMORY_LIMIT").ok().and_then(|v| v.trim().parse().ok()) {
        return v;
    }
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            m.lines().find_map(|l| l.strip_prefix("MemAvailable:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        })
        .map(|kb| kb * 1024)
        .unwrap_or(8 << 30)
}

/// What a run of a scene needs, estimated before anything is allocated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resources {
    pub cells: u64,
    /// Upper bound: initial blocks (ignoring solids) plus everything the emitters can insert
    /// during the run.
    pub particles: u64,
    pub steps: u64,
    pub bytes: u64,
}

struct V<'a> {
    file: &'a str,
}

impl V<'_> {
    fn err(&self, key: impl Into<String>, message: impl Into<String>) -> SceneError {
        SceneError { file: self.file.to_string(), key: key.into(), message: message.into() }
    }
    fn positive(&self, key: &str, v: f64) -> Result<f64, SceneError> {
        if v > 0.0 && v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(key, format!("expected a positive finite number, got {v}")))
        }
    }
    fn finite3(&self, key: &str, v: [f64; 3]) -> Result<[f64; 3], SceneError> {
        if v.iter().all(|x| x.is_finite()) {
            Ok(v)
        } else {
            Err(self.err(key, format!("expected finite numbers, got {v:?}")))
        }
    }
    fn range(&self, key: &str, v: f64, (lo, hi): (f64, f64), unit: &str) -> Result<f64, SceneError> {
        if v >= lo && v <= hi {
            Ok(v)
        } else {
            Err(self.err(key, format!("expected a number in [{lo:e}, {hi:e}]{unit}, got {v}")))
        }
    }
    /// Every component finite with magnitude at most `max`.
    fn bounded<const N: usize>(&self, key: &str, v: [f64; N], max: f64, unit: &str) -> Result<[f64; N], SceneError> {
        if v.iter().all(|x| x.abs() <= max) {
            Ok(v)
        } else {
            Err(self.err(key, format!("expected finite components of magnitude at most {max:e}{unit}, got {v:?}")))
        }
    }
    fn count(&self, key: &str, v: usize, lo: usize, hi: usize) -> Result<usize, SceneError> {
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(key, format!("expected {lo} to {hi}, got {v}")))
        }
    }
    fn cell_box(&self, key: &str, b: &CellBox, n: [usize; 3]) -> Result<(), SceneError> {
        for d in 0..3 {
            if b.min[d] < 0 || b.max[d] > n[d] as i64 || b.min[d] >= b.max[d] {
                return Err(self.err(
                    key,
                    format!(
                        "expected 0 ≤ min < max ≤ size on every axis (cells, max exclusive), got min {:?} max {:?} for grid {:?}",
                        b.min, b.max, n
                    ),
                ));
            }
        }
        Ok(())
    }
    fn eigenvalues(&self, key: &str, l: &[f64]) -> Result<(), SceneError> {
        let (lo, hi) = limits::EIGENVALUE;
        match l.iter().position(|&x| !(x >= lo && x <= hi)) {
            None => Ok(()),
            Some(i) => Err(self.err(key, format!("eigenvalue {i} is {}: eigenvalues (gains) must be positive, in [{lo:e}, {hi:e}]", l[i]))),
        }
    }
    fn tensor(&self, key: &str, t: &TensorSpec) -> Result<Tensor, SceneError> {
        if let Some(g) = t.isotropic {
            self.eigenvalues(key, &[g])?;
        }
        if let Some(l) = t.eigenvalues {
            self.eigenvalues(key, &l)?;
        }
        let e = |e: TensorError| self.err(key, e.to_string());
        match (t.isotropic, t.eigenvalues) {
            (Some(g), None) if t.e1.is_none() && t.e2.is_none() => Tensor::isotropic(g).map_err(e),
            (None, Some(l)) => {
                let e1 = t.e1.unwrap_or([1.0, 0.0, 0.0]);
                let e2 = t.e2.unwrap_or([0.0, 1.0, 0.0]);
                Tensor::from_eigen(l, e1.into(), e2.into()).map_err(e)
            }
            _ => Err(self.err(key, "expected either `isotropic = g` or `eigenvalues = [l1, l2, l3]` (with optional e1, e2)")),
        }
    }
}

impl SceneFile {
    /// Check every value and build the typed [`Scene`].
    pub fn validate(self, file: &str) -> Result<Scene, SceneError> {
        let v = V { file };
        let name = &self.name;
        let one_component = !name.is_empty()
            && name.chars().count() <= limits::NAME_CHARS
            && !name.starts_with('.')
            && name.chars().all(|c| c.is_alphanumeric() || matches!(c, '-' | '_' | '.' | '+'));
        if !one_component {
            return Err(v.err(
                "name",
                format!(
                    "expected 1 to {} letters, digits, '-', '_', '+' or '.', not starting with '.' (it names the output folder), got {name:?}",
                    limits::NAME_CHARS
                ),
            ));
        }
        let n = self.grid.size;
        if n.iter().any(|&s| !(3..=limits::CELLS_PER_AXIS).contains(&s)) {
            return Err(v.err("grid.size", format!("expected 3 to {} cells per axis, got {n:?}", limits::CELLS_PER_AXIS)));
        }
        let h = v.range("grid.h", self.grid.h, limits::H, " m")?;
        let dt = v.range("time.dt", self.time.dt, limits::DT, " s")?;
        let fps = v.range("time.fps", self.time.fps, limits::FPS, " frames/s")?;
        v.count("time.frames", self.time.frames, 1, limits::FRAMES)?;
        let spf = 1.0 / (fps * dt);
        if spf.round() > limits::STEPS_PER_FRAME as f64 {
            return Err(v.err(
                "time.dt",
                format!("1 / (fps dt) = {spf:.3e} steps per frame; expected at most {} (a larger dt or fps)", limits::STEPS_PER_FRAME),
            ));
        }
        let adaptive = match (self.time.adaptive, self.time.cfl, self.time.dt_min) {
            (false, None, None) => None,
            (false, cfl, _) => {
                let key = if cfl.is_some() { "time.cfl" } else { "time.dt_min" };
                return Err(v.err(key, "time.cfl and time.dt_min need time.adaptive = true"));
            }
            (true, cfl, dt_min) => {
                let cfl = v.range("time.cfl", cfl.unwrap_or(DEFAULT_CFL), limits::CFL, " cells per step")?;
                // The smallest step keeps a frame at most STEPS_PER_FRAME steps long.
                let floor = 1.0 / (fps * limits::STEPS_PER_FRAME as f64);
                let dt_min = v.range("time.dt_min", dt_min.unwrap_or((dt / 1000.0).max(floor)), (floor.max(limits::DT.0), dt), " s")?;
                Some(AdaptiveStep { cfl, dt_min })
            }
        };
        v.count("fluid.particles_per_cell", self.fluid.particles_per_cell, 1, limits::PARTICLES_PER_CELL)?;
        let density = v.range("fluid.density", self.fluid.density, limits::DENSITY, " kg/m³")?;
        if !(0.0..=1.0).contains(&self.fluid.alpha) {
            return Err(v.err("fluid.alpha", format!("expected a PIC fraction in [0, 1], got {}", self.fluid.alpha)));
        }
        // Newtons per cell or face become m/s² through the mass of a cell.
        let cell_mass = density * h.powi(3);
        for (i, b) in self.fluid.blocks.iter().enumerate() {
            v.cell_box(&format!("fluid.blocks[{i}]"), b, n)?;
        }
        for (i, b) in self.solids.iter().enumerate() {
            v.cell_box(&format!("solids[{i}]"), b, n)?;
        }
        let (method, solver) = (self.projection.method, self.projection.solver);
        let tolerance = v.positive("projection.tolerance", self.projection.tolerance)?;
        if tolerance >= 1.0 {
            return Err(v.err("projection.tolerance", format!("expected a relative tolerance below 1, got {tolerance}")));
        }
        v.count("projection.max_iterations", self.projection.max_iterations, 1, limits::MAX_ITERATIONS)?;
        let fx = &self.effects;
        let gravity = fx.gravity.map(|g| v.bounded("effects.gravity", g, limits::ACCELERATION, " m/s²")).transpose()?;
        let eta_otherwise = fx.eta_otherwise.unwrap_or(EtaOtherwise::Unchanged);
        // The acceleration reading by default: it reproduces more of chapter 5's described
        // behaviours than the printed one (docs/deviations.md S16, `tflip behaviours`).
        let tensor_advection_reading = fx.tensor_advection_reading.unwrap_or(Reading::Acceleration);
        if fx.tensor_advection_reading.is_some() && !fx.tensor_advection {
            return Err(v.err("effects.tensor_advection_reading", "only meaningful with effects.tensor_advection = true"));
        }
        if fx.eta_otherwise.is_some() && !matches!(method, Method::Face(_)) {
            return Err(v.err("effects.eta_otherwise", format!("only the face method's η rule has this choice, method is {method}")));
        }
        if let Some(r) = &fx.radial {
            v.bounded("effects.radial.centre", r.centre, limits::COORDINATE, " cells")?;
            v.positive("effects.radial.strength", r.strength)?;
            v.bounded("effects.radial.strength", [r.strength], limits::ACCELERATION, " m/s²")?;
        }
        if let Some(f) = fx.top_push {
            v.positive("effects.top_push", f)?;
            v.bounded("effects.top_push", [f / cell_mass], limits::ACCELERATION, " m/s² (force / (density h³))")?;
        }
        for (i, e) in self.emitters.iter().enumerate() {
            let k = format!("emitters[{i}]");
            v.cell_box(&format!("{k}.region"), &e.region, n)?;
            v.range(&format!("{k}.rate"), e.rate, (f64::MIN_POSITIVE, limits::EMITTER_RATE), " particles/s")?;
            if !(e.start >= 0.0 && e.end > e.start && e.start.is_finite()) {
                return Err(v.err(format!("{k}.end"), format!("expected 0 ≤ start < end, got start {} end {}", e.start, e.end)));
            }
            v.bounded(&format!("{k}.velocity"), e.velocity, limits::SPEED, " m/s")?;
            v.finite3(&format!("{k}.force"), e.force)?;
            v.bounded(&format!("{k}.force"), e.force.map(|f| f / cell_mass), limits::ACCELERATION, " m/s² (force / (density h³))")?;
        }
        let mut rules = Vec::new();
        for (i, r) in self.tensors.iter().enumerate() {
            let k = format!("tensors[{i}]");
            rules.push(match r {
                TensorRule::Uniform { tensor, region } => {
                    Rule::Box { min: [0; 3], max: n.map(|s| s as i64), tensor: v.tensor(&format!("{k}.tensor"), tensor)?, region: *region }
                }
                TensorRule::Box { min, max, tensor, region } => {
                    v.cell_box(&k, &CellBox { min: *min, max: *max }, n)?;
                    Rule::Box { min: *min, max: *max, tensor: v.tensor(&format!("{k}.tensor"), tensor)?, region: *region }
                }
                TensorRule::Layer { axis, index, tensor, region } => {
                    let a = *axis as usize;
                    if *index < 0 || *index >= n[a] as i64 {
                        return Err(v.err(format!("{k}.index"), format!("expected 0 ≤ index < {}, got {index}", n[a])));
                    }
                    let mut min = [0; 3];
                    let mut max = n.map(|s| s as i64);
                    min[a] = *index;
                    max[a] = *index + 1;
                    Rule::Box { min, max, tensor: v.tensor(&format!("{k}.tensor"), tensor)?, region: *region }
                }
                TensorRule::Paraboloid { lambda3 } => {
                    v.eigenvalues(&format!("{k}.lambda3"), &[*lambda3])?;
                    Rule::Paraboloid { lambda3: *lambda3 }
                }
                TensorRule::Circular { centre, k_min, k_max, eigenvalues, region } => {
                    if k_min > k_max || *k_min < 0 || *k_max >= n[2] as i64 {
                        return Err(v.err(format!("{k}.k_min"), format!("expected 0 ≤ k_min ≤ k_max < {}", n[2])));
                    }
                    v.bounded(&format!("{k}.centre"), *centre, limits::COORDINATE, " cells")?;
                    v.eigenvalues(&format!("{k}.eigenvalues"), eigenvalues)?;
                    Tensor::from_eigen(*eigenvalues, [1.0, 0.0, 0.0].into(), [0.0, 1.0, 0.0].into())
                        .map_err(|e| v.err(format!("{k}.eigenvalues"), e.to_string()))?;
                    Rule::Circular { centre: *centre, k_min: *k_min, k_max: *k_max, eigenvalues: *eigenvalues, region: *region }
                }
                TensorRule::Tubes { k_min, k_max, background, count, radius, angle_min, angle_max, seed } => {
                    if k_min > k_max || *k_min < 0 || *k_max >= n[2] as i64 {
                        return Err(v.err(format!("{k}.k_min"), format!("expected 0 ≤ k_min ≤ k_max < {}", n[2])));
                    }
                    v.range(&format!("{k}.radius"), *radius, (f64::MIN_POSITIVE, limits::COORDINATE), " cells")?;
                    v.count(&format!("{k}.count"), *count, 0, limits::TUBES)?;
                    v.eigenvalues(&format!("{k}.background"), &[*background])?;
                    if !(0.0 <= *angle_min && angle_min <= angle_max && *angle_max < 90.0) {
                        return Err(v.err(format!("{k}.angle_min"), "expected 0 ≤ angle_min ≤ angle_max < 90 (degrees)"));
                    }
                    Rule::Tubes {
                        k_min: *k_min,
                        k_max: *k_max,
                        background: Tensor::isotropic(*background).map_err(|e| v.err(format!("{k}.background"), e.to_string()))?,
                        count: *count,
                        radius: *radius,
                        angles: [*angle_min, *angle_max],
                        seed: *seed,
                    }
                }
            });
        }
        if self.fluid.blocks.is_empty() && self.emitters.is_empty() {
            return Err(v.err("fluid.blocks", "the scene has no fluid: give fluid.blocks or an emitter"));
        }
        let scene = Scene {
            file: file.to_string(),
            name: self.name,
            description: self.description,
            grid: GridConfig { size: n, h, walls: self.grid.walls },
            time: TimeConfig { dt, fps, frames: self.time.frames, adaptive },
            fluid: FluidConfig {
                particles_per_cell: self.fluid.particles_per_cell,
                seed: self.fluid.seed,
                density,
                alpha: self.fluid.alpha,
                blocks: self.fluid.blocks,
            },
            solids: self.solids,
            projection: ProjectionConfig {
                method,
                solver,
                solver_params: SolverParams { rel_tol: tolerance, max_iters: self.projection.max_iterations },
                warm_start: self.projection.warm_start,
            },
            effects: EffectsConfig {
                gravity,
                surface_condition: fx.surface_condition,
                eta_otherwise,
                tensor_advection: fx.tensor_advection,
                tensor_advection_reading,
                radial: fx.radial.clone(),
                top_push: fx.top_push,
            },
            emitters: self.emitters,
            rules,
        };
        scene.check_run(scene.time.frames)?;
        Ok(scene)
    }
}

impl Scene {
    /// The same scene on a grid `factor` times finer or coarser: sizes, boxes, layer
    /// indices, circular-field centres and k ranges (inclusive ranges as the cells they
    /// cover), tube ranges and radii and the radial
    /// centre scale with it (rounded to cells); the paraboloid is defined by the grid
    /// already. Δt is kept (the sweep varies resolution at fixed Δt).
    pub fn scaled(&self, factor: f64) -> Scene {
        let si = |v: i64| (v as f64 * factor).round() as i64;
        // An inclusive range k_min..=k_max covers cells [k_min, k_max + 1): scale that.
        let last = |lo: i64, hi: i64| (si(hi + 1) - 1).max(si(lo));
        let s3 = |v: [i64; 3]| v.map(si);
        let sbox = |b: &CellBox| {
            let mut n = CellBox { min: s3(b.min), max: s3(b.max) };
            for d in 0..3 {
                n.max[d] = n.max[d].max(n.min[d] + 1);
            }
            n
        };
        let mut s = self.clone();
        s.grid.size = self.grid.size.map(|v| ((v as f64 * factor).round() as usize).max(3));
        s.fluid.blocks = self.fluid.blocks.iter().map(sbox).collect();
        s.solids = self.solids.iter().map(sbox).collect();
        for e in s.emitters.iter_mut() {
            e.region = sbox(&e.region);
            e.rate *= factor.powi(3);
        }
        if let Some(r) = s.effects.radial.as_mut() {
            r.centre = r.centre.map(|v| v * factor);
        }
        s.rules = self
            .rules
            .iter()
            .map(|r| match r {
                Rule::Box { min, max, tensor, region } => {
                    let b = sbox(&CellBox { min: *min, max: *max });
                    Rule::Box { min: b.min, max: b.max, tensor: *tensor, region: *region }
                }
                Rule::Circular { centre, k_min, k_max, eigenvalues, region } => Rule::Circular {
                    centre: centre.map(|v| v * factor),
                    k_min: si(*k_min),
                    k_max: last(*k_min, *k_max),
                    eigenvalues: *eigenvalues,
                    region: *region,
                },
                Rule::Tubes { k_min, k_max, background, count, radius, angles, seed } => Rule::Tubes {
                    k_min: si(*k_min),
                    k_max: last(*k_min, *k_max),
                    background: *background,
                    count: *count,
                    radius: radius * factor,
                    angles: *angles,
                    seed: *seed,
                },
                Rule::Paraboloid { .. } => r.clone(),
            })
            .collect();
        s
    }
}
