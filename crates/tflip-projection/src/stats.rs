//! Divergence fields and their summaries.
use rayon::prelude::*;
use serde::Serialize;
use tflip_grid::{CellClass, StaggeredVelocity};
use tflip_ops::divergence::DivergenceKernel;
use tflip_ops::{Method, OpContext};

/// `max |div|` and `Σ |div|` over fluid cells, 1/s (Figures 26–27 plot these per frame).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DivergenceStats {
    pub max_abs: f64,
    pub sum_abs: f64,
}

impl DivergenceStats {
    pub fn of(values: &[f64]) -> Self {
        DivergenceStats { max_abs: values.iter().fold(0.0f64, |m, v| m.max(v.abs())), sum_abs: values.iter().map(|v| v.abs()).sum() }
    }
}

/// The method's divergence (eq. 3.10 or 4.12) at every fluid cell, in cell-index order.
pub fn divergence_field(method: Method, ctx: &OpContext, vel: &StaggeredVelocity) -> Vec<f64> {
    let dims = ctx.dims;
    let kernel = DivergenceKernel::new(method, vel);
    (0..dims.num_cells())
        .into_par_iter()
        .filter(|&i| ctx.classes.classes[i] == CellClass::Fluid)
        .map(|i| kernel.at(ctx, dims.cell(i)))
        .collect()
}
