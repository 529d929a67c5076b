//! The scene file schema (what a TOML scene may say) and its validated form.
use crate::SceneError;
use serde::Deserialize;
use tflip_grid::{Tensor, TensorError};
use tflip_linsolve::{SolverKind, SolverParams};
use tflip_ops::Method;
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
    /// Fixed time step, s.
    pub dt: f64,
    /// Frames per second of output (30 in the thesis).
    #[serde(default = "thirty")]
    pub fps: f64,
    /// Number of frames (600 = 20 s in the thesis).
    pub frames: usize,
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
    pub method: String,
    #[serde(default = "bicgstab")]
    pub solver: String,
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
    pub eta_otherwise: Option<String>,
    /// Deflection `T u − u` in the advection (eq. 3.20).
    #[serde(default)]
    pub tensor_advection: bool,
    pub radial: Option<RadialSection>,
    /// Force per face on the top fluid cells, N (§5.1.4).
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
    Uniform { tensor: TensorSpec, #[serde(default)] region: Option<String> },
    Box { min: [i64; 3], max: [i64; 3], tensor: TensorSpec, #[serde(default)] region: Option<String> },
    Layer { axis: String, index: i64, tensor: TensorSpec, #[serde(default)] region: Option<String> },
    /// §5.1.3, eq. 5.1: planar tensors (λ1 = λ2 = 1, λ3) on the paraboloid, e3 = its normal.
    Paraboloid { lambda3: f64 },
    /// §5.2.2: linear tensors around the vertical axis through `centre` (cells), e1 tangent,
    /// e2 radial, e3 = z, for `k_min ≤ k ≤ k_max`.
    Circular { centre: [f64; 2], k_min: i64, k_max: i64, eigenvalues: [f64; 3], #[serde(default)] region: Option<String> },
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
fn thirty() -> f64 {
    30.0
}
fn twenty() -> usize {
    20
}
fn alpha() -> f64 {
    0.05
}
fn bicgstab() -> String {
    "bicgstab-ilu0".into()
}
fn tol() -> f64 {
    1e-10
}
fn iters() -> usize {
    2000
}

/// A region restriction of a tensor rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Region {
    All,
    /// `j ≤ i` (§5.2.3, §5.3).
    JLeI,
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
    pub size: [usize; 3],
    pub h: f64,
    pub walls: bool,
    pub dt: f64,
    pub fps: f64,
    pub frames: usize,
    pub particles_per_cell: usize,
    pub seed: u64,
    pub density: f64,
    pub alpha: f64,
    pub blocks: Vec<CellBox>,
    pub solids: Vec<CellBox>,
    pub method: Method,
    pub solver: SolverKind,
    pub solver_params: SolverParams,
    /// `projection.warm_start`: solves start from the previous step's pressure.
    pub warm_start: bool,
    pub gravity: Option<[f64; 3]>,
    pub surface_condition: bool,
    pub eta_otherwise: EtaOtherwise,
    pub tensor_advection: bool,
    pub radial: Option<RadialSection>,
    pub top_push: Option<f64>,
    pub emitters: Vec<EmitterSection>,
    pub rules: Vec<Rule>,
}

impl Scene {
    /// Steps per output frame: `round(1 / (fps dt))`, at least 1 (docs/deviations.md S6).
    pub fn steps_per_frame(&self) -> usize {
        ((1.0 / (self.fps * self.dt)).round() as usize).max(1)
    }
    /// Cells in the initial fluid blocks (without solids), times particles per cell.
    pub fn initial_particles(&self) -> usize {
        crate::build::initial_fluid_cells(self).len() * self.particles_per_cell
    }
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
    fn tensor(&self, key: &str, t: &TensorSpec) -> Result<Tensor, SceneError> {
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
    fn region(&self, key: &str, r: &Option<String>) -> Result<Region, SceneError> {
        match r.as_deref() {
            None | Some("all") => Ok(Region::All),
            Some("j<=i") => Ok(Region::JLeI),
            Some(o) => Err(self.err(key, format!("unknown region '{o}' (expected \"all\" or \"j<=i\")"))),
        }
    }
}

impl SceneFile {
    /// Check every value and build the typed [`Scene`].
    pub fn validate(self, file: &str) -> Result<Scene, SceneError> {
        let v = V { file };
        let n = self.grid.size;
        if n.iter().any(|&s| s < 3) {
            return Err(v.err("grid.size", format!("expected at least 3 cells per axis, got {n:?}")));
        }
        let h = v.positive("grid.h", self.grid.h)?;
        let dt = v.positive("time.dt", self.time.dt)?;
        let fps = v.positive("time.fps", self.time.fps)?;
        if self.time.frames == 0 {
            return Err(v.err("time.frames", "expected at least 1 frame"));
        }
        if self.fluid.particles_per_cell == 0 {
            return Err(v.err("fluid.particles_per_cell", "expected at least 1"));
        }
        let density = v.positive("fluid.density", self.fluid.density)?;
        if !(0.0..=1.0).contains(&self.fluid.alpha) {
            return Err(v.err("fluid.alpha", format!("expected a PIC fraction in [0, 1], got {}", self.fluid.alpha)));
        }
        for (i, b) in self.fluid.blocks.iter().enumerate() {
            v.cell_box(&format!("fluid.blocks[{i}]"), b, n)?;
        }
        for (i, b) in self.solids.iter().enumerate() {
            v.cell_box(&format!("solids[{i}]"), b, n)?;
        }
        let method: Method = self.projection.method.parse().map_err(|e: String| v.err("projection.method", e))?;
        let solver: SolverKind = self.projection.solver.parse().map_err(|e: String| v.err("projection.solver", e))?;
        let tolerance = v.positive("projection.tolerance", self.projection.tolerance)?;
        if self.projection.max_iterations == 0 {
            return Err(v.err("projection.max_iterations", "expected at least 1"));
        }
        let fx = &self.effects;
        let gravity = fx.gravity.map(|g| v.finite3("effects.gravity", g)).transpose()?;
        let eta_otherwise = match fx.eta_otherwise.as_deref() {
            None | Some("unchanged") => EtaOtherwise::Unchanged,
            Some("zero") => EtaOtherwise::Zero,
            Some(o) => return Err(v.err("effects.eta_otherwise", format!("expected \"unchanged\" or \"zero\", got '{o}'"))),
        };
        if fx.eta_otherwise.is_some() && !matches!(method, Method::Face(_)) {
            return Err(v.err("effects.eta_otherwise", format!("only the face method's η rule has this choice, method is {method}")));
        }
        if let Some(r) = &fx.radial {
            v.finite3("effects.radial.centre", r.centre)?;
            v.positive("effects.radial.strength", r.strength)?;
        }
        if let Some(f) = fx.top_push {
            v.positive("effects.top_push", f)?;
        }
        for (i, e) in self.emitters.iter().enumerate() {
            let k = format!("emitters[{i}]");
            v.cell_box(&format!("{k}.region"), &e.region, n)?;
            v.positive(&format!("{k}.rate"), e.rate)?;
            if !(e.start >= 0.0 && e.end > e.start) {
                return Err(v.err(format!("{k}.end"), format!("expected 0 ≤ start < end, got start {} end {}", e.start, e.end)));
            }
            v.finite3(&format!("{k}.velocity"), e.velocity)?;
            v.finite3(&format!("{k}.force"), e.force)?;
        }
        let mut rules = Vec::new();
        for (i, r) in self.tensors.iter().enumerate() {
            let k = format!("tensors[{i}]");
            rules.push(match r {
                TensorRule::Uniform { tensor, region } => Rule::Box {
                    min: [0; 3],
                    max: n.map(|s| s as i64),
                    tensor: v.tensor(&format!("{k}.tensor"), tensor)?,
                    region: v.region(&format!("{k}.region"), region)?,
                },
                TensorRule::Box { min, max, tensor, region } => {
                    v.cell_box(&k, &CellBox { min: *min, max: *max }, n)?;
                    Rule::Box {
                        min: *min,
                        max: *max,
                        tensor: v.tensor(&format!("{k}.tensor"), tensor)?,
                        region: v.region(&format!("{k}.region"), region)?,
                    }
                }
                TensorRule::Layer { axis, index, tensor, region } => {
                    let a = match axis.as_str() {
                        "x" => 0,
                        "y" => 1,
                        "z" => 2,
                        o => return Err(v.err(format!("{k}.axis"), format!("expected \"x\", \"y\" or \"z\", got '{o}'"))),
                    };
                    if *index < 0 || *index >= n[a] as i64 {
                        return Err(v.err(format!("{k}.index"), format!("expected 0 ≤ index < {}, got {index}", n[a])));
                    }
                    let mut min = [0; 3];
                    let mut max = n.map(|s| s as i64);
                    min[a] = *index;
                    max[a] = *index + 1;
                    Rule::Box {
                        min,
                        max,
                        tensor: v.tensor(&format!("{k}.tensor"), tensor)?,
                        region: v.region(&format!("{k}.region"), region)?,
                    }
                }
                TensorRule::Paraboloid { lambda3 } => {
                    v.positive(&format!("{k}.lambda3"), *lambda3)?;
                    Rule::Paraboloid { lambda3: *lambda3 }
                }
                TensorRule::Circular { centre, k_min, k_max, eigenvalues, region } => {
                    if k_min > k_max || *k_min < 0 || *k_max >= n[2] as i64 {
                        return Err(v.err(format!("{k}.k_min"), format!("expected 0 ≤ k_min ≤ k_max < {}", n[2])));
                    }
                    Tensor::from_eigen(*eigenvalues, [1.0, 0.0, 0.0].into(), [0.0, 1.0, 0.0].into())
                        .map_err(|e| v.err(format!("{k}.eigenvalues"), e.to_string()))?;
                    Rule::Circular {
                        centre: *centre,
                        k_min: *k_min,
                        k_max: *k_max,
                        eigenvalues: *eigenvalues,
                        region: v.region(&format!("{k}.region"), region)?,
                    }
                }
                TensorRule::Tubes { k_min, k_max, background, count, radius, angle_min, angle_max, seed } => {
                    if k_min > k_max || *k_min < 0 || *k_max >= n[2] as i64 {
                        return Err(v.err(format!("{k}.k_min"), format!("expected 0 ≤ k_min ≤ k_max < {}", n[2])));
                    }
                    v.positive(&format!("{k}.radius"), *radius)?;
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
        Ok(Scene {
            file: file.to_string(),
            name: self.name,
            description: self.description,
            size: n,
            h,
            walls: self.grid.walls,
            dt,
            fps,
            frames: self.time.frames,
            particles_per_cell: self.fluid.particles_per_cell,
            seed: self.fluid.seed,
            density,
            alpha: self.fluid.alpha,
            blocks: self.fluid.blocks,
            solids: self.solids,
            method,
            solver,
            solver_params: SolverParams { rel_tol: tolerance, max_iters: self.projection.max_iterations },
            warm_start: self.projection.warm_start,
            gravity,
            surface_condition: fx.surface_condition,
            eta_otherwise,
            tensor_advection: fx.tensor_advection,
            radial: fx.radial.clone(),
            top_push: fx.top_push,
            emitters: self.emitters,
            rules,
        })
    }
}

impl Scene {
    /// The same scene on a grid `factor` times finer or coarser: sizes, boxes, layer
    /// indices, circular-field centres and k ranges, tube ranges and radii and the radial
    /// centre scale with it (rounded to cells); the paraboloid is defined by the grid
    /// already. Δt is kept (the sweep varies resolution at fixed Δt).
    pub fn scaled(&self, factor: f64) -> Scene {
        let si = |v: i64| (v as f64 * factor).round() as i64;
        let s3 = |v: [i64; 3]| v.map(si);
        let sbox = |b: &CellBox| {
            let mut n = CellBox { min: s3(b.min), max: s3(b.max) };
            for d in 0..3 {
                n.max[d] = n.max[d].max(n.min[d] + 1);
            }
            n
        };
        let mut s = self.clone();
        s.size = self.size.map(|v| ((v as f64 * factor).round() as usize).max(3));
        s.blocks = self.blocks.iter().map(sbox).collect();
        s.solids = self.solids.iter().map(sbox).collect();
        for e in s.emitters.iter_mut() {
            e.region = sbox(&e.region);
            e.rate *= factor.powi(3);
        }
        if let Some(r) = s.radial.as_mut() {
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
                    k_max: si(*k_max).max(si(*k_min)),
                    eigenvalues: *eigenvalues,
                    region: *region,
                },
                Rule::Tubes { k_min, k_max, background, count, radius, angles, seed } => Rule::Tubes {
                    k_min: si(*k_min),
                    k_max: si(*k_max),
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
