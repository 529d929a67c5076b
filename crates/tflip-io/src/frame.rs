//! One output frame: particles and grid as VTK files plus the two `.pvd` indices.
use crate::pvd::Pvd;
use crate::vtk;
use std::path::{Path, PathBuf};
use tflip_grid::CellClass;
use tflip_ops::{Method, OpContext};
use tflip_sim::SimState;

/// Writes `particles_NNNNN.vtu` and `grid_NNNNN.vti` per frame and keeps `particles.pvd` and
/// `grid.pvd` current.
pub struct FrameWriter {
    dir: PathBuf,
    particles: Pvd,
    grid: Pvd,
}

impl FrameWriter {
    pub fn new(dir: &Path) -> Result<Self, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        Ok(FrameWriter { dir: dir.to_path_buf(), particles: Pvd::default(), grid: Pvd::default() })
    }

    /// Write frame `frame` of `state`; returns the two file paths.
    pub fn write(&mut self, frame: usize, state: &SimState, method: Method) -> Result<(PathBuf, PathBuf), String> {
        let pf = format!("particles_{frame:05}.vtu");
        let gf = format!("grid_{frame:05}.vti");
        vtk::write_particles(&self.dir.join(&pf), &state.particles)?;
        let ctx = OpContext::new(&state.classes, &state.tensors);
        let n = state.classes.dims.num_cells();
        let mut div = vec![0.0; n];
        let fluid = (0..n).filter(|&i| state.classes.classes[i] == CellClass::Fluid);
        for (i, v) in fluid.zip(tflip_projection::divergence_field(method, &ctx, &state.vel)) {
            div[i] = v;
        }
        let p = state.projection.as_ref().map(|r| r.cell_p.clone()).unwrap_or_else(|| vec![0.0; n]);
        vtk::write_grid(&self.dir.join(&gf), &state.classes, &p, &div, &state.tensors)?;
        self.particles.push(state.time, pf.clone());
        self.grid.push(state.time, gf.clone());
        self.particles.write(&self.dir.join("particles.pvd"))?;
        self.grid.write(&self.dir.join("grid.pvd"))?;
        Ok((self.dir.join(pf), self.dir.join(gf)))
    }
}
