//! T-Poisson assembly on fluid cells (eqs. 3.11–3.12, 4.9 with 3.16–3.17, 4.10–4.11).
use rayon::prelude::*;
use tflip_grid::{offset, CellClass};
use tflip_linsolve::CsrMatrix;
use tflip_ops::mask::{cell_mask, fold_boundary, local_offset};
use tflip_ops::{Method, OpContext};

/// The assembled system and the numbering of its unknowns.
#[derive(Clone, Debug)]
pub struct TPoissonSystem {
    /// `A = −(T-Laplacian)`, one row and column per fluid cell, 1/m².
    pub matrix: CsrMatrix,
    /// Cell index of each unknown, increasing.
    pub unknown_cell: Vec<usize>,
    /// Unknown of each cell (`usize::MAX` for non-fluid cells).
    pub cell_unknown: Vec<usize>,
}

impl TPoissonSystem {
    pub fn num_unknowns(&self) -> usize {
        self.unknown_cell.len()
    }
}

/// Assemble the system for `method` on the fluid cells of `ctx`.
///
/// Each row is the cell's mask with its boundary conditions folded in
/// ([`tflip_ops::mask::fold_boundary`]), negated. Rows are built in parallel, each
/// independently, so the result does not depend on the thread count.
pub fn assemble(method: Method, ctx: &OpContext) -> TPoissonSystem {
    let dims = ctx.dims;
    let unknown_cell: Vec<usize> =
        (0..dims.num_cells()).filter(|&i| ctx.classes.classes[i] == CellClass::Fluid).collect();
    let mut cell_unknown = vec![usize::MAX; dims.num_cells()];
    for (u, &c) in unknown_cell.iter().enumerate() {
        cell_unknown[c] = u;
    }
    let rows: Vec<Vec<(usize, f64)>> = unknown_cell
        .par_iter()
        .map(|&ci| {
            let c = dims.cell(ci);
            let m = fold_boundary(&cell_mask(method, ctx, c), ctx, c);
            let mut row = Vec::with_capacity(27);
            for (i, w) in m.iter().enumerate() {
                if *w != 0.0 {
                    let nb = offset(c, local_offset(i));
                    // Only fluid neighbours (and the centre) survive fold_boundary.
                    row.push((cell_unknown[dims.index(nb)], -w));
                }
            }
            row
        })
        .collect();
    let matrix = CsrMatrix::from_rows(unknown_cell.len(), rows);
    TPoissonSystem { matrix, unknown_cell, cell_unknown }
}
