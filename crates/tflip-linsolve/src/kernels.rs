//! Deterministic parallel vector kernels.
use rayon::prelude::*;

/// Chunk length of every reduction: fixed, so partial sums do not depend on scheduling.
pub const CHUNK: usize = 4096;

/// Vectors up to this length are processed on the calling thread: waking the pool costs
/// more than the work. The chunking is the same either way, so the bits are too.
pub const SERIAL_MAX: usize = 1 << 15;

fn chunk_dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, q)| p * q).sum()
}

/// `Σ x_i y_i`, summed per fixed chunk (in parallel for long vectors) and then in chunk order.
pub fn dot(x: &[f64], y: &[f64]) -> f64 {
    debug_assert_eq!(x.len(), y.len());
    if x.len() <= SERIAL_MAX {
        return x.chunks(CHUNK).zip(y.chunks(CHUNK)).map(|(a, b)| chunk_dot(a, b)).collect::<Vec<f64>>().iter().sum();
    }
    let partial: Vec<f64> = x.par_chunks(CHUNK).zip(y.par_chunks(CHUNK)).map(|(a, b)| chunk_dot(a, b)).collect();
    partial.iter().sum()
}

pub fn norm2(x: &[f64]) -> f64 {
    dot(x, x).sqrt()
}

/// `y ← y + a x`.
pub fn axpy(a: f64, x: &[f64], y: &mut [f64]) {
    if y.len() <= SERIAL_MAX {
        y.iter_mut().zip(x).for_each(|(yi, xi)| *yi += a * xi);
        return;
    }
    y.par_chunks_mut(CHUNK).zip(x.par_chunks(CHUNK)).for_each(|(yc, xc)| {
        for (yi, xi) in yc.iter_mut().zip(xc) {
            *yi += a * xi;
        }
    });
}

/// `x_i ← f(x_i)` elementwise, in parallel for long vectors (elementwise: deterministic).
pub fn map_in_place(x: &mut [f64], f: impl Fn(f64) -> f64 + Sync) {
    if x.len() <= SERIAL_MAX {
        x.iter_mut().for_each(|v| *v = f(*v));
        return;
    }
    x.par_chunks_mut(CHUNK).for_each(|c| c.iter_mut().for_each(|v| *v = f(*v)));
}

pub fn all_finite(x: &[f64]) -> bool {
    if x.len() <= SERIAL_MAX {
        return x.iter().all(|v| v.is_finite());
    }
    x.par_chunks(CHUNK).all(|c| c.iter().all(|v| v.is_finite()))
}

/// `out_i ← f(out_i, a_i, b_i)` elementwise, in parallel (elementwise: deterministic).
pub fn zip3(out: &mut [f64], a: &[f64], b: &[f64], f: impl Fn(f64, f64, f64) -> f64 + Sync) {
    if out.len() <= SERIAL_MAX {
        for i in 0..out.len() {
            out[i] = f(out[i], a[i], b[i]);
        }
        return;
    }
    out.par_chunks_mut(CHUNK).zip(a.par_chunks(CHUNK)).zip(b.par_chunks(CHUNK)).for_each(|((o, a), b)| {
        for i in 0..o.len() {
            o[i] = f(o[i], a[i], b[i]);
        }
    });
}
