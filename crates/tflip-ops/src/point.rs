//! Surface points of a cell (face and edge centres), what they store and their boundary
//! status (eqs. 3.16–3.17, 4.10–4.11).
use nalgebra::Matrix3;
use tflip_grid::layout::Storage;
use tflip_grid::{offset, Axis, Cell, CellClass, CellClasses, GridDims, Offset27, StaggeredVelocity, TensorField};

/// A face or edge centre, addressed as in [`tflip_grid::FaceField`] / [`tflip_grid::EdgeField`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Point {
    /// Face normal to `axis` between cells `at − e_axis` and `at`.
    Face { axis: Axis, at: Cell },
    /// Edge parallel to `along`, shared by `at`, `at − e_a`, `at − e_b`, `at − e_a − e_b`
    /// with `(a, b) = along.others()`.
    Edge { along: Axis, at: Cell },
    /// Corner (cell vertex) at the lower corner of cell `at`, shared by the 8 cells
    /// `at − (i, j, k)`, i, j, k ∈ {0, 1}; it carries all three components (the 27-point
    /// method, docs/deviations.md S19), stored on [`tflip_grid::Lattice::corners`].
    Corner { at: Cell },
}

/// What the projection does with one stored component of a point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ComponentStatus {
    /// No incident fluid cell: left untouched.
    Inactive,
    /// Neumann (solid boundary through the point): set to the solid velocity (0, static
    /// solids), T-gradient excluded from the matrix.
    Neumann,
    /// Updated by `u ← u − (Δt/ρ) ∇_T p`.
    Free,
}

/// Everything an operator reads: grid, classes and the (static) tensor field.
#[derive(Clone, Copy)]
pub struct OpContext<'a> {
    pub dims: GridDims,
    pub classes: &'a CellClasses,
    pub tensors: &'a TensorField,
}

/// What the operators need to know about cells: their class and effective tensor. Two
/// implementations: the whole grid ([`OpContext`]) and a copied 3x3x3 block around one cell
/// ([`BlockView`], for fast mask assembly). The operator code is generic over it, so both
/// run the same definitions.
pub trait CellView {
    fn h(&self) -> f64;
    fn class(&self, c: Cell) -> CellClass;
    /// The tensor the operators use at a cell (identity in solids and outside).
    fn tensor(&self, c: Cell) -> &Matrix3<f64>;
    #[inline]
    fn solid(&self, c: Cell) -> bool {
        self.class(c) == CellClass::Solid
    }
    #[inline]
    fn fluid(&self, c: Cell) -> bool {
        self.class(c) == CellClass::Fluid
    }
}

impl<'a> OpContext<'a> {
    pub fn new(classes: &'a CellClasses, tensors: &'a TensorField) -> Self {
        assert_eq!(classes.dims.n(), tensors.dims.n(), "classes and tensors must share the grid");
        OpContext { dims: classes.dims, classes, tensors }
    }
}

impl CellView for OpContext<'_> {
    #[inline]
    fn h(&self) -> f64 {
        self.dims.h
    }
    #[inline]
    fn class(&self, c: Cell) -> CellClass {
        self.classes.get(c)
    }
    #[inline]
    fn tensor(&self, c: Cell) -> &Matrix3<f64> {
        self.tensors.effective(self.classes, c)
    }
}

/// Classes and tensors of the 3x3x3 block around `centre`, copied once. Only cells of the
/// block may be queried (every operator of the centre cell stays inside it).
pub struct BlockView {
    centre: Cell,
    h: f64,
    classes: [CellClass; 27],
    tensors: [Matrix3<f64>; 27],
}

impl BlockView {
    pub fn new(ctx: &OpContext, centre: Cell) -> Self {
        let mut classes = [CellClass::Solid; 27];
        let mut tensors = [Matrix3::identity(); 27];
        for o in Offset27::all() {
            let c = o.cell(centre);
            classes[o.index()] = ctx.class(c);
            tensors[o.index()] = *ctx.tensor(c);
        }
        BlockView { centre, h: ctx.dims.h, classes, tensors }
    }
    /// Replace every tensor of the block (for derivatives of masks that are linear in them).
    pub fn set_tensors(&mut self, f: impl Fn(Cell) -> Matrix3<f64>) {
        for o in Offset27::all() {
            self.tensors[o.index()] = f(o.cell(self.centre));
        }
    }
    /// True when all 27 cells are fluid.
    pub fn all_fluid(&self) -> bool {
        self.classes.iter().all(|c| *c == CellClass::Fluid)
    }
    #[inline]
    fn local(&self, c: Cell) -> usize {
        debug_assert!(Offset27::between(self.centre, c).is_some(), "cell {c:?} outside the block of {:?}", self.centre);
        Offset27::of([c[0] - self.centre[0], c[1] - self.centre[1], c[2] - self.centre[2]]).index()
    }
}

impl CellView for BlockView {
    #[inline]
    fn h(&self) -> f64 {
        self.h
    }
    #[inline]
    fn class(&self, c: Cell) -> CellClass {
        self.classes[self.local(c)]
    }
    #[inline]
    fn tensor(&self, c: Cell) -> &Matrix3<f64> {
        &self.tensors[self.local(c)]
    }
}

/// The sum of [`Point::tensor`]: `terms(add)` calls `add(tensor, weight)` for each term of
/// [`Point::tensor_terms`] (the gradient kernel gives them by linear index); the identity
/// if there is none.
#[inline(always)]
pub fn weighted_tensor_sum(terms: impl FnOnce(&mut dyn FnMut(&Matrix3<f64>, f64))) -> Matrix3<f64> {
    let mut t = Matrix3::zeros();
    let mut any = false;
    terms(&mut |m, w| {
        t += m * w;
        any = true;
    });
    if any {
        t
    } else {
        Matrix3::identity()
    }
}

/// The four pairs `(upper, lower)` of a corner's incident cells (in [`Point::incident`]'s
/// order) across the corner along `d`: the corner gradient's differences and its Neumann rule.
pub fn corner_pairs<T: Copy>(cells: &[T; 8], d: Axis) -> impl Iterator<Item = (T, T)> + '_ {
    let bit = 1 << d.index();
    (0..8).filter(move |n| n & bit == 0).map(move |n| (cells[n | bit], cells[n]))
}

impl Point {
    /// The point of the stored sample at lattice coordinates `at` of the component stored
    /// as `s` ([`tflip_grid::layout::velocity_components`]).
    #[inline]
    pub fn of_sample(s: Storage, at: Cell) -> Point {
        match s {
            Storage::Face(axis) => Point::Face { axis, at },
            Storage::Edge { along, .. } => Point::Edge { along, at },
            Storage::Corner(_) => Point::Corner { at },
        }
    }

    /// Incident cells: 2 for a face `[low, high]`, 4 for an edge `[c00, c10, c01, c11]`
    /// (`c10` is displaced along `a`, `c01` along `b`; `c11 = at`), 8 for a corner, cell
    /// `i + 2j + 4k` at `at − (1 − i, 1 − j, 1 − k)` (bit `d` set: the upper cell along `d`).
    #[inline]
    pub fn incident(&self) -> ([Cell; 8], usize) {
        match *self {
            Point::Face { axis, at } => {
                let mut lo = at;
                lo[axis.index()] -= 1;
                ([lo, at, at, at, at, at, at, at], 2)
            }
            Point::Edge { along, at } => {
                let (a, b) = along.others();
                let mut c00 = at;
                c00[a.index()] -= 1;
                c00[b.index()] -= 1;
                let mut c10 = at;
                c10[b.index()] -= 1;
                let mut c01 = at;
                c01[a.index()] -= 1;
                ([c00, c10, c01, at, at, at, at, at], 4)
            }
            Point::Corner { at } => (std::array::from_fn(|n| [0, 1, 2].map(|d| at[d] - 1 + ((n >> d) & 1) as i64)), 8),
        }
    }
    /// The stored components: the normal axis of a face, the two in-plane axes of an edge,
    /// all three at a corner.
    #[inline]
    pub fn components(&self) -> ([Axis; 3], usize) {
        match *self {
            Point::Face { axis, .. } => ([axis, axis, axis], 1),
            Point::Edge { along, .. } => {
                let (a, b) = along.others();
                ([a, b, b], 2)
            }
            Point::Corner { .. } => (Axis::ALL, 3),
        }
    }
    /// The tensor of the point: mean of the incident cells' tensors (eqs. 3.14, 4.3, 4.5),
    /// over the cells that are not solid (a solid cell's tensor is that of the medium across
    /// the wall, as its pressure ghost is: docs/deviations.md D4); the identity if all are.
    #[inline]
    pub fn tensor(&self, ctx: &impl CellView) -> Matrix3<f64> {
        weighted_tensor_sum(|add| self.tensor_terms(ctx, |c, w| add(ctx.tensor(c), w)))
    }
    /// The terms of [`Point::tensor`]: each non-solid incident cell with its weight
    /// `1 / (number of them)` (the one definition the adjoint differentiates).
    #[inline]
    pub fn tensor_terms(&self, ctx: &impl CellView, mut f: impl FnMut(Cell, f64)) {
        let (cells, n) = self.incident();
        let open: [bool; 8] = std::array::from_fn(|i| i < n && !ctx.solid(cells[i]));
        let m = open.iter().filter(|o| **o).count();
        for (c, _) in cells.iter().zip(open).filter(|(_, o)| *o) {
            f(*c, 1.0 / m as f64);
        }
    }
    /// Boundary status of stored component `comp`.
    #[inline]
    pub fn status(&self, ctx: &impl CellView, comp: Axis) -> ComponentStatus {
        self.status_of(comp, &self.incident_classes(ctx))
    }
    /// The status of every stored component ([`Self::components`]' order; `Inactive` past
    /// their count), the incident cells' classes looked up once.
    #[inline]
    pub fn statuses(&self, ctx: &impl CellView) -> [ComponentStatus; 3] {
        self.statuses_given(&self.incident_classes(ctx))
    }
    /// [`Self::statuses`] from the classes of the incident cells ([`Self::incident`]'s order)
    /// and their count, looked up by the caller (the gradient kernel reads them by index).
    #[inline]
    pub fn statuses_given(&self, classes: &([CellClass; 8], usize)) -> [ComponentStatus; 3] {
        let (comps, n) = self.components();
        // Only the point's own components: the padding repeats one (a face's three entries
        // are its one component), and evaluating it was more than half of `status_of`'s
        // instructions in the point walks.
        std::array::from_fn(|k| if k < n { self.status_of(comps[k], classes) } else { ComponentStatus::Inactive })
    }
    /// The classes of the incident cells ([`Self::incident`]' order) and their count;
    /// `Empty` past the count (neither fluid nor solid, so the rules below ignore them).
    #[inline]
    fn incident_classes(&self, ctx: &impl CellView) -> ([CellClass; 8], usize) {
        let (cells, n) = self.incident();
        (std::array::from_fn(|i| if i < n { ctx.class(cells[i]) } else { CellClass::Empty }), n)
    }
    /// The boundary rule itself, on the incident cells' classes.
    #[inline]
    fn status_of(&self, comp: Axis, classes: &([CellClass; 8], usize)) -> ComponentStatus {
        // Only the point's own incident cells (2, 4 or 8; the rest are padding).
        let (classes, n) = (&classes.0, classes.1);
        if !classes[..n].contains(&CellClass::Fluid) {
            return ComponentStatus::Inactive;
        }
        let s = |i: usize| classes[i] == CellClass::Solid;
        let neumann = match *self {
            // Eq. 3.17: a face with a solid incident cell.
            Point::Face { .. } => s(0) || s(1),
            // Eqs. 4.10–4.11: a solid on each side of the line normal to `comp` (incident
            // cells c00, c10, c01, c11).
            Point::Edge { along, .. } => {
                let (a, _) = along.others();
                if comp == a {
                    (s(0) || s(1)) && (s(2) || s(3))
                } else {
                    (s(0) || s(2)) && (s(1) || s(3))
                }
            }
            // The same rule one dimension up: every one of the four pairs across the corner
            // along `comp` has a solid cell.
            Point::Corner { .. } => corner_pairs(&classes.map(|c| c == CellClass::Solid), comp).all(|(p, m)| p || m),
        };
        if neumann {
            ComponentStatus::Neumann
        } else {
            ComponentStatus::Free
        }
    }
    /// The stored value of component `comp` (0 when the layout has no such point).
    #[inline]
    pub fn value(&self, vel: &StaggeredVelocity, comp: Axis) -> f64 {
        debug_assert!(self.storage(comp).is_some(), "{self:?} stores no {comp:?} component");
        match *self {
            Point::Face { axis, at } => vel.faces.get(axis, at),
            Point::Edge { along, at } => vel.edges.as_ref().map_or(0.0, |e| e.get(along, comp, at)),
            Point::Corner { at } => vel.corners.as_ref().map_or(0.0, |c| {
                let l = tflip_grid::Lattice::corners(&vel.faces.dims);
                l.index(at).map_or(0.0, |i| c[comp.index()][i])
            }),
        }
    }
    /// The array component `comp` of this point is stored in (the inverse of
    /// [`Self::of_sample`]); `None` for a component the point does not store.
    #[inline]
    pub fn storage(&self, comp: Axis) -> Option<Storage> {
        match *self {
            Point::Face { axis, .. } => (comp == axis).then_some(Storage::Face(axis)),
            // The slot rule `EdgeField::get` (and so `value`) reads edges by.
            Point::Edge { along, .. } => tflip_grid::EdgeField::slot(along, comp).map(|slot| Storage::Edge { along, slot }),
            Point::Corner { .. } => Some(Storage::Corner(comp)),
        }
    }
    /// The point's sample coordinates on its lattice.
    #[inline]
    pub fn at(&self) -> Cell {
        match *self {
            Point::Face { at, .. } | Point::Edge { at, .. } | Point::Corner { at } => at,
        }
    }
    /// Position in metres.
    pub fn position(&self, h: f64) -> [f64; 3] {
        let (at, lowered): (Cell, [bool; 3]) = match *self {
            Point::Face { axis, at } => {
                let mut l = [false; 3];
                l[axis.index()] = true;
                (at, l)
            }
            Point::Edge { along, at } => {
                let mut l = [true; 3];
                l[along.index()] = false;
                (at, l)
            }
            Point::Corner { at } => (at, [true; 3]),
        };
        [0, 1, 2].map(|d| (at[d] as f64 + if lowered[d] { 0.0 } else { 0.5 }) * h)
    }
}

/// Face points of a cell: `(point, outward sign)` for the lower and upper face on each axis.
pub fn cell_faces(c: Cell) -> [(Point, f64); 6] {
    let f = |a: Axis, up: bool| {
        let at = if up { offset(c, a.unit()) } else { c };
        (Point::Face { axis: a, at }, if up { 1.0 } else { -1.0 })
    };
    [f(Axis::X, false), f(Axis::X, true), f(Axis::Y, false), f(Axis::Y, true), f(Axis::Z, false), f(Axis::Z, true)]
}

/// Corner points of a cell: `(point, outward signs along x, y, z)` for the 8 vertices.
pub fn cell_corners(c: Cell) -> [(Point, [f64; 3]); 8] {
    std::array::from_fn(|n| {
        let up = [0, 1, 2].map(|d| ((n >> d) & 1) as i64);
        (Point::Corner { at: [0, 1, 2].map(|d| c[d] + up[d]) }, up.map(|u| (2 * u - 1) as f64))
    })
}

/// Edge points of a cell: `(point, outward signs along (a, b))` for the 12 edges.
pub fn cell_edges(c: Cell) -> [(Point, [f64; 2]); 12] {
    let mut out = [(Point::Face { axis: Axis::X, at: c }, [0.0; 2]); 12];
    let mut n = 0;
    for along in Axis::ALL {
        let (a, b) = along.others();
        for da in 0..2i64 {
            for db in 0..2i64 {
                let mut at = c;
                at[a.index()] += da;
                at[b.index()] += db;
                out[n] = (Point::Edge { along, at }, [(2 * da - 1) as f64, (2 * db - 1) as f64]);
                n += 1;
            }
        }
    }
    out
}
