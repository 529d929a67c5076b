//! `tflip render`: PNG pictures of a run's frames (tflip_harness::render).
use clap::Args;
use std::path::PathBuf;
use tflip_harness::render::{self, RenderOptions, Slice, View};

#[derive(Args)]
pub struct RenderArgs {
    /// The folder a `tflip run` wrote (particles_NNNNN.vtu, particles.pvd, tensor.vti).
    dir: PathBuf,
    /// Frames to draw, e.g. `22,23,28,59` (default: every frame of the run).
    #[arg(long, value_delimiter = ',')]
    frames: Option<Vec<usize>>,
    /// The axis looked along: x (y right, z up), y (x right, z up) or z (x right, y up);
    /// default y, or the axis across the slice.
    #[arg(long)]
    view: Option<View>,
    /// Only one layer of cells across the view, e.g. `i=32` (seen along x), `j=10`, `k=4`.
    #[arg(long)]
    slice: Option<Slice>,
    /// Pixels per cell edge (default: about 640 pixels across).
    #[arg(long)]
    pixels_per_cell: Option<usize>,
    /// The speed drawn red, m/s (the thesis's figures use 25).
    #[arg(long, default_value_t = 25.0)]
    max_speed: f64,
    /// Where the PNGs go (default: DIR/pictures).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(a: RenderArgs) -> Result<(), String> {
    if a.pixels_per_cell == Some(0) {
        return Err("--pixels-per-cell must be at least 1".into());
    }
    let view = a.view.unwrap_or(a.slice.map_or(View::Y, |s| View::along(s.axis)));
    let opts = RenderOptions { view, slice: a.slice, pixels_per_cell: a.pixels_per_cell, max_speed: a.max_speed };
    let out = a.out.unwrap_or_else(|| a.dir.join("pictures"));
    let written = render::render(&a.dir, a.frames.as_deref(), &opts, &out)?;
    println!("{} pictures in {}", written.len(), out.display());
    Ok(())
}
