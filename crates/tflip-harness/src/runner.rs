//! Run a scene for some frames and collect what a report needs.
use std::time::Instant;
use tflip_scene::{Scene, Simulation};
use tflip_sim::{SimError, StageTiming, StepMetrics};

/// What a run measured.
pub struct RunSummary {
    pub scene: String,
    pub frames: usize,
    pub steps_per_frame: usize,
    pub particles_start: usize,
    /// Per step.
    pub metrics: Vec<StepMetrics>,
    /// Wall-clock seconds of the stepping (setup excluded).
    pub seconds: f64,
    pub timings: Vec<StageTiming>,
}

impl RunSummary {
    pub fn seconds_per_frame(&self) -> f64 {
        self.seconds / self.frames as f64
    }
    /// The last step of each frame.
    pub fn per_frame(&self) -> impl Iterator<Item = &StepMetrics> {
        self.metrics.iter().skip(self.steps_per_frame - 1).step_by(self.steps_per_frame)
    }
}

/// Run `frames` frames of `scene`; `progress(frame)` is called after each frame.
pub fn run(scene: Scene, frames: usize, mut progress: impl FnMut(usize)) -> Result<RunSummary, SimError> {
    let spf = scene.steps_per_frame();
    let name = scene.name.clone();
    let Simulation { mut state, mut pipeline, .. } = tflip_scene::build(scene);
    let particles_start = state.particles.len();
    let mut metrics = Vec::with_capacity(frames * spf);
    let t0 = Instant::now();
    for f in 1..=frames {
        for _ in 0..spf {
            metrics.push(pipeline.step(&mut state)?);
        }
        progress(f);
    }
    Ok(RunSummary {
        scene: name,
        frames,
        steps_per_frame: spf,
        particles_start,
        metrics,
        seconds: t0.elapsed().as_secs_f64(),
        timings: pipeline.timings().to_vec(),
    })
}
