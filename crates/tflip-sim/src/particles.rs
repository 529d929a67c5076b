//! Marker particles: positions (m) and velocities (m/s).
use crate::rng::Rng;
use tflip_grid::{Cell, CellClass, CellClasses, GridDims};

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particles {
    pub x: Vec<[f64; 3]>,
    pub v: Vec<[f64; 3]>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn push(&mut self, x: [f64; 3], v: [f64; 3]) {
        self.x.push(x);
        self.v.push(v);
    }
    /// `per_cell` particles in each listed cell, jittered uniformly inside the cell by a
    /// per-cell seeded stream (reproducible, independent of the listing order).
    pub fn seed_cells(&mut self, dims: &GridDims, cells: &[Cell], per_cell: usize, seed: u64, v: [f64; 3]) {
        for c in cells {
            let mut rng = Rng::stream(seed, dims.index(*c) as u64);
            for _ in 0..per_cell {
                let x = [0, 1, 2].map(|d| (c[d] as f64 + rng.uniform()) * dims.h);
                self.push(x, v);
            }
        }
    }
    /// Kinetic energy with mass `ρ h³ / per_cell` per particle, J.
    pub fn kinetic_energy(&self, mass: f64) -> f64 {
        self.v.iter().map(|v| 0.5 * mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])).sum()
    }
}

/// The cell containing a position (may be outside the grid).
#[inline]
pub fn cell_of(x: [f64; 3], h: f64) -> Cell {
    x.map(|v| (v / h).floor() as i64)
}

/// Fluid where a particle is (and the cell is not solid), empty elsewhere, solid kept.
pub fn classify(solids: &CellClasses, particles: &Particles) -> CellClasses {
    let dims = solids.dims;
    let mut c = solids.clone();
    for v in c.classes.iter_mut() {
        if *v != CellClass::Solid {
            *v = CellClass::Empty;
        }
    }
    for x in &particles.x {
        if let Some(i) = dims.try_index(cell_of(*x, dims.h)) {
            if c.classes[i] != CellClass::Solid {
                c.classes[i] = CellClass::Fluid;
            }
        }
    }
    c
}
