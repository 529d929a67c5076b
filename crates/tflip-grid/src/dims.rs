//! Grid dimensions, cell addressing and axes.

/// A coordinate axis. `X = 0`, `Y = 1`, `Z = 2`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Axis {
    X = 0,
    Y = 1,
    Z = 2,
}

impl Axis {
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];
    /// Index 0, 1 or 2.
    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }
    #[inline]
    pub fn from_index(i: usize) -> Axis {
        Axis::ALL[i]
    }
    /// The two other axes, in increasing order (the plane normal to `self`).
    #[inline]
    pub fn others(self) -> (Axis, Axis) {
        match self {
            Axis::X => (Axis::Y, Axis::Z),
            Axis::Y => (Axis::X, Axis::Z),
            Axis::Z => (Axis::X, Axis::Y),
        }
    }
    /// The unit offset along this axis.
    #[inline]
    pub fn unit(self) -> [i64; 3] {
        let mut o = [0; 3];
        o[self.index()] = 1;
        o
    }
}

/// Integer cell coordinates; may lie outside the grid (such cells are solid).
pub type Cell = [i64; 3];

/// Dimensions of a regular grid of cubic cells.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridDims {
    pub nx: usize,
    pub ny: usize,
    pub nz: usize,
    /// Cell side, metres.
    pub h: f64,
}

impl GridDims {
    /// A grid of `n = [nx, ny, nz]` cells of side `h`. Panics on zero sizes or `h <= 0`.
    pub fn new(n: [usize; 3], h: f64) -> Self {
        assert!(n.iter().all(|&v| v > 0), "grid sizes must be positive, got {n:?}");
        assert!(h > 0.0 && h.is_finite(), "cell size must be positive, got {h}");
        GridDims { nx: n[0], ny: n[1], nz: n[2], h }
    }
    pub fn n(&self) -> [usize; 3] {
        [self.nx, self.ny, self.nz]
    }
    pub fn num_cells(&self) -> usize {
        self.nx * self.ny * self.nz
    }
    /// Whether `c` is a cell of the grid. A negative coordinate cast to `usize` wraps to at
    /// least 2⁶³, above any grid size, so one unsigned compare per axis covers both ends
    /// (every class lookup tests this: 5 % of a profiled run's instructions with the signed
    /// test).
    #[inline]
    pub fn contains(&self, c: Cell) -> bool {
        (c[0] as usize) < self.nx && (c[1] as usize) < self.ny && (c[2] as usize) < self.nz
    }
    /// Linear index of an in-grid cell (x fastest).
    #[inline]
    pub fn index(&self, c: Cell) -> usize {
        debug_assert!(self.contains(c));
        c[0] as usize + self.nx * (c[1] as usize + self.ny * c[2] as usize)
    }
    /// Linear index, or `None` outside the grid.
    #[inline]
    pub fn try_index(&self, c: Cell) -> Option<usize> {
        self.contains(c).then(|| self.index(c))
    }
    /// Cell coordinates of a linear index.
    #[inline]
    pub fn cell(&self, idx: usize) -> Cell {
        let i = idx % self.nx;
        let j = (idx / self.nx) % self.ny;
        let k = idx / (self.nx * self.ny);
        [i as i64, j as i64, k as i64]
    }
    /// Iterate over all cells in index order.
    pub fn cells(&self) -> impl Iterator<Item = Cell> + '_ {
        (0..self.num_cells()).map(|i| self.cell(i))
    }
}

/// `a + b` componentwise.
#[inline]
pub fn offset(a: Cell, b: [i64; 3]) -> Cell {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unsigned test of `contains` (and the lattices' `staggered_index`) against the
    /// plain signed one, at and around both ends of every axis and far outside.
    #[test]
    fn contains_is_the_signed_range_test() {
        let dims = GridDims::new([3, 1, 4], 1.0);
        let values = [i64::MIN, -(1 << 40), -2, -1, 0, 1, 2, 3, 4, 5, 1 << 40, i64::MAX];
        for &x in &values {
            for &y in &values {
                for &z in &values {
                    let c = [x, y, z];
                    let want = (0..3).all(|d| c[d] >= 0 && c[d] < dims.n()[d] as i64);
                    assert_eq!(dims.contains(c), want, "{c:?}");
                    assert_eq!(dims.try_index(c).is_some(), want, "{c:?}");
                    assert_eq!(crate::layout::staggered_index(dims.n(), c).is_some(), want, "{c:?}");
                }
            }
        }
    }
}
