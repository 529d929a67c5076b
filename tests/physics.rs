//! The simulator against expectations from outside the code: hydrostatics (and the warm
//! start it makes exact), a sloshing standing wave against linear water-wave theory, and
//! the effects doing what the scene file says (emitter counts and velocities, the push's
//! and the radial force's accelerations, the tube field's geometry, `Scene::scaled`).
use tflip::grid::CellClass;
use tflip::scene::{self, Simulation};

/// The consistent methods (face-literal, chapter 3 exactly as printed, is not: see below).
const METHODS: [&str; 5] = ["face-edge", "face-edge-corner", "faces-only", "face", "isotropic"];

fn build(text: &str) -> Simulation {
    scene::build(scene::parse(text, "physics.toml").unwrap_or_else(|e| panic!("{e}\n{text}")))
}

/// A closed box of water, 8 cells deep (k = 1..=8 above the floor wall), h = 0.1 m, ρ = 1000.
fn column(method: &str, tensor: &str) -> String {
    format!(
        r#"
name = "column"
[grid]
size = [8, 8, 14]
h = 0.1
[time]
dt = 0.005
frames = 10
[fluid]
particles_per_cell = 8
density = 1000.0
blocks = [{{ min = [1, 1, 1], max = [7, 7, 9] }}]
[projection]
method = "{method}"
tolerance = 1e-12
[effects]
gravity = [0.0, 0.0, -9.81]
surface_condition = true
tensor_advection = true
{tensor}
"#
    )
}

/// At rest under gravity the column stays at rest and its pressure is hydrostatic,
/// p = ρ g depth / T_zz (rest needs T ∇p = ρ g, so a uniform diagonal tensor scales the
/// pressure by 1/T_zz and leaves the fluid at rest), for every consistent method, with the
/// surface condition and tensor advection on and off. Depth is measured from the top of the
/// fluid (z = 9h). The discretisation puts p = 0 at the empty cell's centre, h/2 above the
/// true surface, so the discrete pressure is ρ g (depth + h/2) / T_zz — that, to round-off,
/// is the assertion; its error against the continuous ρ g depth / T_zz is ρ g h / 2 / T_zz.
/// The chapter-4 surface rule (4.14, `u ↦ T u` on fluid–empty faces; faces-only and
/// isotropic use it too, S8) scales the top faces' gravity by T_zz, which shifts the whole
/// column's pressure by the constant ρ g h (T_zz − 1) / T_zz: the slope, what rest needs, is
/// asserted then, and the shift is printed. The isotropic method's projection ignores T
/// (p = ρ g (depth + h/2)); its surface rule does not. The tensor's eigenvalues are below 1: with a
/// gain above 1 the chapter-4 surface rule multiplies surface velocities (round-off too) by
/// the gain every step, the known instability of docs/deviations.md S10.
#[test]
fn a_column_at_rest_stays_at_rest_with_hydrostatic_pressure() {
    let (rho, g, h) = (1000.0, 9.81, 0.1);
    let diag = "[[tensors]]\nkind = \"uniform\"\ntensor = { eigenvalues = [0.5, 0.8, 0.25], e1 = [1.0, 0.0, 0.0], e2 = [0.0, 1.0, 0.0] }";
    for (tensor, tzz) in [("", 1.0), (diag, 0.25)] {
        for method in METHODS {
            for surface in [true, false] {
                let what = format!("{method}, T_zz = {tzz}, surface condition {surface}");
                let text = column(method, tensor).replace("surface_condition = true", &format!("surface_condition = {surface}"));
                let mut sim = build(&text);
                let x0 = sim.state.particles.x.clone();
                let mut vmax = 0.0f64;
                for _ in 0..200 {
                    sim.pipeline.step(&mut sim.state).unwrap_or_else(|e| panic!("{what}: {e}"));
                    vmax = sim.state.particles.v.iter().flatten().fold(vmax, |m, v| m.max(v.abs()));
                }
                let moved =
                    sim.state.particles.x.iter().zip(&x0).flat_map(|(a, b)| (0..3).map(move |d| (a[d] - b[d]).abs())).fold(0.0, f64::max);
                // One step of gravity is g Δt = 0.05 m/s; rest means 1e-6 of that.
                assert!(vmax < 5e-8 && moved < 1e-9, "{what}: max speed {vmax:e} m/s, moved {moved:e} m over 200 steps");
                let p = &sim.state.projection.as_ref().unwrap().cell_p;
                let dims = sim.state.classes.dims;
                // The tensor the projection sees (the isotropic method's is I).
                let tp = if method == "isotropic" { 1.0 } else { tzz };
                let scale = rho * g * 9.0 * h / tp;
                let chapter4_rule = surface && method != "face";
                let mut shift = (f64::INFINITY, f64::NEG_INFINITY);
                for k in 1..=8i64 {
                    for j in 1..=6i64 {
                        for i in 1..=6i64 {
                            let c = [i, j, k];
                            assert_eq!(sim.state.classes.get(c), CellClass::Fluid, "{what}: {c:?}");
                            let depth = 9.0 * h - (k as f64 + 0.5) * h;
                            let discrete = rho * g * (depth + h / 2.0) / tp;
                            let got = p[dims.index(c)];
                            let off = got - discrete;
                            shift = (shift.0.min(off), shift.1.max(off));
                            if !chapter4_rule || tzz == 1.0 {
                                assert!(off.abs() <= 1e-9 * scale, "{what}: p{c:?} = {got}, ρ g (depth + h/2) / T_zz = {discrete}");
                            }
                        }
                    }
                }
                // The slope is exact in every case: a constant shift at most.
                assert!(shift.1 - shift.0 <= 1e-9 * scale, "{what}: pressure off hydrostatic by {shift:?} Pa, not a constant");
                if chapter4_rule && tzz != 1.0 {
                    let want = rho * g * h * (tzz - 1.0) / tp;
                    assert!(
                        (shift.0 - want).abs() <= 1e-9 * scale,
                        "{what}: shift {} Pa, expected ρ g h (T_zz − 1) / T_p = {want}",
                        shift.0
                    );
                }
                eprintln!(
                    "{what}: max speed {vmax:.1e} m/s over 200 steps; p = ρ g (depth + h/2) / T_p {:+.1} Pa (the continuous ρ g depth / T_p is {:.1} Pa off)",
                    shift.0,
                    rho * g * h / 2.0 / tp
                );
            }
        }
    }
}

/// The warm start against hydrostatics: at rest the pressure is the same every step, so the
/// previous step's pressure (converted to this step's `p̃ = p Δt / ρ`) already solves the
/// next system, and after the first step each solve takes at most one iteration, for every
/// consistent method and with a tensor. A cold start takes the full count each step, so the
/// bound is the warm start's doing (a guess off by a scale, or read from the wrong cells,
/// breaks it). On the published scenes, whose pressure changes from step to step, it saves
/// little (docs/performance-log.md, "Solvers", 2026-12-25, session 35).
#[test]
fn the_warm_start_solves_a_column_at_rest_at_once() {
    let diag = "[[tensors]]\nkind = \"uniform\"\ntensor = { eigenvalues = [0.5, 0.8, 0.25], e1 = [1.0, 0.0, 0.0], e2 = [0.0, 1.0, 0.0] }";
    for tensor in ["", diag] {
        for method in METHODS {
            let what = format!("{method}, tensor {}", if tensor.is_empty() { "I" } else { "diag(0.5, 0.8, 0.25)" });
            let iterations = |warm: bool| {
                let text = column(method, tensor).replace("tolerance = 1e-12", &format!("tolerance = 1e-12\nwarm_start = {warm}"));
                let mut sim = build(&text);
                (0..10)
                    .map(|_| sim.pipeline.step(&mut sim.state).unwrap_or_else(|e| panic!("{what}: {e}")).solver_iterations)
                    .collect::<Vec<_>>()
            };
            let (warm, cold) = (iterations(true), iterations(false));
            assert!(warm[1..].iter().all(|&n| n <= 1), "{what}: warm-started iterations {warm:?}");
            assert!(cold.iter().all(|&n| n >= 5), "{what}: cold iterations {cold:?}");
        }
    }
}

/// Finding: chapter 3 exactly as printed (`face-literal`, docs/deviations.md D1/D2) does not
/// hold a column at rest — its T = I mask is not a consistent Laplacian, and the column blows
/// up. The harness reports it rather than hides it; this test fails if that changes.
#[test]
fn the_literal_face_method_does_not_hold_a_column_at_rest() {
    let mut sim = build(&column("face-literal", ""));
    let mut vmax = 0.0f64;
    for _ in 0..50 {
        if sim.pipeline.step(&mut sim.state).is_err() {
            vmax = f64::INFINITY;
            break;
        }
        vmax = sim.state.particles.v.iter().flatten().fold(vmax, |m, v| m.max(v.abs()));
    }
    eprintln!("face-literal: max speed {vmax:.3e} m/s after 50 steps at rest");
    assert!(vmax > 1.0, "face-literal now stays at rest ({vmax:e} m/s): update docs/deviations.md and this finding");
}

/// A free blob (8 × 8 × 8 cells of fluid, far from every wall) in an otherwise empty box.
fn blob(effects: &str) -> String {
    format!(
        r#"
name = "blob"
[grid]
size = [24, 24, 24]
h = 0.5
[time]
dt = 0.01
frames = 10
[fluid]
particles_per_cell = 8
density = 1000.0
blocks = [{{ min = [8, 8, 8], max = [16, 16, 16] }}]
[projection]
method = "face-edge"
tolerance = 1e-12
[effects]
{effects}
"#
    )
}

fn mean_velocity(sim: &Simulation) -> [f64; 3] {
    let n = sim.state.particles.len() as f64;
    let mut m = [0.0; 3];
    for v in &sim.state.particles.v {
        for d in 0..3 {
            m[d] += v[d] / n;
        }
    }
    m
}

/// Forces on a free body: gravity gives every particle g t (free fall, 10 steps); the radial
/// force of §5.2.1 on a blob far from its centre gives the body `strength · Δt` towards the
/// centre (the mean of the unit vectors over the blob, computed here from the particle
/// positions). The push of §5.1.4 (S4: a pressure F / h² held in the empty cells above the
/// body's top surface) gives the grid exactly the impulse `N_top F Δt` (asserted on the face
/// velocities of the isotropic method, whose z-faces are the only z samples); **finding**:
/// the particles receive 70 % of it per step (the impulse concentrates at the surface faces,
/// which the particles read at partial weight — the first-order surface of S13). The earlier
/// reading, an acceleration on the top faces, gave them 24.5 %.
#[test]
fn gravity_the_radial_force_and_the_push_give_the_body_the_stated_accelerations() {
    let dt = 0.01;
    // Free fall.
    let mut sim = build(&blob("gravity = [0.0, 0.0, -9.81]"));
    for _ in 0..10 {
        sim.pipeline.step(&mut sim.state).unwrap();
    }
    let vz: Vec<f64> = sim.state.particles.v.iter().map(|v| v[2]).collect();
    let worst = vz.iter().map(|v| (v + 9.81 * 0.1).abs()).fold(0.0, f64::max);
    let lateral = sim.state.particles.v.iter().map(|v| v[0].abs().max(v[1].abs())).fold(0.0, f64::max);
    assert!(worst < 1e-9 && lateral < 1e-9, "free fall: v_z off g t by {worst:e}, lateral {lateral:e} m/s");
    // Radial force towards a centre 40 m away along x (the blob is at x ≈ 6 m).
    let (strength, cx) = (10.0, 46.0);
    let mut sim = build(&blob(&format!("radial = {{ centre = [{}, 12.0, 12.0], strength = {strength} }}", cx / 0.5)));
    let x0 = sim.state.particles.x.clone();
    sim.pipeline.step(&mut sim.state).unwrap();
    let n = x0.len() as f64;
    let mut want = [0.0; 3];
    for x in &x0 {
        let d = [cx - x[0], 6.0 - x[1], 6.0 - x[2]];
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        for k in 0..3 {
            want[k] += strength * dt * d[k] / r / n;
        }
    }
    let got = mean_velocity(&sim);
    let err = (0..3).map(|k| (got[k] - want[k]).abs()).fold(0.0, f64::max);
    eprintln!("radial: body velocity {got:?}, stated {want:?} (error {:.2} %)", 100.0 * err / (strength * dt));
    assert!(err < 0.01 * strength * dt, "radial: body velocity {got:?} vs {want:?}");
    // The push: 64 top faces of an 8 × 8 top layer, 512 fluid cells.
    let force = 100.0;
    let (rho, h) = (1000.0, 0.5);
    // Grid impulse after the projection (before G2P), isotropic method: Σ z-face Δu ρ h³.
    let mut sim = build(&blob(&format!("top_push = {force}")).replace("face-edge", "isotropic"));
    sim.pipeline.run_until(&mut sim.state, "g2p").unwrap();
    let grid: f64 = sim.state.vel.faces.face_u[2].iter().sum::<f64>() * rho * h * h * h;
    let stated = -64.0 * force * dt;
    assert!((grid / stated - 1.0).abs() < 1e-9, "push: grid impulse {grid} N s, stated {stated}");
    let mut sim = build(&blob(&format!("top_push = {force}")));
    sim.pipeline.step(&mut sim.state).unwrap();
    let want = stated / (512.0 * rho * h * h * h);
    let got = mean_velocity(&sim);
    eprintln!(
        "push: grid impulse {grid:.6e} N s (stated {stated:.6e}); body v_z {:.6e}, stated {want:.6e} ({:.1} % of it)",
        got[2],
        100.0 * got[2] / want
    );
    let ratio = got[2] / want;
    assert!(
        (0.6..0.8).contains(&ratio),
        "push: the particles get {:.1} % of the stated impulse (the finding says 70 %): update S4",
        100.0 * ratio
    );
    // Sideways: the seeding jitter makes the surface rough at 0.3 % of the push.
    assert!(got[0].abs() < 1e-2 * want.abs() && got[1].abs() < 1e-2 * want.abs(), "push: sideways {got:?}");
}

/// Emitters insert ⌊rate (t − start)⌋ particles by time t (while active, never inside a
/// solid), at the stated velocity, inside their region.
#[test]
fn emitters_insert_rate_times_time_particles_with_the_stated_velocity() {
    let text = blob("").replace(
        "[effects]",
        "[[emitters]]\nregion = { min = [2, 2, 2], max = [5, 4, 3] }\nrate = 1234.5\nstart = 0.05\nend = 0.5\nvelocity = [1.5, -2.0, 0.25]\n[effects]",
    );
    let mut sim = build(&text);
    let n0 = sim.state.particles.len();
    let mut seen = n0;
    for step in 1..=60u64 {
        sim.pipeline.step(&mut sim.state).unwrap();
        let t = step as f64 * 0.01;
        let want = (1234.5 * (t.min(0.5) - 0.05).max(0.0)).floor() as usize;
        assert_eq!(sim.state.particles.len() - n0, want, "after {step} steps (t = {t})");
        seen = sim.state.particles.len();
    }
    assert_eq!(seen - n0, 555, "⌊1234.5 × 0.45⌋");
    // The emitter itself: positions in the region (metres), the stated velocity.
    let e = tflip::sim::emitter::Emitter {
        min: [1.0, 1.0, 1.0],
        max: [2.5, 2.0, 1.5],
        rate: 1000.0,
        start: 0.0,
        end: 1.0,
        velocity: [1.5, -2.0, 0.25],
        acceleration: [0.0; 3],
        seed: 7,
    };
    let mut p = tflip::sim::particles::Particles::default();
    let added = e.emit(&mut p, &sim.state.solids, 3, 0.03, 0.04);
    assert_eq!(added, 10);
    assert!(p.x.iter().all(|x| e.contains(*x)) && p.v.iter().all(|v| *v == [1.5, -2.0, 0.25]));
}

/// The first sloshing mode of a box of water, length L = n cells (2n cells per wavelength,
/// k = π/L), depth H = n/2 cells, thin in y: linear water-wave theory gives
/// ω² = g k tanh(k H). The surface starts at rest as H + A cos(k x) (A = H/8, particles above
/// it removed); the period is the mean spacing of the extrema of the horizontal centre of mass
/// over about two periods. Returns (measured, theory) in seconds.
fn sloshing_period(method: &str, n: usize) -> (f64, f64) {
    let (h, g) = (1.6 / n as f64, 9.81);
    let (l, depth) = (1.6, 0.8);
    let text = format!(
        r#"
name = "slosh"
[grid]
size = [{nx}, 5, {nz}]
h = {h}
[time]
dt = 0.0025
frames = 10
[fluid]
particles_per_cell = 16
density = 1000.0
alpha = 0.0
blocks = [{{ min = [1, 1, 1], max = [{bx}, 4, {bz}] }}]
[projection]
method = "{method}"
tolerance = 1e-10
[effects]
gravity = [0.0, 0.0, -{g}]
surface_condition = true
"#,
        nx = n + 2,
        nz = n + 2,
        bx = n + 1,
        bz = n / 2 + n / 8 + 2,
    );
    let mut sim = build(&text);
    let k = std::f64::consts::PI / l;
    let amp = depth / 8.0;
    // Keep the particles under z = h + H + A cos(k (x − h)) (the floor wall is one cell).
    let p = &mut sim.state.particles;
    let keep: Vec<bool> = p.x.iter().map(|x| x[2] < h + depth + amp * (k * (x[0] - h)).cos()).collect();
    let mut it = keep.iter();
    p.x.retain(|_| *it.next().unwrap());
    p.v.truncate(p.x.len());
    let omega = (g * k * (k * depth).tanh()).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let dt = 0.0025;
    let steps = (2.3 * period / dt) as usize;
    let mut xs = Vec::with_capacity(steps + 1);
    let cm = |p: &tflip::sim::particles::Particles| p.x.iter().map(|x| x[0]).sum::<f64>() / p.len() as f64;
    xs.push(cm(&sim.state.particles));
    for _ in 0..steps {
        sim.pipeline.step(&mut sim.state).unwrap_or_else(|e| panic!("{method}: {e}"));
        xs.push(cm(&sim.state.particles));
    }
    // Extrema: t = 0 (released at rest) and every sign change of the slope of a 9-step
    // running mean (parabolic refinement), at least a quarter period apart.
    let sm: Vec<f64> = (0..xs.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(4), (i + 5).min(xs.len()));
            xs[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect();
    let mut ext = vec![0.0];
    for i in 5..sm.len() - 5 {
        let (d0, d1) = (sm[i] - sm[i - 1], sm[i + 1] - sm[i]);
        if d0 * d1 < 0.0 && i as f64 * dt - ext.last().unwrap() > period / 4.0 {
            let f = 0.5 * (sm[i - 1] - sm[i + 1]) / (sm[i - 1] - 2.0 * sm[i] + sm[i + 1]);
            ext.push((i as f64 + f) * dt);
        }
    }
    assert!(ext.len() >= 4, "{method}, {n} cells: extrema at {ext:?}");
    let measured = 2.0 * (ext[ext.len() - 1] - ext[0]) / (ext.len() - 1) as f64;
    (measured, period)
}

/// **Finding** (docs/deviations.md S13): the period comes out longer than linear theory by
/// 13 % (face + edge) and 21 % (isotropic) at 32 cells per wavelength, 14 % (isotropic) at 64
/// (be87c54) — not the few per cent a second-order free surface gives; p = 0 sits at the
/// empty cell's centre and a cell is fluid if it holds a particle, a first-order surface. The
/// test pins the sign, the size and, for the isotropic method, that refining reduces it. The
/// measured period moves by several points under round-off-level changes (S13: a dot
/// product summed in four lanes gave 13 % and 14 % isotropic), so the refinement check is
/// weaker evidence than its margin suggests.
#[test]
fn the_sloshing_period_against_linear_wave_theory() {
    let mut errs = Vec::new();
    for (method, n) in [("isotropic", 16), ("isotropic", 32), ("face-edge", 16)] {
        let (measured, theory) = sloshing_period(method, n);
        let err = measured / theory - 1.0;
        eprintln!(
            "{method}, {} cells per wavelength: sloshing period {measured:.4} s, linear theory {theory:.4} s ({:+.2} %)",
            2 * n,
            100.0 * err
        );
        assert!(err > 0.0 && err < 0.25, "{method}, {n}: period {measured} s vs {theory} s");
        errs.push(err);
    }
    assert!(errs[1] < 0.7 * errs[0], "isotropic: refining 32 -> 64 cells per wavelength should reduce the error: {errs:?}");
}

/// The tube field of §5.1.4 has the geometry the scene file states: inside `k_min..=k_max`
/// every cell is the background gain or the identity, the identity cells of each layer form
/// the tube's cross-section (area π r² / cos θ), and its centre moves tan θ cells per layer
/// for the stated polar angle; outside the range the field is untouched.
#[test]
fn the_tube_field_has_the_stated_geometry() {
    for (seed, angle) in [(3u64, 30.0f64), (11, 45.0), (5, 0.0)] {
        let text = format!(
            r#"
name = "tubes"
[grid]
size = [48, 48, 14]
[time]
dt = 0.01
frames = 1
[fluid]
blocks = [{{ min = [1, 1, 12], max = [2, 2, 13] }}]
[projection]
method = "face-edge"
[[tensors]]
kind = "tubes"
k_min = 1
k_max = 10
background = 0.1
count = 1
radius = 2.0
angle_min = {angle}
angle_max = {angle}
seed = {seed}
"#
        );
        let sc = scene::parse(&text, "tubes.toml").unwrap();
        let field = scene::build_tensor_field(&sc);
        let bg = tflip::grid::Tensor::isotropic(0.1).unwrap();
        let id = tflip::grid::Tensor::IDENTITY;
        let mut centres = Vec::new();
        for k in 0..14i64 {
            let mut cells = Vec::new();
            for j in 0..48i64 {
                for i in 0..48i64 {
                    let t = field.tensors[field.dims.index([i, j, k])];
                    if (1..=10).contains(&k) {
                        assert!(t == bg || t == id, "layer {k}: a tensor that is neither background nor tube");
                        if t == id {
                            cells.push([i as f64 + 0.5, j as f64 + 0.5]);
                        }
                    } else {
                        assert!(t == id, "layer {k} is outside the range and must be untouched");
                    }
                }
            }
            if (1..=10).contains(&k) {
                let c = cells.iter().fold([0.0, 0.0], |a, c| [a[0] + c[0], a[1] + c[1]]).map(|v| v / cells.len().max(1) as f64);
                let inside = c.iter().all(|v| (4.0..44.0).contains(v));
                if inside {
                    let area = std::f64::consts::PI * 4.0 / angle.to_radians().cos();
                    let n = cells.len() as f64;
                    assert!((n / area - 1.0).abs() < 0.35, "seed {seed}, {angle}°, layer {k}: {n} tube cells, area {area:.1}");
                    centres.push((k as f64, c));
                }
            }
        }
        assert!(centres.len() >= 6, "seed {seed}: the tube should stay inside the grid for most layers");
        // Horizontal displacement of the centre per layer against tan θ (least squares slope).
        let (k0, c0) = centres[0];
        let (k1, c1) = *centres.last().unwrap();
        let per_layer = ((c1[0] - c0[0]).powi(2) + (c1[1] - c0[1]).powi(2)).sqrt() / (k1 - k0);
        let want = angle.to_radians().tan();
        eprintln!("tube seed {seed}: {per_layer:.3} cells/layer, tan {angle}° = {want:.3}");
        assert!((per_layer - want).abs() < 0.12, "seed {seed}: centre moves {per_layer} cells per layer, tan θ = {want}");
    }
}

/// `Scene::scaled` scales what it says it scales: sizes, boxes, particle counts (×f³),
/// emitter rates (×f³), the radial and circular centres and ranges.
#[test]
fn scaled_scenes_scale_their_geometry() {
    let s = scene::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/parameters_a.toml"))).unwrap();
    let d = s.scaled(2.0);
    assert_eq!(d.grid.size, s.grid.size.map(|v| 2 * v));
    assert_eq!(d.initial_particles(), 8 * s.initial_particles());
    for (a, b) in s.fluid.blocks.iter().zip(&d.fluid.blocks) {
        assert_eq!(b.min, a.min.map(|v| 2 * v));
        assert_eq!(b.max, a.max.map(|v| 2 * v));
    }
    let (fa, fb) = (scene::build_tensor_field(&s), scene::build_tensor_field(&d));
    let aniso = |f: &tflip::grid::TensorField| f.tensors.iter().filter(|t| **t != tflip::grid::Tensor::IDENTITY).count();
    // Scaled by 2 the 4 layers k = 1..=4 become the 8 layers 2..=9 (before the fix, 2..=8: an
    // inclusive range scaled as its end points). The original's 4 cells on the axis (centre
    // 15.5 is a cell centre; no tangent there, left I) have no counterpart: the scaled axis
    // (31.0) passes between cell centres.
    assert_eq!(aniso(&fb), 8 * (aniso(&fa) + 4), "the circular field's cells scale with the volume");
    let c = scene::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cloth_l3_02.toml"))).unwrap();
    let e = c.scaled(0.5);
    assert_eq!(e.emitters[0].rate, c.emitters[0].rate / 8.0);
    let r = scene::load(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/projection_planar.toml"))).unwrap();
    assert_eq!(r.scaled(2.0).effects.radial.unwrap().centre, r.effects.radial.clone().unwrap().centre.map(|v| 2.0 * v));
}

/// The push acts on the body only: the empty cells above the top surface of the largest
/// connected fluid region get F / h²; a droplet, and the cells under the body, get nothing.
#[test]
fn the_push_pressure_sits_on_the_top_of_the_body_only() {
    use tflip::grid::{CellClasses, GridDims};
    let dims = GridDims::new([10, 10, 10], 0.5);
    let mut c = CellClasses::filled(dims, CellClass::Empty);
    for k in 2..5 {
        for j in 2..6 {
            for i in 2..6 {
                c.set([i, j, k], CellClass::Fluid);
            }
        }
    }
    c.set([8, 8, 8], CellClass::Fluid); // a droplet
    let p = tflip::sim::forces::top_pressure(&c, 100.0);
    for cell in dims.cells() {
        let want = if (2..6).contains(&cell[0]) && (2..6).contains(&cell[1]) && cell[2] == 5 { 100.0 / 0.25 } else { 0.0 };
        assert_eq!(p[dims.index(cell)], want, "{cell:?}");
    }
}

/// The two readings of the tensor advection (S16) on a free-falling blob in a uniform
/// isotropic gain λ = 2 (far from the walls, so T̂ = 2 I at every stage point): as printed
/// the velocity is g t exactly (the deflection bends only the path); as an acceleration the
/// velocity follows v ← (v + g Δt)(1 + (λ − 1) Δt) each step (gravity on the grid, then the
/// RK3-weighted deflection of the uniform stage velocities) — exactly for particles whose
/// stage points see only fluid samples; next to the surface the stage velocities read the
/// empty side's samples, which carry gravity but not the particles' own velocity (no
/// extrapolation), so there the gain is smaller (printed).
#[test]
fn tensor_advection_readings_on_a_uniform_gain() {
    let (g, dt, lambda) = (-9.81, 0.01, 2.0);
    let gain = "[[tensors]]\nkind = \"uniform\"\ntensor = { isotropic = 2.0 }";
    for (reading, accelerate) in [("path", false), ("acceleration", true)] {
        let text = blob(&format!("gravity = [0.0, 0.0, {g}]\ntensor_advection = true\ntensor_advection_reading = \"{reading}\"\n{gain}"));
        let mut sim = build(&text);
        let mut want = 0.0;
        let h = 0.5;
        let inner = |x: &[f64; 3]| x.iter().all(|v| (10.0 * h..14.0 * h).contains(v));
        for step in 1..=10 {
            sim.pipeline.step(&mut sim.state).unwrap();
            want = if accelerate { (want + g * dt) * (1.0 + (lambda - 1.0) * dt) } else { want + g * dt };
            let p = &sim.state.particles;
            let interior = p.x.iter().zip(&p.v).filter(|(x, _)| inner(x)).map(|(_, v)| (v[2] - want).abs()).fold(0.0, f64::max);
            let all = p.v.iter().map(|v| (v[2] - want).abs()).fold(0.0, f64::max);
            // Exact after one step; later the surface's smaller gain reaches the interior
            // through P2G and the pressure (1e-6 of the velocity after 10 steps).
            let tol = if step == 1 { 1e-12 } else { 1e-5 };
            assert!(interior <= tol * want.abs(), "{reading}, step {step}: interior particles off the expected velocity by {interior:e}");
            if step == 10 {
                eprintln!(
                    "{reading}: v_z expected {want:.6} m/s after 10 steps; interior particles off by {interior:.1e}, all by {all:.1e}"
                );
            }
        }
        let p = &sim.state.particles;
        assert!(p.x.iter().filter(|x| inner(x)).count() > 100);
    }
}

/// The sweep's volume: particles stand for min(n, per cell) / per cell of their cell, so the
/// seeded block is its own volume, spreading particles thinner keeps it, crowding loses it.
#[test]
fn liquid_volume_counts_rest_density_at_most() {
    use tflip::grid::GridDims;
    use tflip::sim::particles::{liquid_volume, Particles};
    let dims = GridDims::new([8, 6, 6], 0.5);
    let cells: Vec<[i64; 3]> = (1..4).flat_map(|k| (1..4).flat_map(move |j| (1..4).map(move |i| [i, j, k]))).collect();
    let mut p = Particles::default();
    p.seed_cells(&dims, &cells, 8, 3, [0.0; 3]);
    assert_eq!(liquid_volume(&dims, &p, 8), 27.0 * 0.125);
    // Half the particles moved to another cell each: still the same volume (thinner, not less).
    let mut spread = p.clone();
    for (_, x) in spread.x.iter_mut().enumerate().filter(|(n, _)| n % 2 == 0) {
        x[0] += 1.5; // three cells along x: cells 4..=6, inside the grid
    }
    assert!((liquid_volume(&dims, &spread, 8) - 27.0 * 0.125).abs() < 1e-12);
    // All particles of two cells crowded into one: one cell's volume is lost.
    let mut crowd = p.clone();
    let target = crowd.x[0];
    for x in crowd.x.iter_mut().skip(8).take(8) {
        *x = target;
    }
    assert_eq!(liquid_volume(&dims, &crowd, 8), 26.0 * 0.125);
}
