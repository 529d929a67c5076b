//! `tflip bench-step SCENE`: per-stage throughput of a scene's step against this machine's
//! memory bandwidth, measured in the same run.
//!
//! The bound of a stage is the time to move the bytes it must read and write at least once
//! at the copy bandwidth measured here (parallel `copy_from_slice` of 256 MiB, best of 5):
//!
//! | stage | bytes per step (N particles, S stored velocity samples, C cells) |
//! |---|---|
//! | sort | 112 N (read x, v; write x, v; write and read an 8-byte key) |
//! | p2g | 48 N (read x, v) + 24 S' (write the accumulators once; S' = samples of the accumulation lattices) + 8 S |
//! | g2p | 72 N (read x, read and write v) + 16 S (two grids) |
//! | advect, advect-tensor | 48 N (read and write x) + 8 S (+ 48 C for the tensor deflection) |
//! | projection | iterations × 2 × (12 nnz + 16 n) (matrix and vectors of the two SpMVs per BiCGSTAB iteration; a lower bound that ignores assembly and preconditioner) |
//! | other grid stages | 16 S (read and write the velocity once) |
//!
//! `--scaling` instead times the same steps from the warmed-up state on one thread and on
//! all of rayon's, in alternated rounds, and checks that every run ends in the same state
//! ([`scaling`]).
use clap::Args;
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;
use tflip_grid::layout::velocity_components;
use tflip_scene::Simulation;

#[derive(Args)]
pub struct BenchStepArgs {
    /// The scene file.
    scene: PathBuf,
    /// Steps to time (after `--warmup` untimed steps).
    #[arg(long, default_value_t = 30)]
    steps: usize,
    /// Steps run before timing (lets the fluid meet the tensors).
    #[arg(long, default_value_t = 0)]
    warmup: usize,
    /// Also time the same steps on one thread: from the warmed-up state, `--rounds` times in
    /// alternation, the `--steps` steps on one thread and on all of rayon's; prints each
    /// stage's minimum for both and the speed-up, and checks that both end in the same bits.
    #[arg(long)]
    scaling: bool,
    /// Rounds of `--scaling` (each runs the steps once per thread count).
    #[arg(long, default_value_t = 3, requires = "scaling")]
    rounds: usize,
}

/// Copy bandwidth, bytes/s (read + write counted), best of 5 parallel copies of 256 MiB.
pub fn copy_bandwidth() -> f64 {
    let n = 32 << 20; // f64s: 256 MiB
    let src = vec![1.0f64; n];
    let mut dst = vec![0.0f64; n];
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        dst.par_chunks_mut(1 << 16).zip(src.par_chunks(1 << 16)).for_each(|(d, s)| d.copy_from_slice(s));
        best = best.min(t.elapsed().as_secs_f64());
    }
    std::hint::black_box(&dst);
    2.0 * (n * 8) as f64 / best
}

pub fn run(a: BenchStepArgs) -> Result<(), String> {
    if a.steps == 0 {
        return Err("--steps must be at least 1".into());
    }
    if a.scaling && a.rounds == 0 {
        return Err("--rounds must be at least 1".into());
    }
    let scene = tflip_scene::load(&a.scene).map_err(|e| e.to_string())?;
    let Simulation { scene, mut state, mut pipeline } = tflip_scene::build(scene);
    for _ in 0..a.warmup {
        pipeline.step(&mut state).map_err(|e| e.to_string())?;
    }
    if a.scaling {
        return scaling(&a, &scene.name, state, &mut pipeline);
    }
    let before: Vec<f64> = pipeline.timings().iter().map(|t| t.seconds).collect();
    let (mut particle_steps, mut iters, mut nnz, mut unknowns) = (0.0, 0.0, 0.0, 0.0);
    let mut phases = [0.0; 3];
    let t0 = Instant::now();
    for _ in 0..a.steps {
        let m = pipeline.step(&mut state).map_err(|e| e.to_string())?;
        particle_steps += m.particles as f64;
        if let Some(r) = &state.projection {
            iters += r.solve.iterations as f64;
            nnz += r.nnz as f64;
            unknowns += r.num_unknowns as f64;
            phases[0] += r.timings.assembly_s;
            phases[1] += r.timings.solve_s;
            phases[2] += r.timings.update_s;
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    let bw = copy_bandwidth();
    let dims = state.solids.dims;
    let comps = velocity_components(&dims, state.layout);
    let samples: f64 = comps.iter().map(|c| c.lattice.len() as f64).sum();
    let mut acc_lattices: Vec<_> = comps.iter().map(|c| c.lattice).collect();
    acc_lattices.dedup();
    let acc_samples: f64 = acc_lattices.iter().map(|l| l.len() as f64).sum();
    let cells = dims.num_cells() as f64;
    let steps = a.steps as f64;
    let n = particle_steps / steps;
    println!(
        "# tflip bench-step {}: {}, grid {:?}, {:.0} particles (mean), method {}, {} rayon threads, lane kernels {}, {} steps after {} warm-up",
        scene.name,
        tflip_harness::machine::description(),
        scene.grid.size,
        n,
        scene.projection.method,
        rayon::current_num_threads(),
        if tflip_grid::lanes::avx2_active() { "AVX2" } else { "baseline" },
        a.steps,
        a.warmup
    );
    println!("# copy bandwidth measured now: {:.1} GB/s (read + write)", bw / 1e9);
    println!("| stage | s/step | throughput | bytes/step | bound s/step | time / bound |");
    println!("|---|---|---|---|---|---|");
    let mut in_stages = 0.0;
    for (t, b0) in pipeline.timings().iter().zip(before) {
        let s = (t.seconds - b0) / steps;
        in_stages += s;
        let (bytes, per, unit) = match t.name {
            "sort" => (112.0 * n, n, "particles/s"),
            "p2g" => (48.0 * n + 24.0 * acc_samples + 8.0 * samples, n, "particles/s"),
            "g2p" => (72.0 * n + 16.0 * samples, n, "particles/s"),
            "advect" => (48.0 * n + 8.0 * samples, n, "particle-steps/s"),
            "advect-tensor" => (48.0 * n + 8.0 * samples + 48.0 * cells, n, "particle-steps/s"),
            "projection" => (2.0 * (12.0 * nnz / steps + 16.0 * unknowns / steps) * iters / steps, cells, "cells/s"),
            _ => (16.0 * samples, cells, "cells/s"),
        };
        let bound = bytes / bw;
        println!(
            "| {} | {:.5} | {:.3e} {unit} | {:.3e} | {:.2e} | {:.1} |",
            t.name,
            s,
            per / s.max(1e-12),
            bytes,
            bound,
            s / bound.max(1e-300)
        );
    }
    println!(
        "# wall {:.5} s/step, {:.5} of it outside the stages (the step's finite check and kinetic energy); \
         projection: {:.1} iterations/step, {:.0} unknowns, {:.0} nnz (means); \
         assembly {:.5} s, solve {:.5} s, update + divergence {:.5} s per step",
        wall / steps,
        wall / steps - in_stages,
        iters / steps,
        unknowns / steps,
        nnz / steps,
        phases[0] / steps,
        phases[1] / steps,
        phases[2] / steps
    );
    Ok(())
}

/// `--scaling`: the same `steps` steps from the warmed-up state `warm`, `rounds` times on one
/// thread and on all of rayon's in alternation (one thread first), each stage's minimum over
/// the rounds. The pipeline is shared: its stages keep only caches between steps (the same
/// bits either way, as checkpoints rely on), so both counts do the same work; the runs must
/// end in the same state, bit for bit (the fingerprint of its checkpoint record), or this
/// stops with an error.
fn scaling(a: &BenchStepArgs, name: &str, warm: tflip_sim::SimState, pipeline: &mut tflip_sim::Pipeline) -> Result<(), String> {
    let threads = rayon::current_num_threads();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().map_err(|e| format!("a one-thread pool: {e}"))?;
    let names: Vec<&'static str> = pipeline.timings().iter().map(|t| t.name).collect();
    // Per thread count (0: one thread, 1: all), each stage's and the wall's minimum s/step.
    let mut best = [vec![f64::INFINITY; names.len() + 1], vec![f64::INFINITY; names.len() + 1]];
    let mut fingerprint: Option<u64> = None;
    let steps = a.steps as f64;
    let out = tflip_io::checkpoint::OutputState {
        frame: 0,
        scene_hash: 0,
        options: String::new(),
        csv_bytes: 0,
        particles: Default::default(),
        grid: Default::default(),
    };
    for round in 0..a.rounds {
        for (k, best) in best.iter_mut().enumerate() {
            let mut state = warm.clone();
            let before: Vec<f64> = pipeline.timings().iter().map(|t| t.seconds).collect();
            let mut run = || -> Result<f64, String> {
                let t0 = Instant::now();
                for _ in 0..a.steps {
                    pipeline.step(&mut state).map_err(|e| e.to_string())?;
                }
                Ok(t0.elapsed().as_secs_f64())
            };
            let wall = if k == 0 { one.install(run)? } else { run()? };
            for (b, (t, b0)) in best.iter_mut().zip(pipeline.timings().iter().zip(&before)) {
                *b = b.min((t.seconds - b0) / steps);
            }
            best[names.len()] = best[names.len()].min(wall / steps);
            let f = tflip_io::checkpoint::fnv1a(&tflip_io::checkpoint::encode(&state, &out));
            match fingerprint {
                None => fingerprint = Some(f),
                Some(g) if g != f => {
                    return Err(format!(
                        "bench-step --scaling: round {} on {} thread(s) ended in another state than the first run \
                         (fingerprint {f:016x}, first {g:016x}): the step is not deterministic",
                        round + 1,
                        if k == 0 { 1 } else { threads }
                    ))
                }
                Some(_) => {}
            }
        }
        eprintln!("# round {}/{} done", round + 1, a.rounds);
    }
    println!(
        "# tflip bench-step {name} --scaling: {} steps after {} warm-up, {} rounds (one thread, then {threads}), minimum s/step per stage",
        a.steps, a.warmup, a.rounds
    );
    println!("# every run ended in the same state (fingerprint {:016x})", fingerprint.unwrap_or(0));
    println!("| stage | 1 thread s/step | {threads} threads s/step | speed-up |");
    println!("|---|---|---|---|");
    for (i, n) in names.iter().copied().chain(["wall"]).enumerate() {
        let (t1, tn) = (best[0][i], best[1][i]);
        println!("| {n} | {t1:.4e} | {tn:.4e} | {:.3} |", t1 / tn.max(1e-12));
    }
    Ok(())
}
