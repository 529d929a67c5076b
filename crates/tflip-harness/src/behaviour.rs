//! Chapter 5's described behaviours, each made a number, a verdict and the frame where it
//! happens, from runs of the published scenes at their published settings (the window run
//! is stated in each row). `tflip behaviours` prints the table; `tflip audit --behaviours`
//! appends it to the claims audit.
//!
//! Positions are measured in cells (`x / h`), frames on the 1/30 s clock of `tflip run`, so
//! a row's frame is the frame `tflip render` draws for it.
use crate::audit::Verdict;
use crate::runner;
use crate::HarnessError;
use std::path::Path;
pub use tflip_sim::advection::Reading;
use tflip_sim::particles::{cell_index_of, cell_of, Particles};
use tflip_sim::SimState;

/// One measured statement of chapter 5.
#[derive(Clone, Debug)]
pub struct Behaviour {
    /// Section and scene.
    pub section: &'static str,
    /// What the thesis says (with its line in the seed file).
    pub claim: &'static str,
    pub measured: String,
    /// Where it happens (`None`: never within the window).
    pub frame: Option<usize>,
    pub verdict: Verdict,
    /// The run it comes from.
    pub window: String,
    /// The `tflip render` call that shows it (on the folder of `tflip run SCENE --frames N`).
    pub picture: String,
}

/// An axis-aligned box in cell units, `min ≤ x < max`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellBox {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl CellBox {
    pub fn contains(&self, c: [f64; 3]) -> bool {
        (0..3).all(|a| c[a] >= self.min[a] && c[a] < self.max[a])
    }
}

/// A particle's position in cells.
fn cells(x: &[f64; 3], h: f64) -> [f64; 3] {
    x.map(|c| c / h)
}

/// Particles inside `b`.
pub fn count_in(p: &Particles, h: f64, b: &CellBox) -> usize {
    p.x.iter().filter(|x| b.contains(cells(x, h))).count()
}

/// The lowest particle's height in cells (`+∞` without particles).
pub fn lowest(p: &Particles, h: f64) -> f64 {
    p.x.iter().map(|x| x[2] / h).fold(f64::INFINITY, f64::min)
}

/// The first frame of `series` (frame, value) whose value satisfies `pred`.
pub fn first_frame<T: Copy>(series: &[(usize, T)], pred: impl Fn(T) -> bool) -> Option<usize> {
    series.iter().find(|(_, v)| pred(*v)).map(|(f, _)| *f)
}

/// How many of the `n × n` column blocks of the xy-plane hold a particle below height `z`
/// (cells), of `n²`; `dims` are the grid's cells in x and y.
pub fn blocks_with_particles_below(p: &Particles, h: f64, dims: [usize; 2], n: usize, z: f64) -> usize {
    let mut hit = vec![false; n * n];
    for x in &p.x {
        let c = cells(x, h);
        if c[2] < z {
            let bx = ((c[0] / dims[0] as f64 * n as f64) as usize).min(n - 1);
            let by = ((c[1] / dims[1] as f64 * n as f64) as usize).min(n - 1);
            hit[bx + n * by] = true;
        }
    }
    hit.iter().filter(|&&b| b).count()
}

/// Accumulates the spread of flow direction about +y: the root-mean-square angle, in
/// degrees, between (v_x, v_y) and +y over the particles it is given that move in +y.
#[derive(Clone, Copy, Debug, Default)]
pub struct DirectionSpread {
    sum_sq: f64,
    n: usize,
}

impl DirectionSpread {
    pub fn add(&mut self, v: [f64; 3]) {
        if v[1] > 0.0 {
            let a = v[0].atan2(v[1]).to_degrees();
            self.sum_sq += a * a;
            self.n += 1;
        }
    }
    pub fn rms_degrees(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            (self.sum_sq / self.n as f64).sqrt()
        }
    }
    pub fn samples(&self) -> usize {
        self.n
    }
}

/// Kinetic plus potential energy (`m |g| z`, z in metres from the floor), J.
pub fn mechanical_energy(s: &SimState, g: f64) -> f64 {
    let m = s.particle_mass;
    s.particles.x.iter().zip(&s.particles.v).map(|(x, v)| m * (0.5 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) + g * x[2])).sum()
}

/// The largest rise of a series: `max over t of (e(t) − min over s ≤ t of e(s))`, with the
/// frame where the rise ends.
pub fn largest_rise(series: &[(usize, f64)]) -> (f64, Option<usize>) {
    let mut low = f64::INFINITY;
    let mut best = (0.0, None);
    for &(f, e) in series {
        low = low.min(e);
        if e - low > best.0 {
            best = (e - low, Some(f));
        }
    }
    best
}

fn verdict(holds: bool) -> Verdict {
    if holds {
        Verdict::Holds
    } else {
        Verdict::DoesNotHold
    }
}

fn frame_text(f: Option<usize>, window: usize) -> String {
    f.map_or(format!("not within {window} frames"), |f| format!("frame {f}"))
}

/// What the report runs the published scenes with.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Settings {
    /// Replaces each scene's `effects.tensor_advection_reading` (scenes with tensor advection).
    pub reading: Option<Reading>,
}

/// The scene file with the report's settings applied.
fn load(scenes: &Path, file: &str, settings: Settings) -> Result<tflip_scene::Scene, HarnessError> {
    let mut scene = tflip_scene::load(&scenes.join(file))?;
    if let Some(r) = settings.reading {
        if scene.effects.tensor_advection {
            scene.effects.tensor_advection_reading = r;
        }
    }
    Ok(scene)
}

/// Run `frames` frames of `scene` and call `observe` at the end of every frame; `label`
/// names the run in the progress and in errors.
fn observe_scene(
    scene: tflip_scene::Scene,
    label: &str,
    frames: usize,
    progress: &mut dyn FnMut(&str, usize, usize),
    mut observe: impl FnMut(usize, &SimState),
) -> Result<runner::RunSummary, HarnessError> {
    runner::run_observed(scene, frames, |f, s| {
        observe(f, s);
        progress(label, f, frames);
    })
    .map_err(|e| format!("{label}: {e}"))
    .map_err(Into::into)
}

/// [`observe_scene`] on `scenes/<file>` with the report's settings.
fn observe_run(
    scenes: &Path,
    file: &str,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
    observe: impl FnMut(usize, &SimState),
) -> Result<(), HarnessError> {
    observe_scene(load(scenes, file, settings)?, file, frames, progress, observe).map(|_| ())
}

/// 5.1.1, the falling cube (Figure 10): touch, hold, entry into and passage through the
/// planar layer at k = 32.
pub fn cube(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let mut low = vec![];
    observe_run(scenes, "cube.toml", frames, settings, progress, |f, s| low.push((f, lowest(&s.particles, s.classes.dims.h))))?;
    Ok(cube_rows(&low, frames))
}

/// The cube's rows from the lowest particle's height (cells) per frame.
pub fn cube_rows(low: &[(usize, f64)], frames: usize) -> Vec<Behaviour> {
    let window = format!("scenes/cube.toml, published settings, frames 1–{frames}");
    let touch = first_frame(low, |z| z < 33.5);
    let enter = first_frame(low, |z| z < 33.0);
    let through = first_frame(low, |z| z < 32.0);
    let bottom = first_frame(low, |z| z < 1.0);
    let pic = |fr: &str| format!("tflip render out/cube --frames {fr} --slice i=32");
    vec![
        Behaviour {
            section: "5.1.1 cube",
            claim: "the cube is about to touch the planar layer at frame 22 and touches it at frame 23 (l.968)",
            measured: format!(
                "lowest particle within half a cell of the layer's top (z < 33.5 cells) first at {}",
                frame_text(touch, frames)
            ),
            frame: touch,
            verdict: verdict(touch.is_some_and(|f| f.abs_diff(23) <= 2)),
            window: window.clone(),
            picture: pic("22,23"),
        },
        Behaviour {
            section: "5.1.1 cube",
            claim: "the fluid is held above the layer through frame 59; the first particles enter it at frame 62 (l.968)",
            measured: format!(
                "first particle inside the layer (z < 33 cells) at {}; below it (z < 32) at {}",
                frame_text(enter, frames),
                frame_text(through, frames)
            ),
            frame: enter,
            verdict: verdict(enter.is_some_and(|f| f > 59 && f.abs_diff(62) <= 5)),
            window: window.clone(),
            picture: pic("59,62"),
        },
        Behaviour {
            section: "5.1.1 cube",
            claim: "at frame 113 the fluid has not yet touched the bottom of the grid (l.968)",
            measured: format!("first particle in the bottom cell row (z < 1 cell) at {}", frame_text(bottom, frames)),
            frame: bottom,
            verdict: verdict(frames >= 113 && bottom.is_none_or(|f| f > 113)),
            window,
            picture: pic("113"),
        },
    ]
}

/// 5.1.1, the pool (Figure 9): passage through the layer at k = 32, rain-like droplets,
/// the bottom reached near frame 97.
pub fn pool(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let mut low = vec![];
    let mut blocks_84 = None;
    let mut below_84 = 0;
    observe_run(scenes, "pool.toml", frames, settings, progress, |f, s| {
        let h = s.classes.dims.h;
        low.push((f, lowest(&s.particles, h)));
        if f == 84 {
            let d = s.classes.dims;
            blocks_84 = Some(blocks_with_particles_below(&s.particles, h, [d.nx, d.ny], 8, 32.0));
            below_84 = s.particles.x.iter().filter(|x| x[2] / h < 32.0).count();
        }
    })?;
    Ok(pool_rows(&low, blocks_84, below_84, frames))
}

/// The pool's rows from the lowest particle's height (cells) per frame and, at frame 84,
/// the 8 × 8 column blocks holding particles below the layer and their count.
pub fn pool_rows(low: &[(usize, f64)], blocks_84: Option<usize>, below_84: usize, frames: usize) -> Vec<Behaviour> {
    let window = format!("scenes/pool.toml, published settings, frames 1–{frames}");
    let through = first_frame(low, |z| z < 32.0);
    let bottom = first_frame(low, |z| z < 1.0);
    let pic = |fr: &str| format!("tflip render out/pool --frames {fr} --view y");
    vec![
        Behaviour {
            section: "5.1.1 pool",
            claim: "eventually the first particles pass through the planar layer, before the droplets of frame 84 (l.958)",
            measured: format!("first particle below the layer (z < 32 cells) at {}", frame_text(through, frames)),
            frame: through,
            verdict: verdict(through.is_some_and(|f| f <= 84)),
            window: window.clone(),
            picture: pic("84"),
        },
        Behaviour {
            section: "5.1.1 pool",
            claim: "droplets form uniformly distributed below the plane, frame 84 (l.958)",
            measured: match blocks_84 {
                Some(b) => format!("{below_84} particles below the layer; {b} of the 64 (8 × 8) column blocks hold some"),
                None => format!("frame 84 not reached in {frames} frames"),
            },
            frame: blocks_84.map(|_| 84),
            verdict: verdict(blocks_84.is_some_and(|b| b >= 48)),
            window: window.clone(),
            picture: pic("84"),
        },
        Behaviour {
            section: "5.1.1 pool",
            claim: "droplets reach the bottom of the volume at frame 97 (l.958)",
            measured: format!("first particle in the bottom cell row (z < 1 cell) at {}", frame_text(bottom, frames)),
            frame: bottom,
            verdict: verdict(bottom.is_some_and(|f| f.abs_diff(97) <= 10)),
            window,
            picture: pic("97"),
        },
    ]
}

/// The dam's four containers (scenes/dam.toml): interior x range, in cells, and the hole
/// tensor above each, as the scene file places them.
pub const DAM_CONTAINERS: [(&str, [f64; 2]); 4] = [
    ("green (isotropic 1)", [2.0, 12.0]),
    ("cyan (isotropic 6)", [13.0, 23.0]),
    ("yellow (linear 1)", [24.0, 34.0]),
    ("magenta (linear 6)", [35.0, 43.0]),
];
/// Interior y range and height of the containers, cells.
pub const DAM_CONTAINER_Y: [f64; 2] = [21.0, 35.0];
pub const DAM_CONTAINER_HEIGHT: f64 = 6.0;
/// The jets are measured just in front of the wall (which is the cell row j = 14), before the
/// containers.
pub const DAM_JET_Y: [f64; 2] = [15.0, 20.0];

/// 5.1.2, the dam (Figures 11–12): what each hole drains, which container backs are hit
/// first, how narrow the jets are.
pub fn dam(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let container = |c: usize| CellBox {
        min: [DAM_CONTAINERS[c].1[0], DAM_CONTAINER_Y[0], 0.0],
        max: [DAM_CONTAINERS[c].1[1], DAM_CONTAINER_Y[1], DAM_CONTAINER_HEIGHT],
    };
    let back = |c: usize| CellBox {
        min: [DAM_CONTAINERS[c].1[0], DAM_CONTAINER_Y[1] - 1.0, 0.0],
        max: [DAM_CONTAINERS[c].1[1], DAM_CONTAINER_Y[1], DAM_CONTAINER_HEIGHT],
    };
    let jet = |c: usize| CellBox { min: [DAM_CONTAINERS[c].1[0], DAM_JET_Y[0], 0.0], max: [DAM_CONTAINERS[c].1[1], DAM_JET_Y[1], 1e9] };
    let mut collected: Vec<(usize, [usize; 4])> = vec![];
    let mut back_hit = [None; 4];
    let mut spread = [DirectionSpread::default(); 4];
    observe_run(scenes, "dam.toml", frames, settings, progress, |f, s| {
        let h = s.classes.dims.h;
        collected.push((f, [0, 1, 2, 3].map(|c| count_in(&s.particles, h, &container(c)))));
        for (c, hit) in back_hit.iter_mut().enumerate() {
            if hit.is_none() && count_in(&s.particles, h, &back(c)) > 0 {
                *hit = Some(f);
            }
        }
        for (x, v) in s.particles.x.iter().zip(&s.particles.v) {
            for (c, sp) in spread.iter_mut().enumerate() {
                if jet(c).contains(cells(x, h)) {
                    sp.add(*v);
                }
            }
        }
    })?;
    Ok(dam_rows(&collected, back_hit, &spread, frames))
}

/// The dam's rows from the particles per container per frame, the frame each container's
/// back was first hit and the jets' direction spreads.
pub fn dam_rows(
    collected: &[(usize, [usize; 4])],
    back_hit: [Option<usize>; 4],
    spread: &[DirectionSpread; 4],
    frames: usize,
) -> Vec<Behaviour> {
    let window = format!("scenes/dam.toml, published settings, frames 1–{frames}");
    let at = |f: usize| collected.iter().find(|c| c.0 == f).map(|c| c.1);
    let last = collected.last().map(|c| c.1).unwrap_or_default();
    let table = [50, 100, 175]
        .iter()
        .filter_map(|&f| at(f).map(|c| format!("frame {f}: {} / {} / {} / {}", c[0], c[1], c[2], c[3])))
        .collect::<Vec<_>>()
        .join("; ");
    let hits = back_hit.map(|h| h.map_or("—".to_string(), |f| f.to_string()));
    let hit_before = |a: usize, b: usize| match (back_hit[a], back_hit[b]) {
        (Some(x), Some(y)) => x < y,
        (Some(_), None) => true,
        _ => false,
    };
    let sp = spread.map(|s| s.rms_degrees());
    let pic = |fr: &str| format!("tflip render out/dam --frames {fr} --view x");
    vec![
        Behaviour {
            section: "5.1.2 dam",
            claim: "the boosted holes (cyan, magenta) drain more fluid than the unit ones (green, yellow) (l.980)",
            measured: format!(
                "particles in the containers green / cyan / yellow / magenta: {table}; at the end ({frames}): {} / {} / {} / {}",
                last[0], last[1], last[2], last[3]
            ),
            frame: Some(frames.min(175)),
            verdict: verdict(frames >= 175 && at(175).is_some_and(|c| c[1] > c[0] && c[3] > c[2])),
            window: window.clone(),
            picture: pic("50,100,175"),
        },
        Behaviour {
            section: "5.1.2 dam",
            claim: "after 175 frames the backs of the boosted holes' containers have been hit before the others (l.980)",
            measured: format!("first particle at a container's back wall (last cell row before y = 35): {} / {} / {} / {}", hits[0], hits[1], hits[2], hits[3]),
            frame: back_hit.iter().flatten().min().copied(),
            verdict: verdict(hit_before(1, 0) && hit_before(3, 2) && back_hit[1].is_some_and(|f| f <= 175) && back_hit[3].is_some_and(|f| f <= 175)),
            window: window.clone(),
            picture: pic("175"),
        },
        Behaviour {
            section: "5.1.2 dam",
            claim: "the linear holes (yellow, magenta) give jets much more aligned with y than the isotropic ones (l.980, l.987)",
            measured: format!(
                "RMS angle of (v_x, v_y) from +y just past the wall (y in [15, 20) cells), frames 1–{frames}: {:.1}° / {:.1}° / {:.1}° / {:.1}° ({} / {} / {} / {} samples)",
                sp[0],
                sp[1],
                sp[2],
                sp[3],
                spread[0].samples(),
                spread[1].samples(),
                spread[2].samples(),
                spread[3].samples()
            ),
            frame: None,
            verdict: verdict(sp[2] < sp[0] && sp[3] < sp[1]),
            window,
            picture: "tflip render out/dam --frames 100 --view z".into(),
        },
    ]
}

/// One method's run of the 5.3 comparison.
#[derive(Clone, Debug, Default)]
pub struct ComparisonRun {
    pub first_in_field: Option<usize>,
    pub held_at_end: usize,
    pub in_field_at_end: usize,
    pub particles: usize,
    /// Kinetic energy: the first peak (the largest before the fluid settles: the maximum
    /// over the run), the lowest after it, the highest after that, at the end; J and frame.
    pub ke_peak: (f64, usize),
    pub ke_min: (f64, usize),
    pub ke_max_after_min: (f64, usize),
    pub ke_end: f64,
    pub energy_rise: (f64, Option<usize>),
    pub energy_drop: f64,
    pub volume_drift: f64,
    pub steps_div_over_1: usize,
    pub steps: usize,
}

/// Of a (frame, value) series: its maximum, the minimum after it, the maximum after that
/// minimum (value, frame); the first of equal values.
pub fn peak_trough_rebound(series: &[(usize, f64)]) -> ((f64, usize), (f64, usize), (f64, usize)) {
    let pick = |from: usize, better: fn(f64, f64) -> bool| -> (usize, (f64, usize)) {
        let mut best: Option<(usize, (f64, usize))> = None;
        for (i, &(f, v)) in series.iter().enumerate().skip(from) {
            if best.is_none_or(|b| better(v, b.1 .0)) {
                best = Some((i, (v, f)));
            }
        }
        best.unwrap_or((from, (f64::NAN, 0)))
    };
    let (ip, peak) = pick(0, |a, b| a > b);
    let (it, trough) = pick(ip, |a, b| a < b);
    let (_, rebound) = pick(it, |a, b| a > b);
    (peak, trough, rebound)
}

/// The linear field of the 5.3 scenes: `j ≤ i`, `k < 4` (cells).
fn in_linear_field(c: [f64; 3]) -> bool {
    c[2] >= 0.0 && c[2] < 4.0 && c[1].floor() <= c[0].floor()
}

fn comparison_run(
    scenes: &Path,
    file: &str,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<ComparisonRun, HarnessError> {
    let scene = load(scenes, file, settings)?;
    let g = scene.effects.gravity.map_or(0.0, |g| (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt());
    let ppc = scene.fluid.particles_per_cell;
    let mut r = ComparisonRun::default();
    let mut energy = vec![];
    let mut ke = vec![];
    let mut volume0 = None;
    let mut volume_end = 0.0;
    let summary = observe_scene(scene, file, frames, progress, |f, s| {
        let h = s.classes.dims.h;
        let d = s.classes.dims;
        let v = tflip_sim::particles::liquid_volume(&d, &s.particles, ppc);
        volume0.get_or_insert(v);
        volume_end = v;
        if r.first_in_field.is_none() && s.particles.x.iter().any(|x| in_linear_field(cells(x, h))) {
            r.first_in_field = Some(f);
        }
        energy.push((f, mechanical_energy(s, g)));
        ke.push((f, s.particles.kinetic_energy(s.particle_mass)));
        if f == frames {
            // Held (suspended) in the field: in it and above the isotropic side's liquid,
            // whose level is the 90th percentile height of the particles with j > i.
            let mut iso: Vec<f64> =
                s.particles.x.iter().map(|x| cells(x, h)).filter(|c| c[1].floor() > c[0].floor()).map(|c| c[2]).collect();
            iso.sort_by(f64::total_cmp);
            let level = iso.get(iso.len() * 9 / 10).copied().unwrap_or(0.0);
            let field: Vec<[f64; 3]> = s.particles.x.iter().map(|x| cells(x, h)).filter(|c| in_linear_field(*c)).collect();
            r.in_field_at_end = field.len();
            r.held_at_end = field.iter().filter(|c| c[2] > level).count();
            r.particles = s.particles.len();
        }
    })?;
    (r.ke_peak, r.ke_min, r.ke_max_after_min) = peak_trough_rebound(&ke);
    r.ke_end = ke.last().map_or(0.0, |k| k.1);
    r.energy_rise = largest_rise(&energy);
    r.energy_drop = energy.first().map_or(0.0, |e| e.1) - energy.iter().map(|e| e.1).fold(f64::INFINITY, f64::min);
    r.volume_drift = volume0.map_or(0.0, |v0| volume_end / v0 - 1.0);
    r.steps = summary.metrics.len();
    r.steps_div_over_1 = summary.metrics.iter().filter(|m| m.div_max > 1.0).count();
    Ok(r)
}

/// 5.3, both methods over the whole run (Figures 22–25): when the fluid meets the linear
/// field, how much it holds at the end, and the energy and volume of each method.
pub fn comparison(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let face = comparison_run(scenes, "comparison_face.toml", frames, settings, progress)?;
    let edge = comparison_run(scenes, "comparison_face_edge.toml", frames, settings, progress)?;
    Ok(comparison_rows(&face, &edge, frames))
}

/// The 5.3 rows from the two methods' runs.
pub fn comparison_rows(face: &ComparisonRun, edge: &ComparisonRun, frames: usize) -> Vec<Behaviour> {
    let window = format!("scenes/comparison_face{{,_edge}}.toml, published settings, frames 1–{frames}");
    let pic = |fr: &str| format!("tflip render out/comparison_face --frames {fr} --view x (and out/comparison_face_edge)");
    let energy = |r: &ComparisonRun| {
        format!(
            "kinetic energy peaks at {:.0} J (frame {}), falls to {:.0} J (frame {}), climbs back to {:.0} J (frame {}), ends at {:.0} J; largest rise of kinetic + potential energy {:.0} J (frame {}) against {:.0} J lost overall; liquid volume {:+.1} %; max abs(div) > 1 in {} of {} steps",
            r.ke_peak.0,
            r.ke_peak.1,
            r.ke_min.0,
            r.ke_min.1,
            r.ke_max_after_min.0,
            r.ke_max_after_min.1,
            r.ke_end,
            r.energy_rise.0,
            r.energy_rise.1.map_or("—".into(), |f| f.to_string()),
            r.energy_drop,
            100.0 * r.volume_drift,
            r.steps_div_over_1,
            r.steps
        )
    };
    let injects = |r: &ComparisonRun| r.energy_rise.0 > 0.1 * r.energy_drop.max(f64::MIN_POSITIVE);
    vec![
        Behaviour {
            section: "5.3 comparison",
            claim: "the fluid interacts with the linear field from frame 40 (l.1103)",
            measured: format!(
                "first particle in the field (j ≤ i, k < 4): face {}, face + edge {}",
                frame_text(face.first_in_field, frames),
                frame_text(edge.first_in_field, frames)
            ),
            frame: face.first_in_field,
            verdict: verdict([face.first_in_field, edge.first_in_field].iter().all(|f| f.is_some_and(|f| f.abs_diff(40) <= 5))),
            window: window.clone(),
            picture: pic("40"),
        },
        Behaviour {
            section: "5.3 comparison",
            claim: "at frame 599 both methods hold fluid suspended in the linear field, the face method much more (l.1127)",
            measured: format!(
                "particles in the field above the isotropic side's liquid level at frame {frames}: face {}, face + edge {} (in the field at all: {} and {}, of {})",
                face.held_at_end, edge.held_at_end, face.in_field_at_end, edge.in_field_at_end, face.particles
            ),
            frame: Some(frames),
            verdict: verdict(frames >= 599 && edge.held_at_end > 0 && face.held_at_end > edge.held_at_end && face.in_field_at_end > edge.in_field_at_end),
            window: window.clone(),
            picture: pic("599"),
        },
        Behaviour {
            section: "5.3 comparison",
            claim: "(issue 10, not the thesis) energy and volume per method: the face method injects energy (its kinetic + potential energy rises by more than 10 % of what the run loses), the face + edge method does not",
            measured: format!("face: {}. Face + edge: {}", energy(face), energy(edge)),
            frame: face.energy_rise.1,
            verdict: verdict(injects(face) && !injects(edge)),
            window,
            picture: pic("360,600"),
        },
    ]
}

/// Whether the cell under a particle carries a tensor other than the identity.
fn in_field(s: &SimState, x: &[f64; 3]) -> bool {
    cell_index_of(&s.classes.dims, *x).is_some_and(|i| !s.tensors.tensors[i].is_identity())
}

/// 5.1.4, the isotropic field with tubes (Figures 14–15): the fluid enters the unit tubes more
/// easily than the λ = 0.1 field around them and reaches the unit layer at k = 10.
pub fn tubes(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let mut low = vec![];
    let mut density_20 = None;
    observe_run(scenes, "isotropic.toml", frames, settings, progress, |f, s| {
        let h = s.classes.dims.h;
        low.push((f, lowest(&s.particles, h)));
        if f == 20 {
            // Particles per cell in the unit tubes and in the 0.1 field, above the layer k = 10
            // and inside the 21-cell field (k < 21).
            let d = s.classes.dims;
            let (mut tube_cells, mut slow_cells) = (0usize, 0usize);
            for k in 11..21 {
                for j in 0..d.ny as i64 {
                    for i in 0..d.nx as i64 {
                        if s.tensors.tensors[d.index([i, j, k])].is_identity() {
                            tube_cells += 1;
                        } else {
                            slow_cells += 1;
                        }
                    }
                }
            }
            let (mut tube, mut slow) = (0usize, 0usize);
            for x in &s.particles.x {
                let z = x[2] / h;
                if (11.0..21.0).contains(&z) {
                    if in_field(s, x) {
                        slow += 1;
                    } else {
                        tube += 1;
                    }
                }
            }
            density_20 = Some((tube as f64 / tube_cells.max(1) as f64, slow as f64 / slow_cells.max(1) as f64));
        }
    })?;
    Ok(tubes_rows(&low, density_20, frames))
}

/// The tubes' rows from the lowest particle's height per frame and the particles per cell in
/// the tubes and in the slow field at frame 20.
pub fn tubes_rows(low: &[(usize, f64)], density_20: Option<(f64, f64)>, frames: usize) -> Vec<Behaviour> {
    let window = format!("scenes/isotropic.toml, published settings, frames 1–{frames}");
    let layer = first_frame(low, |z| z < 11.0);
    vec![
        Behaviour {
            section: "5.1.4 tubes",
            claim: "λ = 0.1 slows the flow without stopping it, so the fluid enters the unit tubes more easily (frame 20) (l.1028)",
            measured: match density_20 {
                Some((t, sl)) => format!("particles per cell at frame 20, 11 ≤ k < 21: tubes {t:.2}, λ = 0.1 field {sl:.2}"),
                None => format!("frame 20 not reached in {frames} frames"),
            },
            frame: density_20.map(|_| 20),
            verdict: verdict(density_20.is_some_and(|(t, sl)| t > sl && sl > 0.0)),
            window: window.clone(),
            picture: "tflip render out/isotropic --frames 20 --slice j=32".into(),
        },
        Behaviour {
            section: "5.1.4 tubes",
            claim: "under the push the fluid goes deeper and reaches the unit layer at k = 10 at frame 40 (l.1028)",
            measured: format!("first particle in the layer (z < 11 cells) at {}", frame_text(layer, frames)),
            frame: layer,
            verdict: verdict(layer.is_some_and(|f| f.abs_diff(40) <= 5)),
            window,
            picture: "tflip render out/isotropic --frames 40 --slice j=32".into(),
        },
    ]
}

/// Standard deviations of the particle positions along x, y, z (cells).
pub fn spreads(p: &Particles, h: f64) -> [f64; 3] {
    let n = p.x.len().max(1) as f64;
    let mean = [0, 1, 2].map(|a| p.x.iter().map(|x| x[a] / h).sum::<f64>() / n);
    [0, 1, 2].map(|a| (p.x.iter().map(|x| (x[a] / h - mean[a]).powi(2)).sum::<f64>() / n).sqrt())
}

/// λ3 of the 5.2.1 runs: the planar scene's 0.1, two more by replacing its tensor, and the
/// isotropic scene (λ3 = 1).
pub const FLATTENING_LAMBDA3: [f64; 4] = [0.1, 0.3, 0.6, 1.0];

/// The planar scene's rule with another λ3: λ = (1, 1, λ3), e3 = z, in every cell.
fn planar_everywhere(scene: &tflip_scene::Scene, l3: f64) -> Result<tflip_scene::Rule, HarnessError> {
    let t = tflip_grid::Tensor::from_eigen([1.0, 1.0, l3], nalgebra::Vector3::x(), nalgebra::Vector3::y()).map_err(|e| e.to_string())?;
    Ok(tflip_scene::Rule::Box { min: [0; 3], max: scene.grid.size.map(|v| v as i64), tensor: t, region: tflip_scene::Region::All })
}

/// 5.2.1, the radial force in an isotropic and a planar field (Figure 17): the isotropic
/// blob tends to a sphere, the planar one flattens, the more the smaller λ3.
pub fn flattening(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let mut ratio = [f64::NAN; 4];
    for (n, &l3) in FLATTENING_LAMBDA3.iter().enumerate() {
        let file = if l3 == 1.0 { "projection_isotropic.toml" } else { "projection_planar.toml" };
        let mut scene = load(scenes, file, settings)?;
        if l3 != 1.0 && l3 != 0.1 {
            scene.rules = vec![planar_everywhere(&scene, l3)?];
        }
        observe_scene(scene, &format!("{file} (λ3 = {l3})"), frames, progress, |f, s| {
            if f == frames {
                let sd = spreads(&s.particles, s.classes.dims.h);
                ratio[n] = sd[2] / (0.5 * (sd[0] + sd[1]));
            }
        })?;
    }
    Ok(flattening_rows(ratio, frames))
}

/// The 5.2.1 rows from σ_z / mean(σ_x, σ_y) at the last frame for [`FLATTENING_LAMBDA3`].
pub fn flattening_rows(ratio: [f64; 4], frames: usize) -> Vec<Behaviour> {
    let window =
        format!("scenes/projection_{{isotropic,planar}}.toml (planar with λ3 = 0.1, 0.3, 0.6), published settings, frames 1–{frames}");
    let list = ratio.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(" / ");
    vec![
        Behaviour {
            section: "5.2.1 radial force",
            claim: "in the isotropic field the blob tends to a sphere (frame 599); with λ3 = 0.1 the pressure is relieved along the freer directions and it flattens (l.1046)",
            measured: format!("σ_z / mean(σ_x, σ_y) of the particles at frame {frames}: isotropic {:.2}, planar {:.2} (1 for a sphere)", ratio[3], ratio[0]),
            frame: Some(frames),
            verdict: verdict(frames >= 599 && (0.8..=1.25).contains(&ratio[3]) && ratio[0] < 0.8 * ratio[3]),
            window: window.clone(),
            picture: "tflip render out/projection_planar --frames 599 --view x".into(),
        },
        Behaviour {
            section: "5.2.1 radial force",
            claim: "the larger λ3 the rounder the fluid, the smaller the flatter (l.1052)",
            measured: format!("σ_z / mean(σ_x, σ_y) at frame {frames} for λ3 = 0.1 / 0.3 / 0.6 / 1: {list}"),
            frame: Some(frames),
            verdict: verdict(ratio.windows(2).all(|w| w[1] > w[0])),
            window,
            picture: "tflip render out/projection_planar --frames 599 --view x".into(),
        },
    ]
}

/// The mean magnitude of the vorticity of the particle velocity binned to cells (central
/// differences between cells that both hold particles), 1/s; a vortex measure.
pub fn mean_vorticity(p: &Particles, dims: tflip_grid::GridDims) -> f64 {
    let n = dims.num_cells();
    let mut sum = vec![[0.0f64; 3]; n];
    let mut count = vec![0u32; n];
    for (x, v) in p.x.iter().zip(&p.v) {
        if let Some(i) = cell_index_of(&dims, *x) {
            for a in 0..3 {
                sum[i][a] += v[a];
            }
            count[i] += 1;
        }
    }
    let mean = |c: [i64; 3]| dims.try_index(c).filter(|&i| count[i] > 0).map(|i| sum[i].map(|s| s / count[i] as f64));
    // d(component `comp`)/d(axis `a`) at c, when both neighbours along a hold particles.
    let d = |c: [i64; 3], comp: usize, a: usize| {
        let (mut lo, mut hi) = (c, c);
        lo[a] -= 1;
        hi[a] += 1;
        Some((mean(hi)?[comp] - mean(lo)?[comp]) / (2.0 * dims.h))
    };
    let (mut total, mut cells) = (0.0, 0usize);
    for c in dims.cells() {
        if mean(c).is_none() {
            continue;
        }
        let w = (|| Some([d(c, 2, 1)? - d(c, 1, 2)?, d(c, 0, 2)? - d(c, 2, 0)?, d(c, 1, 0)? - d(c, 0, 1)?]))();
        if let Some(w) = w {
            total += (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
            cells += 1;
        }
    }
    if cells == 0 {
        0.0
    } else {
        total / cells as f64
    }
}

/// One 5.2.2 run: the first frame a particle is in the field, the mean vertical velocity of
/// the particles in the field three frames later, the mean vorticity over the second half.
#[derive(Clone, Copy, Debug, Default)]
pub struct SwitchRun {
    pub touch: Option<usize>,
    pub vz_after_touch: f64,
    pub vorticity: f64,
}

/// 5.2.2 (a)–(d), the surface condition and tensor advection switched (Figure 19).
pub fn switches(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let mut runs = [SwitchRun::default(); 4];
    for (n, file) in ["parameters_a.toml", "parameters_b.toml", "parameters_c.toml", "parameters_d.toml"].iter().enumerate() {
        let r = &mut runs[n];
        let (mut vort, mut vort_frames) = (0.0, 0usize);
        observe_run(scenes, file, frames, settings, progress, |f, s| {
            if r.touch.is_none() && s.particles.x.iter().any(|x| in_field(s, x)) {
                r.touch = Some(f);
            }
            if r.touch.is_some_and(|t| f == t + 3) {
                let vz: Vec<f64> = s.particles.x.iter().zip(&s.particles.v).filter(|(x, _)| in_field(s, x)).map(|(_, v)| v[2]).collect();
                r.vz_after_touch = vz.iter().sum::<f64>() / vz.len().max(1) as f64;
            }
            if 2 * f > frames {
                vort += mean_vorticity(&s.particles, s.classes.dims);
                vort_frames += 1;
            }
        })?;
        r.vorticity = vort / vort_frames.max(1) as f64;
    }
    Ok(switches_rows(&runs, frames))
}

/// The 5.2.2 rows from the runs (a), (b), (c), (d).
pub fn switches_rows(runs: &[SwitchRun; 4], frames: usize) -> Vec<Behaviour> {
    let window = format!("scenes/parameters_{{a,b,c,d}}.toml, published settings, frames 1–{frames}");
    let touches: Vec<String> = runs.iter().map(|r| r.touch.map_or("—".into(), |f| f.to_string())).collect();
    vec![
        Behaviour {
            section: "5.2.2 switches",
            claim: "touching the field (frame 30) the block is not slowed without the surface condition (a), and is slowed at its bottom with it (b, c, d) (l.1080)",
            measured: format!(
                "first particle in the field at frame {} / {} / {} / {} (a / b / c / d); mean v_z of the particles in the field 3 frames later: {:.2} / {:.2} / {:.2} / {:.2} m/s",
                touches[0], touches[1], touches[2], touches[3], runs[0].vz_after_touch, runs[1].vz_after_touch, runs[2].vz_after_touch, runs[3].vz_after_touch
            ),
            frame: runs[0].touch,
            verdict: verdict(runs.iter().all(|r| r.touch.is_some()) && runs[1..].iter().all(|r| r.vz_after_touch.abs() < runs[0].vz_after_touch.abs())),
            window: window.clone(),
            picture: "tflip render out/parameters_a --frames 30,33 --view y (and b, c, d)".into(),
        },
        Behaviour {
            section: "5.2.2 switches",
            claim: "faces and edges (c) give more vortices than face points only (b); tensor advection (d) reduces them (l.1082)",
            measured: format!(
                "mean abs(vorticity) of the cell-binned particle velocity, frames {}–{frames}: {:.2} / {:.2} / {:.2} / {:.2} 1/s (a / b / c / d)",
                frames / 2 + 1,
                runs[0].vorticity,
                runs[1].vorticity,
                runs[2].vorticity,
                runs[3].vorticity
            ),
            frame: None,
            verdict: verdict(runs[2].vorticity > runs[1].vorticity && runs[3].vorticity < runs[2].vorticity),
            window,
            picture: "tflip render out/parameters_c --frames 300,599 --view z (and b, d)".into(),
        },
    ]
}

/// 5.2.3, the discontinuous field (Figures 20–21): the fluid meets the linear field at frame
/// 30 and the floor, inside the field, at frame 40.
pub fn discontinuous(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let (mut touch, mut floor) = (None, None);
    observe_run(scenes, "discontinuous.toml", frames, settings, progress, |f, s| {
        let h = s.classes.dims.h;
        if touch.is_none() && s.particles.x.iter().any(|x| in_field(s, x)) {
            touch = Some(f);
        }
        if floor.is_none() && s.particles.x.iter().any(|x| x[2] / h < 1.0 && in_field(s, x)) {
            floor = Some(f);
        }
    })?;
    Ok(discontinuous_rows(touch, floor, frames))
}

/// The 5.2.3 rows from the first frames in the field and on the floor inside it.
pub fn discontinuous_rows(touch: Option<usize>, floor: Option<usize>, frames: usize) -> Vec<Behaviour> {
    vec![Behaviour {
        section: "5.2.3 discontinuous",
        claim: "the fluid touches the linear field at frame 30 and the floor, still under the field, at frame 40 (l.1093)",
        measured: format!(
            "first particle in the field at {}; on the floor (z < 1 cell) inside it at {}",
            frame_text(touch, frames),
            frame_text(floor, frames)
        ),
        frame: touch,
        verdict: verdict(touch.is_some_and(|f| f.abs_diff(30) <= 3) && floor.is_some_and(|f| f.abs_diff(40) <= 3)),
        window: format!("scenes/discontinuous.toml, published settings, frames 1–{frames}"),
        picture: "tflip render out/discontinuous --frames 30,40 --view y".into(),
    }]
}

/// The resolution factor of the cloth runs: the published 64³ with 1.25 M particles and
/// Δt = 1e-3 takes hours here, so the report runs the scenes `Scene::scaled` by this factor
/// (grid, emitter window and rate; Δt and the paraboloid's definition kept), said in the row.
pub const CLOTH_SCALE: f64 = 0.375;

/// Particles above the sheet in their column: above the lowest non-identity cell under them.
fn above_sheet(s: &SimState) -> usize {
    let d = s.classes.dims;
    let mut sheet = vec![i64::MAX; d.nx * d.ny];
    for k in (0..d.nz as i64).rev() {
        for j in 0..d.ny as i64 {
            for i in 0..d.nx as i64 {
                if !s.tensors.tensors[d.index([i, j, k])].is_identity() {
                    sheet[i as usize + d.nx * j as usize] = k;
                }
            }
        }
    }
    s.particles
        .x
        .iter()
        .filter(|x| {
            let c = cell_of(**x, d.h);
            d.contains(c) && sheet[c[0] as usize + d.nx * c[1] as usize] < c[2]
        })
        .count()
}

/// 5.1.3, the cloth (Figure 13): the fluid retained on the paraboloid sheet at frame 480
/// falls as λ3 goes 0.2 → 0.8.
pub fn cloth(
    scenes: &Path,
    frames: usize,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let mut retained = [(0usize, 0usize); 4];
    for (n, file) in ["cloth_l3_02.toml", "cloth_l3_04.toml", "cloth_l3_06.toml", "cloth_l3_08.toml"].iter().enumerate() {
        observe_scene(load(scenes, file, settings)?.scaled(CLOTH_SCALE), file, frames, progress, |f, s| {
            if f == frames {
                retained[n] = (above_sheet(s), s.particles.len());
            }
        })?;
    }
    Ok(cloth_rows(retained, frames))
}

/// The cloth row from (particles above the sheet, all particles) at the last frame for
/// λ3 = 0.2, 0.4, 0.6, 0.8.
pub fn cloth_rows(retained: [(usize, usize); 4], frames: usize) -> Vec<Behaviour> {
    let r = retained.map(|(a, n)| format!("{a} of {n}"));
    vec![Behaviour {
        section: "5.1.3 cloth",
        claim: "the larger λ3, the more permeable the sheet: at frame 480 only a few particles are still held with λ3 = 0.8 (l.1006)",
        measured: format!(
            "particles above the sheet at frame {frames}, λ3 = 0.2 / 0.4 / 0.6 / 0.8: {} / {} / {} / {}",
            r[0], r[1], r[2], r[3]
        ),
        frame: Some(frames),
        verdict: verdict(frames >= 480 && retained.windows(2).all(|w| w[1].0 < w[0].0)),
        window: format!(
            "scenes/cloth_l3_0{{2,4,6,8}}.toml scaled by {CLOTH_SCALE} (grid 24³, emitter rate × {:.3}), frames 1–{frames}",
            CLOTH_SCALE.powi(3)
        ),
        picture: "tflip render out/cloth_l3_02 --frames 480 --view y (and 04, 06, 08; runs of the scaled scenes)".into(),
    }]
}

/// The experiments of the report, by name: (name, default frames, run).
type Experiment =
    (&'static str, usize, fn(&Path, usize, Settings, &mut dyn FnMut(&str, usize, usize)) -> Result<Vec<Behaviour>, HarnessError>);
pub const EXPERIMENTS: [Experiment; 9] = [
    ("cube", 130, cube),
    ("pool", 100, pool),
    ("dam", 175, dam),
    ("cloth", 480, cloth),
    ("tubes", 60, tubes),
    ("flattening", 600, flattening),
    ("switches", 600, switches),
    ("discontinuous", 60, discontinuous),
    ("comparison", 600, comparison),
];

/// Run the experiments whose name contains `only` (all when `None`) for their default
/// frames (or `frames`), with `settings`.
pub fn report(
    scenes: &Path,
    only: Option<&str>,
    frames: Option<usize>,
    settings: Settings,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<Behaviour>, HarnessError> {
    let chosen: Vec<&Experiment> = EXPERIMENTS.iter().filter(|e| only.is_none_or(|o| e.0.contains(o))).collect();
    if chosen.is_empty() {
        let names: Vec<&str> = EXPERIMENTS.iter().map(|e| e.0).collect();
        return Err(format!("no experiment matches '{}' (have {})", only.unwrap_or(""), names.join(", ")).into());
    }
    let mut rows = vec![];
    for (_, default, run) in chosen {
        rows.extend(run(scenes, frames.unwrap_or(*default), settings, progress)?);
    }
    Ok(rows)
}

/// The rows as a markdown table.
pub fn markdown(rows: &[Behaviour]) -> String {
    let mut s = String::from("| section | thesis says | measured | frame | verdict | run | picture |\n|---|---|---|---|---|---|---|\n");
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | `{}` |\n",
            r.section,
            r.claim,
            r.measured,
            r.frame.map_or("—".into(), |f| f.to_string()),
            r.verdict.text(),
            r.window,
            r.picture
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn particles(x: &[[f64; 3]], v: &[[f64; 3]]) -> Particles {
        Particles { x: x.to_vec(), v: v.to_vec() }
    }

    #[test]
    fn counts_and_first_frames() {
        let p = particles(&[[0.5, 0.5, 0.5], [1.5, 0.5, 2.5], [3.0, 3.0, 3.0]], &[[0.0; 3]; 3]);
        // h = 0.5: the cells are (1, 1, 1), (3, 1, 5), (6, 6, 6).
        let b = CellBox { min: [0.0, 0.0, 0.0], max: [4.0, 2.0, 6.0] };
        assert_eq!(count_in(&p, 0.5, &b), 2);
        assert_eq!(lowest(&p, 0.5), 1.0);
        let series = [(1, 40.0), (2, 34.0), (3, 32.9), (4, 31.0)];
        assert_eq!(first_frame(&series, |z| z < 33.0), Some(3));
        assert_eq!(first_frame(&series, |z| z < 1.0), None);
        assert_eq!(frame_text(None, 130), "not within 130 frames");
    }

    #[test]
    fn blocks_and_spread() {
        // A 16 × 16 grid in 4 × 4 blocks: two particles below z = 8 in two blocks, one above.
        let p = particles(&[[1.0, 1.0, 2.0], [15.0, 15.0, 7.9], [8.0, 8.0, 9.0]], &[[0.0; 3]; 3]);
        assert_eq!(blocks_with_particles_below(&p, 1.0, [16, 16], 4, 8.0), 2);
        let mut s = DirectionSpread::default();
        s.add([1.0, 1.0, 0.0]); // 45°
        s.add([-1.0, 1.0, 5.0]); // −45°
        s.add([1.0, -1.0, 0.0]); // moving back: not counted
        assert_eq!(s.samples(), 2);
        assert!((s.rms_degrees() - 45.0).abs() < 1e-12);
        assert!(DirectionSpread::default().rms_degrees().is_nan());
    }

    #[test]
    fn vorticity_of_a_rigid_rotation_is_twice_its_rate() {
        // Particles at cell centres of a 6³ grid rotating about z at 3 rad/s: |ω| = 6.
        let dims = tflip_grid::GridDims::new([6, 6, 6], 0.5);
        let mut p = Particles::default();
        for c in dims.cells() {
            let x = c.map(|v| (v as f64 + 0.5) * 0.5);
            p.push(x, [-3.0 * (x[1] - 1.5), 3.0 * (x[0] - 1.5), 0.0]);
        }
        assert!((mean_vorticity(&p, dims) - 6.0).abs() < 1e-12);
        let still = Particles { x: p.x.clone(), v: vec![[1.0, 2.0, 3.0]; p.x.len()] };
        assert_eq!(mean_vorticity(&still, dims), 0.0);
        let sd = spreads(&p, 0.5);
        assert!(sd.iter().all(|&s| (s - sd[0]).abs() < 1e-12), "a cube's spreads are equal: {sd:?}");
    }

    #[test]
    fn the_chapter_5_2_verdicts_follow_the_numbers() {
        let v = |r: Vec<Behaviour>| verdicts(&r);
        assert_eq!(v(tubes_rows(&fall(24.0, 11.5, 38, 1.0, 60), Some((3.0, 1.0)), 60)), [true, true]);
        assert_eq!(v(tubes_rows(&fall(24.0, 11.5, 20, 1.0, 60), Some((1.0, 3.0)), 60)), [false, false]);
        assert_eq!(v(flattening_rows([0.4, 0.6, 0.8, 1.05], 600)), [true, true]);
        assert_eq!(v(flattening_rows([0.4, 0.5, 0.55, 0.6], 600)), [false, true]);
        assert_eq!(v(flattening_rows([0.9, 0.7, 0.95, 1.0], 600)), [false, false]);
        let run = |vz, w| SwitchRun { touch: Some(31), vz_after_touch: vz, vorticity: w };
        assert_eq!(v(switches_rows(&[run(-9.0, 1.0), run(-3.0, 1.0), run(-2.0, 2.0), run(-2.5, 1.5)], 600)), [true, true]);
        assert_eq!(v(switches_rows(&[run(-2.0, 1.0), run(-3.0, 2.0), run(-2.0, 1.0), run(-2.5, 1.5)], 600)), [false, false]);
        assert_eq!(v(discontinuous_rows(Some(31), Some(41), 60)), [true]);
        assert_eq!(v(discontinuous_rows(Some(31), None, 60)), [false]);
        assert_eq!(v(cloth_rows([(900, 9), (500, 9), (100, 9), (10, 9)], 480)), [true]);
        assert_eq!(v(cloth_rows([(900, 9), (500, 9), (600, 9), (10, 9)], 480)), [false]);
    }

    #[test]
    fn peak_trough_and_rebound() {
        let ke = [(1, 0.0), (2, 9.0), (3, 3.0), (4, 1.0), (5, 4.0), (6, 2.0)];
        assert_eq!(peak_trough_rebound(&ke), ((9.0, 2), (1.0, 4), (4.0, 5)));
    }

    #[test]
    fn the_largest_rise_follows_the_running_minimum() {
        let e = [(1, 10.0), (2, 4.0), (3, 7.0), (4, 2.0), (5, 6.5), (6, 5.0)];
        assert_eq!(largest_rise(&e), (4.5, Some(5)));
        assert_eq!(largest_rise(&[(1, 3.0), (2, 2.0), (3, 1.0)]), (0.0, None));
    }

    fn scene(file: &str) -> tflip_scene::Simulation {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        tflip_scene::build(tflip_scene::load(&dir.join(file)).unwrap())
    }

    /// The report's geometry is the scene file's: the hole tensors over the containers, the
    /// containers' walls, the 5.3 field, the layers of the cube and the pool.
    #[test]
    fn the_measured_regions_are_where_the_scenes_put_them() {
        use tflip_grid::CellClass;
        let dam = scene("dam.toml").state;
        let eig = |c: [i64; 3]| {
            let t = tflip_grid::Tensor::from_matrix(*dam.tensors.get(c)).unwrap();
            t.eigenvalues_desc().map(|l| (l * 100.0).round() / 100.0)
        };
        let want = [[1.0, 1.0, 1.0], [6.0, 6.0, 6.0], [1.0, 0.01, 0.01], [6.0, 0.01, 0.01]];
        for (c, (name, x)) in DAM_CONTAINERS.iter().enumerate() {
            // The hole (3 × 3 cells in the wall row j = 14) sits over the container's middle.
            let mid = ((x[0] + x[1]) / 2.0).floor() as i64;
            assert_eq!(eig([mid, 14, 17]), want[c], "{name}");
            // Walls on both x sides, the front and the back; open inside.
            let solid = |i: i64, j: i64| dam.solids.classes[dam.solids.dims.index([i, j, 1])] == CellClass::Solid;
            assert!(solid(x[0] as i64 - 1, 25) && solid(x[1] as i64, 25), "{name}: side walls");
            assert!(solid(mid, DAM_CONTAINER_Y[0] as i64 - 1) && solid(mid, DAM_CONTAINER_Y[1] as i64), "{name}: front and back");
            assert!(!solid(mid, DAM_CONTAINER_Y[1] as i64 - 1) && !solid(mid, 25), "{name}: inside");
            let top = DAM_CONTAINER_HEIGHT as i64;
            let wall_top = |k: i64| dam.solids.classes[dam.solids.dims.index([mid, DAM_CONTAINER_Y[1] as i64, k])] == CellClass::Solid;
            assert!(wall_top(top - 1) && !wall_top(top), "{name}: walls are {top} cells high");
        }
        // The jet window lies between the wall and the containers, in open cells.
        assert!(dam.tensors.get([5, DAM_JET_Y[0] as i64, 17]) == &nalgebra::Matrix3::identity());
        let cmp = scene("comparison_face.toml").state;
        for c in [[5, 4, 2], [5, 5, 0], [29, 0, 3]] {
            assert!(in_linear_field(c.map(|v| v as f64 + 0.5)));
            assert!(cmp.tensors.get(c) != &nalgebra::Matrix3::identity(), "{c:?} is in the field");
        }
        for c in [[4, 5, 2], [5, 4, 4], [0, 29, 0]] {
            assert!(!in_linear_field(c.map(|v| v as f64 + 0.5)));
            assert!(cmp.tensors.get(c) == &nalgebra::Matrix3::identity(), "{c:?} is outside the field");
        }
        // The scaled cloth's sheet spans every column, so "above the sheet" is defined
        // everywhere; a particle put just over it counts, one just under it does not.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
        let mut cloth = tflip_scene::build(tflip_scene::load(&dir.join("cloth_l3_02.toml")).unwrap().scaled(CLOTH_SCALE)).state;
        let d = cloth.classes.dims;
        assert_eq!(d.n(), [24, 24, 24]);
        let sheet = |i: i64, j: i64| (0..d.nz as i64).find(|&k| !cloth.tensors.tensors[d.index([i, j, k])].is_identity());
        assert!((0..d.nx as i64).all(|i| (0..d.ny as i64).all(|j| sheet(i, j).is_some())));
        let k = sheet(5, 7).unwrap() as f64;
        cloth.particles = Particles::default();
        cloth.particles.push([5.5 * d.h, 7.5 * d.h, (k + 1.5) * d.h], [0.0; 3]);
        cloth.particles.push([5.5 * d.h, 7.5 * d.h, (k - 0.5) * d.h], [0.0; 3]);
        assert_eq!(above_sheet(&cloth), 1);
        // The λ3 variants of 5.2.1 replace the planar scene's rule by an equal one.
        let planar = tflip_scene::load(&dir.join("projection_planar.toml")).unwrap();
        let mut same = planar.clone();
        same.rules = vec![planar_everywhere(&planar, 0.1).unwrap()];
        assert_eq!(tflip_scene::build_tensor_field(&same), tflip_scene::build_tensor_field(&planar));
        for file in ["cube.toml", "pool.toml"] {
            let s = scene(file).state;
            assert!(s.tensors.get([10, 10, 32]) != &nalgebra::Matrix3::identity(), "{file}: the layer is k = 32");
            assert!(
                s.tensors.get([10, 10, 31]) == &nalgebra::Matrix3::identity()
                    && s.tensors.get([10, 10, 33]) == &nalgebra::Matrix3::identity()
            );
            assert!(lowest(&s.particles, s.classes.dims.h) >= 33.0, "{file}: the fluid starts above the layer");
        }
    }

    fn verdicts(rows: &[Behaviour]) -> Vec<bool> {
        rows.iter().map(|r| r.verdict == Verdict::Holds).collect()
    }

    /// A lowest-height series falling at 1 cell per frame from `start`, then resting at
    /// `rest` until frame `stay`, then falling again at `rate` cells per frame.
    fn fall(start: f64, rest: f64, stay: usize, rate: f64, frames: usize) -> Vec<(usize, f64)> {
        (1..=frames)
            .map(|f| {
                let z = (start - f as f64).max(rest);
                (f, if f > stay { (rest - rate * (f - stay) as f64).max(0.0) } else { z })
            })
            .collect()
    }

    #[test]
    fn cube_and_pool_verdicts_follow_the_frames() {
        // Touch (z < 33.5) at frame 23, rest at 33.2 until frame 61, inside the layer at 62,
        // at the bottom at 126.
        let thesis = fall(56.0, 33.2, 61, 0.5, 130);
        assert_eq!(first_frame(&thesis, |z| z < 33.5), Some(23));
        assert_eq!(verdicts(&cube_rows(&thesis, 130)), [true, true, true]);
        // Entering at frame 41 breaks the hold; reaching the bottom at 74 breaks the last row.
        assert_eq!(verdicts(&cube_rows(&fall(56.0, 33.2, 40, 1.0, 130), 130)), [true, false, false]);
        // Touching at frame 13 is too early.
        assert!(!verdicts(&cube_rows(&fall(46.0, 33.2, 61, 0.5, 130), 130))[0]);
        // The pool: through at 64 and at the bottom at 95.
        let pool = fall(38.0, 32.5, 63, 1.0, 100);
        assert_eq!(verdicts(&pool_rows(&pool, Some(60), 5000, 100)), [true, true, true]);
        assert_eq!(verdicts(&pool_rows(&pool, Some(20), 5000, 100)), [true, false, true]);
        assert_eq!(verdicts(&pool_rows(&fall(38.0, 32.5, 90, 1.0, 100), None, 0, 100)), [false, false, false]);
    }

    #[test]
    fn dam_and_comparison_verdicts_follow_the_numbers() {
        let jets = |a: [f64; 4]| {
            a.map(|deg| {
                let mut s = DirectionSpread::default();
                s.add([deg.to_radians().tan(), 1.0, 0.0]);
                s
            })
        };
        let collected = vec![(50, [1, 2, 3, 4]), (175, [100, 300, 80, 250])];
        let rows = dam_rows(&collected, [Some(120), Some(90), None, Some(100)], &jets([30.0, 40.0, 5.0, 8.0]), 175);
        assert_eq!(verdicts(&rows), [true, true, true]);
        let rows = dam_rows(&[(175, [300, 100, 80, 250])], [Some(80), Some(90), None, None], &jets([30.0, 4.0, 5.0, 8.0]), 175);
        assert_eq!(verdicts(&rows), [false, false, false]);
        let run = |first, held, rise| ComparisonRun {
            first_in_field: first,
            held_at_end: held,
            in_field_at_end: 2 * held,
            energy_rise: (rise, Some(400)),
            energy_drop: 1000.0,
            ..Default::default()
        };
        let rows = comparison_rows(&run(Some(41), 500, 400.0), &run(Some(38), 50, 10.0), 600);
        assert_eq!(verdicts(&rows), [true, true, true]);
        let rows = comparison_rows(&run(Some(20), 50, 10.0), &run(Some(38), 500, 10.0), 600);
        assert_eq!(verdicts(&rows), [false, false, false]);
        assert!(!verdicts(&comparison_rows(&run(Some(41), 500, 400.0), &run(Some(38), 50, 10.0), 300))[1], "frame 599 is not reached");
    }

    #[test]
    fn the_linear_field_is_j_at_most_i_below_k_4() {
        assert!(in_linear_field([5.5, 5.2, 3.9]));
        assert!(in_linear_field([5.5, 4.9, 0.0]));
        assert!(!in_linear_field([5.5, 6.0, 1.0]));
        assert!(!in_linear_field([5.5, 2.0, 4.0]));
    }
}
