//! The staggered layout, defined once: where every sample of every lattice sits, how it is
//! stored, and the trilinear (hat-kernel) weights of a point on any of them
//! (eqs. 2.44–2.45, 4.15).
//!
//! A [`Lattice`] is an array of samples at positions `(idx + offset) h`, the offset 0 or ½
//! per axis. Along an axis with offset ½ there are `n` samples (cell centres), with offset 0
//! there are `n + 1` (cell walls). Storage is x fastest, then y, then z (the VTK order):
//!
//! | lattice | offset | shape |
//! |---|---|---|
//! | cells | (½, ½, ½) | `n` |
//! | faces normal to `a` | 0 along `a`, ½ elsewhere | `n + e_a` |
//! | edges along `e` | ½ along `e`, 0 elsewhere | `n + 1 − e_e` |
//!
//! Because a lattice's extent along an axis depends only on its offset there, the per-axis
//! weights of a point are the same for every lattice with that offset: a [`PointStencil`]
//! computes the six (3 axes × 2 offsets) once and serves all nine velocity lattices and the
//! cell lattice.
use crate::dims::{Axis, Cell, GridDims};
use crate::lanes::{Lanes, Real, LANES};

/// Coordinates of linear index `idx` in an array of `shape` (x fastest).
#[inline]
pub fn staggered_cell(shape: [usize; 3], idx: usize) -> Cell {
    [(idx % shape[0]) as i64, ((idx / shape[0]) % shape[1]) as i64, (idx / (shape[0] * shape[1])) as i64]
}

/// Linear index of `c` in an array of `shape` (x fastest), `None` outside.
#[inline]
pub fn staggered_index(shape: [usize; 3], c: Cell) -> Option<usize> {
    // One unsigned compare per axis: a negative coordinate wraps to at least 2⁶³.
    if (0..3).all(|a| (c[a] as usize) < shape[a]) {
        Some(c[0] as usize + shape[0] * (c[1] as usize + shape[1] * c[2] as usize))
    } else {
        None
    }
}

/// One of the 27 offsets `{−1, 0, 1}³` of a cell's 3×3×3 neighbourhood — the one place
/// that numbers them. Masks (`[f64; 27]`), the block views of the operators and `tflip
/// mask` use index `(di+1)·9 + (dj+1)·3 + (dk+1)` (dk fastest; the centre is 13).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Offset27(u8);

impl Offset27 {
    pub const COUNT: usize = 27;
    pub const CENTRE: Offset27 = Offset27(13);

    /// The offset of index `i` (< 27).
    #[inline]
    pub const fn new(i: usize) -> Offset27 {
        debug_assert!(i < 27, "a 3×3×3 index is below 27");
        Offset27(i as u8)
    }
    /// The offset `o` (each component in −1..=1; checked in debug builds, as it is on the
    /// operators' hot path).
    #[inline]
    pub const fn of(o: [i64; 3]) -> Offset27 {
        debug_assert!(o[0].abs() <= 1 && o[1].abs() <= 1 && o[2].abs() <= 1, "a 3×3×3 offset is in {{-1, 0, 1}}³");
        Offset27(((o[0] + 1) * 9 + (o[1] + 1) * 3 + (o[2] + 1)) as u8)
    }
    /// `cell − centre` as an offset, `None` outside the block.
    #[inline]
    pub fn between(centre: Cell, cell: Cell) -> Option<Offset27> {
        let o = [cell[0] - centre[0], cell[1] - centre[1], cell[2] - centre[2]];
        o.iter().all(|v| v.abs() <= 1).then(|| Offset27::of(o))
    }
    #[inline]
    pub const fn index(self) -> usize {
        self.0 as usize
    }
    #[inline]
    pub const fn offset(self) -> [i64; 3] {
        let i = self.0 as i64;
        [i / 9 - 1, (i / 3) % 3 - 1, i % 3 - 1]
    }
    /// The cell at this offset from `centre`.
    #[inline]
    pub fn cell(self, centre: Cell) -> Cell {
        let o = self.offset();
        [centre[0] + o[0], centre[1] + o[1], centre[2] + o[2]]
    }
    /// All 27, in index order.
    pub fn all() -> impl Iterator<Item = Offset27> {
        (0..27).map(Offset27::new)
    }
    /// All 27 in increasing linear index of the cell they reach (x fastest): the column
    /// order of an assembled matrix row.
    pub const BY_CELL_INDEX: [Offset27; 27] = {
        let mut out = [Offset27(0); 27];
        let mut n = 0;
        while n < 27 {
            out[n] = Offset27::of([(n % 3) as i64 - 1, ((n / 3) % 3) as i64 - 1, (n / 9) as i64 - 1]);
            n += 1;
        }
        out
    };
}

/// One staggered lattice of a grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lattice {
    /// Samples per axis.
    pub shape: [usize; 3],
    /// Offset ½ (true) or 0 (false) per axis.
    pub half: [bool; 3],
    /// Cell side, m.
    pub h: f64,
}

impl Lattice {
    /// The lattice with offset ½ on the axes marked `half`.
    #[inline]
    pub fn new(dims: &GridDims, half: [bool; 3]) -> Self {
        Lattice { shape: Self::shape_on(dims.n(), half), half, h: dims.h }
    }
    /// Samples per axis of the lattice with offset ½ on the axes marked `half`, on a grid of
    /// `n` cells per axis: `n + 1` along an offset-0 axis, `n` along a half-offset one.
    #[inline(always)]
    pub fn shape_on(n: [usize; 3], half: [bool; 3]) -> [usize; 3] {
        [0, 1, 2].map(|d| n[d] + (!half[d]) as usize)
    }
    /// Cell centres.
    #[inline]
    pub fn cells(dims: &GridDims) -> Self {
        Self::new(dims, [true; 3])
    }
    /// Faces normal to `a` (the MAC samples of component `a`).
    #[inline]
    pub fn faces(dims: &GridDims, a: Axis) -> Self {
        let mut half = [true; 3];
        half[a.index()] = false;
        Self::new(dims, half)
    }
    /// Cell corners (the 27-point method's samples of all three components).
    #[inline]
    pub fn corners(dims: &GridDims) -> Self {
        Self::new(dims, [false; 3])
    }
    /// Edges parallel to `e` (chapter 4's samples of the two other components).
    #[inline]
    pub fn edges(dims: &GridDims, e: Axis) -> Self {
        let mut half = [false; 3];
        half[e.index()] = true;
        Self::new(dims, half)
    }
    /// Offset of the samples per axis, in cells (0 or ½).
    pub fn offset(&self) -> [f64; 3] {
        self.half.map(|h| if h { 0.5 } else { 0.0 })
    }
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Linear index of sample `c`, `None` outside the lattice.
    #[inline]
    pub fn index(&self, c: Cell) -> Option<usize> {
        staggered_index(self.shape, c)
    }
    /// Sample coordinates of a linear index.
    #[inline]
    pub fn cell_of(&self, idx: usize) -> Cell {
        staggered_cell(self.shape, idx)
    }
    /// Position (m) of sample `c`.
    #[inline]
    pub fn position_of(&self, c: Cell) -> [f64; 3] {
        let o = self.offset();
        [0, 1, 2].map(|d| (c[d] as f64 + o[d]) * self.h)
    }
    /// Position (m) of the sample with linear index `idx`.
    #[inline]
    pub fn position(&self, idx: usize) -> [f64; 3] {
        self.position_of(self.cell_of(idx))
    }
    /// The samples whose coordinates lie in `[lo, hi]` (inclusive, clamped to the lattice),
    /// as x, y, z index ranges; `None` if there are none.
    pub fn sub_box(&self, lo: Cell, hi: Cell) -> Option<[std::ops::Range<usize>; 3]> {
        let r = [0, 1, 2].map(|d| {
            let a = lo[d].max(0) as usize;
            let b = (hi[d] + 1).clamp(0, self.shape[d] as i64) as usize;
            a..b.max(a)
        });
        r.iter().all(|r| !r.is_empty()).then_some(r)
    }
    /// The samples that can touch a cell of `[lo, hi]` (a face or edge is incident to the
    /// cells at its coordinates minus 0 or 1 per axis): `[lo, hi + 1]`.
    pub fn touching(&self, lo: Cell, hi: Cell) -> Option<[std::ops::Range<usize>; 3]> {
        self.sub_box(lo, [hi[0] + 1, hi[1] + 1, hi[2] + 1])
    }
    /// The samples of row `(y, z)` that touch a cell of `cells`, as maximal runs of x in
    /// increasing order, written into `out` (cleared first): a sample is incident to the
    /// cells at its coordinates minus 0 (and, along an offset-0 axis, 1), so the runs are
    /// the union of every incident cell row's runs (one sample longer along an offset-0 x).
    pub fn runs_touching(&self, cells: &crate::cells::RowExtents, y: usize, z: usize, out: &mut Vec<std::ops::Range<usize>>) {
        let back = |d: usize| if self.half[d] { 0 } else { 1 };
        out.clear();
        for k in z as i64 - back(2)..=z as i64 {
            for j in y as i64 - back(1)..=y as i64 {
                out.extend(cells.runs(j, k).iter().map(|r| r.start..(r.end + back(0) as usize).min(self.shape[0])));
            }
        }
        crate::cells::merge_runs(out);
    }
    /// Linear index and coordinates of every sample in the index ranges `r` (from
    /// [`Self::sub_box`] or [`Self::touching`]), in storage order.
    pub fn samples_in(&self, r: [std::ops::Range<usize>; 3]) -> impl Iterator<Item = (usize, Cell)> + '_ {
        let [bx, by, bz] = r;
        bz.flat_map(move |z| {
            let bx = bx.clone();
            by.clone().flat_map(move |y| bx.clone().map(move |x| [x as i64, y as i64, z as i64]))
        })
        .map(|c| (self.index(c).expect("sample ranges inside the lattice"), c))
    }
    /// Samples per z-plane.
    #[inline]
    pub fn plane(&self) -> usize {
        self.shape[0] * self.shape[1]
    }
}

/// The two linear weights of a point along one axis for one offset: samples `idx[0]` and
/// `idx[1]`; a sample outside the lattice has weight 0 and its index clamped inside.
/// `inv` is `1 / (w[0] + w[1])` — exactly 1 when both samples are inside (their weights sum
/// to 1), 0 when neither is — so normalizing by the weight inside needs no division on the
/// hot path.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AxisWeights {
    // Private: the trilinear kernel relies on `idx[0] ≤ idx[1]`, which only `of` guarantees.
    idx: [usize; 2],
    w: [f64; 2],
    inv: f64,
}

impl AxisWeights {
    /// The weights of coordinate `s` (in sample units) with `i0 = ⌊s⌋` on samples `0..=last`.
    #[inline(always)]
    fn of(s: f64, i0: i64, last: i64) -> Self {
        let f = s - i0 as f64;
        if i0 >= 0 && i0 < last {
            // Both samples inside (the common case): what the general rule below gives.
            return AxisWeights { idx: [i0 as usize, i0 as usize + 1], w: [1.0 - f, f], inv: 1.0 };
        }
        let inside = |i: i64| i >= 0 && i <= last;
        // Saturating: `i0` is `i64::MAX` for `s = +∞`, and a wrapped `i0 + 1` made the pair
        // `[last, 0]`, a negative step the kernels would have read past the lattice with.
        let i1 = i0.saturating_add(1);
        let (in0, in1) = (inside(i0), inside(i1));
        let w = [if in0 { 1.0 - f } else { 0.0 }, if in1 { f } else { 0.0 }];
        let inv = match (in0, in1) {
            (true, true) => 1.0,
            (false, false) => 0.0,
            _ if w[0] + w[1] > 0.0 => 1.0 / (w[0] + w[1]),
            _ => 0.0,
        };
        AxisWeights { idx: [i0.clamp(0, last) as usize, i1.clamp(0, last) as usize], w, inv }
    }
}

/// `⌊s⌋` for finite `s` in the `i64` range (0 for NaN), without a libm call: the baseline
/// x86-64 target has no rounding instruction, and this is the transfers' hottest line.
#[inline]
pub fn floor_i64(s: f64) -> i64 {
    let t = s as i64; // truncates toward zero (saturating: ±∞ give i64::MIN / MAX)
    t.saturating_sub(((t as f64) > s) as i64)
}

/// [`floor_i64`] of each lane in 32 bits, and the fraction `s − ⌊s⌋`: for `|s| < 2^30`
/// (the lane path's [`LANE_COORD_MAX`]), where the truncation fits and is exact. Written as
/// one pattern per lane (truncate, compare, subtract) so that it compiles to vector
/// instructions.
#[inline(always)]
fn floor_lanes(s: [f64; LANES]) -> ([i32; LANES], [f64; LANES]) {
    let i: [i32; LANES] = std::array::from_fn(|l| {
        // SAFETY: |s| < 2^30 and not NaN (the caller's check): the truncation fits.
        let t: i32 = unsafe { s[l].to_int_unchecked() };
        t - ((t as f64) > s[l]) as i32
    });
    (i, std::array::from_fn(|l| s[l] - i[l] as f64))
}

/// Trilinear weights of one point on every lattice of a grid (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointStencil {
    /// `axes[d][half as usize]`.
    axes: [[AxisWeights; 2]; 3],
    /// Cells per axis of the grid the stencil was built for: every index it holds is a sample
    /// of that grid's lattice with the same offsets ([`Self::interpolate_on_unchecked`]).
    grid: [usize; 3],
}

/// What a [`PointStencil`] needs of a grid — its cells per axis and `1 / h` — taken once
/// for many points: the particle loops make a stencil per particle (per RK3 stage), and
/// with `PointStencil::new` inside them the compiler reloaded `h` and divided by it for each
/// stencil (it cannot move the load past the loops' writes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StencilGrid {
    n: [usize; 3],
    inv_h: f64,
    /// Whether the lanes' 32-bit sample indices hold every lattice of this grid
    /// ([`Self::at_lanes`]).
    lanes_fit: bool,
}

impl StencilGrid {
    pub fn new(dims: &GridDims) -> Self {
        let n = dims.n();
        let [a, b, c] = n.map(|n| n as u64 + 1);
        let lanes_fit = a * b * c <= u32::MAX as u64 && n.iter().all(|&n| (n as f64) < LANE_COORD_MAX);
        StencilGrid { n, inv_h: 1.0 / dims.h, lanes_fit }
    }
    /// The stencil of the point `x` (m).
    #[inline(always)]
    pub fn at(&self, x: [f64; 3]) -> PointStencil {
        let (n, inv_h) = (self.n, self.inv_h);
        let mut axes = [[AxisWeights::default(); 2]; 3];
        for d in 0..3 {
            // One floor per axis: the half-offset lattice's `s − ½` (exact in f64 for any
            // grid coordinate below 2^52) has floor `i0` or `i0 − 1`, by the fraction.
            let s0 = x[d] * inv_h;
            let i0 = floor_i64(s0);
            let s1 = s0 - 0.5;
            let i1 = if s0 - i0 as f64 >= 0.5 { i0 } else { i0.saturating_sub(1) }; // i64::MIN at −∞
            axes[d][0] = AxisWeights::of(s0, i0, n[d] as i64);
            axes[d][1] = AxisWeights::of(s1, i1, n[d] as i64 - 1);
        }
        PointStencil { axes, grid: n }
    }
}

impl PointStencil {
    /// The stencil of the point `x` (m) on `dims` ([`StencilGrid::at`]; a loop over many
    /// points takes the [`StencilGrid`] once).
    #[inline(always)]
    pub fn new(dims: &GridDims, x: [f64; 3]) -> Self {
        StencilGrid::new(dims).at(x)
    }
    /// Cells per axis of the grid the stencil was built for.
    #[inline(always)]
    pub fn grid(&self) -> [usize; 3] {
        self.grid
    }
    /// The linear index of the cell containing the point, clamped into the grid (the
    /// offset-0 lower sample along each axis is the cell's lower wall).
    #[inline(always)]
    pub fn cell(&self, dims: &GridDims) -> usize {
        let c = [0, 1, 2].map(|d| self.axes[d][0].idx[0].min(dims.n()[d] - 1));
        c[0] + dims.nx * (c[1] + dims.ny * c[2])
    }
    /// The per-axis weights for lattice `l`.
    #[inline(always)]
    fn on(&self, l: &Lattice) -> [&AxisWeights; 3] {
        [0, 1, 2].map(|d| &self.axes[d][l.half[d] as usize])
    }
    /// Visit the 8 surrounding samples of `l` with their weights (zero outside).
    #[inline(always)]
    pub fn for_each(&self, l: &Lattice, f: impl FnMut(usize, f64)) {
        visit(self.on(l), l.shape[0], l.plane(), f)
    }
    /// The 2×2×2 block of `l`'s samples around the point, with their weights (zero outside).
    #[inline(always)]
    pub fn block(&self, l: &Lattice) -> Block {
        Block::of(self.on(l), l.shape[0], l.plane())
    }
    /// [`Self::block`] with weight 0 on the samples whose y index lies outside `rows`: the
    /// same samples, and the same weights on those inside (P2G splits a block of particles
    /// between threads by the sample rows each one writes).
    #[inline(always)]
    pub fn block_in_rows(&self, l: &Lattice, rows: &std::ops::Range<usize>) -> Block {
        let [ax, ay, az] = self.on(l);
        let mut ay = *ay;
        for k in 0..2 {
            if !rows.contains(&ay.idx[k]) {
                ay.w[k] = 0.0;
            }
        }
        Block::of([ax, &ay, az], l.shape[0], l.plane())
    }
    /// [`Self::for_each`] with the lattice's offsets known at compile time (see
    /// [`Self::interpolate_on`]).
    #[inline(always)]
    pub fn for_each_on<const HX: usize, const HY: usize, const HZ: usize>(&self, sx: usize, sxy: usize, f: impl FnMut(usize, f64)) {
        visit([&self.axes[0][HX], &self.axes[1][HY], &self.axes[2][HZ]], sx, sxy, f)
    }
    /// `1 / weight_sum` with the interior value exactly 1 (0 where no sample has weight).
    #[inline(always)]
    pub fn inv_weight_sum(&self, l: &Lattice) -> f64 {
        let [ax, ay, az] = self.on(l);
        ax.inv * ay.inv * az.inv
    }
    /// [`Self::inv_weight_sum`] on the cell-centre lattice (offset ½ on every axis).
    #[inline(always)]
    pub fn inv_weight_sum_cells(&self) -> f64 {
        self.axes[0][1].inv * self.axes[1][1].inv * self.axes[2][1].inv
    }
    /// Trilinear interpolation of `values` (stored on `l`), normalized by the weight inside
    /// the lattice; 0 where no sample has weight.
    #[inline(always)]
    pub fn interpolate(&self, l: &Lattice, values: &[f64]) -> f64 {
        trilinear(self.on(l), LatticeValues::new(l, values))
    }
    /// [`Self::interpolate`] on a lattice whose offsets (`H = 1` for ½ along that axis) are
    /// known at compile time (the velocity sampler's lattices): the per-axis weights are
    /// picked without reading the lattice (1.4 % of the advection's instructions). Same
    /// arithmetic, same bits.
    #[inline(always)]
    pub fn interpolate_on<const HX: usize, const HY: usize, const HZ: usize>(&self, v: LatticeValues) -> f64 {
        trilinear([&self.axes[0][HX], &self.axes[1][HY], &self.axes[2][HZ]], v)
    }
    /// [`Self::interpolate_on`] without its per-call bounds check, for a caller that checked
    /// once for many lattices (the velocity sampler: 9 or 12 lattices per point, where the
    /// check was an eighth of the kernel's instructions). Same arithmetic, same bits.
    ///
    /// # Safety
    /// `v` must be the lattice with offsets `(HX, HY, HZ)` of the grid in
    /// [`Self::grid`]: `v`'s shape is [`Lattice::shape_on`] of them. The stencil's
    /// indices on that lattice are then inside it ([`AxisWeights`] clamps them to it).
    #[inline(always)]
    pub unsafe fn interpolate_on_unchecked<const HX: usize, const HY: usize, const HZ: usize>(&self, v: LatticeValues) -> f64 {
        debug_assert_eq!(v.shape, Lattice::shape_on(self.grid, [HX == 1, HY == 1, HZ == 1]));
        // SAFETY: the caller's contract gives `idx[1] < shape` on every axis (see `of`'s
        // `last`: n for an offset-0 axis, n − 1 for a half-offset one).
        unsafe { trilinear_in_bounds([&self.axes[0][HX], &self.axes[1][HY], &self.axes[2][HZ]], v) }
    }
}

/// The samples of one lattice with its shape (checked to match), for the interpolation
/// kernel.
#[derive(Clone, Copy, Debug, Default)]
pub struct LatticeValues<'a> {
    shape: [usize; 3],
    /// Samples per z-plane.
    plane: usize,
    values: &'a [f64],
}

impl<'a> LatticeValues<'a> {
    #[inline(always)]
    pub fn new(l: &Lattice, values: &'a [f64]) -> Self {
        let [a, b, c] = l.shape;
        assert!(
            a.checked_mul(b).and_then(|ab| ab.checked_mul(c)) == Some(values.len()),
            "{} values on a {a}×{b}×{c} lattice",
            values.len()
        );
        LatticeValues { shape: l.shape, plane: a * b, values }
    }
    /// Samples per axis.
    #[inline(always)]
    pub fn shape(&self) -> [usize; 3] {
        self.shape
    }
}

/// The 2×2×2 block of samples around a point on one lattice ([`PointStencil::block`]): its
/// sample `(kx, ky, kz)` is `first + kx step[0] + ky step[1] + kz step[2]` with weight
/// `w[0][kx] · (w[1][ky] · w[2][kz])` (a step is 0 along an axis where both indices were
/// clamped to one sample). The one addressing of the block: the visit, the trilinear kernel
/// and P2G's accumulation use it. Its fields are private: a block comes only from a
/// [`PointStencil`], whose indices lie in its lattice, so every sample it visits lies in
/// `first() ..= last()` (P2G's unchecked accumulation relies on that).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Block {
    first: usize,
    step: [usize; 3],
    w: [[f64; 2]; 3],
}

impl Block {
    /// The block's first sample (its smallest index).
    #[inline(always)]
    pub fn first(&self) -> usize {
        self.first
    }
    /// The block at the per-axis weights (rows of `sx`, planes of `sxy` samples).
    #[inline(always)]
    fn of([ax, ay, az]: [&AxisWeights; 3], sx: usize, sxy: usize) -> Self {
        Block {
            first: ax.idx[0] + ay.idx[0] * sx + az.idx[0] * sxy,
            step: [ax.idx[1] - ax.idx[0], (ay.idx[1] - ay.idx[0]) * sx, (az.idx[1] - az.idx[0]) * sxy],
            w: [ax.w, ay.w, az.w],
        }
    }
    /// The block's last sample (its largest index).
    #[inline(always)]
    pub fn last(&self) -> usize {
        self.first + self.step[0] + self.step[1] + self.step[2]
    }
    /// Visit the 8 samples with their weights, z slowest, then y, x fastest.
    #[inline(always)]
    pub fn for_each(&self, mut f: impl FnMut(usize, f64)) {
        let [dx, dy, dz] = self.step;
        let [wx, wy, wz] = self.w;
        for kz in 0..2 {
            for ky in 0..2 {
                let wyz = wy[ky] * wz[kz];
                let row = self.first + ky * dy + kz * dz;
                for kx in 0..2 {
                    f(row + kx * dx, wx[kx] * wyz);
                }
            }
        }
    }
}

/// The 8 samples of the 2×2×2 block at the per-axis weights `w` (rows of `sx`, planes of
/// `sxy` samples), z slowest, with their weights.
#[inline(always)]
fn visit(w: [&AxisWeights; 3], sx: usize, sxy: usize, f: impl FnMut(usize, f64)) {
    Block::of(w, sx, sxy).for_each(f)
}

/// The one trilinear interpolation: the 2×2×2 block of `v` at the per-axis weights `w`,
/// normalized by the weight inside the lattice.
///
/// The block is addressed as its first sample plus the step to the second one along each
/// axis (0 where both indices were clamped to one sample), and read after one bounds check
/// per axis on its last sample: this is the particle stages' innermost loop, where eight
/// checked loads and their index sums were a third of the instructions.
#[inline(always)]
fn trilinear(w: [&AxisWeights; 3], v: LatticeValues) -> f64 {
    let [nx, ny, nz] = v.shape;
    let [ax, ay, az] = w;
    assert!(ax.idx[1] < nx && ay.idx[1] < ny && az.idx[1] < nz, "trilinear: a block outside a {nx}×{ny}×{nz} lattice");
    // SAFETY: checked just above.
    unsafe { trilinear_in_bounds(w, v) }
}

/// The body of [`trilinear`].
///
/// # Safety
/// `w[d].idx[1] < v.shape[d]` on every axis.
#[inline(always)]
unsafe fn trilinear_in_bounds([ax, ay, az]: [&AxisWeights; 3], v: LatticeValues) -> f64 {
    let Block { first: base, step: [dx, dy, dz], .. } = Block::of([ax, ay, az], v.shape[0], v.plane);
    // SAFETY: `idx[0] ≤ idx[1] < n` on every axis (`AxisWeights::of` builds only such pairs;
    // the bounds are the caller's contract), so every index below is at most
    // `(nx − 1) + (ny − 1) nx + (nz − 1) nx ny < nx ny nz`, the length (`LatticeValues::new`).
    let at = |kx: usize, ky: usize, kz: usize| unsafe { *v.values.get_unchecked(base + kx * dx + ky * dy + kz * dz) };
    trilinear_sum([ax.w, ay.w, az.w], Some([ax.inv, ay.inv, az.inv]), at)
}

/// The trilinear formula, once for one point (`f64`) and for [`LANES`] points ([`Lanes`]):
/// the samples `at(kx, ky, kz)` of a 2×2×2 block with per-axis weights `w`, combined along
/// x, then y, then z, times the product of the per-axis `1 / weight sum`. Each lane of the
/// lane form does the one-point arithmetic in the same order, so both give the same bits.
#[inline(always)]
fn trilinear_sum<T: Real>(w: [[T; 2]; 3], inv: Option<[T; 3]>, at: impl Fn(usize, usize, usize) -> T) -> T {
    let [wx, wy, wz] = w;
    let row = |ky: usize, kz: usize| wx[0] * at(0, ky, kz) + wx[1] * at(1, ky, kz);
    let s = wz[0] * (wy[0] * row(0, 0) + wy[1] * row(1, 0)) + wz[1] * (wy[0] * row(0, 1) + wy[1] * row(1, 1));
    // `None`: every `1 / weight sum` is exactly 1 (both samples inside on every axis), and
    // `s · 1 = s` exactly, so the product is skipped.
    match inv {
        Some(inv) => s * (inv[0] * inv[1] * inv[2]),
        None => s,
    }
}

/// What reads a lattice at one point ([`PointStencil`], values `f64`) or at a group of
/// [`LANES`] points ([`LaneStencil`], values [`Lanes`]): the velocity sampler is written once
/// over it.
pub trait Stencil {
    type Value: Real;
    /// Cells per axis of the grid the stencil was built for.
    fn grid(&self) -> [usize; 3];
    /// The interpolation on a lattice with offsets `(HX, HY, HZ)`, unchecked.
    ///
    /// # Safety
    /// As [`PointStencil::interpolate_on_unchecked`].
    unsafe fn interpolate_on_unchecked<const HX: usize, const HY: usize, const HZ: usize>(&self, v: LatticeValues) -> Self::Value;
}

impl Stencil for PointStencil {
    type Value = f64;
    #[inline(always)]
    fn grid(&self) -> [usize; 3] {
        self.grid
    }
    #[inline(always)]
    unsafe fn interpolate_on_unchecked<const HX: usize, const HY: usize, const HZ: usize>(&self, v: LatticeValues) -> f64 {
        // SAFETY: the caller's contract.
        unsafe { PointStencil::interpolate_on_unchecked::<HX, HY, HZ>(self, v) }
    }
}

impl Stencil for LaneStencil {
    type Value = Lanes;
    #[inline(always)]
    fn grid(&self) -> [usize; 3] {
        self.grid
    }
    #[inline(always)]
    unsafe fn interpolate_on_unchecked<const HX: usize, const HY: usize, const HZ: usize>(&self, v: LatticeValues) -> Lanes {
        // SAFETY: the caller's contract.
        unsafe { LaneStencil::interpolate_on_unchecked::<HX, HY, HZ>(self, v) }
    }
}

/// The [`PointStencil`]s of [`LANES`] points, stored lane by lane (one array per field, a
/// lane per point): the particle kernels interpolate the group's points on a lattice in one
/// pass, each lane with its point's weights and samples.
#[derive(Clone, Copy, Debug)]
pub struct LaneStencil {
    /// `first[d][half]`: the lower sample index along axis `d` (per lane).
    first: [[[u32; LANES]; 2]; 3],
    /// `step[d][half]`: the second sample's index minus the first (0 or 1).
    step: [[[u32; LANES]; 2]; 3],
    w: [[[Lanes; 2]; 2]; 3],
    inv: [[Lanes; 2]; 3],
    /// Every lane has both samples inside on every axis and offset (the common case): every
    /// step is 1 sample and every `inv` exactly 1, so the kernels take them as constants.
    interior: bool,
    grid: [usize; 3],
}

/// Coordinates (in sample units) below this magnitude take the lane path of
/// [`StencilGrid::at_lanes`] (their floor fits an `i32` with room for the `+ 1`).
const LANE_COORD_MAX: f64 = (1u64 << 30) as f64;

impl StencilGrid {
    /// The stencils of `xs` (m): per lane, the weights and indices [`Self::at`] gives that
    /// point (`layout::tests::lane_stencils_are_the_point_stencils` compares them).
    /// Computed lane by lane in the vector registers; a group with a point far outside the
    /// grid (or not finite) is made point by point through [`Self::at`] instead.
    #[inline(always)]
    pub fn at_lanes(&self, xs: [Lanes; 3]) -> LaneStencil {
        let mut st = self.lane_stencil();
        self.at_lanes_in(xs, &mut st);
        st
    }
    /// A lane stencil of this grid for [`Self::at_lanes_in`] to fill.
    pub fn lane_stencil(&self) -> LaneStencil {
        LaneStencil {
            first: [[[0; LANES]; 2]; 3],
            step: [[[1; LANES]; 2]; 3],
            w: [[[Lanes::default(); 2]; 2]; 3],
            inv: [[Lanes::splat(1.0); 2]; 3],
            interior: true,
            grid: self.n,
        }
    }
    /// [`Self::at_lanes`] written into `st`, a stencil of this grid ([`Self::lane_stencil`],
    /// or one an earlier call filled): the same stencil, built where it is used. P2G, G2P and
    /// the advection keep one per task: returned, P2G's was copied out with a memcpy every
    /// group, and a fresh one per call writes its 800 bytes of defaults each time.
    #[inline(always)]
    pub fn at_lanes_in(&self, xs: [Lanes; 3], st: &mut LaneStencil) {
        assert!(self.lanes_fit, "lane stencils: a {:?} grid has samples beyond 32-bit indices", self.n);
        assert_eq!(st.grid, self.n, "lane stencils: a stencil of another grid");
        // The interior path writes `first` and `w` only: the steps and `inv` a group near a
        // wall (or far outside) left are put back to a fresh stencil's.
        if !st.interior {
            let fresh = self.lane_stencil();
            (st.step, st.inv, st.interior) = (fresh.step, fresh.inv, fresh.interior);
        }
        let s: [[f64; LANES]; 3] = std::array::from_fn(|d| (xs[d] * Lanes::splat(self.inv_h)).0);
        // NaN fails the comparison: such a group takes the point path, filled into `st`
        // (returning a second stencil from here made the advection and G2P copy every
        // group's 800-byte stencil out with a memcpy, 6 % of a dam step's profile).
        if !s.iter().flatten().all(|v| v.abs() < LANE_COORD_MAX) {
            st.interior = false;
            for (l, p) in self.at_points(xs).iter().enumerate() {
                for a in 0..3 {
                    for h in 0..2 {
                        st.set(a, h, l, &p.axes[a][h]);
                    }
                }
            }
        } else {
            for (d, &s0) in s.iter().enumerate() {
                // The half-offset lattice's coordinate `s0 − ½` is exact (`Self::at`), and its
                // floor is `i0` or `i0 − 1` by the fraction, as `Self::at` takes it: both
                // floors in the one lane form below.
                let s1: [f64; LANES] = std::array::from_fn(|l| s0[l] - 0.5);
                let (i0, f0) = floor_lanes(s0);
                let (i1, f1) = floor_lanes(s1);
                let n = self.n[d] as f64;
                // `0 ≤ ⌊s⌋ < m` ⟺ `0 ≤ s < m` for an integer `m`: the interior test on the
                // coordinates, four compares a lane and no branch until the last.
                let inside = (0..LANES).fold(true, |all, l| all & (s0[l] >= 0.0) & (s0[l] < n) & (s1[l] >= 0.0) & (s1[l] < n - 1.0));
                if !inside {
                    st.interior = false;
                    let n = self.n[d] as i64;
                    // Near a wall: `AxisWeights::of`'s general rule, point by point.
                    for l in 0..LANES {
                        st.set(d, 0, l, &AxisWeights::of(s0[l], i0[l] as i64, n));
                        st.set(d, 1, l, &AxisWeights::of(s1[l], i1[l] as i64, n - 1));
                    }
                    continue;
                }
                // Both samples inside on every lane: `AxisWeights::of`'s first case.
                st.first[d][0] = i0.map(|i| i as u32);
                st.first[d][1] = i1.map(|i| i as u32);
                st.w[d][0] = [Lanes::from_fn(|l| 1.0 - f0[l]), Lanes(f0)];
                st.w[d][1] = [Lanes::from_fn(|l| 1.0 - f1[l]), Lanes(f1)];
            }
        }
    }
    /// The stencils of the points of `xs`, through [`Self::at`].
    #[cold]
    fn at_points(&self, xs: [Lanes; 3]) -> [PointStencil; LANES] {
        std::array::from_fn(|l| self.at(xs.map(|x| x.0[l])))
    }
}

impl LaneStencil {
    /// Lane `l`'s weights along axis `d` for offset `h`: `a`, as the point's stencil holds
    /// them.
    #[inline(always)]
    fn set(&mut self, d: usize, h: usize, l: usize, a: &AxisWeights) {
        self.first[d][h][l] = a.idx[0] as u32;
        self.step[d][h][l] = (a.idx[1] - a.idx[0]) as u32;
        self.w[d][h][0].0[l] = a.w[0];
        self.w[d][h][1].0[l] = a.w[1];
        self.inv[d][h].0[l] = a.inv;
    }
    /// Cells per axis of the grid the stencils were built for.
    #[inline(always)]
    pub fn grid(&self) -> [usize; 3] {
        self.grid
    }
    /// The linear index of each point's cell ([`PointStencil::cell`]).
    #[inline(always)]
    pub fn cells(&self, dims: &GridDims) -> [usize; LANES] {
        std::array::from_fn(|l| {
            let c = [0, 1, 2].map(|d| (self.first[d][0][l] as usize).min(dims.n()[d] - 1));
            c[0] + dims.nx * (c[1] + dims.ny * c[2])
        })
    }
    /// Per lane, the block's first sample and its steps along x, y, z on a lattice with
    /// offsets `(HX, HY, HZ)`, rows of `sx` and planes of `sxy` samples ([`Block`]'s
    /// addressing; in 32 bits, which `StencilGrid::at_lanes` checked hold the grid's
    /// lattices).
    #[inline(always)]
    fn blocks<const HX: usize, const HY: usize, const HZ: usize>(&self, sx: usize, sxy: usize) -> [[u32; LANES]; 4] {
        self.blocks_at([HX, HY, HZ], sx, sxy)
    }
    /// [`Self::blocks`] with the offsets `h` known at run time.
    #[inline(always)]
    fn blocks_at(&self, [hx, hy, hz]: [usize; 3], sx: usize, sxy: usize) -> [[u32; LANES]; 4] {
        let (sx, sxy) = (sx as u32, sxy as u32);
        [
            std::array::from_fn(|l| self.first[0][hx][l] + self.first[1][hy][l] * sx + self.first[2][hz][l] * sxy),
            self.step[0][hx],
            self.step[1][hy].map(|s| s * sx),
            self.step[2][hz].map(|s| s * sxy),
        ]
    }
    /// The weights of the 2×2×2 block with offsets `(HX, HY, HZ)`.
    #[inline(always)]
    fn weights<const HX: usize, const HY: usize, const HZ: usize>(&self) -> [[Lanes; 2]; 3] {
        self.weights_at([HX, HY, HZ])
    }
    /// [`Self::weights`] with the offsets `h` known at run time.
    #[inline(always)]
    fn weights_at(&self, [hx, hy, hz]: [usize; 3]) -> [[Lanes; 2]; 3] {
        [self.w[0][hx], self.w[1][hy], self.w[2][hz]]
    }
    /// [`PointStencil::block`] of every lane.
    #[inline(always)]
    pub fn block(&self, l: &Lattice) -> LaneBlock {
        self.block_clipped(l, None)
    }
    /// [`PointStencil::block_in_rows`] of every lane: weight 0 on the samples whose y index
    /// lies outside `rows`.
    #[inline(always)]
    pub fn block_in_rows(&self, l: &Lattice, rows: &std::ops::Range<usize>) -> LaneBlock {
        self.block_clipped(l, Some(rows))
    }
    #[inline(always)]
    fn block_clipped(&self, l: &Lattice, rows: Option<&std::ops::Range<usize>>) -> LaneBlock {
        let h = l.half.map(usize::from);
        let mut w = self.weights_at(h);
        if let Some(rows) = rows {
            for (k, wy) in w[1].iter_mut().enumerate() {
                for ln in 0..LANES {
                    let y = self.first[1][h[1]][ln] + k as u32 * self.step[1][h[1]][ln];
                    if !rows.contains(&(y as usize)) {
                        wy.0[ln] = 0.0;
                    }
                }
            }
        }
        LaneBlock::of(self.blocks_at(h, l.shape[0], l.plane()), w)
    }
    /// [`PointStencil::interpolate_on_unchecked`] of every lane: the same bits per lane.
    ///
    /// # Safety
    /// As [`PointStencil::interpolate_on_unchecked`]: `v` is the lattice with offsets
    /// `(HX, HY, HZ)` of the grid in [`Self::grid`].
    #[inline(always)]
    pub unsafe fn interpolate_on_unchecked<const HX: usize, const HY: usize, const HZ: usize>(&self, v: LatticeValues) -> Lanes {
        debug_assert_eq!(v.shape, Lattice::shape_on(self.grid, [HX == 1, HY == 1, HZ == 1]));
        let [b, dx, dy, dz] = self.blocks::<HX, HY, HZ>(v.shape[0], v.plane);
        let w = self.weights::<HX, HY, HZ>();
        let load = |i: [u32; LANES]| Lanes::from_fn(|l| unsafe { *v.values.get_unchecked(i[l] as usize) });
        // SAFETY (both loads): per lane as in `trilinear_in_bounds` (the caller's contract).
        if self.interior {
            let (sx, sxy) = (v.shape[0] as u32, v.plane as u32);
            // A row's two samples are adjacent (the x step is 1): one 16-byte load per lane
            // and row instead of two 8-byte ones. The same values, so the same bits
            // (advection 3.19 → 2.87 ms per step on the discontinuous scene). SAFETY: the
            // pair at `b + o` is the row's two samples, in bounds as the contract above.
            let pair = |i: u32| unsafe { v.values.as_ptr().add(i as usize).cast::<[f64; 2]>().read_unaligned() };
            let rows: [[Lanes; 2]; 4] = std::array::from_fn(|r| {
                let o = (r & 1) as u32 * sx + (r >> 1) as u32 * sxy;
                let p: [[f64; 2]; LANES] = std::array::from_fn(|l| pair(b[l] + o));
                [Lanes::from_fn(|l| p[l][0]), Lanes::from_fn(|l| p[l][1])]
            });
            return trilinear_sum(w, None, |kx, ky, kz| rows[ky + 2 * kz][kx]);
        }
        let at = |kx: usize, ky: usize, kz: usize| {
            let (kx, ky, kz) = (kx as u32, ky as u32, kz as u32);
            load(std::array::from_fn(|l| b[l] + kx * dx[l] + ky * dy[l] + kz * dz[l]))
        };
        trilinear_sum(w, Some([self.inv[0][HX], self.inv[1][HY], self.inv[2][HZ]]), at)
    }
    /// [`PointStencil::for_each_on`] of every lane: the 8 samples (z slowest, then y, x
    /// fastest) as each lane's index and the lanes' weights, each weight computed as
    /// [`Block::for_each`] computes it.
    #[inline(always)]
    pub fn for_each_on<const HX: usize, const HY: usize, const HZ: usize>(
        &self,
        sx: usize,
        sxy: usize,
        mut f: impl FnMut([usize; LANES], Lanes),
    ) {
        let b = LaneBlock::of(self.blocks::<HX, HY, HZ>(sx, sxy), self.weights::<HX, HY, HZ>());
        for s in 0..8 {
            f(std::array::from_fn(|l| b.first(l) + LaneBlock::offset(b.steps(l), s)), b.w[s]);
        }
    }
    /// [`PointStencil::inv_weight_sum_cells`] of every lane; `None` where it is exactly 1 on
    /// every lane (an interior group).
    #[inline(always)]
    pub fn inv_weight_sum_cells(&self) -> Option<Lanes> {
        (!self.interior).then(|| self.inv[0][1] * self.inv[1][1] * self.inv[2][1])
    }
    /// [`Self::block`] of an interior group (every step 1), as runs of two x-adjacent
    /// samples ([`InteriorBlock`]); `None` for a group with a point at or past a wall.
    #[inline(always)]
    pub fn interior_block(&self, l: &Lattice) -> Option<InteriorBlock> {
        if !self.interior {
            return None;
        }
        let h = l.half.map(usize::from);
        let (sx, sxy) = (l.shape[0], l.plane());
        let [first, ..] = self.blocks_at(h, sx, sxy);
        Some(InteriorBlock { first, y: self.first[1][h[1]], sx, sxy, w: self.weights_at(h) })
    }
}

/// [`LaneBlock`] of an interior group: every step is one sample, so each lane's block is
/// four runs of two x-adjacent samples, one per `(ky, kz)`, and P2G adds a run's two
/// accumulators with one vector operation. The indices and weights are the lane block's
/// (`layout::tests::lane_stencils_are_the_point_stencils` compares them); its fields are
/// private for the same reason.
#[derive(Clone, Copy, Debug)]
pub struct InteriorBlock {
    first: [u32; LANES],
    /// The y index of each lane's first sample.
    y: [u32; LANES],
    sx: usize,
    sxy: usize,
    /// Per axis, the two samples' weights.
    w: [[Lanes; 2]; 3],
}

impl InteriorBlock {
    /// Lane `l`'s first sample (its smallest index).
    #[inline(always)]
    pub fn first(&self, l: usize) -> usize {
        self.first[l] as usize
    }
    /// Lane `l`'s last sample (its largest index).
    #[inline(always)]
    pub fn last(&self, l: usize) -> usize {
        self.first(l) + 1 + self.sx + self.sxy
    }
    /// Lane `l`'s sample `(0, ky, kz)` of the block (the first of its run); the run's second
    /// sample is the next index.
    #[inline(always)]
    pub fn run(&self, l: usize, ky: usize, kz: usize) -> usize {
        self.first(l) + ky * self.sx + kz * self.sxy
    }
    /// The y index of lane `l`'s samples `(·, ky, ·)`.
    #[inline(always)]
    pub fn y(&self, l: usize, ky: usize) -> usize {
        self.y[l] as usize + ky
    }
    /// Lane `l`'s weights of the run `(ky, kz)`: the lane block's weights
    /// `kx + 2 ky + 4 kz` for `kx = 0, 1`, computed as it computes them: each is
    /// `Self::x_weights · Self::yz_weight`.
    #[inline(always)]
    pub fn run_weights(&self, l: usize, ky: usize, kz: usize) -> [f64; 2] {
        let yz = self.yz_weight(l, ky, kz);
        self.x_weights(l).map(|wx| wx * yz)
    }
    /// [`Self::run_weights`] of every lane at once (each lane's with the same two
    /// multiplies): the lane block's weights `kx + 2 ky + 4 kz` for `kx = 0, 1`.
    #[inline(always)]
    pub fn run_weights_lanes(&self, ky: usize, kz: usize) -> [Lanes; 2] {
        let yz = self.w[1][ky] * self.w[2][kz];
        self.w[0].map(|wx| wx * yz)
    }
    /// Lane `l`'s two weights along x.
    #[inline(always)]
    fn x_weights(&self, l: usize) -> [f64; 2] {
        [self.w[0][0].0[l], self.w[0][1].0[l]]
    }
    /// Lane `l`'s weight of the run `(ky, kz)` in y and z.
    #[inline(always)]
    fn yz_weight(&self, l: usize, ky: usize, kz: usize) -> f64 {
        self.w[1][ky].0[l] * self.w[2][kz].0[l]
    }
}

/// The 2×2×2 blocks of a group's points on one lattice ([`LaneStencil::block`]): per lane,
/// [`Block`]'s addressing, and the 8 samples' weights as lanes, in [`Block::for_each`]'s order
/// (z slowest, then y, x fastest) and each computed as it computes it. Its fields are
/// private: a lane block comes only from a [`LaneStencil`], whose indices lie in its
/// lattice, so every sample it gives lies in `first(l) ..= last(l)`.
#[derive(Clone, Copy, Debug)]
pub struct LaneBlock {
    first: [u32; LANES],
    /// Along x, y, z.
    step: [[u32; LANES]; 3],
    w: [Lanes; 8],
}

impl LaneBlock {
    /// The block with per lane the first sample and the steps `[first, dx, dy, dz]`
    /// ([`LaneStencil::blocks`]) and the per-axis weights `w`: the 8 weights in
    /// [`Block::for_each`]'s order, with its products.
    #[inline(always)]
    fn of([first, dx, dy, dz]: [[u32; LANES]; 4], [wx, wy, wz]: [[Lanes; 2]; 3]) -> Self {
        let w = std::array::from_fn(|s| {
            let (kx, ky, kz) = (s & 1, (s >> 1) & 1, s >> 2);
            wx[kx] * (wy[ky] * wz[kz])
        });
        LaneBlock { first, step: [dx, dy, dz], w }
    }
    /// Lane `l`'s steps along x, y, z.
    #[inline(always)]
    fn steps(&self, l: usize) -> [usize; 3] {
        self.step.map(|d| d[l] as usize)
    }
    /// Sample `s` (in the weights' order) minus the first one, for a lane's `steps`.
    #[inline(always)]
    fn offset([dx, dy, dz]: [usize; 3], s: usize) -> usize {
        (s & 1) * dx + ((s >> 1) & 1) * dy + (s >> 2) * dz
    }
    /// Lane `l`'s first sample (its smallest index).
    #[inline(always)]
    pub fn first(&self, l: usize) -> usize {
        self.first[l] as usize
    }
    /// Lane `l`'s last sample (its largest index).
    #[inline(always)]
    pub fn last(&self, l: usize) -> usize {
        (self.first[l] + self.step[0][l] + self.step[1][l] + self.step[2][l]) as usize
    }
    /// Lane `l`'s 8 samples minus its first one, in the weights' order.
    #[inline(always)]
    pub fn offsets(&self, l: usize) -> [usize; 8] {
        let steps = self.steps(l);
        std::array::from_fn(|s| Self::offset(steps, s))
    }
    /// The 8 samples' weights, lane by lane.
    #[inline(always)]
    pub fn weights(&self) -> &[Lanes; 8] {
        &self.w
    }
}

/// Where a velocity component is stored: a lattice, the component it holds, and its array
/// in a [`crate::StaggeredVelocity`] (faces `a`, edges `e` slot `s`, or corners component `a`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Storage {
    Face(Axis),
    Edge { along: Axis, slot: usize },
    Corner(Axis),
}

/// Which points a staggered velocity stores: MAC faces; faces and edges (chapter 4); faces,
/// edges and cell corners (the 27-point method, docs/deviations.md S19). Each contains the one
/// before, so the points two layouts share are the smaller one (`a.min(b)`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Layout {
    Faces,
    FacesEdges,
    FacesEdgesCorners,
}

impl Layout {
    pub fn has_edges(self) -> bool {
        !matches!(self, Layout::Faces)
    }
    pub fn has_corners(self) -> bool {
        matches!(self, Layout::FacesEdgesCorners)
    }
}

/// One stored velocity component of a layout.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ComponentLattice {
    pub lattice: Lattice,
    /// The velocity component stored (m/s along this axis).
    pub comp: Axis,
    pub storage: Storage,
}

/// Every stored velocity component of a layout — faces (3), faces and edges (9), faces,
/// edges and corners (12) — in storage order: faces x, y, z; then edges along x (slots y, z),
/// along y (x, z), along z (x, y); then corners x, y, z.
pub fn velocity_components(dims: &GridDims, layout: Layout) -> Vec<ComponentLattice> {
    let mut v: Vec<ComponentLattice> =
        Axis::ALL.iter().map(|&a| ComponentLattice { lattice: Lattice::faces(dims, a), comp: a, storage: Storage::Face(a) }).collect();
    if layout.has_edges() {
        for along in Axis::ALL {
            let (a, b) = along.others();
            for (slot, comp) in [(0, a), (1, b)] {
                v.push(ComponentLattice { lattice: Lattice::edges(dims, along), comp, storage: Storage::Edge { along, slot } });
            }
        }
    }
    if layout.has_corners() {
        for comp in Axis::ALL {
            v.push(ComponentLattice { lattice: Lattice::corners(dims), comp, storage: Storage::Corner(comp) });
        }
    }
    v
}

/// The velocity points of a layout: one lattice per kind of point (faces normal to each
/// axis, then edges along each axis, then corners), with the components stored at each point
/// of it in storage order — one at a face, two at an edge, three at a corner. For rules that
/// act on a point's stored components together (eq. 4.14's `T_m u_m`).
pub struct PointLattice {
    pub lattice: Lattice,
    pub components: Vec<ComponentLattice>,
}

/// [`velocity_components`] grouped by the point they are stored at.
pub fn velocity_points(dims: &GridDims, layout: Layout) -> Vec<PointLattice> {
    let mut out: Vec<PointLattice> = Vec::new();
    for c in velocity_components(dims, layout) {
        let same_point = |p: &PointLattice| match (p.components[0].storage, c.storage) {
            (Storage::Edge { along: a, .. }, Storage::Edge { along: b, .. }) => a == b,
            (Storage::Corner(_), Storage::Corner(_)) => true,
            _ => false,
        };
        match out.last_mut() {
            Some(p) if same_point(p) => p.components.push(c),
            _ => out.push(PointLattice { lattice: c.lattice, components: vec![c] }),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The numbering of `tflip mask` and the masks: dk fastest, centre 13; the cell order is
    /// x fastest and visits every offset once.
    /// Points group the stored components: three face lattices of one component, three edge
    /// lattices of two (the components across the edge), one corner lattice of three, in
    /// storage order.
    #[test]
    fn velocity_points_group_the_components_by_point() {
        let dims = GridDims::new([3, 4, 5], 1.0);
        for layout in [Layout::Faces, Layout::FacesEdges, Layout::FacesEdgesCorners] {
            let points = velocity_points(&dims, layout);
            let flat: Vec<Storage> = points.iter().flat_map(|p| p.components.iter().map(|c| c.storage)).collect();
            let want: Vec<Storage> = velocity_components(&dims, layout).iter().map(|c| c.storage).collect();
            assert_eq!(flat, want);
            assert_eq!(points.len(), [3, 6, 7][layout as usize]);
            for p in &points {
                assert!(p.components.iter().all(|c| c.lattice == p.lattice));
                let n = match p.components[0].storage {
                    Storage::Face(_) => 1,
                    Storage::Edge { .. } => 2,
                    Storage::Corner(_) => 3,
                };
                assert_eq!(p.components.len(), n);
            }
        }
    }

    /// The runs a sample row touches are exactly its samples with an incident cell in the
    /// set (none missing: the walks would skip a point they must visit; none extra: the
    /// walks visit only those), on every offset pattern, for sparse and dense sets of cells
    /// and on grids one cell wide along an axis.
    #[test]
    fn runs_touching_are_the_samples_with_an_incident_cell_of_the_set() {
        let mut state = 0x853c_49e6_748f_ea9bu64;
        for n in [[7, 5, 6], [1, 4, 3], [6, 1, 2]] {
            let dims = GridDims::new(n, 1.0);
            for density in [0.0, 0.03, 0.2, 0.6, 1.0] {
                let wanted = crate::cells::tests::random_cells(&dims, density, &mut state);
                let rows = crate::RowExtents::of(&dims, &wanted, |w| *w);
                let mut runs = Vec::new();
                for half in (0..8).map(|b| [b & 1 == 1, b & 2 == 2, b & 4 == 4]) {
                    let l = Lattice::new(&dims, half);
                    let back = half.map(|h| if h { 0 } else { 1 });
                    for z in 0..l.shape[2] {
                        for y in 0..l.shape[1] {
                            l.runs_touching(&rows, y, z, &mut runs);
                            let got: Vec<usize> = runs.iter().flat_map(|r| r.clone()).collect();
                            let want: Vec<usize> = (0..l.shape[0])
                                .filter(|&x| {
                                    (0..8).any(|o: i64| {
                                        let d = [o & 1, (o >> 1) & 1, o >> 2];
                                        let c = [x as i64 - d[0] * back[0], y as i64 - d[1] * back[1], z as i64 - d[2] * back[2]];
                                        dims.try_index(c).is_some_and(|i| wanted[i])
                                    })
                                })
                                .collect();
                            assert_eq!(got, want, "{n:?}, density {density}, offsets {half:?}, row ({y}, {z})");
                            assert!(runs.windows(2).all(|w| w[0].end < w[1].start), "runs not maximal: {runs:?}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn offsets27_number_the_block_once() {
        assert_eq!(Offset27::of([-1, -1, -1]).index(), 0);
        assert_eq!(Offset27::of([0, 0, 1]).index(), 14);
        assert_eq!(Offset27::of([1, 0, 0]).index(), 22);
        assert_eq!(Offset27::CENTRE.offset(), [0, 0, 0]);
        for o in Offset27::all() {
            assert_eq!(Offset27::of(o.offset()), o);
            assert_eq!(Offset27::between([5, 6, 7], o.cell([5, 6, 7])), Some(o));
        }
        assert_eq!(Offset27::between([5, 6, 7], [7, 6, 7]), None);
        let dims = GridDims::new([4, 4, 4], 1.0);
        let lin: Vec<usize> = Offset27::BY_CELL_INDEX.iter().map(|o| dims.index(o.cell([1, 1, 1]))).collect();
        assert!(lin.windows(2).all(|w| w[0] < w[1]), "{lin:?}");
        let mut seen: Vec<usize> = Offset27::BY_CELL_INDEX.iter().map(|o| o.index()).collect();
        seen.sort();
        assert_eq!(seen, (0..27).collect::<Vec<_>>());
    }

    #[test]
    fn floor_matches_std() {
        for s in
            [-2.5, -2.0, -1e-300, -0.0, 0.0, 0.3, 1.0, 1.999999, 7.5e12, -7.5e12, 1e300, -1e300, f64::INFINITY, f64::NEG_INFINITY, f64::NAN]
        {
            assert_eq!(floor_i64(s), s.floor() as i64, "{s}");
        }
    }

    /// Far outside and infinite coordinates give both samples weight 0 and an ordered pair
    /// of indices inside the lattice (the kernels step from the first to the second).
    #[test]
    fn axis_weights_far_outside_are_zero_and_ordered() {
        for s in [1e300, -1e300, f64::INFINITY, f64::NEG_INFINITY] {
            let a = AxisWeights::of(s, floor_i64(s), 4);
            assert!(a.idx[0] <= a.idx[1] && a.idx[1] <= 4, "{s}: {:?}", a.idx);
            assert_eq!((a.w, a.inv), ([0.0, 0.0], 0.0), "{s}");
        }
    }

    #[test]
    fn shapes_follow_the_offsets() {
        let d = GridDims::new([4, 5, 6], 0.5);
        assert_eq!(Lattice::cells(&d).shape, [4, 5, 6]);
        assert_eq!(Lattice::faces(&d, Axis::Y).shape, [4, 6, 6]);
        assert_eq!(Lattice::edges(&d, Axis::Y).shape, [5, 5, 7]);
        let l = Lattice::faces(&d, Axis::X);
        assert_eq!(l.position_of([1, 2, 3]), [0.5, 1.25, 1.75]);
        for idx in [0, 7, l.len() - 1] {
            assert_eq!(l.index(l.cell_of(idx)), Some(idx));
        }
    }

    /// The per-axis weights, at coordinates inside, on and past both ends of a lattice,
    /// are the clipped linear rule (weight of a sample outside 0, the rest renormalized):
    /// the interior shortcut of `AxisWeights::of` gives what the rule gives.
    #[test]
    fn axis_weights_follow_the_clipped_rule_everywhere() {
        for last in [0i64, 1, 4] {
            for k in -30..=(10 * last + 30) {
                let s = k as f64 * 0.1 + 0.03 * (k % 3) as f64;
                let i0 = s.floor() as i64;
                let f = s - i0 as f64;
                let inside = |i: i64| (0..=last).contains(&i);
                let w = [if inside(i0) { 1.0 - f } else { 0.0 }, if inside(i0 + 1) { f } else { 0.0 }];
                let inv = if w[0] + w[1] > 0.0 { 1.0 / (w[0] + w[1]) } else { 0.0 };
                let a = AxisWeights::of(s, floor_i64(s), last);
                assert_eq!(a.w, w, "s = {s}, last = {last}");
                assert!((a.inv - inv).abs() <= 1e-15 * inv, "s = {s}, last = {last}: {} vs {inv}", a.inv);
                assert_eq!(a.idx, [i0.clamp(0, last) as usize, (i0 + 1).clamp(0, last) as usize]);
            }
        }
    }

    /// The trilinear kernel (one bounds check, unchecked loads, the offsets as constants)
    /// equals the weighted sum over the eight samples `for_each` visits, normalized, on every
    /// lattice at points inside, on the walls and outside the grid.
    #[test]
    fn trilinear_kernel_is_the_weighted_sum_of_its_samples() {
        let d = GridDims::new([5, 4, 3], 0.3);
        let mut x = [0.0; 3];
        for l in velocity_components(&d, Layout::FacesEdgesCorners).iter().map(|c| c.lattice).chain([Lattice::cells(&d)]) {
            let vals: Vec<f64> = (0..l.len()).map(|i| ((i * 7919) % 101) as f64 * 0.01 - 0.4).collect();
            for k in 0..400 {
                for (a, v) in x.iter_mut().enumerate() {
                    *v = ((k * (3 + 2 * a) + 5 * a) % 41) as f64 * 0.05 - 0.2; // −0.2 … 1.8 m
                }
                let st = PointStencil::new(&d, x);
                let mut sum = 0.0;
                st.for_each(&l, |i, w| sum += w * vals[i]);
                let expect = sum * st.inv_weight_sum(&l);
                let got = st.interpolate(&l, &vals);
                assert!((got - expect).abs() <= 1e-14, "{l:?} at {x:?}: {got} vs {expect}");
                let h = l.half.map(usize::from);
                let lv = LatticeValues::new(&l, &vals);
                let on = match h {
                    [0, 1, 1] => st.interpolate_on::<0, 1, 1>(lv),
                    [1, 0, 1] => st.interpolate_on::<1, 0, 1>(lv),
                    [1, 1, 0] => st.interpolate_on::<1, 1, 0>(lv),
                    [1, 0, 0] => st.interpolate_on::<1, 0, 0>(lv),
                    [0, 1, 0] => st.interpolate_on::<0, 1, 0>(lv),
                    [0, 0, 1] => st.interpolate_on::<0, 0, 1>(lv),
                    [0, 0, 0] => st.interpolate_on::<0, 0, 0>(lv),
                    _ => st.interpolate_on::<1, 1, 1>(lv),
                };
                assert_eq!(on.to_bits(), got.to_bits(), "{l:?} at {x:?}");
            }
        }
    }

    /// The lane stencil gives every lane its point's bits: on every lattice the lane
    /// interpolation is `interpolate_on` of that point, the visited samples and weights are
    /// `for_each_on`'s, the cells `cell`'s. Groups wholly inside (the constant-step path),
    /// groups with points on and past the walls (the per-lane rule), and groups with a point
    /// far outside or not finite (the point-by-point path).
    #[test]
    fn lane_stencils_are_the_point_stencils() {
        let d = GridDims::new([6, 5, 4], 0.25);
        let grid = StencilGrid::new(&d);
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut unit = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let hi = [1.5, 1.25, 1.0];
        let mut groups: Vec<[[f64; 3]; LANES]> = Vec::new();
        for g in 0..300 {
            groups.push(std::array::from_fn(|_| {
                std::array::from_fn(|a| match g % 3 {
                    0 => (0.1 + 0.8 * unit()) * hi[a],                                            // inside
                    1 => (-0.3 + 1.6 * unit()) * hi[a],                                           // about the walls
                    _ => [0.0, hi[a], 0.5 * d.h, hi[a] - 0.5 * d.h][(unit() * 4.0) as usize % 4], // on walls and centres
                })
            }));
        }
        for far in [1e12, -1e12, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            groups.push([[0.3, 0.4, 0.5], [far, 0.2, 0.2], [0.7, 0.3, 0.9], [0.1, 0.1, 0.1]]);
        }
        let mut paths = [0; 2];
        // P2G's form: one stencil filled group after group (inside, near the walls, far).
        let mut reused = grid.lane_stencil();
        for (gi, g) in groups.iter().enumerate() {
            let xs = [0, 1, 2].map(|a| Lanes::from_fn(|l| g[l][a]));
            grid.at_lanes_in(xs, &mut reused);
            let lanes = grid.at_lanes(xs);
            assert_eq!(format!("{reused:?}"), format!("{lanes:?}"), "group {gi}: the reused stencil");
            paths[usize::from(lanes.interior)] += 1;
            let points = g.map(|x| grid.at(x));
            assert_eq!(lanes.cells(&d), points.map(|p| p.cell(&d)), "group {gi}");
            for l in velocity_components(&d, Layout::FacesEdgesCorners).iter().map(|c| c.lattice).chain([Lattice::cells(&d)]) {
                let vals: Vec<f64> = (0..l.len()).map(|i| ((i * 7919) % 101) as f64 * 0.01 - 0.4).collect();
                let lv = LatticeValues::new(&l, &vals);
                macro_rules! on {
                    ($($h:literal),*) => {{
                        // SAFETY: `lv` is the lattice with these offsets of `d`.
                        let got = unsafe { lanes.interpolate_on_unchecked::<$($h),*>(lv) };
                        let want = points.map(|p| p.interpolate_on::<$($h),*>(lv));
                        let mut visits = vec![];
                        lanes.for_each_on::<$($h),*>(l.shape[0], l.plane(), |i, w| visits.push((i, w.0.map(f64::to_bits))));
                        let mut point_visits = vec![];
                        for k in 0..8 {
                            let mut n = 0;
                            let mut iw = [(0, 0); LANES];
                            for (j, p) in points.iter().enumerate() {
                                n = 0;
                                p.for_each_on::<$($h),*>(l.shape[0], l.plane(), |i, w| {
                                    if n == k {
                                        iw[j] = (i, w.to_bits());
                                    }
                                    n += 1;
                                });
                            }
                            assert_eq!(n, 8);
                            point_visits.push((iw.map(|v| v.0), iw.map(|v| v.1)));
                        }
                        (got, want, visits, point_visits)
                    }};
                }
                let (got, want, visits, point_visits) = match l.half.map(usize::from) {
                    [0, 1, 1] => on!(0, 1, 1),
                    [1, 0, 1] => on!(1, 0, 1),
                    [1, 1, 0] => on!(1, 1, 0),
                    [1, 0, 0] => on!(1, 0, 0),
                    [0, 1, 0] => on!(0, 1, 0),
                    [0, 0, 1] => on!(0, 0, 1),
                    [0, 0, 0] => on!(0, 0, 0),
                    _ => on!(1, 1, 1),
                };
                assert_eq!(got.0.map(f64::to_bits), want.map(f64::to_bits), "group {gi} on {l:?}: {g:?}");
                assert_eq!(visits, point_visits, "group {gi} on {l:?}: visited samples");
                // P2G's blocks, whole and clipped to sample rows.
                for rows in [None, Some(1..3), Some(0..1), Some(2..usize::MAX)] {
                    let lb = rows.as_ref().map_or_else(|| lanes.block(&l), |r| lanes.block_in_rows(&l, r));
                    for (j, p) in points.iter().enumerate() {
                        let pb = rows.as_ref().map_or_else(|| p.block(&l), |r| p.block_in_rows(&l, r));
                        let mut pv = vec![];
                        pb.for_each(|i, w| pv.push((i, w.to_bits())));
                        let lv: Vec<(usize, u64)> =
                            lb.offsets(j).iter().zip(lb.weights()).map(|(o, w)| (lb.first(j) + o, w.0[j].to_bits())).collect();
                        assert_eq!(lv, pv, "group {gi} lane {j} on {l:?}, rows {rows:?}: block");
                        assert_eq!((lb.first(j), lb.last(j)), (pb.first(), pb.last()), "group {gi} lane {j} on {l:?}: block bounds");
                    }
                }
                // The interior form of the whole block: the same samples and weights.
                let lb = lanes.block(&l);
                match lanes.interior_block(&l) {
                    None => assert!(!lanes.interior, "group {gi}: an interior group without its interior block"),
                    Some(ib) => {
                        assert!(lanes.interior, "group {gi}: an interior block of a group at a wall");
                        for j in 0..LANES {
                            let mut runs = vec![];
                            for s in 0..8 {
                                let (kx, ky, kz) = (s & 1, (s >> 1) & 1, s >> 2);
                                runs.push((ib.run(j, ky, kz) + kx, ib.run_weights(j, ky, kz)[kx].to_bits()));
                                assert_eq!(ib.y(j, ky), staggered_cell(l.shape, ib.run(j, ky, kz))[1] as usize, "group {gi} lane {j}: row");
                            }
                            let want: Vec<(usize, u64)> =
                                lb.offsets(j).iter().zip(lb.weights()).map(|(o, w)| (lb.first(j) + o, w.0[j].to_bits())).collect();
                            assert_eq!(runs, want, "group {gi} lane {j} on {l:?}: interior block");
                            assert_eq!((ib.first(j), ib.last(j)), (lb.first(j), lb.last(j)), "group {gi} lane {j} on {l:?}: bounds");
                        }
                    }
                }
            }
            let inv = lanes.inv_weight_sum_cells().map_or([1f64.to_bits(); LANES], |v| v.0.map(f64::to_bits));
            assert_eq!(inv, points.map(|p| p.inv_weight_sum_cells().to_bits()), "group {gi}");
        }
        assert!(paths[0] > 50 && paths[1] > 50, "both paths taken: {paths:?}");
    }

    #[test]
    fn stencil_reproduces_linear_fields_and_sums_to_one_inside() {
        let d = GridDims::new([5, 4, 3], 0.3);
        let f = |x: [f64; 3]| 1.5 - 2.0 * x[0] + 0.7 * x[1] + 3.0 * x[2];
        for l in velocity_components(&d, Layout::FacesEdgesCorners).iter().map(|c| c.lattice).chain([Lattice::cells(&d)]) {
            let vals: Vec<f64> = (0..l.len()).map(|i| f(l.position(i))).collect();
            // Points strictly inside the lattice's hull.
            for x in [[0.61, 0.47, 0.42], [0.9, 0.6, 0.5], [1.0, 0.75, 0.45]] {
                let st = PointStencil::new(&d, x);
                let mut sum = 0.0;
                st.for_each(&l, |_, w| sum += w);
                assert!((sum - 1.0).abs() < 1e-15);
                assert_eq!(st.inv_weight_sum(&l), 1.0);
                assert!((st.interpolate(&l, &vals) - f(x)).abs() < 1e-12, "{l:?} at {x:?}");
            }
        }
    }
}
