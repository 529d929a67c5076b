//! One output frame: particles (and, every `grid_every` frames, the grid) as VTK files, then
//! the `.pvd` indices, rewritten only after the frame's files are complete.
use crate::atomic::OutputError;
use crate::pvd::Pvd;
use crate::vtk::{self, Encoding};
use crate::IoError;
use std::path::{Path, PathBuf};
use tflip_grid::CellClass;
use tflip_ops::{Method, OpContext};
use tflip_sim::SimState;

/// What a run writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OutputOptions {
    pub encoding: Encoding,
    /// Write the grid every this many written frames (0: never).
    pub grid_every: usize,
}

impl Default for OutputOptions {
    fn default() -> Self {
        OutputOptions { encoding: Encoding::default(), grid_every: 1 }
    }
}

/// Writes `particles_NNNNN.vtu` and (by `grid_every`) `grid_NNNNN.vti` per frame, keeps
/// `particles.pvd` and `grid.pvd` current, and `tensor.vti` once.
pub struct FrameWriter {
    dir: PathBuf,
    opts: OutputOptions,
    pub particles: Pvd,
    pub grid: Pvd,
    written_frames: usize,
    /// Bytes written so far.
    pub bytes: u64,
}

/// File names a run writes into its folder (frames, indices, tensor field, metrics,
/// checkpoint): what `--overwrite` removes and what marks a folder as holding a run.
pub fn is_run_file(name: &str) -> bool {
    frame_of(name).is_some()
        || matches!(name, "particles.pvd" | "grid.pvd" | "tensor.vti" | "metrics.csv" | "checkpoint.bin")
        || is_temporary(name)
}

/// A temporary file of [`crate::atomic`] (left behind only by a killed run).
pub fn is_temporary(name: &str) -> bool {
    name.starts_with('.') && name.contains(".tmp-")
}

/// The frame files' names: `particles_NNNNN.vtu` and `grid_NNNNN.vti`.
fn particles_file(frame: usize) -> String {
    format!("particles_{frame:05}.vtu")
}
fn grid_file(frame: usize) -> String {
    format!("grid_{frame:05}.vti")
}

/// The frame number of a frame file's name, `None` for any other name.
pub fn frame_of(name: &str) -> Option<usize> {
    let digits = |p: &str, ext: &str| name.strip_prefix(p).and_then(|r| r.strip_suffix(ext));
    let d = digits("particles_", ".vtu").or_else(|| digits("grid_", ".vti"))?;
    if d.is_empty() || !d.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    d.parse().ok()
}

impl FrameWriter {
    pub fn new(dir: &Path, opts: OutputOptions) -> Result<Self, IoError> {
        std::fs::create_dir_all(dir).map_err(|source| OutputError { path: dir.to_path_buf(), action: "create directory", source })?;
        Ok(FrameWriter { dir: dir.to_path_buf(), opts, particles: Pvd::default(), grid: Pvd::default(), written_frames: 0, bytes: 0 })
    }

    /// A writer continuing a run whose indices held `particles` and `grid`.
    pub fn resume(dir: &Path, opts: OutputOptions, particles: Pvd, grid: Pvd) -> Self {
        let written_frames = particles.entries.len();
        FrameWriter { dir: dir.to_path_buf(), opts, particles, grid, written_frames, bytes: 0 }
    }

    /// Write the static tensor field (`tensor.vti`); returns the bytes written.
    pub fn write_tensors(&mut self, state: &SimState) -> Result<u64, IoError> {
        let b = vtk::write_tensors(&self.dir.join("tensor.vti"), &state.tensors, self.opts.encoding)?;
        self.bytes += b;
        Ok(b)
    }

    /// Write frame `frame` of `state`; returns the bytes written.
    pub fn write(&mut self, frame: usize, state: &SimState, method: Method) -> Result<u64, IoError> {
        let mut bytes = 0;
        let pf = particles_file(frame);
        bytes += vtk::write_particles(&self.dir.join(&pf), &state.particles, self.opts.encoding)?;
        let with_grid = self.opts.grid_every > 0 && self.written_frames.is_multiple_of(self.opts.grid_every);
        let gf = grid_file(frame);
        if with_grid {
            let ctx = OpContext::new(&state.classes, &state.tensors);
            let n = state.classes.dims.num_cells();
            let mut div = vec![0.0; n];
            let fluid = (0..n).filter(|&i| state.classes.classes[i] == CellClass::Fluid);
            for (i, v) in fluid.zip(tflip_projection::divergence_field(method, &ctx, &state.vel)) {
                div[i] = v;
            }
            let zeros;
            let p = match state.projection.as_ref() {
                Some(r) => r.cell_p.as_slice(),
                None => {
                    zeros = vec![0.0; n];
                    &zeros
                }
            };
            bytes += vtk::write_grid(&self.dir.join(&gf), &state.classes, p, &div, self.opts.encoding)?;
        }
        self.particles.push(state.time, pf);
        self.particles.write(&self.dir.join("particles.pvd"))?;
        if with_grid {
            self.grid.push(state.time, gf);
            self.grid.write(&self.dir.join("grid.pvd"))?;
        }
        self.written_frames += 1;
        self.bytes += bytes;
        Ok(bytes)
    }
}
