//! Deterministic parallel vector kernels.
use rayon::prelude::*;

/// Chunk length of every reduction: fixed, so partial sums do not depend on scheduling.
pub const CHUNK: usize = 4096;

/// `Σ x_i y_i`, summed per fixed chunk in parallel and then in chunk order.
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    debug_assert_eq!(x.len(), y.len());
    let partial: Vec<f64> =
        x.par_chunks(CHUNK).zip(y.par_chunks(CHUNK)).map(|(a, b)| a.iter().zip(b).map(|(p, q)| p * q).sum()).collect();
    partial.iter().sum()
}

pub fn norm2(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

/// `y ← y + a x`.
pub fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    y.par_chunks_mut(CHUNK).zip(x.par_chunks(CHUNK)).for_each(|(yc, xc)| {
        for (yi, xi) in yc.iter_mut().zip(xc) {
            *yi += a * xi;
        }
    });
}

pub fn all_finite(x: &[f64]) -> bool {
    x.par_chunks(CHUNK).all(|c| c.iter().all(|v| v.is_finite()))
}

/// `out_i ← f(out_i, a_i, b_i)` elementwise, in parallel (elementwise: deterministic).
pub fn zip3(out: &mut [f64], a: &[f64], b: &[f64], f: impl Fn(f64, f64, f64) -> f64 + Sync) {
    out.par_chunks_mut(CHUNK).zip(a.par_chunks(CHUNK)).zip(b.par_chunks(CHUNK)).for_each(|((o, a), b)| {
        for i in 0..o.len() {
            o[i] = f(o[i], a[i], b[i]);
        }
    });
}
