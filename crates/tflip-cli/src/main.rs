//! `tflip`: the command line of the anisotropic FLIP solver and verification harness.
use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod bench;
mod fields;
mod mask_cmd;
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
    /// Run a scene: VTK output per frame, a .pvd index, per-step CSV metrics.
    Run(run_cmd::RunArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let out = match cli.command {
        Command::Mask(a) => mask_cmd::run(a),
        Command::BenchProjection(a) => bench::run(a),
        Command::Run(a) => run_cmd::run(a),
    };
    match out {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tflip: error: {e}");
            ExitCode::FAILURE
        }
    }
}
