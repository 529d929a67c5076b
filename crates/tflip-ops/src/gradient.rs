//! T-gradients at faces and edges as linear forms over cell pressures.
//!
//! * Face, all methods but isotropic (eqs. 3.13–3.14 and 4.2–4.3): normal component from the
//!   two incident cells, tangential components from the central differences of both incident
//!   cells, tensor = mean of the two incident tensors.
//! * Edge, face + edge method (eqs. 4.4–4.5): in-plane components from the two pairs of
//!   cells across the edge, the component along the edge from the four incident cells'
//!   central differences, tensor = mean of the four.
//! * Corner, 27-point method (beyond the thesis, docs/deviations.md S19): all three
//!   components, each the mean of the four differences across the corner along it, tensor =
//!   mean of the eight incident cells'.
//! * Isotropic: the normal difference only, T ignored.
//!
//! Boundary rules, applied identically wherever a gradient is used (matrix, update, checks):
//! empty cells hold `p = 0` (eq. 3.16: their terms stay in the form and evaluate to 0, and
//! are dropped as matrix columns); every difference is a sum of differences between adjacent
//! cells, and an adjacent difference across a solid face is zero (zero pressure gradient into
//! walls, the homogeneous Neumann ghost `p_solid = p_neighbour`). Where an edge component
//! averages several differences (the two pairs across the edge, the four incident cells'
//! central differences along it), a pair or cell with a solid cell is left out and the mean
//! is taken over the rest: the ghost of a solid cell is the fluid cell across the wall, so at
//! a flat wall the tangential gradient is the fluid's, not half of it (a column of water at
//! rest stays at rest: tests/physics.rs). Neumann points themselves are handled by
//! [`crate::ComponentStatus`]. See docs/deviations.md (D4).
use crate::linform::LinForm;
use crate::method::{Method, TangentialAverage};
use crate::point::{corner_pairs, weighted_tensor_sum, CellView, ComponentStatus, OpContext, Point};
use std::sync::Arc;
use tflip_grid::{offset, Axis, Cell, CellClass};

/// `w (q(plus) − q(minus))` for adjacent cells, or nothing if either is solid.
#[inline]
fn diff(emit: &mut impl FnMut(Cell, f64), ctx: &impl CellView, plus: Cell, minus: Cell, w: f64) {
    if !ctx.solid(plus) && !ctx.solid(minus) {
        emit(plus, w);
        emit(minus, -w);
    }
}

/// `w (q(mid + e) − q(mid − e))` as two adjacent differences through `mid`.
#[inline]
fn central(emit: &mut impl FnMut(Cell, f64), ctx: &impl CellView, mid: Cell, axis: Axis, w: f64) {
    let e = axis.unit();
    let up = offset(mid, e);
    let down = offset(mid, [-e[0], -e[1], -e[2]]);
    diff(emit, ctx, up, mid, w);
    diff(emit, ctx, mid, down, w);
}

/// Component `d` of the plain (untensored) gradient at a point, 1/m: calls `emit(cell, w)`
/// for each term of `Σ w q(cell)`. This is the single definition every gradient, matrix row
/// and velocity update is built from.
pub fn raw_gradient_each(method: Method, ctx: &impl CellView, point: &Point, d: Axis, emit: &mut impl FnMut(Cell, f64)) {
    let h = ctx.h();
    match *point {
        Point::Face { axis, .. } => {
            let (cells, _) = point.incident();
            let (lo, hi) = (cells[0], cells[1]);
            if d == axis {
                diff(emit, ctx, hi, lo, 1.0 / h);
                return;
            }
            let tw = match method {
                Method::Isotropic => return,
                Method::Face(r) if r.tangential == TangentialAverage::HalfSum => 1.0 / (2.0 * h),
                _ => 1.0 / (4.0 * h),
            };
            central(emit, ctx, hi, d, tw);
            central(emit, ctx, lo, d, tw);
        }
        Point::Edge { along, .. } => {
            assert!(method.uses_edges(), "{method} has no edge points");
            let (a, b) = along.others();
            let ([c00, c10, c01, c11, ..], _) = point.incident();
            let open = |c: Cell| !ctx.solid(c);
            // The mean of the pairs (plus, minus) that have no solid cell.
            let mut pairs = |pairs: [(Cell, Cell); 2]| {
                let n = pairs.iter().filter(|(p, m)| open(*p) && open(*m)).count();
                if n > 0 {
                    for (p, m) in pairs {
                        diff(emit, ctx, p, m, 1.0 / (n as f64 * h));
                    }
                }
            };
            if d == a {
                pairs([(c10, c00), (c11, c01)]);
            } else if d == b {
                pairs([(c01, c00), (c11, c10)]);
            } else {
                let cells = [c00, c10, c01, c11];
                let n = cells.iter().filter(|c| open(**c)).count();
                for x in cells.into_iter().filter(|c| open(*c)) {
                    central(emit, ctx, x, along, 1.0 / (2.0 * n as f64 * h));
                }
            }
        }
        Point::Corner { .. } => {
            assert!(method.uses_corners(), "{method} has no corner points");
            // Every component from the four pairs of incident cells across the corner along
            // it, the mean over the pairs without a solid cell (the edge rule, one
            // dimension up).
            let (cells, _) = point.incident();
            let n = corner_pairs(&cells, d).filter(|(p, m)| !ctx.solid(*p) && !ctx.solid(*m)).count();
            if n > 0 {
                for (p, m) in corner_pairs(&cells, d) {
                    diff(emit, ctx, p, m, 1.0 / (n as f64 * h));
                }
            }
        }
    }
}

/// Component `comp` of the T-gradient `T_m ∇q` at a point (1/m), term by term.
pub fn t_gradient_each(method: Method, ctx: &impl CellView, point: &Point, comp: Axis, emit: &mut impl FnMut(Cell, f64)) {
    if method == Method::Isotropic {
        return raw_gradient_each(method, ctx, point, comp, emit);
    }
    let t = point.tensor(ctx);
    for d in Axis::ALL {
        let tcd = t[(comp.index(), d.index())];
        if tcd != 0.0 {
            raw_gradient_each(method, ctx, point, d, &mut |c, w| emit(c, tcd * w));
        }
    }
}

/// The T-gradient's stored components at a point evaluated on cell values `q`: for each
/// component `comps[k]` with `wanted[k]`, `Σ (t_cd w) q(cell)` over the terms of
/// [`t_gradient_each`] in its order, summed from 0 — the same value bit for bit as
/// accumulating `t_gradient_each`'s terms — but with the point tensor and each raw gradient
/// component (and its `q` lookups) generated once for all the components (an edge's two,
/// a corner's three share them). Unwanted components are 0.
pub fn t_gradient_values(
    method: Method,
    ctx: &impl CellView,
    point: &Point,
    comps: &[Axis],
    wanted: [bool; 3],
    q: impl Fn(Cell) -> f64,
) -> [f64; 3] {
    let terms = |d: Axis, f: &mut dyn FnMut(f64, f64)| raw_gradient_each(method, ctx, point, d, &mut |c, w| f(w, q(c)));
    combine(method, || point.tensor(ctx), comps, wanted, terms)
}

/// How [`t_gradient_values`] sums a point's raw gradient terms — the one rule, whichever way
/// the terms are generated: `terms(d, f)` calls `f(w, q)` for each term `w q(cell)` of raw
/// gradient component `d`, in [`raw_gradient_each`]'s order. Per direction d, the wanted
/// components with `t_cd ≠ 0` (in order) each add `t_cd w q` as the term comes: per
/// component the same sums in the same order (d, then the terms) as summing its own terms.
/// The isotropic method adds component `comp`'s own raw terms `w q` (T ignored).
#[inline(always)]
fn combine(
    method: Method,
    tensor: impl FnOnce() -> nalgebra::Matrix3<f64>,
    comps: &[Axis],
    wanted: [bool; 3],
    mut terms: impl FnMut(Axis, &mut dyn FnMut(f64, f64)),
) -> [f64; 3] {
    let mut g = [0.0; 3];
    if method == Method::Isotropic {
        for (k, comp) in comps.iter().enumerate().filter(|(k, _)| wanted[*k]) {
            terms(*comp, &mut |w, qc| g[k] += w * qc);
        }
        return g;
    }
    let t = tensor();
    for d in Axis::ALL {
        // The wanted components with t_cd ≠ 0, in order.
        let (mut ks, mut m) = ([(0usize, 0.0f64); 3], 0);
        for (k, comp) in comps.iter().enumerate() {
            let tcd = t[(comp.index(), d.index())];
            if wanted[k] && tcd != 0.0 {
                ks[m] = (k, tcd);
                m += 1;
            }
        }
        if m > 0 {
            let ks = &ks[..m];
            terms(d, &mut |w, qc| {
                for &(k, tcd) in ks {
                    g[k] += tcd * w * qc;
                }
            });
        }
    }
    g
}

/// The 3×3×3 neighbourhood of a cell with no solid cell inside the grid, around the
/// reference cell `[1, 1, 1]`: the cells past the grid's border (solid, as
/// [`tflip_grid::CellClasses::get`] has them) are those the border code marks, every other
/// cell open. What [`GradientKernel`] takes the translated terms from.
struct BorderView {
    h: f64,
    /// Bit `2d`: the cell lies on the grid's low border along axis `d`; bit `2d + 1`: on the
    /// high one (both on a grid one cell wide).
    code: u8,
}
impl BorderView {
    fn outside(&self, c: Cell) -> bool {
        (0..3).any(|d| (c[d] < 1 && self.code & (1 << (2 * d)) != 0) || (c[d] > 1 && self.code & (2 << (2 * d)) != 0))
    }
}
impl CellView for BorderView {
    fn h(&self) -> f64 {
        self.h
    }
    fn class(&self, c: Cell) -> CellClass {
        if self.outside(c) {
            CellClass::Solid
        } else {
            CellClass::Fluid
        }
    }
    fn tensor(&self, _: Cell) -> &nalgebra::Matrix3<f64> {
        unreachable!("the raw gradient reads no tensor")
    }
}

/// One kind of point (faces normal to an axis, edges along one, corners) at one border
/// position, translated to the origin: its incident cells (and which lie past the border),
/// the terms of its tensor and of each raw gradient component, each cell as its position in
/// the `at` cell's 3×3×3 block (`(o_x + 1) + 3 (o_y + 1) + 9 (o_z + 1)` for the offset `o`:
/// independent of the grid's size, which [`GradientKernel`] turns into linear offsets).
/// Only cells inside the grid are ever read through a position: a term's cells and the
/// tensor's are open ([`diff`], [`Point::tensor_terms`]), and an incident cell past the
/// border is taken as solid without reading it.
struct TranslatedPoint {
    incident: [u8; 8],
    n_incident: usize,
    outside: [bool; 8],
    /// [`Point::tensor_terms`]: the open incident cells, each with its weight.
    tensor: [(u8, f64); 8],
    n_tensor: usize,
    /// Per raw gradient component, its terms and their count.
    terms: [([(u8, f64); MAX_TERMS], usize); 3],
}

/// The most terms of one raw gradient component: an edge's component along it, four
/// incident cells' central differences of two adjacent differences each.
const MAX_TERMS: usize = 16;

/// The point kinds' slots in [`GradientKernel`]: faces by axis, edges by axis, corners.
fn kind(point: &Point) -> usize {
    match *point {
        Point::Face { axis, .. } => axis.index(),
        Point::Edge { along, .. } => 3 + along.index(),
        Point::Corner { .. } => 6,
    }
}

/// A cell's [`BorderView`] code, or [`NOT_SERVED`].
const NOT_SERVED: u8 = u8::MAX;

/// [`Point::statuses`] and [`t_gradient_values`] at the many points of one grid a velocity
/// update visits. Where a point's `at` cell has no solid cell inside the grid in its 3×3×3
/// neighbourhood — every cell the point's statuses, tensor and gradient read lies there —
/// the raw gradient's and the tensor's terms are those of any other such point at the same
/// position relative to the grid's border (inside, or on the low or high border along each
/// axis: the cells past the border are solid, the others open) translated, so they are
/// taken once per border position and kind of point from [`raw_gradient_each`] and
/// [`Point::tensor_terms`] (on a `BorderView`) and read at each point by linear index; the
/// statuses are [`Point::statuses_given`] of the incident classes read by index (solid past
/// the border), and the sum is [`t_gradient_values`]' own. Same terms, same order, same
/// bits. Elsewhere — near a solid cell inside the grid, or at a point whose `at` cell is
/// past the border ([`Self::values`] returns `None`) — the caller takes the general
/// functions. The kernel holds the context it was built for, so its codes cannot be read
/// against other classes.
pub struct GradientKernel<'a> {
    ctx: OpContext<'a>,
    method: Method,
    /// Per cell: its border code when no cell of its 3×3×3 neighbourhood inside the grid is
    /// solid, else [`NOT_SERVED`].
    code: Arc<[u8]>,
    /// The linear offset of each position in a cell's 3×3×3 block.
    block: [isize; 27],
    tables: Arc<KernelTables>,
}

/// The translated points a [`GradientKernel`] reads, per border code and kind of point, for
/// one method and cell size: they depend on nothing else, so the kernels of one simulation
/// share them ([`GradientKernel::with_tables`]; building them was most of a kernel's cost).
pub struct KernelTables {
    method: Method,
    h: f64,
    /// Per border code (`None` for codes not built), per kind of point.
    kinds: Vec<Option<[Option<TranslatedPoint>; 7]>>,
    /// The border codes of the last grid and solid cells a kernel was built on: the codes
    /// depend on nothing else, and the simulator's solids are static, so a kernel built on
    /// the same solids reuses them ([`GradientKernel::with_tables`]; computing them was
    /// about 0.4 ms a step on a 64³ grid, comparing the solids is a tenth of that).
    codes: std::sync::Mutex<Option<BorderCodes>>,
}

/// Border codes and what they were computed from.
struct BorderCodes {
    n: [usize; 3],
    /// Per cell, 1 where solid.
    solid: Vec<u8>,
    code: Arc<[u8]>,
}

impl KernelTables {
    /// The tables of every border code.
    pub fn new(method: Method, h: f64) -> Self {
        Self::for_codes(method, h, &[true; 64])
    }

    /// The cell size the tables are built for.
    pub fn h(&self) -> f64 {
        self.h
    }

    /// The tables of the codes with `present[code]`.
    fn for_codes(method: Method, h: f64, present: &[bool; 64]) -> Self {
        let reference: Cell = [1, 1, 1];
        let mut points = vec![
            Point::Face { axis: Axis::X, at: reference },
            Point::Face { axis: Axis::Y, at: reference },
            Point::Face { axis: Axis::Z, at: reference },
        ];
        if method.uses_edges() {
            points.extend(Axis::ALL.map(|along| Point::Edge { along, at: reference }));
        }
        if method.uses_corners() {
            points.push(Point::Corner { at: reference });
        }
        // Positions in the 3×3×3 block.
        let translate = |view: &BorderView, point: &Point| {
            let rel = |c: Cell| {
                let o = [0, 1, 2].map(|d| c[d] - reference[d]);
                assert!(o.iter().all(|v| v.abs() <= 1), "gradient kernel: {point:?} reads cell {c:?} outside its 3×3×3");
                ((o[0] + 1) + 3 * (o[1] + 1) + 9 * (o[2] + 1)) as u8
            };
            let (cells, n_incident) = point.incident();
            let (mut incident, mut outside) = ([0; 8], [false; 8]);
            for (k, c) in cells[..n_incident].iter().enumerate() {
                (incident[k], outside[k]) = (rel(*c), view.outside(*c));
            }
            let terms = Axis::ALL.map(|d| {
                let (mut list, mut n) = ([(0, 0.0); MAX_TERMS], 0);
                raw_gradient_each(method, view, point, d, &mut |c, w| {
                    assert!(n < MAX_TERMS, "gradient kernel: {point:?} has more than {MAX_TERMS} terms");
                    list[n] = (rel(c), w);
                    n += 1;
                });
                (list, n)
            });
            let (mut tensor, mut n_tensor) = ([(0, 0.0); 8], 0);
            point.tensor_terms(view, |c, w| {
                tensor[n_tensor] = (rel(c), w);
                n_tensor += 1;
            });
            TranslatedPoint { incident, n_incident, outside, tensor, n_tensor, terms }
        };
        let kinds = (0..64u8)
            .map(|code| {
                present[code as usize].then(|| {
                    let view = BorderView { h, code };
                    let mut kinds: [Option<TranslatedPoint>; 7] = Default::default();
                    for point in &points {
                        kinds[kind(point)] = Some(translate(&view, point));
                    }
                    kinds
                })
            })
            .collect();
        KernelTables { method, h, kinds, codes: std::sync::Mutex::new(None) }
    }

    /// The border codes of `ctx` (those kept if its grid and solid cells are the ones they
    /// were computed for; else computed and kept).
    fn codes_for(&self, ctx: &OpContext) -> Arc<[u8]> {
        let solid = solid_cells(ctx);
        let n = ctx.dims.n();
        let mut kept = self.codes.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(k) = kept.as_ref().filter(|k| k.n == n && k.solid == solid) {
            return k.code.clone();
        }
        let code: Arc<[u8]> = border_codes_of(&solid, n).into();
        *kept = Some(BorderCodes { n, solid, code: code.clone() });
        code
    }
}

impl<'a> GradientKernel<'a> {
    /// The kernel of `ctx`, its tables built for the border codes the grid has.
    pub fn new(method: Method, ctx: &OpContext<'a>) -> Self {
        let code: Arc<[u8]> = border_codes_of(&solid_cells(ctx), ctx.dims.n()).into();
        let mut present = [false; 64];
        for &c in code.iter().filter(|c| **c != NOT_SERVED) {
            present[c as usize] = true;
        }
        let tables = Arc::new(KernelTables::for_codes(method, ctx.dims.h, &present));
        GradientKernel { ctx: *ctx, method, code, block: block_offsets(ctx), tables }
    }

    /// The kernel of `ctx` reading `tables` (built for `method` and the grid's cell size: the
    /// same kernel as [`Self::new`]'s).
    pub fn with_tables(method: Method, ctx: &OpContext<'a>, tables: Arc<KernelTables>) -> Self {
        assert!(
            tables.method == method && tables.h.to_bits() == ctx.dims.h.to_bits(),
            "gradient kernel: tables of {} at h = {} for {method} at h = {}",
            tables.method,
            tables.h,
            ctx.dims.h
        );
        GradientKernel { ctx: *ctx, method, code: tables.codes_for(ctx), block: block_offsets(ctx), tables }
    }

    /// The context the kernel was built for (and reads).
    pub fn context(&self) -> &OpContext<'a> {
        &self.ctx
    }

    /// The linear index of `point`'s `at` cell, its border code and its translated kind, if
    /// the point is one the kernel serves (its `at` cell inside the grid, with no solid cell
    /// inside the grid in its 3×3×3 neighbourhood).
    #[inline]
    fn translated(&self, point: &Point) -> Option<(usize, u8, &TranslatedPoint)> {
        let i = self.ctx.dims.try_index(point.at())?;
        let code = self.code[i];
        if code == NOT_SERVED {
            return None;
        }
        self.tables.kinds[code as usize].as_ref()?[kind(point)].as_ref().map(|k| (i, code, k))
    }

    /// True when no solid cell lies in the 3×3×3 neighbourhood of `point`'s `at` cell, inside
    /// the grid or past its border (so none of its components is Neumann), as far as the
    /// kernel can tell cheaply (false near the grid's border).
    #[inline]
    pub fn far_from_solids(&self, point: &Point) -> bool {
        self.translated(point).is_some_and(|(_, code, _)| code == 0)
    }

    /// `point`'s component statuses and the T-gradient on its free components of the cell
    /// values `p` held in the cells of class `held` (0 elsewhere), bit for bit
    /// `t_gradient_values(method, ctx, point, comps, free, q)` with `free` from
    /// [`Point::statuses`] on the kernel's context — or `None` where the kernel does not
    /// serve the point.
    #[inline]
    pub fn values(&self, point: &Point, comps: &[Axis], held: CellClass, p: &[f64]) -> Option<([ComponentStatus; 3], [f64; 3])> {
        let (at, _, kind) = self.translated(point)?;
        let ctx = &self.ctx;
        let classes = &ctx.classes.classes;
        assert_eq!(p.len(), classes.len(), "gradient kernel: one value per cell");
        // Only for cells inside the grid (see `TranslatedPoint`).
        let cell = |o: u8| (at as isize + self.block[o as usize]) as usize;
        let mut incident = [CellClass::Empty; 8];
        for k in 0..kind.n_incident {
            incident[k] = if kind.outside[k] { CellClass::Solid } else { classes[cell(kind.incident[k])] };
        }
        let statuses = point.statuses_given(&(incident, kind.n_incident));
        let free = statuses.map(|s| s == ComponentStatus::Free);
        if !free.iter().any(|f| *f) {
            return Some((statuses, [0.0; 3]));
        }
        let q = |i: usize| if classes[i] == held { p[i] } else { 0.0 };
        let terms = |d: Axis, f: &mut dyn FnMut(f64, f64)| {
            let (list, n) = &kind.terms[d.index()];
            for &(o, w) in &list[..*n] {
                let i = cell(o);
                f(w, q(i))
            }
        };
        let tensors = &ctx.tensors.tensors;
        // Point::tensor: the open incident cells (inside the grid, not solid: their
        // effective tensor is their own), each with its weight.
        let tensor = || {
            weighted_tensor_sum(|add| {
                for &(o, w) in &kind.tensor[..kind.n_tensor] {
                    add(tensors[cell(o)].matrix(), w)
                }
            })
        };
        Some((statuses, combine(self.method, tensor, comps, free, terms)))
    }
}

/// The linear offset of each position `(o_x + 1) + 3 (o_y + 1) + 9 (o_z + 1)` of a cell's
/// 3×3×3 block on the grid of `ctx`.
fn block_offsets(ctx: &OpContext) -> [isize; 27] {
    let [nx, ny, _] = ctx.dims.n().map(|v| v as isize);
    std::array::from_fn(|k| {
        let k = k as isize;
        (k % 3 - 1) + nx * ((k / 3) % 3 - 1) + nx * ny * (k / 9 - 1)
    })
}

/// Per cell, 1 where solid.
fn solid_cells(ctx: &OpContext) -> Vec<u8> {
    ctx.classes.classes.iter().map(|c| (*c == CellClass::Solid) as u8).collect()
}

/// Per cell of a grid of `n` cells with the solid cells `solid`: its [`BorderView`] code when
/// no cell of its 3×3×3 neighbourhood inside the grid is solid (the solid cells dilated by
/// one along each axis in turn), else [`NOT_SERVED`].
fn border_codes_of(solid: &[u8], n: [usize; 3]) -> Vec<u8> {
    let [nx, ny, nz] = n;
    let solid = solid.to_vec();
    let near = [(1, nx), (nx, ny), (nx * ny, nz)].into_iter().fold(solid, |src, (stride, len)| dilate(&src, stride, len));
    // Bits 2d (low border) and 2d + 1 (high border) of coordinate `v` along an axis of `n`.
    let border = |v: usize, n: usize, d: usize| (u8::from(v == 0) | (u8::from(v + 1 == n) << 1)) << (2 * d);
    let mut code = vec![NOT_SERVED; near.len()];
    for z in 0..nz {
        for y in 0..ny {
            let row = nx * (y + ny * z);
            let yz = border(y, ny, 1) | border(z, nz, 2);
            for x in 0..nx {
                if near[row + x] == 0 {
                    code[row + x] = border(x, nx, 0) | yz;
                }
            }
        }
    }
    code
}

/// `src` ORed with its neighbours `stride` apart in runs of `len` (the array is blocks of
/// `len` runs of `stride` values; a run's neighbours are the runs before and after it in
/// its block).
fn dilate(src: &[u8], stride: usize, len: usize) -> Vec<u8> {
    let mut out = src.to_vec();
    if len < 2 {
        return out;
    }
    let span = stride * (len - 1);
    for (o, s) in out.chunks_mut(stride * len).zip(src.chunks(stride * len)) {
        for (d, v) in o[stride..].iter_mut().zip(&s[..span]) {
            *d |= v;
        }
        for (d, v) in o[..span].iter_mut().zip(&s[stride..]) {
            *d |= v;
        }
    }
    out
}

/// The plain gradient at a point as three linear forms (for inspection and tests).
pub fn raw_gradient(method: Method, ctx: &impl CellView, point: &Point) -> [LinForm; 3] {
    Axis::ALL.map(|d| {
        let mut f = LinForm::new();
        raw_gradient_each(method, ctx, point, d, &mut |c, w| f.push(c, w));
        f
    })
}
