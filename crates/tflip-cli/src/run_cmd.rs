//! `tflip run SCENE.toml`: run a scene, write ParaView output and metrics, say where the
//! time went.
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::time::Instant;
use tflip_io::{csv::MetricsCsv, frame::FrameWriter};
use tflip_scene::Simulation;

#[derive(Args)]
pub struct RunArgs {
    /// The scene file (see scenes/).
    scene: PathBuf,
    /// Override the number of frames.
    #[arg(long)]
    frames: Option<usize>,
    /// Output directory (default out/<scene name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write metrics only, no VTK files.
    #[arg(long)]
    no_vtk: bool,
}

pub fn run(a: RunArgs) -> Result<(), String> {
    let scene = tflip_scene::load(&a.scene).map_err(|e| e.to_string())?;
    if a.frames == Some(0) {
        return Err("--frames must be at least 1".into());
    }
    let frames = a.frames.unwrap_or(scene.frames);
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
    let spf = scene.steps_per_frame();
    let t_build = Instant::now();
    let Simulation { scene, mut state, mut pipeline } = tflip_scene::build(scene);
    let build_s = t_build.elapsed().as_secs_f64();
    eprintln!(
        "tflip run: {} — grid {:?}, {} particles, method {}, dt {} s, {} steps/frame, {} frames → {}",
        scene.name,
        scene.size,
        state.particles.len(),
        scene.method,
        scene.dt,
        spf,
        frames,
        out.display()
    );
    eprintln!("stages: {}", pipeline.stage_names().join(" → "));
    let mut csv = MetricsCsv::create(&out.join("metrics.csv"), &pipeline.stage_names())?;
    let mut writer = if a.no_vtk { None } else { Some(FrameWriter::new(&out)?) };
    let bar = ProgressBar::new(frames as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames [{elapsed_precise} < {eta_precise}] {msg}")
            .map_err(|e| e.to_string())?,
    );
    let t0 = Instant::now();
    let mut particle_steps = 0u64;
    for frame in 1..=frames {
        for _ in 0..spf {
            let m = pipeline.step(&mut state).map_err(|e| e.to_string())?;
            particle_steps += m.particles as u64;
            csv.row(&m)?;
            bar.set_message(format!("max|div| {:.2e}, {} its", m.div_max, m.solver_iterations));
        }
        if let Some(w) = writer.as_mut() {
            w.write(frame, &state, scene.method)?;
        }
        bar.inc(1);
        if !bar.is_hidden() {
            continue;
        }
        if frame % 10 == 0 || frame == frames {
            eprintln!("frame {frame}/{frames} ({:.1} s elapsed)", t0.elapsed().as_secs_f64());
        }
    }
    bar.finish_and_clear();
    csv.flush()?;
    let total = t0.elapsed().as_secs_f64();
    let steps = (frames * spf) as f64;
    eprintln!("\nwhere the time went ({} steps, {total:.2} s, {:.3} s/frame; setup {build_s:.2} s):", steps, total / frames as f64);
    eprintln!("{:<16} {:>8} {:>10} {:>10} {:>7}", "stage", "calls", "total s", "s/step", "share");
    let staged: f64 = pipeline.timings().iter().map(|t| t.seconds).sum();
    for t in pipeline.timings() {
        eprintln!("{:<16} {:>8} {:>10.3} {:>10.4} {:>6.1}%", t.name, t.calls, t.seconds, t.seconds / steps, 100.0 * t.seconds / staged);
    }
    eprintln!("{:<16} {:>8} {:>10.3} (VTK output and bookkeeping)", "other", "", total - staged);
    for t in pipeline.timings().iter().filter(|t| t.name == "p2g" || t.name == "g2p") {
        eprintln!("{}: {:.3e} particles/s", t.name, particle_steps as f64 / t.seconds.max(1e-12));
    }
    eprintln!("final: {} particles, {} fluid cells, t = {:.3} s", state.particles.len(), state.fluid_cells(), state.time);
    Ok(())
}
