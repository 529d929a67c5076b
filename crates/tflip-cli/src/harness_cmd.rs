//! `tflip table1`, `tflip divergence-history`, `tflip audit`.
use clap::Args;
use std::io::Write;
use std::path::PathBuf;
use tflip_harness::shard::Shard;
use tflip_harness::{audit, behaviour, cfl_study, history, machine, plot, sweep, table1};
use tflip_io::atomic::write_atomic;
use tflip_linsolve::SolverKind;
use tflip_ops::Method;

/// A progress line: rewritten in place on a terminal, one line each when stderr is a file or
/// a pipe (a log then reads line by line instead of as one line of carriage returns).
fn status(text: &str, last: bool) {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        eprint!("\r{text}\x1b[K"); // erase what a longer earlier line left
        std::io::stderr().flush().ok();
        if last {
            end_status();
        }
    } else {
        eprintln!("{text}");
    }
}

/// End the line [`status`] rewrites (on a terminal; elsewhere every status is a whole line).
fn end_status() {
    if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        eprintln!();
    }
}

fn progress(what: &str, frame: usize, of: usize) {
    if frame == of || frame.is_multiple_of(10) || of <= 30 {
        status(&format!("{what}: frame {frame}/{of}"), frame == of);
    }
}

#[derive(Args)]
pub struct Table1Args {
    /// Frames per experiment (default: each scene's 600; use a few for a quick look).
    #[arg(long)]
    frames: Option<usize>,
    /// Only rows whose name or scene file contains this.
    #[arg(long)]
    only: Option<String>,
    /// Directory of the scene files.
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// Also write the table to this file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only shard I of N (rows I, I+N, I+2N, … of the selection), e.g. `--shard 2/4`.
    #[arg(long)]
    shard: Option<Shard>,
    /// Write the rows as JSON (for `tflip table1-merge`).
    #[arg(long)]
    json: Option<PathBuf>,
}

pub fn table1(a: Table1Args) -> Result<(), String> {
    if a.frames == Some(0) {
        return Err("--frames must be at least 1".into());
    }
    let rows = table1::run_table(&a.scenes, a.frames, a.only.as_deref(), a.shard, progress)?;
    let md = table1::markdown(&rows, &machine::description());
    println!("{md}");
    if let Some(p) = a.out {
        write_atomic(&p, &md)?;
    }
    if let Some(p) = a.json {
        write_atomic(&p, table1::to_json(&rows, &machine::description()))?;
    }
    Ok(())
}

#[derive(Args)]
pub struct Table1MergeArgs {
    /// JSON files written by `tflip table1 --shard I/N --json FILE`.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Also write the merged table to this file.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn table1_merge(a: Table1MergeArgs) -> Result<(), String> {
    let texts = a
        .files
        .iter()
        .map(|f| std::fs::read_to_string(f).map(|t| (f.display().to_string(), t)).map_err(|e| format!("{}: {e}", f.display())))
        .collect::<Result<Vec<_>, _>>()?;
    let (rows, machines) = table1::merge(&texts)?;
    let ran_on = if machines.iter().all(|m| m.is_empty()) { "machines not recorded".to_string() } else { machines.join("; ") };
    let md = table1::markdown(&rows, &format!("{ran_on}; merged from {} shard files", a.files.len()));
    println!("{md}");
    if let Some(p) = a.out {
        write_atomic(&p, &md)?;
    }
    Ok(())
}

#[derive(Args)]
pub struct HistoryArgs {
    /// Frames of each run (the thesis ran 600).
    #[arg(long, default_value_t = 600)]
    frames: usize,
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// Output directory for divergence_history.csv, divergence_max.png, divergence_sum.png.
    #[arg(long, default_value = "out/divergence_history")]
    out: PathBuf,
}

pub fn history(a: HistoryArgs) -> Result<(), String> {
    if a.frames == 0 {
        return Err("--frames must be at least 1".into());
    }
    let h = history::run_comparison(&a.scenes, a.frames, |m, f| progress(m, f, a.frames))?;
    h.write(&a.out)?;
    let (pf, pfe) = h.peak();
    println!(
        "5.3 comparison, {} frames: peak max|div| face {pf:.3e}, face + edge {pfe:.3e}; {:.3} vs {:.3} s/frame\nwrote {}/divergence_history.csv, divergence_max.png, divergence_sum.png",
        a.frames,
        h.face.seconds_per_frame(),
        h.face_edge.seconds_per_frame(),
        a.out.display()
    );
    Ok(())
}

#[derive(Args)]
pub struct AuditArgs {
    /// Frames of the 5.3 comparison runs the divergence and speed claims use.
    #[arg(long, default_value_t = 60)]
    frames: usize,
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// Also measure chapter 5's described behaviours (`tflip behaviours`, ~50 min here).
    #[arg(long)]
    behaviours: bool,
}

#[derive(Args)]
pub struct BehavioursArgs {
    /// Only the experiments whose name contains this (cube, pool, dam, cloth, tubes,
    /// flattening, switches, discontinuous, comparison).
    #[arg(long)]
    only: Option<String>,
    /// Frames per experiment (default: each experiment's window: cube 130, pool 100, dam
    /// 175, cloth 480, tubes 60, flattening 600, switches 600, discontinuous 60, comparison
    /// 600).
    #[arg(long)]
    frames: Option<usize>,
    #[arg(long, default_value = "scenes")]
    scenes: PathBuf,
    /// Also write the table to this file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run every scene with tensor advection under this reading of eq. 3.20 instead of the
    /// scene's: `path` (as printed) or `acceleration` (docs/deviations.md S16).
    #[arg(long)]
    reading: Option<behaviour::Reading>,
}

#[derive(Args)]
pub struct CflArgs {
    #[arg(long, value_delimiter = ',', default_value = "face-edge,face")]
    methods: Vec<Method>,
    /// Only these hard cases (wall_1e-5, linear_0.01_rotated, paraboloid_0.2,
    /// discontinuous_j_le_i, planar_pool_dt_0.03, gain_6_linear_and_isotropic).
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// Courant number of the adaptive runs.
    #[arg(long, default_value_t = tflip_scene::DEFAULT_CFL)]
    cfl: f64,
    /// Doublings of the thesis's Δt in the fixed ladder.
    #[arg(long, default_value_t = 6)]
    doublings: u32,
    /// Simulated seconds of every run (default: each case's own duration, 0.8–1.2 s).
    #[arg(long)]
    seconds: Option<f64>,
    /// Also write the table to this file.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn cfl(a: CflArgs) -> Result<(), String> {
    if let Some(bad) = a.only.iter().find(|o| !cfl_study::HARD_CASES.iter().any(|c| c.name == o.as_str())) {
        let names: Vec<&str> = cfl_study::HARD_CASES.iter().map(|c| c.name).collect();
        return Err(format!("--only: no hard case '{bad}' (the cases: {})", names.join(", ")));
    }
    if !(a.cfl > 0.0 && a.cfl <= tflip_scene::limits::CFL.1) {
        return Err(format!("--cfl: expected a Courant number in (0, {}], got {}", tflip_scene::limits::CFL.1, a.cfl));
    }
    let methods: Vec<String> = a.methods.iter().map(|m| m.to_string()).collect();
    let names: Vec<&str> = methods.iter().map(String::as_str).collect();
    if a.doublings > 12 {
        return Err(format!("--doublings: expected at most 12, got {}", a.doublings));
    }
    if let Some(t) = a.seconds.filter(|t| !(*t > 0.0 && *t <= 600.0)) {
        return Err(format!("--seconds: expected a duration in (0, 600] s, got {t}"));
    }
    let settings = cfl_study::StudySettings { cfl: a.cfl, doublings: a.doublings, seconds: a.seconds };
    let rows = cfl_study::study(&names, &a.only, &settings, |what| status(&format!("{what}: fixed Δt ladder and adaptive run"), false))?;
    end_status();
    let md = format!(
        "Fixed against adaptive Δt on the stability suite's hard cases ({}; ladder Δt … 2^{} Δt from the thesis's Δt over {}; adaptive with the ladder's largest Δt as its largest step)\n\n{}",
        machine::description(),
        a.doublings,
        a.seconds.map_or("each case's duration".to_string(), |t| format!("{t} s")),
        cfl_study::markdown(&rows)
    );
    println!("{md}");
    if let Some(p) = a.out {
        write_atomic(&p, &md)?;
    }
    Ok(())
}

pub fn behaviours(a: BehavioursArgs) -> Result<(), String> {
    if a.frames == Some(0) {
        return Err("--frames must be at least 1".into());
    }
    let settings = behaviour::Settings { reading: a.reading };
    let rows = behaviour::report(&a.scenes, a.only.as_deref(), a.frames, settings, &mut |what: &str, f, of| progress(what, f, of))?;
    let how = a.reading.map_or(String::new(), |r| format!("; tensor advection read as {r:?}"));
    let md = format!("Chapter 5 behaviours ({}{how})\n\n{}", machine::description(), behaviour::markdown(&rows));
    println!("{md}");
    if let Some(p) = a.out {
        write_atomic(&p, &md)?;
    }
    Ok(())
}

pub fn audit(a: AuditArgs) -> Result<(), String> {
    if a.frames == 0 {
        return Err("--frames must be at least 1".into());
    }
    let h = history::run_comparison(&a.scenes, a.frames, |m, f| progress(m, f, a.frames))?;
    let claims = audit::audit(&h, &a.scenes)?;
    println!("Claims audit ({}; 5.3 runs of {} frames)\n\n{}", machine::description(), a.frames, audit::markdown(&claims));
    if a.behaviours {
        let rows =
            behaviour::report(&a.scenes, None, None, behaviour::Settings::default(), &mut |what: &str, f, of| progress(what, f, of))?;
        println!("Chapter 5 behaviours\n\n{}", behaviour::markdown(&rows));
    }
    Ok(())
}

#[derive(Args)]
pub struct SweepArgs {
    /// The scene to sweep.
    scene: PathBuf,
    #[arg(long, value_delimiter = ',', default_value = "face-edge,face-edge-corner,faces-only,face,isotropic")]
    methods: Vec<Method>,
    #[arg(long, value_delimiter = ',', default_value = "bicgstab-ilu0,pcg-ic0")]
    solvers: Vec<SolverKind>,
    #[arg(long, value_delimiter = ',', default_value = "1e-4,1e-7,1e-10")]
    tolerances: Vec<f64>,
    /// Resolution factors applied to the scene (grid, regions, fields).
    #[arg(long, value_delimiter = ',', default_value = "0.5,1")]
    scales: Vec<f64>,
    /// Steps per configuration.
    #[arg(long, default_value_t = 30)]
    steps: usize,
    /// Output directory for sweep.md, sweep.json and pareto.png.
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
    /// Run only shard I of N of the configurations, e.g. `--shard 2/4` (merge the shards'
    /// directories with `tflip sweep-merge`).
    #[arg(long)]
    shard: Option<Shard>,
}

pub fn sweep(a: SweepArgs) -> Result<(), String> {
    let scene = tflip_scene::load(&a.scene).map_err(|e| e.to_string())?;
    if a.steps == 0 {
        return Err("--steps must be at least 1".into());
    }
    if let Some(t) = a.tolerances.iter().find(|t| !(**t > 0.0 && **t < 1.0)) {
        return Err(format!("tolerances must lie in (0, 1), got {t}"));
    }
    if let Some(s) = a.scales.iter().find(|s| !(**s > 0.0 && **s <= 4.0)) {
        return Err(format!("scales must lie in (0, 4], got {s}"));
    }
    let spec = sweep::SweepSpec {
        methods: a.methods,
        solvers: a.solvers,
        tolerances: a.tolerances,
        scales: a.scales,
        steps: a.steps,
        shard: a.shard,
    };
    let points = sweep::sweep(&scene, &spec, |i, n| progress("sweep", i, n));
    write_sweep(&a.out, &points, &scene.name, a.steps)
}

/// sweep.md, sweep.json and pareto.png in `out`.
fn write_sweep(out: &std::path::Path, points: &[sweep::SweepPoint], scene: &str, steps: usize) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))?;
    let md = sweep::markdown(points, scene, steps);
    write_atomic(&out.join("sweep.md"), &md)?;
    let json = serde_json::json!({ "scene": scene, "steps": steps, "points": points });
    write_atomic(&out.join("sweep.json"), format!("{json:#}\n"))?;
    plot::log_scatter(
        &out.join("pareto.png"),
        &format!("accuracy against time: {scene}"),
        "seconds per step",
        "max rel. distance of the pressure from LU",
        &sweep::pareto_series(points),
    )?;
    println!("{md}\nwrote {}/sweep.md, sweep.json and pareto.png", out.display());
    Ok(())
}

#[derive(Args)]
pub struct SweepMergeArgs {
    /// Output directories of `tflip sweep --shard I/N`.
    #[arg(required = true)]
    dirs: Vec<PathBuf>,
    #[arg(long, default_value = "out/sweep")]
    out: PathBuf,
}

pub fn sweep_merge(a: SweepMergeArgs) -> Result<(), String> {
    let (mut points, mut meta): (Vec<sweep::SweepPoint>, Option<(String, usize)>) = (Vec::new(), None);
    for d in &a.dirs {
        let f = d.join("sweep.json");
        let text = std::fs::read_to_string(&f).map_err(|e| format!("{}: {e}", f.display()))?;
        let v: serde_json::Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", f.display()))?;
        let this = (v["scene"].as_str().unwrap_or("").to_string(), v["steps"].as_u64().unwrap_or(0) as usize);
        match &meta {
            Some(m) if *m != this => return Err(format!("{}: scene/steps {this:?} differ from {m:?}", f.display())),
            _ => meta = Some(this),
        }
        let p: Vec<sweep::SweepPoint> = serde_json::from_value(v["points"].clone()).map_err(|e| format!("{}: {e}", f.display()))?;
        points.extend(p);
    }
    let (scene, steps) = meta.expect("at least one directory");
    write_sweep(&a.out, &points, &scene, steps)
}

#[derive(Args)]
pub struct DesignArgs {
    /// λ3 whose flux is the target.
    #[arg(long, default_value_t = 0.3)]
    target_lambda3: f64,
    /// Starting λ3.
    #[arg(long, default_value_t = 0.02)]
    start: f64,
    #[arg(long, default_value_t = 20)]
    iterations: usize,
    /// face-edge or faces-only.
    #[arg(long, default_value = "face-edge")]
    method: Method,
}

pub fn design_layer(a: DesignArgs) -> Result<(), String> {
    if !matches!(a.method, Method::FaceEdge | Method::FacesOnly) {
        return Err(format!("--method must be face-edge or faces-only (tensor gradients need D∘G), got {}", a.method));
    }
    for (k, v) in [("--target-lambda3", a.target_lambda3), ("--start", a.start)] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(format!("{k} must be positive, got {v}"));
        }
    }
    let solver = SolverKind::SparseLu.build(tflip_linsolve::SolverParams::default());
    let p = tflip_adjoint::design::LayerProblem::new(a.method);
    let (target, steps) =
        tflip_adjoint::design::design(&p, a.target_lambda3, a.start, a.iterations, solver.as_ref()).map_err(|e| e.to_string())?;
    println!("target flux {target:.12e} (λ3 = {}), method {}, Gauss–Newton in ln λ3\n", a.target_lambda3, a.method);
    println!("| it | λ3 | flux | loss | dL/dλ3 adjoint | dL/dλ3 central diff. | rel. diff |");
    println!("|---|---|---|---|---|---|---|");
    for s in &steps {
        let rel = if s.grad_fd != 0.0 { ((s.grad_adjoint - s.grad_fd) / s.grad_fd).abs() } else { 0.0 };
        println!(
            "| {} | {:.10} | {:.10e} | {:.3e} | {:.6e} | {:.6e} | {rel:.1e} |",
            s.iteration, s.lambda3, s.flux, s.loss, s.grad_adjoint, s.grad_fd
        );
    }
    let last = steps.last().ok_or("no iterations")?;
    println!("\nλ3 = {:.10} after {} iterations (target {})", last.lambda3, steps.len(), a.target_lambda3);
    Ok(())
}
