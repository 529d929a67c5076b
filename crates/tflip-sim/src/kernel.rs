//! Trilinear (hat-kernel) weights on the staggered lattices (eqs. 2.44–2.45, 4.15).
//!
//! A lattice is an array of `shape` samples at positions `(idx + offset) h`, with offset 0
//! or ½ per axis: cell centres (½, ½, ½), faces normal to a (0 along a, ½ elsewhere), edges
//! along e (½ along e, 0 elsewhere).
use tflip_grid::{Axis, GridDims};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lattice {
    pub shape: [usize; 3],
    pub offset: [f64; 3],
    pub h: f64,
}

impl Lattice {
    pub fn cells(d: &GridDims) -> Self {
        Lattice { shape: d.n(), offset: [0.5; 3], h: d.h }
    }
    pub fn faces(d: &GridDims, a: Axis) -> Self {
        let mut shape = d.n();
        shape[a.index()] += 1;
        let mut offset = [0.5; 3];
        offset[a.index()] = 0.0;
        Lattice { shape, offset, h: d.h }
    }
    pub fn edges(d: &GridDims, e: Axis) -> Self {
        let mut shape = d.n().map(|v| v + 1);
        shape[e.index()] -= 1;
        let mut offset = [0.0; 3];
        offset[e.index()] = 0.5;
        Lattice { shape, offset, h: d.h }
    }
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The 8 surrounding samples and their weights; samples outside the lattice are
    /// reported with weight 0 (their index clamped), so weights may sum to less than 1 only
    /// outside the sampled region.
    #[inline]
    pub fn stencil(&self, x: [f64; 3]) -> ([usize; 8], [f64; 8]) {
        let mut i0 = [0i64; 3];
        let mut f = [0.0; 3];
        for d in 0..3 {
            let s = x[d] / self.h - self.offset[d];
            let fl = s.floor();
            i0[d] = fl as i64;
            f[d] = s - fl;
        }
        let mut idx = [0usize; 8];
        let mut w = [0.0; 8];
        for n in 0..8 {
            let o = [n & 1, (n >> 1) & 1, (n >> 2) & 1];
            let mut weight = 1.0;
            let mut lin = 0usize;
            let mut stride = 1usize;
            let mut inside = true;
            for d in 0..3 {
                let c = i0[d] + o[d] as i64;
                weight *= if o[d] == 1 { f[d] } else { 1.0 - f[d] };
                if c < 0 || c >= self.shape[d] as i64 {
                    inside = false;
                }
                lin += (c.clamp(0, self.shape[d] as i64 - 1) as usize) * stride;
                stride *= self.shape[d];
            }
            idx[n] = lin;
            w[n] = if inside { weight } else { 0.0 };
        }
        (idx, w)
    }
    /// Trilinear interpolation of `values` at `x` (normalized by the weight inside).
    #[inline]
    pub fn interpolate(&self, values: &[f64], x: [f64; 3]) -> f64 {
        let (idx, w) = self.stencil(x);
        let mut s = 0.0;
        let mut ws = 0.0;
        for n in 0..8 {
            s += w[n] * values[idx[n]];
            ws += w[n];
        }
        if ws > 0.0 {
            s / ws
        } else {
            0.0
        }
    }
}
