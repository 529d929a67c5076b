//! T-Poisson assembly on fluid cells (eqs. 3.11–3.12, 4.9 with 3.16–3.17, 4.10–4.11).
use rayon::prelude::*;
use tflip_grid::{offset, CellClass};
use tflip_linsolve::CsrMatrix;
use tflip_ops::mask::{cell_mask, fold_boundary, local_offset};
use tflip_ops::{Method, OpContext};

/// Mask indices ordered by increasing linear cell index of the offset (x fastest).
const BY_CELL_INDEX: [usize; 27] = {
    let mut out = [0; 27];
    let mut n = 0;
    while n < 27 {
        let (di, dj, dk) = (n % 3, (n / 3) % 3, n / 9);
        out[n] = di * 9 + dj * 3 + dk;
        n += 1;
    }
    out
};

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
    assemble_with(method, ctx, AssemblyOptions::default())
}

/// How to assemble.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AssemblyOptions {
    /// Reuse one precomputed mask for every cell whose 3x3x3 block is all fluid with
    /// identity tensors (the cheap path where the field is the identity). The mask is
    /// computed by the same code, so the matrix is bitwise the same either way.
    pub identity_shortcut: bool,
}

impl Default for AssemblyOptions {
    fn default() -> Self {
        AssemblyOptions { identity_shortcut: true }
    }
}

/// [`assemble`] with explicit options.
pub fn assemble_with(method: Method, ctx: &OpContext, opts: AssemblyOptions) -> TPoissonSystem {
    let dims = ctx.dims;
    let identity_mask = opts.identity_shortcut.then(|| {
        let d = tflip_grid::GridDims::new([3, 3, 3], dims.h);
        let classes = tflip_grid::CellClasses::filled(d, CellClass::Fluid);
        let field = tflip_grid::TensorField::identity(d);
        cell_mask(method, &OpContext::new(&classes, &field), [1, 1, 1])
    });
    let unknown_cell: Vec<usize> = (0..dims.num_cells()).filter(|&i| ctx.classes.classes[i] == CellClass::Fluid).collect();
    let mut cell_unknown = vec![usize::MAX; dims.num_cells()];
    for (u, &c) in unknown_cell.iter().enumerate() {
        cell_unknown[c] = u;
    }
    let masks: Vec<[f64; 27]> = unknown_cell
        .par_iter()
        .map(|&ci| {
            let c = dims.cell(ci);
            if let Some(id) = &identity_mask {
                if identity_block(ctx, c) {
                    return *id;
                }
            }
            fold_boundary(&cell_mask(method, ctx, c), ctx, c)
        })
        .collect();
    let n = unknown_cell.len();
    let mut row_ptr = Vec::with_capacity(n + 1);
    let mut col_idx = Vec::with_capacity(19 * n);
    let mut vals = Vec::with_capacity(19 * n);
    row_ptr.push(0);
    for (&ci, m) in unknown_cell.iter().zip(&masks) {
        let c = dims.cell(ci);
        // Visit offsets with dk slowest and di fastest: increasing cell (and unknown) index.
        for &i in &BY_CELL_INDEX {
            let w = &m[i];
            if *w != 0.0 {
                // Only fluid neighbours (and the centre) survive fold_boundary.
                col_idx.push(cell_unknown[dims.index(offset(c, local_offset(i)))]);
                vals.push(-w);
            }
        }
        row_ptr.push(col_idx.len());
    }
    let matrix = CsrMatrix { nrows: n, ncols: n, row_ptr, col_idx, vals };
    debug_assert!((0..n).all(|r| matrix.row(r).0.windows(2).all(|w| w[0] < w[1])));
    TPoissonSystem { matrix, unknown_cell, cell_unknown }
}

/// All 27 cells of the block around `c` are fluid with identity tensors.
fn identity_block(ctx: &OpContext, c: tflip_grid::Cell) -> bool {
    (0..27).all(|i| {
        let nb = offset(c, local_offset(i));
        ctx.classes.get(nb) == CellClass::Fluid && ctx.tensors.get(nb).eq(&nalgebra::Matrix3::identity())
    })
}
