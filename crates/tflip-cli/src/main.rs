//! `tflip`: the command line of the anisotropic FLIP solver and verification harness.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod bench;
mod bench_machine;
mod bench_step;
mod bench_system;
mod export_cmd;
mod fields;
mod harness_cmd;
mod mask_cmd;
mod memory;
mod render_cmd;
mod run_cmd;

#[derive(Parser)]
#[command(name = "tflip", version, about = "Anisotropic tensor-field-driven FLIP: projections and verification")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print the 27-weight T-Laplacian mask of the centre of a 3x3x3 block (Figure 5).
    Mask(mask_cmd::MaskArgs),
    /// Time assembly and solve of each method × solver on all-fluid boxes.
    BenchProjection(bench::BenchArgs),
    /// Per-stage throughput of a scene's step against the memory bandwidth measured in the same run.
    BenchStep(bench_step::BenchStepArgs),
    /// Solve systems written by export-system with tflip's solvers and PyAMG, side by side.
    BenchSystem(bench_system::BenchSystemArgs),
    /// What every further thread gives on this machine: memory probes on one thread and on all of rayon's.
    BenchMachine(bench_machine::BenchMachineArgs),
    /// Write the T-Poisson system of one step (Matrix Market matrix and rhs, unknown → cell).
    ExportSystem(export_cmd::ExportArgs),
    /// Run a scene: VTK output per frame, a .pvd index, per-step CSV metrics.
    Run(run_cmd::RunArgs),
    /// PNG pictures of a run's frames: particles coloured by speed (blue 0 → red 25 m/s) over the tensor regions.
    Render(render_cmd::RenderArgs),
    /// Reproduce Table 1: each experiment at its published size, timed here.
    Table1(harness_cmd::Table1Args),
    /// Merge the JSON of `table1 --shard I/N --json FILE` runs into one table.
    Table1Merge(harness_cmd::Table1MergeArgs),
    /// Merge the output directories of `sweep --shard I/N` runs.
    SweepMerge(harness_cmd::SweepMergeArgs),
    /// Reproduce Figures 26–27: per-frame max and sum |div u| of the 5.3 comparison (CSV + PNG).
    DivergenceHistory(harness_cmd::HistoryArgs),
    /// Check the thesis's quantitative claims and print a verdict and a number for each.
    Audit(harness_cmd::AuditArgs),
    /// Measure chapter 5's described behaviours on the published scenes: number, frame, verdict.
    Behaviours(harness_cmd::BehavioursArgs),
    /// Accuracy against time: method × solver × tolerance × resolution on one scene.
    Sweep(harness_cmd::SweepArgs),
    /// Anisotropic CFL: the hard cases at a ladder of fixed Δt and with the adaptive step.
    Cfl(harness_cmd::CflArgs),
    /// Tensor design: gradient descent on λ3 of a planar layer to reach a target flux.
    DesignLayer(harness_cmd::DesignArgs),
}

/// A print to a closed pipe (`tflip table1 | head`) ends the process quietly, by SIGPIPE, as
/// it ends other Unix tools. Rust starts programs with SIGPIPE ignored, so without this such a
/// print fails and `println!` panics with a backtrace hint. Files are unaffected: each is
/// written under a temporary name and renamed when complete, so a run ended this way leaves
/// complete files or temporary ones, never a partial file under its final name.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn default_sigpipe() {
    // SAFETY: called first in `main`, before any thread is started; it only restores the
    // default disposition of one signal.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Other platforms: Rust's default (a print to a closed pipe is an error).
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn default_sigpipe() {}

/// `TFLIP_SIMD=baseline` runs the particle kernels' baseline build on a CPU with AVX2 (the
/// same bits; for measuring the two with one binary); unset or `auto` is the default.
fn simd_setting() -> Result<(), String> {
    use tflip_grid::lanes::{set_simd, Simd};
    match std::env::var("TFLIP_SIMD").as_deref() {
        Ok("") | Ok("auto") | Err(std::env::VarError::NotPresent) => set_simd(Simd::Auto),
        Ok("baseline") => set_simd(Simd::Baseline),
        Ok(o) => return Err(format!("TFLIP_SIMD={o}: expected \"auto\" (the default) or \"baseline\"")),
        Err(e) => return Err(format!("TFLIP_SIMD: {e}")),
    }
    Ok(())
}

fn main() -> ExitCode {
    default_sigpipe();
    let cli = Cli::parse();
    if let Err(e) = memory::keep_freed_memory().and_then(|_| simd_setting()) {
        eprintln!("tflip: error: {e}");
        return ExitCode::FAILURE;
    }
    // The command runs on a worker of the pool (the pool's size is rayon's default: the
    // RAYON_NUM_THREADS variable, else the cores), so the serial parts between parallel
    // loops do not compete for a core with the workers going idle.
    let pool = match rayon::ThreadPoolBuilder::new().build() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("tflip: error: thread pool: {e}");
            return ExitCode::FAILURE;
        }
    };
    let out = pool.install(|| dispatch(cli.command));
    match out {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tflip: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn dispatch(command: Command) -> Result<(), String> {
    match command {
        Command::Mask(a) => mask_cmd::run(a),
        Command::BenchProjection(a) => bench::run(a),
        Command::BenchStep(a) => bench_step::run(a),
        Command::BenchMachine(a) => bench_machine::run(a),
        Command::ExportSystem(a) => export_cmd::run(a),
        Command::BenchSystem(a) => bench_system::run(a),
        Command::Run(a) => run_cmd::run(a),
        Command::Render(a) => render_cmd::run(a),
        Command::Table1(a) => harness_cmd::table1(a),
        Command::Table1Merge(a) => harness_cmd::table1_merge(a),
        Command::SweepMerge(a) => harness_cmd::sweep_merge(a),
        Command::DivergenceHistory(a) => harness_cmd::history(a),
        Command::Audit(a) => harness_cmd::audit(a),
        Command::Behaviours(a) => harness_cmd::behaviours(a),
        Command::Sweep(a) => harness_cmd::sweep(a),
        Command::DesignLayer(a) => harness_cmd::design_layer(a),
        Command::Cfl(a) => harness_cmd::cfl(a),
    }
}
