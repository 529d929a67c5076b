//! The FLIP step end to end: classic FLIP for T = I, determinism, conservation (rest under
//! gravity, and other outside expectations: tests/physics.rs),
//! the cheap identity path, and scene validation (output: tests/output.rs; inputs that
//! used to crash: tests/bad_inputs.rs).
use tflip::scene::{self, Simulation};
use tflip::sim::StepMetrics;

/// A small scene; `method` and extra TOML (effects, tensors, solids) vary.
fn scene_text(method: &str, effects: &str, extra: &str) -> String {
    format!(
        r#"
name = "test"
[grid]
size = [14, 12, 13]
walls = false
[time]
dt = 0.01
frames = 10
[fluid]
particles_per_cell = 8
blocks = [{{ min = [3, 2, 5], max = [10, 9, 11] }}]
[projection]
method = "{method}"
tolerance = 1e-11
[effects]
{effects}
{extra}
"#
    )
}

const ANISO: &str = r#"
[[solids]]
min = [6, 5, 1]
max = [8, 7, 3]
[[tensors]]
kind = "box"
min = [0, 0, 1]
max = [14, 12, 4]
region = "j<=i"
tensor = { eigenvalues = [1.0, 0.1, 0.1], e1 = [0.0, 1.0, 0.0], e2 = [0.0, 0.0, 1.0] }
[[tensors]]
kind = "circular"
centre = [7.0, 6.0]
k_min = 4
k_max = 5
eigenvalues = [1.0, 0.05, 0.2]
"#;

const FULL: &str = "gravity = [0.0, 0.0, -10.0]\nsurface_condition = true\ntensor_advection = true";

fn build(text: &str) -> Simulation {
    scene::build(scene::parse(text, "test.toml").unwrap_or_else(|e| panic!("{e}")))
}

fn run(sim: &mut Simulation, steps: usize) -> Vec<StepMetrics> {
    (0..steps).map(|_| sim.pipeline.step(&mut sim.state).unwrap_or_else(|e| panic!("{e}"))).collect()
}

fn particle_bits(sim: &Simulation) -> Vec<u64> {
    sim.state.particles.x.iter().chain(&sim.state.particles.v).flatten().map(|v| v.to_bits()).collect()
}

fn metric_bits(m: &[StepMetrics]) -> Vec<u64> {
    m.iter()
        .flat_map(|m| {
            [m.particles as u64, m.fluid_cells as u64, m.solver_iterations as u64]
                .into_iter()
                .chain([m.div_max, m.div_sum, m.solver_residual, m.kinetic_energy].map(f64::to_bits))
        })
        .collect()
}

/// T = I everywhere: the face method (normalized) and faces-only steps are classic FLIP,
/// bit for bit the isotropic-projection step.
#[test]
fn identity_field_reproduces_classic_flip() {
    let mut reference = build(&scene_text("isotropic", FULL, ""));
    let m_ref = run(&mut reference, 12);
    assert!(m_ref.last().unwrap().kinetic_energy > 1.0, "the scene must move");
    for method in ["face", "faces-only"] {
        let mut sim = build(&scene_text(method, FULL, ""));
        let m = run(&mut sim, 12);
        assert_eq!(particle_bits(&sim), particle_bits(&reference), "{method}: particles differ from classic FLIP");
        assert_eq!(metric_bits(&m), metric_bits(&m_ref), "{method}: metrics differ from classic FLIP");
    }
}

#[test]
fn same_bits_for_1_and_2_threads_and_across_runs() {
    let go = |threads: usize, method: &str| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let mut sim = build(&scene_text(method, FULL, ANISO));
            let m = run(&mut sim, 10);
            (particle_bits(&sim), metric_bits(&m))
        })
    };
    for method in ["face-edge", "face-edge-corner", "face"] {
        let a = go(1, method);
        let b = go(2, method);
        let c = go(2, method);
        assert!(a == b, "{method}: 1 vs 2 threads differ");
        assert!(b == c, "{method}: two runs differ");
    }
}

#[test]
fn particles_are_conserved_and_stay_in_the_domain_out_of_solids() {
    for method in ["face-edge", "face-edge-corner", "face", "faces-only"] {
        let mut sim = build(&scene_text(method, FULL, ANISO));
        let n0 = sim.state.particles.len();
        let m = run(&mut sim, 40);
        assert!(m.iter().all(|m| m.particles == n0), "{method}: particle count changed");
        let d = sim.state.solids.dims;
        for x in &sim.state.particles.x {
            let n = d.n();
            assert!((0..3).all(|a| x[a] > 0.0 && x[a] < n[a] as f64 * d.h), "{method}: particle {x:?} outside");
            let c = tflip::sim::particles::cell_of(*x, d.h);
            assert!(!sim.state.solids.is_solid(c), "{method}: particle {x:?} in a solid cell");
        }
        assert!(m.iter().all(|m| m.div_max.is_finite() && m.kinetic_energy.is_finite()));
    }
}

/// A disabled effect is absent from the pipeline, not skipped.
#[test]
fn pipeline_lists_exactly_the_enabled_stages() {
    let sim = build(&scene_text("face-edge", "", ""));
    assert_eq!(sim.pipeline.stage_names(), ["sort", "p2g", "classify", "save-grid", "projection", "g2p", "advect"]);
    let sim = build(&scene_text("face", "gravity = [0.0, 0.0, -10.0]\nsurface_condition = true\ntensor_advection = true\ntop_push = 100.0\nradial = { centre = [7.0, 6.0, 6.0], strength = 10.0 }", ""));
    assert_eq!(
        sim.pipeline.stage_names(),
        [
            "sort",
            "p2g",
            "classify",
            "save-grid",
            "gravity",
            "radial-force",
            "surface-eta",
            "top-push",
            "projection",
            "g2p",
            "advect-tensor"
        ]
    );
}

/// The cheap identity paths (the shared identity mask, the skipped deflection) give the
/// same bits as the general code.
#[test]
fn identity_shortcuts_match_the_general_code() {
    use tflip::ops::OpContext;
    use tflip::projection::{assemble_with, AssemblyOptions};
    let mut sim = build(&scene_text("face-edge", FULL, ANISO));
    run(&mut sim, 3);
    let s = &sim.state;
    let ctx = OpContext::new(&s.classes, &s.tensors);
    for method in [tflip::ops::Method::FaceEdge, tflip::ops::Method::FACE] {
        let fast = assemble_with(method, &ctx, AssemblyOptions { identity_shortcut: true }).matrix;
        let slow = assemble_with(method, &ctx, AssemblyOptions { identity_shortcut: false }).matrix;
        assert_eq!(fast.col_idx, slow.col_idx, "{method}");
        assert!(fast.vals.iter().zip(&slow.vals).all(|(a, b)| a.to_bits() == b.to_bits()), "{method}: values differ");
    }
    let defl = tflip::sim::advection::Deflection::new(&s.tensors, &s.solids);
    let (mut a, mut b) = (s.particles.clone(), s.particles.clone());
    tflip::sim::advection::advect(&mut a, &s.vel, &s.solids, s.dt, Some(&defl), false);
    tflip::sim::advection::advect(&mut b, &s.vel, &s.solids, s.dt, Some(&defl), true);
    assert!(a == b, "advection shortcut differs from the general deflection");
    assert!(a.x != s.particles.x, "the test must move particles");
}

/// The mask cache the simulator assembles through gives the general assembly's matrix bit
/// for bit, for every method, at steps whose fluid cells (and so the neighbourhoods) change,
/// with solids, walls and anisotropic tensors; and it is used (it holds fewer masks than the
/// rows it served).
#[test]
fn cached_masks_give_the_assembled_matrix() {
    use tflip::ops::{Method, OpContext};
    use tflip::projection::{assemble_cached, assemble_with, AssemblyOptions, MaskCache};
    for method in [Method::FaceEdge, Method::FacesOnly, Method::FACE, Method::Isotropic, Method::FaceEdgeCorner] {
        let mut sim = build(&scene_text("face-edge", FULL, ANISO));
        let mut cache = MaskCache::new(method);
        let mut rows = 0;
        for step in 0..6 {
            run(&mut sim, 2);
            let s = &sim.state;
            let ctx = OpContext::new(&s.classes, &s.tensors);
            let cached = assemble_cached(method, &ctx, &mut cache).matrix;
            let general = assemble_with(method, &ctx, AssemblyOptions { identity_shortcut: false }).matrix;
            assert_eq!(cached.row_ptr, general.row_ptr, "{method} step {step}");
            assert_eq!(cached.col_idx, general.col_idx, "{method} step {step}");
            assert!(cached.vals.iter().zip(&general.vals).all(|(a, b)| a.to_bits() == b.to_bits()), "{method} step {step}: values differ");
            rows += cached.nrows;
        }
        assert!(cache.len() < rows / 2, "{method}: {} masks cached for {rows} rows", cache.len());
        // A changed tensor field is seen (its bits differ): the cache starts afresh.
        let s = &mut sim.state;
        let fluid = (0..s.classes.dims.num_cells()).find(|&i| s.classes.classes[i] == tflip::grid::CellClass::Fluid).unwrap();
        s.tensors.tensors[fluid] = tflip::grid::Tensor::isotropic(3.0).unwrap();
        let ctx = OpContext::new(&s.classes, &s.tensors);
        let cached = assemble_cached(method, &ctx, &mut cache).matrix;
        let general = assemble_with(method, &ctx, AssemblyOptions { identity_shortcut: false }).matrix;
        assert!(
            cached.vals.iter().zip(&general.vals).all(|(a, b)| a.to_bits() == b.to_bits()),
            "{method}: a changed field reused stale masks"
        );
    }
}

/// The mask cache keys a mask by its block's tensors *and solid cells*: in a uniform
/// anisotropic field, the fluid cells next to a solid obstacle and the ones away from it
/// share their tensor blocks, and the cached matrix is still the general one bit for bit
/// (every method), with the free surface cutting through the obstacle's neighbourhood.
#[test]
fn cached_masks_tell_solid_neighbourhoods_apart() {
    use tflip::grid::{CellClass, CellClasses, GridDims, Tensor, TensorField};
    use tflip::ops::{Method, OpContext};
    use tflip::projection::{assemble_cached, assemble_with, AssemblyOptions, MaskCache};
    let dims = GridDims::new([9, 8, 10], 0.1);
    let mut classes = CellClasses::filled(dims, CellClass::Fluid);
    for c in dims.cells().collect::<Vec<_>>() {
        if c[2] >= 6 {
            classes.set(c, CellClass::Empty);
        }
        if (3..5).contains(&c[0]) && (3..5).contains(&c[1]) && (2..7).contains(&c[2]) {
            classes.set(c, CellClass::Solid);
        }
    }
    let tensor =
        Tensor::from_eigen([1.0, 0.3, 0.05], nalgebra::Vector3::new(1.0, 1.0, 0.0).normalize(), nalgebra::Vector3::new(0.0, 0.0, 1.0))
            .unwrap();
    let field = TensorField::uniform(dims, tensor);
    let ctx = OpContext::new(&classes, &field);
    for method in [Method::FaceEdge, Method::FacesOnly, Method::FACE, Method::Isotropic, Method::FaceEdgeCorner] {
        let mut cache = MaskCache::new(method);
        let general = assemble_with(method, &ctx, AssemblyOptions { identity_shortcut: false }).matrix;
        // The first assembly computes every row's mask; the second reads them all from the cache.
        for pass in 0..2 {
            let cached = assemble_cached(method, &ctx, &mut cache).matrix;
            assert_eq!(cached.col_idx, general.col_idx, "{method} pass {pass}");
            assert!(cached.vals.iter().zip(&general.vals).all(|(a, b)| a.to_bits() == b.to_bits()), "{method} pass {pass}: values differ");
        }
        assert!(cache.len() * 4 < general.nrows, "{method}: {} masks for {} rows", cache.len(), general.nrows);
    }
}

/// The mask cache compares only the tensors its rows read (the fluid's bounding box grown by
/// one cell) with the bits its block ids came from. A tensor changed in an empty cell next to
/// the fluid is in a fluid cell's block and is seen at once; one changed far from the fluid
/// is read by no row, and is seen by the first assembly whose fluid reaches it. Every
/// assembly gives the general matrix bit for bit (every method).
#[test]
fn cached_masks_see_a_changed_tensor_where_the_fluid_reads_it() {
    use tflip::grid::{CellClass, CellClasses, GridDims, Tensor, TensorField};
    use tflip::ops::{Method, OpContext};
    use tflip::projection::{assemble_cached, assemble_with, AssemblyOptions, MaskCache};
    let dims = GridDims::new([12, 9, 8], 0.1);
    let block = |x: std::ops::Range<i64>| {
        let mut classes = CellClasses::filled(dims, CellClass::Empty);
        for c in dims.cells().collect::<Vec<_>>() {
            if x.contains(&c[0]) && (1..7).contains(&c[1]) && (1..6).contains(&c[2]) {
                classes.set(c, CellClass::Fluid);
            }
        }
        classes
    };
    let tensor =
        Tensor::from_eigen([1.0, 0.3, 0.05], nalgebra::Vector3::new(1.0, 1.0, 0.0).normalize(), nalgebra::Vector3::new(0.0, 0.0, 1.0))
            .unwrap();
    let other =
        Tensor::from_eigen([0.8, 0.5, 0.1], nalgebra::Vector3::new(1.0, 0.0, 1.0).normalize(), nalgebra::Vector3::new(0.0, 1.0, 0.0))
            .unwrap();
    for method in [Method::FaceEdge, Method::FacesOnly, Method::FACE, Method::Isotropic, Method::FaceEdgeCorner] {
        let mut field = TensorField::uniform(dims, tensor);
        let mut cache = MaskCache::new(method);
        let check = |classes: &CellClasses, field: &TensorField, cache: &mut MaskCache, what: &str| {
            let ctx = OpContext::new(classes, field);
            let cached = assemble_cached(method, &ctx, cache).matrix;
            let general = assemble_with(method, &ctx, AssemblyOptions { identity_shortcut: false }).matrix;
            assert!(cached.nrows > 0, "{method} {what}: the test needs fluid");
            assert_eq!(cached.col_idx, general.col_idx, "{method} {what}");
            assert!(cached.vals.iter().zip(&general.vals).all(|(a, b)| a.to_bits() == b.to_bits()), "{method} {what}: stale masks");
        };
        // Fluid in x = 1..4: the cache learns the uniform field's masks.
        let left = block(1..4);
        check(&left, &field, &mut cache, "first assembly");
        // An empty cell next to the fluid is in the blocks of the fluid cells beside it: one
        // on each of the six sides of the fluid's box (x = 0 and 4, y = 0 and 7, z = 0 and 6),
        // each changed alone (a change on another side would start the cache afresh too).
        for cell in [[4, 3, 3], [0, 3, 3], [2, 7, 3], [2, 0, 3], [2, 3, 6], [2, 3, 0]] {
            field.tensors[dims.index(cell)] = other;
            check(&left, &field, &mut cache, &format!("changed next to the fluid at {cell:?}"));
        }
        // Far from the fluid (x = 10): no row reads it; the fluid then reaches it.
        field.tensors[dims.index([10, 4, 2])] = other;
        check(&left, &field, &mut cache, "changed far from the fluid");
        check(&block(8..12), &field, &mut cache, "the fluid reaching the change");
    }
}

/// Each mistake gives an error naming the key and what was expected.
#[test]
fn bad_scene_files_give_the_intended_errors() {
    let good = scene_text("face-edge", FULL, ANISO);
    assert!(scene::parse(&good, "good.toml").is_ok());
    let cases: Vec<(&str, String, &str, &str)> = vec![
        ("unknown key", good.replace("walls = false", "walls = false\nwall = true"), "grid.wall", "unknown field `wall`"),
        ("dt ≤ 0", good.replace("dt = 0.01", "dt = -0.01"), "time.dt", "expected a number in [1e-9, 1e1] s, got -0.01"),
        (
            "unknown method",
            good.replace("method = \"face-edge\"", "method = \"mac\""),
            "projection.method",
            "unknown projection method 'mac'",
        ),
        ("unknown solver", good.replace("tolerance = 1e-11", "solver = \"gmres\""), "projection.solver", "unknown solver 'gmres'"),
        (
            "non-SPD tensor",
            good.replace("eigenvalues = [1.0, 0.1, 0.1], e1", "eigenvalues = [1.0, -0.1, 0.1], e1"),
            "tensors[0].tensor",
            "must be positive",
        ),
        (
            "non-orthonormal",
            good.replace("e1 = [0.0, 1.0, 0.0], e2 = [0.0, 0.0, 1.0]", "e1 = [0.0, 1.0, 0.0], e2 = [0.0, 0.5, 1.0]"),
            "tensors[0].tensor",
            "not orthonormal",
        ),
        ("region outside grid", good.replace("max = [10, 9, 11]", "max = [10, 9, 40]"), "fluid.blocks[0]", "max ≤ size"),
        ("empty region", good.replace("min = [6, 5, 1]", "min = [8, 5, 1]"), "solids[0]", "min < max"),
        ("alpha > 1", good.replace("particles_per_cell = 8", "particles_per_cell = 8\nalpha = 1.5"), "fluid.alpha", "[0, 1]"),
        ("no frames", good.replace("frames = 10", "frames = 0"), "time.frames", "expected 1 to 1000000, got 0"),
        (
            "eta choice for face-edge",
            good.replace("tensor_advection = true", "tensor_advection = true\neta_otherwise = \"zero\""),
            "effects.eta_otherwise",
            "only the face method",
        ),
        // serde buffers a tagged enum, so a bad value inside a rule is reported at its table.
        (
            "bad tensor region",
            good.replace("region = \"j<=i\"", "region = \"i<j\""),
            "tensors[0]",
            "unknown variant `i<j`, expected `all` or `j<=i`",
        ),
        (
            "layer out of range",
            good.replace(
                "[[tensors]]\nkind = \"box\"",
                "[[tensors]]\nkind = \"layer\"\naxis = \"z\"\nindex = 99\ntensor = { isotropic = 2.0 }\n[[tensors]]\nkind = \"box\"",
            ),
            "tensors[0].index",
            "0 ≤ index < 13",
        ),
        ("unknown tensor kind", good.replace("kind = \"circular\"", "kind = \"spiral\""), "tensors[1].kind", "unknown variant `spiral`"),
        (
            "emitter times",
            good.replace(
                "[[solids]]",
                "[[emitters]]\nregion = { min = [1, 1, 1], max = [2, 2, 2] }\nrate = 10.0\nstart = 2.0\nend = 1.0\n[[solids]]",
            ),
            "emitters[0].end",
            "start < end",
        ),
        ("no fluid", good.replace("blocks = [{ min = [3, 2, 5], max = [10, 9, 11] }]", "blocks = []"), "fluid.blocks", "no fluid"),
        ("wrong type", good.replace("dt = 0.01", "dt = \"fast\""), "time.dt", "invalid type"),
    ];
    for (what, text, key, msg) in cases {
        assert_ne!(text, good, "{what}: the mutation did not apply");
        match scene::parse(&text, "bad.toml") {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => {
                assert_eq!(e.file, "bad.toml");
                assert_eq!(e.key, key, "{what}: {e}");
                assert!(e.message.contains(msg), "{what}: message `{}` lacks `{msg}`", e.message);
            }
        }
    }
}

/// Every scene in scenes/ loads, and the 30³ ones and Table 1's particle counts match.
#[test]
fn published_scenes_load_with_the_published_particle_counts() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let s = scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        let want = match s.name.as_str() {
            "pool" => Some(491_520),
            "cube" => Some(185_220),
            "dam" => Some(126_000),
            "isotropic" => Some(327_680),
            name if name.starts_with("cloth") => Some(0),
            _ => Some(32_000),
        };
        assert_eq!(Some(s.initial_particles()), want, "{}", s.name);
        n += 1;
    }
    assert_eq!(n, 17, "one scene per published experiment and variant");
}

/// The warm start changes how the solver gets there, not where: warm and cold runs agree to
/// the solver tolerance's effect, and the warm one needs fewer iterations in all.
#[test]
fn warm_started_solves_give_the_same_flow_with_fewer_iterations() {
    let text = scene_text("face-edge", FULL, ANISO);
    let cold_text = text.replace("tolerance = 1e-11", "tolerance = 1e-11\nwarm_start = false");
    let (mut warm, mut cold) = (build(&text), build(&cold_text));
    let (mw, mc) = (run(&mut warm, 12), run(&mut cold, 12));
    let its = |m: &[StepMetrics]| m.iter().map(|m| m.solver_iterations).sum::<usize>();
    assert!(its(&mw) < its(&mc), "warm {} vs cold {} iterations", its(&mw), its(&mc));
    let (pw, pc) = (&warm.state.particles, &cold.state.particles);
    assert_eq!(pw.len(), pc.len());
    let worst = pw.x.iter().zip(&pc.x).flat_map(|(a, b)| (0..3).map(move |d| (a[d] - b[d]).abs())).fold(0.0, f64::max);
    assert!(worst < 1e-6, "warm and cold particle positions differ by {worst:e} m");
}

/// Frames are on the 1/fps clock (S6, §5.1 "30 quadros por segundo"): frame n is written
/// after the first step whose end time reaches n/30, so 600 frames are 20 s whatever Δt.
#[test]
fn frames_are_written_on_the_output_clock() {
    let scene_with =
        |dt: &str| scene::parse(&scene_text("face-edge", "", "").replace("dt = 0.01", &format!("dt = {dt}")), "clock.toml").unwrap();
    let s = scene_with("0.01");
    let steps: Vec<u64> = (1..=6).map(|n| s.frame_step(n)).collect();
    assert_eq!(steps, [4, 7, 10, 14, 17, 20], "Δt = 0.01 s: frames of 4, 3, 3 steps");
    assert_eq!(s.frame_step(600), 2000, "600 frames are 20 s");
    for dt in ["0.01", "0.005", "0.0035", "0.001", "0.03"] {
        let s = scene_with(dt);
        for n in 1..=700 {
            let k = s.frame_step(n);
            let t = |step: u64| step as f64 * s.time.dt;
            assert!(t(k) >= n as f64 / 30.0 - 1e-12 && t(k - 1) < n as f64 / 30.0 - 1e-12, "Δt {dt}, frame {n}: step {k} (t = {})", t(k));
        }
    }
    // A step longer than the frame interval: every frame still gets its own step.
    let s = scene_with("0.05");
    assert_eq!((1..=4).map(|n| s.frame_step(n)).collect::<Vec<_>>(), [1, 2, 3, 4]);
}

/// The adaptive step keeps the clock: every frame ends exactly at n/30 s, no step exceeds
/// the largest Δt or one frame interval, the steps inside a frame are equal, and the metrics'
/// Δt add up to the time.
#[test]
fn adaptive_steps_land_every_frame_on_the_clock() {
    let text = scene_text("face-edge", FULL, "").replace("dt = 0.01", "dt = 0.05\nadaptive = true\ncfl = 0.05");
    let sc = scene::parse(&text, "adaptive.toml").unwrap();
    let mut ends = Vec::new();
    let run = tflip_harness::runner::run_observed(sc, 8, |f, st| ends.push((f, st.time))).unwrap();
    for (f, t) in &ends {
        assert_eq!(*t, *f as f64 / 30.0, "frame {f} ends at {t} s");
    }
    let mut start = 0;
    for (f, &end) in run.frame_ends.iter().enumerate() {
        let m = &run.metrics[start..end];
        assert!(
            m.iter().all(|m| m.dt > 0.0 && m.dt <= 1.0 / 30.0 + 1e-15),
            "frame {}: {:?}",
            f + 1,
            m.iter().map(|m| m.dt).collect::<Vec<_>>()
        );
        let spread = m.iter().map(|m| m.dt).fold(0.0, f64::max) - m.iter().map(|m| m.dt).fold(f64::INFINITY, f64::min);
        assert!(spread <= 1e-15, "frame {}: unequal steps", f + 1);
        let sum: f64 = m.iter().map(|m| m.dt).sum();
        assert!((sum - 1.0 / 30.0).abs() <= 1e-14, "frame {}: steps add up to {sum}", f + 1);
        start = end;
    }
    assert!(run.metrics.iter().all(|m| m.courant <= 0.05 * (1.0 + 1e-12)), "a step past its Courant number");
    assert!(run.metrics.len() > 8, "the velocity never asked for a shorter step than a frame");
}

/// A state that needs a shorter step than `time.dt_min` stops the run with the typed error,
/// its numbers in the message.
#[test]
fn an_adaptive_step_below_dt_min_is_an_error() {
    let text = scene_text("face-edge", FULL, "").replace("dt = 0.01", "dt = 0.01\nadaptive = true\ncfl = 0.05\ndt_min = 0.01");
    let mut sim = build(&text);
    let err = (0..200).find_map(|_| sim.pipeline.step(&mut sim.state).err()).expect("gravity makes the step too short");
    let tflip::sim::SimError::TimeStep { source, .. } = &err else { panic!("{err:?}") };
    // The predicted step meets Δt (U0 + g Δt) = C h (no tensors here: D = 0).
    let bound = source.needed * (source.speed + 10.0 * source.needed);
    assert!(source.needed < 0.01 && (bound - 0.05).abs() < 1e-12, "{source:?}: {bound}");
    assert!(err.to_string().contains("below time.dt_min = 1.000e-2 s"), "{err}");
}

/// 5.2.2 puts "4 dessas camadas de tensores lineares no fundo do domínio", and in 5.2.3 the
/// fluid touches "o chão do domínio enquanto ainda está sob influência do campo linear": the
/// 30³ scenes' linear fields are the 4 layers k = 0..=3 on the floor (S7).
#[test]
fn published_fields_lie_on_the_floor() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes");
    for name in ["parameters_a", "parameters_b", "parameters_c", "parameters_d", "discontinuous", "comparison_face", "comparison_face_edge"]
    {
        let s = scene::load(&std::path::Path::new(dir).join(format!("{name}.toml"))).unwrap();
        let f = scene::build_tensor_field(&s);
        let layers: Vec<i64> = (0..s.grid.size[2] as i64)
            .filter(|&k| {
                (0..s.grid.size[0] as i64)
                    .any(|i| (0..s.grid.size[1] as i64).any(|j| f.tensors[f.dims.index([i, j, k])] != tflip::grid::Tensor::IDENTITY))
            })
            .collect();
        assert_eq!(layers, [0, 1, 2, 3], "{name}: anisotropic layers");
    }
}

/// A solve that cannot converge stops the step with the typed error kept as the source:
/// `SimError::Projection` → `ProjectionError::Solve` → `SolveError::NoConvergence`.
#[test]
fn a_failed_solve_keeps_its_typed_error() {
    use std::error::Error;
    let text = scene_text("face-edge", FULL, ANISO).replace("tolerance = 1e-11", "tolerance = 1e-11\nmax_iterations = 1");
    let mut sim = build(&text);
    let err = sim.pipeline.step(&mut sim.state).expect_err("one iteration cannot reach 1e-11");
    let tflip::sim::SimError::Projection { step: 0, source } = &err else { panic!("{err:?}") };
    let tflip::projection::ProjectionError::Solve(solve) = source else { panic!("{source:?}") };
    assert!(matches!(solve, tflip::linsolve::SolveError::NoConvergence { iterations: 1, .. }), "{solve:?}");
    let chain = err.source().and_then(|s| s.source()).expect("the solve error at the end of the chain");
    assert_eq!(chain.to_string(), solve.to_string());
}

/// The particle kernels run [`tflip::grid::LANES`] particles at a time. Each particle's
/// result must be its own RK3 step and G2P update, bit for bit: here restated point by point
/// (the scalar stencil, sampler and deflection, Ralston's weights, the clamp and the solid
/// rule), for particles of a running scene plus particles everywhere in the box, on and
/// past its walls, far outside and not finite; with no deflection and with both readings;
/// in the AVX2 build (where the CPU has it) and the baseline build. Twice: in the
/// anisotropic field of the other tests, and in one of isotropic gains beside a linear box
/// (where groups of particles whose neighbourhoods are all isotropic take the deflection's
/// one-sum path, and groups that straddle the linear box the general one).
#[test]
fn lane_kernels_are_the_one_particle_rk3_and_g2p() {
    lanes_are_one_particle(ANISO);
    lanes_are_one_particle(ISOTROPIC_GAINS);
}

/// Isotropic gains 0.1 (below) and 6 (above, one half), and a linear box in the other half.
const ISOTROPIC_GAINS: &str = r#"
[[solids]]
min = [6, 5, 1]
max = [8, 7, 3]
[[tensors]]
kind = "box"
min = [0, 0, 0]
max = [14, 12, 7]
tensor = { isotropic = 0.1 }
[[tensors]]
kind = "box"
min = [0, 0, 7]
max = [7, 12, 13]
tensor = { isotropic = 6.0 }
[[tensors]]
kind = "box"
min = [9, 0, 8]
max = [14, 12, 13]
tensor = { eigenvalues = [1.0, 0.1, 0.1], e1 = [0.0, 1.0, 0.0], e2 = [0.0, 0.0, 1.0] }
"#;

fn lanes_are_one_particle(field: &str) {
    use tflip::grid::lanes::{set_simd, Simd};
    use tflip::grid::{CellClass, PointStencil};
    use tflip::sim::advection::{advect, Deflection, Reading};
    use tflip::sim::particles::cell_of;
    use tflip::sim::transfer::{grid_to_particles, VelocitySampler};
    let mut sim = build(&scene_text("face-edge", FULL, field));
    run(&mut sim, 3);
    let s = &sim.state;
    let (d, dt) = (s.solids.dims, s.dt);
    let hi = [d.nx, d.ny, d.nz].map(|n| n as f64 * d.h);
    let mut p = s.particles.clone();
    let mut rng = tflip::sim::rng::Rng::new(0x2545_f491_4f6c_dd1d);
    let mut unit = || rng.uniform();
    for _ in 0..1500 {
        let x = hi.map(|h| (-0.05 + 1.1 * unit()) * h);
        let v = [0; 3].map(|_| 4.0 * unit() - 2.0);
        p.push(x, v);
    }
    for far in [1e12, -1e12, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        p.push([0.3, far, 0.4], [0.1, 0.2, 0.3]);
    }
    if p.len().is_multiple_of(tflip::grid::LANES) {
        p.push([0.41, 0.52, 0.63], [0.0, 0.0, -1.0]); // a padded last group
    }
    let sampler = VelocitySampler::new(&s.vel);
    let mut defl = Deflection::new(&s.tensors, &s.solids);
    let bits = |v: &[[f64; 3]]| v.iter().flat_map(|x| x.map(f64::to_bits)).collect::<Vec<_>>();
    let mut moved_by_deflection = 0;
    for reading in [None, Some(Reading::Path), Some(Reading::Acceleration)] {
        if let Some(r) = reading {
            defl.reading = r;
        }
        let defl = reading.map(|_| &defl);
        // The point-by-point statement of one RK3 step (advection.rs, eq. 3.20).
        let stage = |x: [f64; 3]| {
            let st = PointStencil::new(&d, x);
            let u = sampler.at(&st);
            match defl {
                None => (u, [0.0; 3]),
                Some(df) => {
                    let du = df.apply(&st, st.cell(&d), u, false);
                    ([0, 1, 2].map(|a| u[a] + dt * du[a]), du)
                }
            }
        };
        let mut want = p.clone();
        for (x, v) in want.x.iter_mut().zip(want.v.iter_mut()) {
            let x0 = *x;
            let (k1, a1) = stage(x0);
            let (k2, a2) = stage([0, 1, 2].map(|a| x0[a] + 0.5 * dt * k1[a]));
            let (k3, a3) = stage([0, 1, 2].map(|a| x0[a] + 0.75 * dt * k2[a]));
            if reading == Some(Reading::Acceleration) {
                for a in 0..3 {
                    v[a] += dt * (2.0 / 9.0 * a1[a] + 3.0 / 9.0 * a2[a] + 4.0 / 9.0 * a3[a]);
                }
            }
            let x1 = [0, 1, 2]
                .map(|a| (x0[a] + dt * (2.0 / 9.0 * k1[a] + 3.0 / 9.0 * k2[a] + 4.0 / 9.0 * k3[a])).clamp(1e-9 * d.h, hi[a] - 1e-9 * d.h));
            if s.solids.get(cell_of(x1, d.h)) != CellClass::Solid && x1.iter().all(|c| c.is_finite()) {
                *x = x1;
            }
        }
        for simd in [Simd::Auto, Simd::Baseline] {
            set_simd(simd);
            let mut got = p.clone();
            advect(&mut got, &s.vel, &s.solids, dt, defl, false);
            assert_eq!(bits(&got.x), bits(&want.x), "{reading:?}, {simd:?}: positions");
            assert_eq!(bits(&got.v), bits(&want.v), "{reading:?}, {simd:?}: velocities");
        }
        set_simd(Simd::Auto);
        if reading.is_some() {
            let mut plain = p.clone();
            advect(&mut plain, &s.vel, &s.solids, dt, None, false);
            moved_by_deflection = bits(&plain.x).iter().zip(bits(&want.x)).filter(|(a, b)| *a != b).count();
        }
    }
    assert!(moved_by_deflection > 100, "the deflection must act on the test's particles ({moved_by_deflection} coordinates)");
    // G2P: (1 − α) u_p + I(û_new − (1 − α) û_saved), the saved grid a scaled copy.
    let mut saved = s.vel.clone();
    for c in tflip::grid::layout::velocity_components(&d, saved.layout()) {
        saved.component_mut(c.storage).iter_mut().for_each(|u| *u *= 0.7);
    }
    let alpha = 0.05;
    let mut w = s.vel.clone();
    for c in tflip::grid::layout::velocity_components(&d, w.layout()) {
        let old = saved.component(c.storage).to_vec();
        w.component_mut(c.storage).iter_mut().zip(&old).for_each(|(u, o)| *u -= (1.0 - alpha) * o);
    }
    let sw = VelocitySampler::new(&w);
    let mut want = p.clone();
    for (v, x) in want.v.iter_mut().zip(&want.x) {
        let iw = sw.at(&PointStencil::new(&d, *x));
        *v = [0, 1, 2].map(|a| (1.0 - alpha) * v[a] + iw[a]);
    }
    for simd in [Simd::Auto, Simd::Baseline] {
        set_simd(simd);
        let mut got = p.clone();
        grid_to_particles(&mut got, &s.vel, &saved, alpha);
        assert_eq!(bits(&got.v), bits(&want.v), "G2P, {simd:?}");
    }
    set_simd(Simd::Auto);
}

/// P2G (four particles at a time, blocks of planes split between threads by sample rows)
/// gives the bits of the one-particle statement of eq. 2.44: per sample, the weight sum and
/// the weighted velocity component summed over the particles in sorted order, samples of
/// weight 0 skipped, then divided (0 where no particle contributes), the particles taken by
/// blocks of two cell planes, the even blocks first (P2G's two passes). On scene particles and
/// on a crowded floor layer (which makes P2G split its block between threads), for every
/// layout, on 1 and 4 threads, in the AVX2 and the baseline builds.
#[test]
fn p2g_is_the_one_particle_accumulation() {
    use tflip::grid::lanes::{set_simd, Simd};
    use tflip::grid::layout::velocity_components;
    use tflip::grid::{Layout, PointStencil, StaggeredVelocity};
    use tflip::sim::particles::sort_by_cell;
    use tflip::sim::transfer::particles_to_grid;
    let mut sim = build(&scene_text("face-edge", FULL, ANISO));
    run(&mut sim, 3);
    let d = sim.state.solids.dims;
    let hi = [d.nx, d.ny, d.nz].map(|n| n as f64 * d.h);
    let mut p = sim.state.particles.clone();
    let mut rng = tflip::sim::rng::Rng::new(0x9e37_79b9_7f4a_7c15);
    for k in 0..6000 {
        // Two thirds in the lowest block of cell planes (z below 2h), a few past the walls.
        let z = if k % 3 == 0 { (-0.05 + 1.1 * rng.uniform()) * hi[2] } else { 2.0 * d.h * rng.uniform() };
        let x = [(-0.05 + 1.1 * rng.uniform()) * hi[0], (-0.05 + 1.1 * rng.uniform()) * hi[1], z];
        p.push(x, [0; 3].map(|_| 4.0 * rng.uniform() - 2.0));
    }
    for far in [1e12, -1e12] {
        p.push([0.3, far, 0.4], [0.1, 0.2, 0.3]);
    }
    // Inside, on cell faces and centres: samples of weight 0 on some lattices (skipped, or
    // added as +0), with a velocity of −0 and one not finite (whose samples of weight 0 must
    // stay untouched).
    for (k, v) in [[-0.0, 0.5, -0.0], [1.0, f64::NAN, -2.0], [-0.0, -0.0, -0.0]].into_iter().enumerate() {
        for x in [[2.0, 3.5, 2.0], [3.0, 2.0, 4.5], [2.5, 2.5, 3.0 + k as f64]] {
            p.push(x.map(|c| c * d.h), v);
        }
    }
    let bins = sort_by_cell(&mut p, &d);
    let bits = |v: &StaggeredVelocity, layout| {
        velocity_components(&d, layout).iter().flat_map(|c| v.component(c.storage).iter().map(|u| u.to_bits())).collect::<Vec<_>>()
    };
    for layout in [Layout::Faces, Layout::FacesEdges, Layout::FacesEdgesCorners] {
        let mut want = StaggeredVelocity::zeros(d, layout);
        for c in velocity_components(&d, layout) {
            let mut sums = vec![[0.0f64; 2]; c.lattice.len()];
            // The particles of the even blocks of two cell planes, then of the odd ones, in
            // sorted order (particles_to_grid's passes): a sample between two blocks takes
            // its contributions in that order.
            let plane = d.nx * d.ny;
            let order = [0, 1]
                .into_iter()
                .flat_map(|parity| (0..d.nz).filter(move |z| (z / 2) % 2 == parity))
                .flat_map(|z| bins.range(z * plane, (z + 1) * plane));
            for (x, v) in order.map(|i| (&p.x[i], &p.v[i])) {
                PointStencil::new(&d, *x).block(&c.lattice).for_each(|i, w| {
                    if w != 0.0 {
                        sums[i][0] += w;
                        sums[i][1] += w * v[c.comp.index()];
                    }
                });
            }
            for (u, s) in want.component_mut(c.storage).iter_mut().zip(&sums) {
                *u = if s[0] > 0.0 { s[1] / s[0] } else { 0.0 };
            }
        }
        for threads in [1, 4] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            for simd in [Simd::Auto, Simd::Baseline] {
                set_simd(simd);
                let got = pool.install(|| particles_to_grid(&d, &p, &bins, layout));
                let (g, w) = (bits(&got, layout), bits(&want, layout));
                let bad: Vec<usize> = (0..g.len()).filter(|&i| g[i] != w[i]).collect();
                assert!(
                    bad.is_empty(),
                    "{layout:?}, {threads} threads, {simd:?}: {} of {} differ, first {:?} {} vs {}",
                    bad.len(),
                    g.len(),
                    bad.first(),
                    f64::from_bits(g[bad[0]]),
                    f64::from_bits(w[bad[0]])
                );
            }
            set_simd(Simd::Auto);
        }
    }
}
