//! Hard cases stay numerically stable: extreme anisotropy (λ3 = 1e-5 walls, linear tensors
//! with λ2 = λ3 = 0.01), rotated fields (the paraboloid), the discontinuous field and gains
//! of 6, at the largest Δt the thesis used for each, for long enough to cross the tensor
//! region. Asserted per step: finite values, converged solves (a failed solve is an error),
//! max |div| at solver tolerance for the consistent methods, particles in the domain, and
//! kinetic energy bounded by what gravity can have supplied (times the deflection's gain).
use tflip::scene;

struct Case {
    name: &'static str,
    dt: f64,
    steps: usize,
    /// Largest eigenvalue in the field (gain of the deflection when > 1).
    lambda_max: f64,
    tensors: &'static str,
}

const CASES: [Case; 6] = [
    Case {
        name: "wall_1e-5",
        dt: 0.005,
        steps: 160,
        lambda_max: 1.0,
        tensors: r#"[[tensors]]
kind = "layer"
axis = "z"
index = 3
tensor = { eigenvalues = [1.0, 1.0, 1e-5], e1 = [1.0, 0.0, 0.0], e2 = [0.0, 1.0, 0.0] }"#,
    },
    Case {
        name: "linear_0.01_rotated",
        dt: 0.01,
        steps: 100,
        lambda_max: 1.0,
        tensors: r#"[[tensors]]
kind = "box"
min = [0, 0, 1]
max = [14, 14, 5]
tensor = { eigenvalues = [1.0, 0.01, 0.01], e1 = [0.7071067811865476, 0.7071067811865476, 0.0], e2 = [0.0, 0.0, 1.0] }"#,
    },
    Case { name: "paraboloid_0.2", dt: 0.01, steps: 100, lambda_max: 1.0, tensors: "[[tensors]]\nkind = \"paraboloid\"\nlambda3 = 0.2" },
    Case {
        name: "discontinuous_j_le_i",
        dt: 0.01,
        steps: 100,
        lambda_max: 1.0,
        tensors: r#"[[tensors]]
kind = "circular"
centre = [7.0, 7.0]
k_min = 1
k_max = 4
eigenvalues = [1.0, 0.1, 0.1]
region = "j<=i""#,
    },
    Case {
        name: "planar_pool_dt_0.03",
        dt: 0.03,
        steps: 40,
        lambda_max: 1.0,
        tensors: r#"[[tensors]]
kind = "layer"
axis = "z"
index = 3
tensor = { eigenvalues = [1.0, 1.0, 0.1], e1 = [1.0, 0.0, 0.0], e2 = [0.0, 1.0, 0.0] }"#,
    },
    Case {
        name: "gain_6_linear_and_isotropic",
        dt: 0.005,
        steps: 160,
        lambda_max: 6.0,
        tensors: r#"[[tensors]]
kind = "box"
min = [0, 0, 1]
max = [7, 14, 4]
tensor = { isotropic = 6.0 }
[[tensors]]
kind = "box"
min = [7, 0, 1]
max = [14, 14, 4]
tensor = { eigenvalues = [6.0, 0.01, 0.01], e1 = [0.0, 1.0, 0.0], e2 = [0.0, 0.0, 1.0] }"#,
    },
];

fn text_with(case: &Case, method: &str, surface: bool) -> String {
    format!(
        r#"name = "{name}"
[grid]
size = [14, 14, 14]
walls = false
[time]
dt = {dt}
frames = 1
[fluid]
particles_per_cell = 8
blocks = [{{ min = [3, 3, 6], max = [11, 11, 11] }}]
[projection]
method = "{method}"
tolerance = 1e-10
max_iterations = 3000
[effects]
gravity = [0.0, 0.0, -10.0]
surface_condition = {surface}
tensor_advection = true
{tensors}
"#,
        name = case.name,
        dt = case.dt,
        tensors = case.tensors
    )
}

/// Run a case; returns (max kinetic energy, the gravity bound at t = 0).
fn run_case(case: &Case, method: &str, surface: bool) -> (f64, f64) {
    let g = 10.0;
    {
        {
            let what = format!("{} / {method} / surface {surface}", case.name);
            let sc = scene::parse(&text_with(case, method, surface), &what).unwrap_or_else(|e| panic!("{e}"));
            let consistent = sc.projection.method.is_consistent();
            let mut sim = scene::build(sc);
            let m = sim.state.particle_mass;
            let n = sim.state.particles.len();
            // Energy gravity can supply: every particle falling to z = 0.
            let potential: f64 = sim.state.particles.x.iter().map(|x| m * g * x[2]).sum();
            let mut ke_max: f64 = 0.0;
            let mut entered = 0usize;
            for _ in 0..case.steps {
                let step = sim.pipeline.step(&mut sim.state).unwrap_or_else(|e| panic!("{what}: {e}"));
                let t = step.time;
                let gain = (2.0 * (case.lambda_max - 1.0) * t).exp();
                assert!(step.kinetic_energy.is_finite() && step.div_max.is_finite(), "{what}: non-finite at step {}", step.step);
                assert!(
                    step.kinetic_energy <= potential * gain,
                    "{what} step {}: kinetic energy {:.4e} J > bound {:.4e} J",
                    step.step,
                    step.kinetic_energy,
                    potential * gain
                );
                if consistent {
                    assert!(
                        step.div_max <= 1e-9_f64.max(1e-8 * step.div_before_max),
                        "{what} step {}: max|div| {:e} (before {:e})",
                        step.step,
                        step.div_max,
                        step.div_before_max
                    );
                }
                ke_max = ke_max.max(step.kinetic_energy);
                let st = &sim.state;
                entered += st
                    .particles
                    .x
                    .iter()
                    .filter(|x| {
                        // in the tensor region, or resting right on it (a barrier)
                        let c = tflip::sim::particles::cell_of(**x, st.solids.dims.h);
                        let below = [c[0], c[1], c[2] - 1];
                        [c, below].iter().any(|c| !st.tensors.get(*c).eq(&nalgebra::Matrix3::identity()))
                    })
                    .count();
            }
            let d = sim.state.solids.dims;
            assert_eq!(sim.state.particles.len(), n, "{what}");
            assert!(sim.state.particles.x.iter().all(|x| (0..3).all(|a| x[a] > 0.0 && x[a] < d.n()[a] as f64)), "{what}: outside");
            println!(
                "{what:45} KE max {ke_max:10.3e} J (bound {potential:9.3e} × gain), particle-steps in or on the tensor region: {entered}"
            );
            assert!(entered > 0, "{what}: no particle reached the tensor region in {} steps", case.steps);
            (ke_max, potential)
        }
    }
}

#[test]
fn hard_cases_stay_stable() {
    for case in &CASES {
        for method in ["face-edge", "faces-only", "face"] {
            // The chapter-4 surface rule with a gain is the finding below, not stable.
            let surface = !(case.lambda_max > 1.0 && method != "face");
            run_case(case, method, surface);
        }
    }
}

/// Finding (docs/deviations.md S10): the chapter-4 surface rule (eq. 4.14, `u ↦ T_m u` at
/// every fluid–empty face and edge, every step) multiplies boundary velocities by up to λ
/// per step whatever Δt is. With a gain of 6 the kinetic energy leaves any bound gravity and
/// the deflection allow (~1e8 J against ~1e4 J here); without the rule the same scene stays
/// bounded. The face method's η rule clips η ≤ 1 and has no such growth.
#[test]
fn finding_tensor_surface_rule_with_gain_is_unstable() {
    let case = &CASES[5];
    assert!(case.lambda_max > 1.0);
    for method in ["face-edge", "faces-only"] {
        let cfg = |surface: bool| {
            let sc = scene::parse(&text_with(case, method, surface), "gain").unwrap();
            let mut sim = scene::build(sc);
            let m = sim.state.particle_mass;
            let potential: f64 = sim.state.particles.x.iter().map(|x| m * 10.0 * x[2]).sum();
            let mut worst: f64 = 0.0;
            for _ in 0..case.steps {
                let s = sim.pipeline.step(&mut sim.state).unwrap();
                worst = worst.max(s.kinetic_energy / (potential * (2.0 * (case.lambda_max - 1.0) * s.time).exp()));
            }
            worst
        };
        let (with, without) = (cfg(true), cfg(false));
        println!("{method}: worst KE / bound with the rule {with:.3e}, without {without:.3e}");
        assert!(without <= 1.0, "{method}: without the surface rule KE / bound = {without}");
        assert!(with > 1.0, "{method}: the rule no longer amplifies (KE / bound = {with}); update docs/deviations.md S10");
    }
}
