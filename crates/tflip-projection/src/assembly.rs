//! T-Poisson assembly on fluid cells (eqs. 3.11–3.12, 4.9 with 3.16–3.17, 4.10–4.11).
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use tflip_grid::{CellClass, Offset27};
use tflip_linsolve::CsrMatrix;
use tflip_ops::mask::{cell_mask, fold_boundary, fold_boundary_by};
use tflip_ops::{Method, OpContext};

/// The assembled system and the numbering of its unknowns.
#[derive(Clone, Debug)]
pub struct TPoissonSystem {
    /// `A = −(T-Laplacian)`, one row and column per fluid cell, 1/m².
    pub matrix: CsrMatrix,
    /// Cell index of each unknown, increasing.
    pub unknown_cell: Vec<usize>,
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
    let fluid = fluid_cells(ctx);
    build(ctx, fluid, |c| {
        if let Some(id) = &identity_mask {
            if identity_block(ctx, c) {
                return *id;
            }
        }
        fold_boundary(&cell_mask(method, ctx, c), ctx, c)
    })
}

/// An assembly's fluid cells: in increasing index order, and their bounding box.
struct FluidCells {
    cells: Vec<usize>,
    /// Smallest and largest coordinates (inclusive); `None` without fluid.
    bounds: Option<(tflip_grid::Cell, tflip_grid::Cell)>,
}

/// The fluid cells (each cell row's fluid runs) and their bounding box, from one pass over
/// the classes.
fn fluid_cells(ctx: &OpContext) -> FluidCells {
    let dims = ctx.dims;
    let rows = ctx.classes.row_extents(CellClass::Fluid);
    let mut cells = Vec::new();
    for k in 0..dims.nz as i64 {
        for j in 0..dims.ny as i64 {
            let row = dims.index([0, j, k]);
            cells.extend(rows.runs(j, k).iter().flat_map(|r| r.clone()).map(|i| row + i));
        }
    }
    FluidCells { cells, bounds: rows.bounding_box() }
}

/// The CSR matrix of the fluid cells' folded masks, `row_mask(c)` the folded mask of fluid
/// cell `c` (rows in the cells' order, built in parallel in fixed blocks of rows by
/// [`CsrMatrix::par_build_in`]: the same matrix for any thread count).
fn build(ctx: &OpContext, fluid: FluidCells, row_mask: impl Fn(tflip_grid::Cell) -> [f64; 27] + Sync) -> TPoissonSystem {
    let dims = ctx.dims;
    let unknown_cell = fluid.cells;
    let n = unknown_cell.len();
    // The unknown of each cell of the fluid's bounding box (the columns are fluid cells).
    let (lo, hi) = fluid.bounds.unwrap_or(([0; 3], [-1; 3]));
    let ext: [usize; 3] = std::array::from_fn(|d| (hi[d] - lo[d] + 1) as usize);
    let local = |c: tflip_grid::Cell| {
        let o: [usize; 3] = std::array::from_fn(|d| (c[d] - lo[d]) as usize);
        o[0] + ext[0] * (o[1] + ext[1] * o[2])
    };
    let mut box_unknown = vec![usize::MAX; ext[0] * ext[1] * ext[2]];
    for (u, &ci) in unknown_cell.iter().enumerate() {
        box_unknown[local(dims.cell(ci))] = u;
    }
    // Blocks of 256 rows (a row's mask costs ~0.3 µs): a 30³ scene's few thousand rows
    // still spread over the threads.
    let matrix = CsrMatrix::par_build_in(
        256,
        n,
        n,
        |rows| 27 * rows.len(),
        || (),
        |_, u, cols, vals| {
            let c = dims.cell(unknown_cell[u]);
            let m = row_mask(c);
            // Visit offsets with dk slowest and di fastest: increasing cell (and unknown) index.
            for o in Offset27::BY_CELL_INDEX {
                let w = &m[o.index()];
                if *w != 0.0 {
                    // Only fluid neighbours (and the centre) survive fold_boundary.
                    let nb = o.cell(c);
                    let in_box = (0..3).all(|d| (lo[d]..=hi[d]).contains(&nb[d]));
                    let u = if in_box { box_unknown[local(nb)] } else { usize::MAX };
                    assert!(u != usize::MAX, "assembly: cell {c:?} couples to a non-fluid cell {nb:?}");
                    cols.push(u);
                    vals.push(-w);
                }
            }
        },
    );
    TPoissonSystem { matrix, unknown_cell }
}

/// All 27 cells of the block around `c` are fluid with identity tensors.
fn identity_block(ctx: &OpContext, c: tflip_grid::Cell) -> bool {
    Offset27::all().all(|o| {
        let nb = o.cell(c);
        ctx.classes.get(nb) == CellClass::Fluid && ctx.tensors.get(nb).eq(&nalgebra::Matrix3::identity())
    })
}

/// The masks an assembly has computed, for the next assemblies on the same tensor field.
///
/// A fluid cell's mask before folding ([`cell_mask`]) is a function of the method, `h`, and
/// the tensors and *solid* cells of its 3x3x3 block only: a consistent method's mask runs on
/// a copy of that block ([`tflip_ops::BlockView`]) and reads fluid and empty cells alike
/// (every surface point of a fluid cell has a fluid incident cell, so its status is Free or
/// Neumann, a property of the solids; empty neighbours keep their weights until folding),
/// and the face method reads the six neighbours' tensors. So the unfolded mask is stored
/// under the key (id of the block's tensors, the block's solid cells) and reused bit for bit
/// wherever the key repeats — across a uniform layer in one assembly, and across steps
/// however the free surface moves — and each row folds its own block's classes into it
/// ([`fold_boundary`], which is cheap). `tests/gradients.rs` checks the independence of
/// fluid and empty cells, `tests/simulation.rs` the matrix over simulated steps. The block
/// ids are computed once per tensor field and kept with a copy of its bits; every assembly
/// compares the tensors its rows read (the fluid's bounding box grown by one cell) with
/// that copy, and starts afresh if one differs.
pub struct MaskCache {
    method: Method,
    /// The grid and the tensors' bits the block ids belong to.
    field: FieldBits,
    /// Per cell: the id of its block's 27 tensors (equal ids, bitwise equal blocks).
    block_id: Vec<u32>,
    /// Unfolded masks by (block id, solid cells of the block).
    masks: HashMap<MaskKey, [f64; 27], BuildHasherDefault<KeyHasher>>,
}

/// A cached mask's key: its block's tensor id and [`solid_pattern`].
type MaskKey = (u32, u32);

/// Masks kept at most (about 240 bytes each); the cache starts afresh when full.
pub const MASK_CACHE_ENTRIES: usize = 1 << 17;

/// A small multiplicative hasher for the cache's integer keys (the standard SipHash costs
/// more than the lookups it guards; the keys are not attacker-chosen).
#[derive(Default)]
pub struct KeyHasher(u64);
impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(*b as u64);
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

/// A tensor's entries as bits (equal bits, the same mask).
fn tensor_bits(m: &nalgebra::Matrix3<f64>) -> [u64; 9] {
    std::array::from_fn(|k| m.as_slice()[k].to_bits())
}

/// The exact identity of a tensor field for the cache: the grid and every tensor's bits
/// (compared, not hashed: no collision can reuse a stale mask).
#[derive(Default)]
struct FieldBits {
    grid: [u64; 4],
    tensors: Vec<[u64; 9]>,
}

impl FieldBits {
    fn grid(ctx: &OpContext) -> [u64; 4] {
        let d = ctx.dims;
        [d.nx as u64, d.ny as u64, d.nz as u64, d.h.to_bits()]
    }
    /// Whether `ctx`'s grid is this one and its tensors are these in every cell an assembly on
    /// `ctx` reads: the 3×3×3 blocks of the fluid cells, inside the fluid's bounding box grown
    /// by one cell. (A tensor changed elsewhere is read by no row now; the bits kept are the
    /// ones the block ids came from, so the first assembly whose fluid reaches it sees it.)
    fn matches_near_fluid(&self, ctx: &OpContext, fluid: &FluidCells) -> bool {
        if self.grid != Self::grid(ctx) || self.tensors.len() != ctx.tensors.tensors.len() {
            return false;
        }
        let Some((lo, hi)) = fluid.bounds else { return true };
        let n = ctx.dims.n();
        let lo = lo.map(|v| (v - 1).max(0));
        let hi: [i64; 3] = std::array::from_fn(|d| (hi[d] + 1).min(n[d] as i64 - 1));
        let (now, kept) = (&ctx.tensors.tensors, &self.tensors);
        (lo[2]..=hi[2]).all(|z| {
            (lo[1]..=hi[1]).all(|y| {
                let a = ctx.dims.index([lo[0], y, z]);
                let e = a + (hi[0] - lo[0]) as usize + 1;
                // The XOR of the bits, ORed over the row (no early exit: the loop vectorizes).
                let diff = now[a..e]
                    .iter()
                    .zip(&kept[a..e])
                    .fold(0u64, |acc, (t, b)| t.matrix().as_slice().iter().zip(b).fold(acc, |acc, (x, y)| acc | (x.to_bits() ^ y)));
                diff == 0
            })
        })
    }
}

impl MaskCache {
    pub fn new(method: Method) -> Self {
        MaskCache { method, field: FieldBits::default(), block_id: Vec::new(), masks: HashMap::default() }
    }
    /// Masks currently stored.
    pub fn len(&self) -> usize {
        self.masks.len()
    }
    pub fn is_empty(&self) -> bool {
        self.masks.is_empty()
    }
    /// Make the block ids those of `ctx`'s tensor field where its fluid cells read it
    /// (recomputed everywhere if a tensor there changed).
    fn prepare(&mut self, ctx: &OpContext, fluid: &FluidCells) {
        if self.block_id.len() == ctx.dims.num_cells() && self.field.matches_near_fluid(ctx, fluid) {
            return;
        }
        let dims = ctx.dims;
        let bits: Vec<[u64; 9]> = ctx.tensors.tensors.iter().map(|t| tensor_bits(t.matrix())).collect();
        let mut tensor_ids: HashMap<[u64; 9], u32, BuildHasherDefault<KeyHasher>> = HashMap::default();
        let mut intern = |key: [u64; 9]| {
            let next = tensor_ids.len() as u32;
            *tensor_ids.entry(key).or_insert(next)
        };
        let outside = intern(tensor_bits(&nalgebra::Matrix3::identity()));
        let cell_tensor: Vec<u32> = bits.iter().map(|b| intern(*b)).collect();
        let mut block_ids: HashMap<[u32; 27], u32, BuildHasherDefault<KeyHasher>> = HashMap::default();
        self.block_id = (0..dims.num_cells())
            .map(|i| {
                let c = dims.cell(i);
                let key: [u32; 27] = std::array::from_fn(|k| dims.try_index(Offset27::new(k).cell(c)).map_or(outside, |j| cell_tensor[j]));
                let next = block_ids.len() as u32;
                *block_ids.entry(key).or_insert(next)
            })
            .collect();
        self.masks.clear();
        self.field = FieldBits { grid: FieldBits::grid(ctx), tensors: bits };
    }
}

/// The solid cells of a block (its classes by [`Offset27::index`]), bit [`Offset27::index`].
fn solid_pattern(classes: &[CellClass; 27]) -> u32 {
    classes.iter().enumerate().fold(0u32, |acc, (i, c)| acc | (((*c == CellClass::Solid) as u32) << i))
}

/// [`assemble`] reusing the masks in `cache` (and adding the new ones): the same matrix, bit
/// for bit (`tests/simulation.rs` checks it over simulated steps of every method).
pub fn assemble_cached(method: Method, ctx: &OpContext, cache: &mut MaskCache) -> TPoissonSystem {
    assert_eq!(cache.method, method, "a mask cache serves one method");
    let fluid = fluid_cells(ctx);
    cache.prepare(ctx, &fluid);
    if cache.masks.len() > MASK_CACHE_ENTRIES {
        cache.masks.clear();
    }
    let dims = ctx.dims;
    // One pass, in the matrix's row blocks: each row's key, its unfolded mask from the cache
    // or computed (the new ones kept for the cache), and the row's folded mask. Rows of one
    // key compute the same mask bit for bit (that is what makes it a key), so the order the
    // new masks are kept in changes nothing.
    let stored = &cache.masks;
    let block_id = &cache.block_id;
    let new = std::sync::Mutex::new(Vec::new());
    let system = build(ctx, fluid, |c| {
        // The block's classes, read once for the key and the fold.
        let classes = ctx.classes.block(c);
        let key = (block_id[dims.index(c)], solid_pattern(&classes));
        match stored.get(&key) {
            Some(m) => fold_boundary_by(m, &classes),
            None => {
                let m = cell_mask(method, ctx, c);
                new.lock().expect("no row panicked holding the list").push((key, m));
                fold_boundary_by(&m, &classes)
            }
        }
    });
    cache.masks.extend(new.into_inner().expect("no row panicked holding the list"));
    system
}
