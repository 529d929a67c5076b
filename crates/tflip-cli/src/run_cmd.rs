//! `tflip run SCENE.toml`: run a scene, write ParaView output, metrics and checkpoints, say
//! where the time went; `--resume DIR` continues a killed run bit for bit.
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::time::Instant;
use tflip_io::checkpoint::{self, OutputState};
use tflip_io::csv::MetricsCsv;
use tflip_io::frame::{frame_of, is_run_file, is_temporary, FrameWriter, OutputOptions};
use tflip_io::vtk::{Compression, Encoding, Format, Precision};
use tflip_scene::Simulation;

#[derive(Args)]
pub struct RunArgs {
    /// The scene file (see scenes/).
    scene: PathBuf,
    /// Override the number of frames (with --resume: the total the run should reach).
    #[arg(long)]
    frames: Option<usize>,
    /// Output directory (default `out/<scene name>`).
    #[arg(long, conflicts_with = "resume")]
    out: Option<PathBuf>,
    /// Write metrics only, no VTK files.
    #[arg(long)]
    no_vtk: bool,
    /// Write every N-th frame's VTK files (default 1: all).
    #[arg(long)]
    every: Option<usize>,
    /// Grid files: `none`, or a grid every N-th written frame (default 1).
    #[arg(long)]
    grid: Option<String>,
    /// Width of the written arrays: f32 (default) or f64 (exact).
    #[arg(long)]
    precision: Option<Precision>,
    /// VTK array compression: lzma (default; the smallest files), zlib (about 12 % larger,
    /// written 3–4× faster), lz4, none. VTK, ParaView and meshio read all but lz4 (VTK only).
    #[arg(long)]
    compression: Option<Compression>,
    /// Where the VTK arrays go: raw (default; binary appended after the XML header, as VTK's
    /// own writers do) or base64 (inside the XML, a third larger; for tools that need the file
    /// to be valid XML).
    #[arg(long)]
    vtk_format: Option<Format>,
    /// Write `checkpoint.bin` every K frames and at the end (0: never; default 10).
    #[arg(long)]
    checkpoint_every: Option<usize>,
    /// Continue the run in DIR from its checkpoint (same scene file; output options are the
    /// first run's).
    #[arg(long, value_name = "DIR")]
    resume: Option<PathBuf>,
    /// Remove an earlier run's files from the output directory first.
    #[arg(long, conflicts_with = "resume")]
    overwrite: bool,
}

/// The output options of a run, as stored in its checkpoint.
#[derive(Clone, Copy, Debug, PartialEq)]
struct RunOptions {
    vtk: bool,
    every: usize,
    output: OutputOptions,
    checkpoint_every: usize,
}

impl RunOptions {
    fn from_args(a: &RunArgs) -> Result<Self, String> {
        let every = a.every.unwrap_or(1);
        if every == 0 {
            return Err("--every must be at least 1".into());
        }
        let grid_every = match a.grid.as_deref().unwrap_or("1") {
            "none" => 0,
            s => match s.parse::<usize>() {
                Ok(n) if n > 0 => n,
                _ => return Err(format!("--grid: expected `none` or a positive number of written frames, got '{s}'")),
            },
        };
        let d = Encoding::default();
        let encoding = Encoding {
            precision: a.precision.unwrap_or(d.precision),
            compression: a.compression.unwrap_or(d.compression),
            format: a.vtk_format.unwrap_or(d.format),
        };
        Ok(RunOptions {
            vtk: !a.no_vtk,
            every,
            output: OutputOptions { encoding, grid_every },
            checkpoint_every: a.checkpoint_every.unwrap_or(10),
        })
    }
    /// The options and the run's frame target as one line (stored in the checkpoint).
    fn to_line(self, frames: usize) -> String {
        let e = self.output.encoding;
        format!(
            "vtk={} every={} grid={} precision={} compression={} format={} checkpoint_every={} frames={frames}",
            self.vtk,
            self.every,
            self.output.grid_every,
            e.precision.name(),
            e.compression.name(),
            e.format.name(),
            self.checkpoint_every
        )
    }
    fn from_line(s: &str) -> Result<(Self, usize), String> {
        let get = |k: &str| {
            s.split(' ').find_map(|kv| kv.strip_prefix(k).and_then(|r| r.strip_prefix('='))).ok_or(format!("option {k} missing in '{s}'"))
        };
        let num = |k: &str| get(k)?.parse::<usize>().map_err(|e| format!("{k}: {e}"));
        let opts = RunOptions {
            vtk: get("vtk")? == "true",
            every: num("every")?.max(1),
            output: OutputOptions {
                encoding: Encoding {
                    precision: get("precision")?.parse()?,
                    compression: get("compression")?.parse()?,
                    // Checkpoints written before the raw format existed wrote base64.
                    format: get("format").map_or(Ok(Format::Base64), |f| f.parse())?,
                },
                grid_every: num("grid")?,
            },
            checkpoint_every: num("checkpoint_every")?,
        };
        Ok((opts, num("frames")?))
    }
}

/// The run files of an earlier run in `dir`.
fn run_files(dir: &Path) -> Result<Vec<PathBuf>, String> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| format!("{}: {e}", dir.display()))? {
        let e = e.map_err(|e| format!("{}: {e}", dir.display()))?;
        if is_run_file(&e.file_name().to_string_lossy()) {
            v.push(e.path());
        }
    }
    v.sort();
    Ok(v)
}

fn remove(p: &Path) -> Result<(), String> {
    std::fs::remove_file(p).map_err(|e| format!("{}: cannot remove: {e}", p.display()))
}

fn megabytes(b: u64) -> String {
    format!("{:.2} MB", b as f64 / 1e6)
}

pub fn run(a: RunArgs) -> Result<(), String> {
    let scene_text = std::fs::read(&a.scene).map_err(|e| format!("{}: {e}", a.scene.display()))?;
    let scene = tflip_scene::load(&a.scene).map_err(|e| e.to_string())?;
    if a.frames == Some(0) {
        return Err("--frames must be at least 1".into());
    }
    let mut frames = a.frames.unwrap_or(scene.time.frames);
    scene.check_run(frames).map_err(|e| e.to_string())?;
    let scene_hash = checkpoint::fnv1a(&scene_text);
    let spf = scene.steps_per_frame();
    let t_build = Instant::now();
    let Simulation { scene, mut state, mut pipeline } = tflip_scene::build(scene);
    let build_s = t_build.elapsed().as_secs_f64();
    let stages = pipeline.stage_names();

    // Where the output goes, and where it stands.
    let (out, opts, start, mut csv, mut writer) = if let Some(dir) = &a.resume {
        let given = [
            a.no_vtk,
            a.every.is_some(),
            a.grid.is_some(),
            a.precision.is_some(),
            a.compression.is_some(),
            a.vtk_format.is_some(),
            a.checkpoint_every.is_some(),
        ];
        if given.iter().any(|&g| g) {
            return Err("--resume continues with the first run's output options; drop --no-vtk/--every/--grid/--precision/--compression/--vtk-format/--checkpoint-every".into());
        }
        let cp = dir.join("checkpoint.bin");
        if !cp.exists() {
            return Err(format!(
                "{}: no checkpoint to resume from (the run wrote none yet, or ran with --checkpoint-every 0)",
                cp.display()
            ));
        }
        let st = checkpoint::restore(&cp, &mut state, scene.projection.method)?;
        if st.scene_hash != scene_hash {
            return Err(format!(
                "{}: the checkpoint is of another scene file than {} (its text changed?)",
                cp.display(),
                a.scene.display()
            ));
        }
        let (opts, first_frames) = RunOptions::from_line(&st.options).map_err(|e| format!("{}: {e}", cp.display()))?;
        frames = a.frames.unwrap_or(first_frames);
        scene.check_run(frames).map_err(|e| e.to_string())?;
        let start = st.frame as usize;
        if frames <= start {
            return Err(format!("{}: the run already has {start} frames; give --frames above that to continue", dir.display()));
        }
        let csv = MetricsCsv::resume(&dir.join("metrics.csv"), st.csv_bytes)?;
        let writer = if opts.vtk {
            let w = FrameWriter::resume(dir, opts.output, st.particles, st.grid);
            w.particles.write(&dir.join("particles.pvd"))?;
            if opts.output.grid_every > 0 {
                w.grid.write(&dir.join("grid.pvd"))?;
            }
            Some(w)
        } else {
            None
        };
        // Frames after the checkpoint are from the killed run: they are written again. The
        // indices above already list only the checkpoint's frames, so this never leaves a
        // listed frame missing.
        for f in run_files(dir)? {
            let name = f.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            if frame_of(&name).is_some_and(|n| n > start) || is_temporary(&name) {
                remove(&f)?;
            }
        }
        eprintln!("tflip run: resuming {} at frame {start} (step {}) from {}", scene.name, state.step, cp.display());
        (dir.clone(), opts, start, csv, writer)
    } else {
        let opts = RunOptions::from_args(&a)?;
        let out = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
        let old = run_files(&out)?;
        if !old.is_empty() {
            if !a.overwrite {
                return Err(format!(
                    "{}: holds another run's files ({} of them, e.g. {}); give --overwrite to remove them, --resume {} to continue it, or another --out",
                    out.display(),
                    old.len(),
                    old[0].file_name().unwrap_or_default().to_string_lossy(),
                    out.display()
                ));
            }
            // The indices first: a kill half-way leaves no index listing a removed frame.
            let index = |f: &PathBuf| f.extension().is_some_and(|e| e == "pvd");
            for f in old.iter().filter(|f| index(f)).chain(old.iter().filter(|f| !index(f))) {
                remove(f)?;
            }
        }
        std::fs::create_dir_all(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        let csv = MetricsCsv::create(&out.join("metrics.csv"), &stages)?;
        let mut writer = if opts.vtk { Some(FrameWriter::new(&out, opts.output)?) } else { None };
        if let Some(w) = writer.as_mut() {
            w.write_tensors(&state)?;
        }
        (out, opts, 0, csv, writer)
    };

    eprintln!(
        "tflip run: {} — grid {:?}, {} particles, method {}, {}, frames every 1/{} s ({} steps), frames {}..={} → {}",
        scene.name,
        scene.grid.size,
        state.particles.len(),
        scene.projection.method,
        match scene.time.adaptive {
            None => format!("dt {} s", scene.time.dt),
            Some(a) => format!("adaptive dt in [{:e}, {}] s at CFL {}", a.dt_min, scene.time.dt, a.cfl),
        },
        scene.time.fps,
        if scene.time.adaptive.is_some() { format!("at least {spf}") } else { format!("up to {spf}") },
        start + 1,
        frames,
        out.display()
    );
    eprintln!("stages: {}", stages.join(" → "));
    if opts.vtk {
        let e = opts.output.encoding;
        let w = if e.precision == Precision::F32 { 4 } else { 8 };
        // Points and velocity, then Int32 connectivity and offsets and a UInt8 type per particle.
        let raw = state.particles.len() as u64 * (6 * w + 9)
            + if opts.output.grid_every > 0 { state.classes.classes.len() as u64 * (1 + 2 * w) } else { 0 };
        eprintln!(
            "output: {:?}, {}, {}, every {} frame(s), grid {}; about {} per written frame before compression",
            e.precision,
            e.compression.name(),
            e.format.name(),
            opts.every,
            if opts.output.grid_every == 0 { "never".to_string() } else { format!("every {} written frame(s)", opts.output.grid_every) },
            megabytes(raw)
        );
    }
    let bar = ProgressBar::new((frames - start) as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} frames [{elapsed_precise} < {eta_precise}] {msg}").map_err(|e| e.to_string())?,
    );
    let t0 = Instant::now();
    let mut particle_steps = 0u64;
    let mut frames_written = 0u64;
    let mut checkpoint_bytes = 0u64;
    let mut steps_run = 0u64;
    for frame in start + 1..=frames {
        while !scene.frame_reached(frame, state.step, state.time) {
            let m = pipeline.step(&mut state).map_err(|e| format!("{}: {e}", scene.file))?;
            particle_steps += m.particles as u64;
            steps_run += 1;
            csv.row(&m);
            bar.set_message(format!("max|div| {:.2e}, {} its", m.div_max, m.solver_iterations));
        }
        if let Some(w) = writer.as_mut() {
            if frame % opts.every == 0 {
                w.write(frame, &state, scene.projection.method)?;
                frames_written += 1;
            }
        }
        csv.flush()?;
        if opts.checkpoint_every > 0 && (frame % opts.checkpoint_every == 0 || frame == frames) {
            let (particles, grid) = match writer.as_ref() {
                Some(w) => (w.particles.clone(), w.grid.clone()),
                None => Default::default(),
            };
            let st =
                OutputState { frame: frame as u64, scene_hash, options: opts.to_line(frames), csv_bytes: csv.committed(), particles, grid };
            checkpoint_bytes = checkpoint::save(&out.join("checkpoint.bin"), &state, &st)?;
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
    let total = t0.elapsed().as_secs_f64();
    let ran = frames - start;
    let steps = steps_run.max(1) as f64;
    eprintln!("\nwhere the time went ({} steps, {total:.2} s, {:.3} s/frame; setup {build_s:.2} s):", steps, total / ran as f64);
    eprintln!("{:<16} {:>8} {:>10} {:>10} {:>7}", "stage", "calls", "total s", "s/step", "share");
    let staged: f64 = pipeline.timings().iter().map(|t| t.seconds).sum();
    for t in pipeline.timings() {
        eprintln!("{:<16} {:>8} {:>10.3} {:>10.4} {:>6.1}%", t.name, t.calls, t.seconds, t.seconds / steps, 100.0 * t.seconds / staged);
    }
    eprintln!("{:<16} {:>8} {:>10.3} (output, checkpoints and bookkeeping)", "other", "", total - staged);
    for t in pipeline.timings().iter().filter(|t| t.name == "p2g" || t.name == "g2p") {
        eprintln!("{}: {:.3e} particles/s", t.name, particle_steps as f64 / t.seconds.max(1e-12));
    }
    if let Some(w) = writer.as_ref() {
        eprintln!(
            "output: {} VTK in {frames_written} frame(s) ({} per frame){}",
            megabytes(w.bytes),
            megabytes(w.bytes / frames_written.max(1)),
            if checkpoint_bytes > 0 { format!("; checkpoint {}", megabytes(checkpoint_bytes)) } else { String::new() }
        );
    }
    eprintln!("final: {} particles, {} fluid cells, t = {:.3} s", state.particles.len(), state.fluid_cells(), state.time);
    Ok(())
}
