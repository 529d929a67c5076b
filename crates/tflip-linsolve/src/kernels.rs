//! Deterministic parallel vector kernels.
use rayon::prelude::*;

/// Chunk length of every reduction: fixed, so partial sums do not depend on scheduling.
pub const CHUNK: usize = 4096;

/// Vectors up to this length are processed on the calling thread: waking the pool costs
/// more than the work. The chunking is the same either way, so the bits are too.
pub const SERIAL_MAX: usize = 1 << 15;

/// A sum in the order given, from −0.0 (what `Iterator::sum` does for f64, pinned here so
/// that [`dot`] and [`dot2`] share one definition of the order).
#[inline(always)]
fn sum_in_order(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(-0.0, |s, x| s + x)
}

fn chunk_dot<T: Copy + Into<f64>>(a: &[T], b: &[T]) -> f64 {
    sum_in_order(a.iter().zip(b).map(|(p, q)| (*p).into() * (*q).into()))
}

/// `Σ x_i y_i`, summed per fixed chunk (in parallel for long vectors) and then in chunk order,
/// in `f64` (an `f32` entry is widened first, exactly).
pub fn dot<T: Copy + Into<f64> + Sync>(x: &[T], y: &[T]) -> f64 {
    debug_assert_eq!(x.len(), y.len());
    if x.len() <= SERIAL_MAX {
        return sum_in_order(x.chunks(CHUNK).zip(y.chunks(CHUNK)).map(|(a, b)| chunk_dot(a, b)));
    }
    let partial: Vec<f64> = x.par_chunks(CHUNK).zip(y.par_chunks(CHUNK)).map(|(a, b)| chunk_dot(a, b)).collect();
    sum_in_order(partial.into_iter())
}

/// [`sum_in_order`] of two sequences side by side: each sum in the order given, from −0.0.
#[inline(always)]
fn sum2_in_order(v: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    v.fold((-0.0, -0.0), |(s, t), (x, y)| (s + x, t + y))
}

/// `(Σ x_i a_i, Σ x_i b_i)` in one pass, each summed exactly as [`dot`] sums it (the same
/// bits as the two calls): a sum is a chain of dependent additions, and the two chains run
/// side by side instead of one after the other.
pub fn dot2(x: &[f64], a: &[f64], b: &[f64]) -> (f64, f64) {
    debug_assert!(x.len() == a.len() && x.len() == b.len());
    let chunk = |x: &[f64], a: &[f64], b: &[f64]| sum2_in_order(x.iter().zip(a).zip(b).map(|((xi, ai), bi)| (xi * ai, xi * bi)));
    if x.len() <= SERIAL_MAX {
        return sum2_in_order(x.chunks(CHUNK).zip(a.chunks(CHUNK).zip(b.chunks(CHUNK))).map(|(x, (a, b))| chunk(x, a, b)));
    }
    let partial: Vec<(f64, f64)> =
        x.par_chunks(CHUNK).zip(a.par_chunks(CHUNK).zip(b.par_chunks(CHUNK))).map(|(x, (a, b))| chunk(x, a, b)).collect();
    sum2_in_order(partial.into_iter())
}

pub fn norm2<T: Copy + Into<f64> + Sync>(x: &[T]) -> f64 {
    dot(x, x).sqrt()
}

/// `max_i |x_i|` (0 for an empty `x`; NaN entries are passed over). A maximum is exact in
/// any order, so the parallel reduction gives the serial one's value.
pub fn max_abs(x: &[f64]) -> f64 {
    let m = |c: &[f64]| c.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if x.len() <= SERIAL_MAX {
        return m(x);
    }
    x.par_chunks(CHUNK).map(m).reduce(|| 0.0, f64::max)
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
pub fn map_in_place<T: Copy + Send>(x: &mut [T], f: impl Fn(T) -> T + Sync) {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// `dot2` is the two dots, bit for bit, on the serial path and the parallel one, with a
    /// last chunk shorter than the others.
    #[test]
    fn dot2_is_the_two_dots() {
        let mut bits = crate::xorshift(0x2545f4914f6cdd1d);
        let mut next = || (bits() % 20001) as f64 / 1e4 - 1.0;
        for n in [0, 1, 4095, 4097, SERIAL_MAX, SERIAL_MAX + 12_345] {
            let (x, a, b): (Vec<f64>, Vec<f64>, Vec<f64>) =
                (0..n).map(|_| (next(), next(), next())).fold((Vec::new(), Vec::new(), Vec::new()), |(mut x, mut a, mut b), (p, q, r)| {
                    x.push(p);
                    a.push(q);
                    b.push(r * 1e-3);
                    (x, a, b)
                });
            let (da, db) = dot2(&x, &a, &b);
            assert_eq!((da.to_bits(), db.to_bits()), (dot(&x, &a).to_bits(), dot(&x, &b).to_bits()), "n = {n}");
        }
    }
}
