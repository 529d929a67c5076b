//! Linear forms over cell values: `Σ w_i q(c_i)`, the representation every operator is built
//! in. Evaluating one on a pressure field gives a gradient; composing them gives a matrix row.
use tflip_grid::Cell;

/// Capacity: the largest T-gradient component (an edge's, 4 + 4 + 16 terms) needs 24.
pub const LINFORM_CAP: usize = 32;

/// A small linear form over cells. Repeated cells are allowed (terms add up).
#[derive(Clone, Copy, Debug)]
pub struct LinForm {
    len: usize,
    cells: [Cell; LINFORM_CAP],
    weights: [f64; LINFORM_CAP],
}

impl Default for LinForm {
    fn default() -> Self {
        LinForm { len: 0, cells: [[0; 3]; LINFORM_CAP], weights: [0.0; LINFORM_CAP] }
    }
}

impl LinForm {
    pub fn new() -> Self {
        Self::default()
    }
    #[inline]
    pub fn push(&mut self, c: Cell, w: f64) {
        assert!(self.len < LINFORM_CAP, "LinForm capacity exceeded");
        self.cells[self.len] = c;
        self.weights[self.len] = w;
        self.len += 1;
    }
    /// Add `scale × other`.
    #[inline]
    pub fn add_scaled(&mut self, other: &LinForm, scale: f64) {
        if scale == 0.0 {
            return;
        }
        for (c, w) in other.iter() {
            self.push(c, scale * w);
        }
    }
    pub fn len(&self) -> usize {
        self.len
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn iter(&self) -> impl Iterator<Item = (Cell, f64)> + '_ {
        self.cells[..self.len].iter().copied().zip(self.weights[..self.len].iter().copied())
    }
    /// `Σ w_i q(c_i)`.
    #[inline]
    pub fn eval(&self, q: impl Fn(Cell) -> f64) -> f64 {
        let mut s = 0.0;
        for i in 0..self.len {
            s += self.weights[i] * q(self.cells[i]);
        }
        s
    }
}
