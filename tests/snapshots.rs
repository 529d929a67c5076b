//! insta snapshots (in the top-level `snapshots/`): masks of every method for the canonical
//! tensors of Figure 5, and divergence histories and pressure solutions of small versions
//! of the dam, pool, cube and discontinuous-field scenes (tests/scenes/*.toml say how each
//! relates to the published one). Values are rounded for review; hard tolerances are
//! `assert!`s. Update with `INSTA_UPDATE=always cargo test --test snapshots` (or
//! `cargo insta test --accept`), then review `git diff snapshots/`.
mod common;
use std::fmt::Write;
use tflip::grid::{CellClass, CellClasses, GridDims, TensorField};
use tflip::ops::mask::cell_mask;
use tflip::ops::{Method, OpContext};

macro_rules! with_snapshot_dir {
    ($b:block) => {{
        let mut s = insta::Settings::clone_current();
        s.set_snapshot_path(concat!(env!("CARGO_MANIFEST_DIR"), "/snapshots"));
        s.set_prepend_module_to_snapshot(false);
        s.bind(|| $b)
    }};
}

/// Six significant digits; exact zeros (and −0) print as 0.
fn sig(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:+.5e}")
    }
}

#[test]
fn figure5_masks() {
    let mut out = String::new();
    for (name, t) in common::figure5_tensors() {
        for method in [Method::FaceEdge, Method::FacesOnly, Method::FACE, Method::FACE_LITERAL, Method::Isotropic] {
            let dims = GridDims::new([3, 3, 3], 1.0);
            let classes = CellClasses::filled(dims, CellClass::Fluid);
            let m = cell_mask(method, &OpContext::new(&classes, &TensorField::uniform(dims, t)), [1, 1, 1]);
            writeln!(out, "{name} / {method}  (rows: di = -1, 0, 1; within a row dj = -1, 0, 1 blocks of dk = -1, 0, 1)").unwrap();
            for di in 0..3 {
                let row: Vec<String> = (0..9).map(|k| format!("{:>13}", sig(m[di * 9 + k]))).collect();
                writeln!(out, "  {}", row.join(" ")).unwrap();
            }
        }
    }
    with_snapshot_dir!({ insta::assert_snapshot!("figure5_masks", out) });
}

/// Below these a divergence after projection is solver noise (max, and sum over ≤ 1000
/// cells), printed as "<1e-9" / "<1e-6".
const NOISE: f64 = 1e-9;
const NOISE_SUM: f64 = 1e-6;
/// Below these a divergence before projection is round-off of a divergence-free field (a
/// block in free fall: ~1e-16 per cell), printed as "<1e-12" / "<1e-10".
const ROUND_OFF: f64 = 1e-12;
const ROUND_OFF_SUM: f64 = 1e-10;

fn history(scene_file: &str, steps: usize) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes").join(scene_file);
    let scene = tflip::scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let method = scene.projection.method;
    let mut sim = tflip::scene::build(scene);
    let mut out = format!("{scene_file}: method {method}\nstep  max|div| before   sum|div| before  max|div| after  sum|div| after  its\n");
    for _ in 0..steps {
        let m = sim.pipeline.step(&mut sim.state).unwrap_or_else(|e| panic!("{scene_file}: {e}"));
        let after = |v: f64, noise: f64| if v < noise { format!("<{noise:.0e}") } else { format!("{v:.3e}") };
        let before = |v: f64, noise: f64| if v < noise { format!("<{noise:.0e}") } else { sig(v) };
        writeln!(
            out,
            "{:4}  {:>15}  {:>15}  {:>14}  {:>14}  {:3}",
            m.step,
            before(m.div_before_max, ROUND_OFF),
            before(m.div_before_sum, ROUND_OFF_SUM),
            after(m.div_max, NOISE),
            after(m.div_sum, NOISE_SUM),
            m.solver_iterations
        )
        .unwrap();
        if method.is_consistent() {
            assert!(m.div_max <= NOISE.max(1e-9 * m.div_before_max), "{scene_file} step {}: max|div| {:e}", m.step, m.div_max);
        }
    }
    // The pressure solution of the last step along the vertical column through the centre.
    let s = &sim.state;
    let d = s.classes.dims;
    let p = &s.projection.as_ref().unwrap().cell_p;
    writeln!(out, "pressure (Pa) at the last step, column i = {}, j = {}:", d.nx / 2, d.ny / 2).unwrap();
    for k in 0..d.nz as i64 {
        let c = [d.nx as i64 / 2, d.ny as i64 / 2, k];
        let class = match s.classes.get(c) {
            CellClass::Fluid => "fluid",
            CellClass::Empty => "empty",
            CellClass::Solid => "solid",
        };
        writeln!(out, "  k = {k:2}  {class:5}  {}", sig(p[d.index(c)])).unwrap();
    }
    out
}

#[test]
fn pool_history() {
    let h = history("pool_small.toml", 12);
    with_snapshot_dir!({ insta::assert_snapshot!("pool_small_history", h) });
}

#[test]
fn cube_history() {
    let h = history("cube_small.toml", 40);
    with_snapshot_dir!({ insta::assert_snapshot!("cube_small_history", h) });
}

#[test]
fn dam_history() {
    let h = history("dam_small.toml", 40);
    with_snapshot_dir!({ insta::assert_snapshot!("dam_small_history", h) });
}

#[test]
fn discontinuous_history() {
    let h = history("discontinuous_small.toml", 60);
    with_snapshot_dir!({ insta::assert_snapshot!("discontinuous_small_history", h) });
}
