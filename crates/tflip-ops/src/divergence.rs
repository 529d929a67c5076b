//! Cell divergence of a staggered velocity (eqs. 3.10 and 4.12), 1/s.
//!
//! Six-point methods: `(1/h) Σ_faces u·n`. Face + edge: `(1/3h) Σ_faces u·n +
//! (1/(3h√2)) Σ_edges u·n` with edge normals `(±1, ±1)/√2`, i.e. each stored edge component
//! enters with weight `±1/(6h)`.
//!
//! The 27-point method (docs/deviations.md S19) adds the 8 corners, each with its three
//! components: `(23/45)(1/h) Σ_faces + (14/45)(1/4h) Σ_edge components + (8/45)(1/4h)
//! Σ_corner components` (each sum over the outward-signed components), which for T = I
//! composes with the T-gradient to the Gupta–Kouatchou 27-point Laplacian.
//!
//! Solid cut (docs/deviations.md D4): an edge component's term is left out of cell `c`'s
//! divergence when the cell across the edge from `c` along that component is solid — that
//! part of the corner is a wall. Applied with the gradient rule that drops differences
//! across solid faces, this makes the divergence the negative adjoint of the T-gradient, so
//! the face + edge matrix stays symmetric for axis-aligned tensors next to walls. When both
//! pairs of an edge component are cut it is exactly the Neumann edge of eqs. 4.10–4.11.
use crate::method::Method;
use crate::point::{cell_corners, cell_edges, cell_faces, CellView, OpContext, Point};
use tflip_grid::layout::velocity_components;
use tflip_grid::{Axis, Cell, CellClass, GridDims, StaggeredVelocity};

/// One surface term: `coef × (stored component comp at point)`.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceTerm {
    pub point: Point,
    pub comp: Axis,
    /// Quadrature weight × outward normal component, 1/m.
    pub coef: f64,
    /// For edge terms, the cell across the edge from the centre along `comp`.
    pub partner: Option<Cell>,
}

impl SurfaceTerm {
    /// False when the term is cut by a solid partner cell (see the module doc).
    #[inline]
    pub fn active(&self, ctx: &impl CellView) -> bool {
        self.partner.is_none_or(|p| !ctx.solid(p))
    }
}

/// Most surface terms of a cell: 6 faces, 12 edges × 2, 8 corners × 3.
pub const MAX_SURFACE_TERMS: usize = 54;

/// The surface terms of a cell's divergence: 6 for six-point methods, 6 + 24 for face +
/// edge, 6 + 24 + 24 for the 27-point method (the order of [`for_each_surface_term`]).
pub fn surface_terms(method: Method, h: f64, c: Cell) -> ([SurfaceTerm; MAX_SURFACE_TERMS], usize) {
    let dummy = SurfaceTerm { point: Point::Face { axis: Axis::X, at: c }, comp: Axis::X, coef: 0.0, partner: None };
    let mut out = [dummy; MAX_SURFACE_TERMS];
    let mut n = 0;
    for_each_surface_term(method, h, c, |t| {
        out[n] = t;
        n += 1;
    });
    (out, n)
}

/// Visit the surface terms of a cell's divergence in order: the 6 faces, then (edge
/// methods) each edge's two components, then (27-point) each corner's three. The one
/// definition of the terms: [`surface_terms`] collects them, [`divergence`] sums them as
/// they come (without building the 54-term array per cell).
#[inline]
pub fn for_each_surface_term(method: Method, h: f64, c: Cell, mut f: impl FnMut(SurfaceTerm)) {
    // Quadrature weights: faces, each edge component, each corner component.
    let (face_w, edge_w, corner_w) = match method {
        Method::FaceEdgeCorner => (23.0 / (45.0 * h), 14.0 / (45.0 * 4.0 * h), 8.0 / (45.0 * 4.0 * h)),
        m if m.uses_edges() => (1.0 / (3.0 * h), 1.0 / (6.0 * h), 0.0),
        _ => (1.0 / h, 0.0, 0.0),
    };
    let across = |ax: Axis, sign: f64| {
        let mut p = c;
        p[ax.index()] += sign as i64;
        Some(p)
    };
    for (point, sign) in cell_faces(c) {
        let Point::Face { axis, .. } = point else { unreachable!() };
        f(SurfaceTerm { point, comp: axis, coef: sign * face_w, partner: None });
    }
    if method.uses_edges() {
        for (point, signs) in cell_edges(c) {
            let ([a, b, _], _) = point.components();
            f(SurfaceTerm { point, comp: a, coef: signs[0] * edge_w, partner: across(a, signs[0]) });
            f(SurfaceTerm { point, comp: b, coef: signs[1] * edge_w, partner: across(b, signs[1]) });
        }
    }
    if method.uses_corners() {
        for (point, signs) in cell_corners(c) {
            for d in Axis::ALL {
                let s = signs[d.index()];
                f(SurfaceTerm { point, comp: d, coef: s * corner_w, partner: across(d, s) });
            }
        }
    }
}

/// Divergence at cell `c` (1/s).
pub fn divergence(method: Method, ctx: &OpContext, vel: &StaggeredVelocity, c: Cell) -> f64 {
    // Summed in term order from -0.0, as `Iterator::sum` of the active terms does.
    let mut s = -0.0;
    for_each_surface_term(method, vel.faces.dims.h, c, |t| {
        if t.active(ctx) {
            s += t.coef * t.point.value(vel, t.comp);
        }
    });
    s
}

/// One surface term of [`DivergenceKernel`], translated to the cell at the origin.
#[derive(Clone, Copy)]
struct TranslatedTerm<'v> {
    /// The stored array of the term's component, and its lattice's row and plane lengths.
    values: &'v [f64],
    sx: usize,
    sxy: usize,
    /// The term's point minus the cell, in that lattice's coordinates (each 0 or 1).
    at: [usize; 3],
    coef: f64,
    /// Edge and corner terms: the partner cell's offset from the cell, and its linear one.
    has_partner: bool,
    partner_offset: Cell,
    partner_index: isize,
}

/// [`divergence`] at many cells of one grid and velocity. A cell's surface terms are the
/// same up to translation (points, partner cells, components, coefficients), so they are
/// taken once from [`for_each_surface_term`] at the origin cell and applied at each cell by
/// linear index: the same terms in the same order, the same sum, the bits of [`divergence`].
/// On the grid's border layer, where partner cells can lie outside (solid there), their
/// classes are looked up by coordinates; a velocity without the method's points takes
/// [`divergence`] itself (which reads those as 0).
pub struct DivergenceKernel<'v> {
    method: Method,
    vel: &'v StaggeredVelocity,
    dims: GridDims,
    /// `None`: the velocity lacks points the method reads (they count as 0 there).
    terms: Option<Vec<TranslatedTerm<'v>>>,
}

impl<'v> DivergenceKernel<'v> {
    pub fn new(method: Method, vel: &'v StaggeredVelocity) -> Self {
        let dims = vel.faces.dims;
        if vel.layout() < method.layout() {
            return DivergenceKernel { method, vel, dims, terms: None };
        }
        let (nx, ny) = (dims.nx as isize, dims.ny as isize);
        let components = velocity_components(&dims, vel.layout());
        let mut terms = Vec::new();
        for_each_surface_term(method, dims.h, [0, 0, 0], |t| {
            let storage = t.point.storage(t.comp).expect("a surface term's component is stored at its point");
            let lattice = components.iter().find(|c| c.storage == storage).expect("the layout stores the method's points").lattice;
            let at = t.point.at();
            let values = vel.component(storage);
            assert_eq!(values.len(), lattice.len(), "divergence kernel: the array of {storage:?}");
            let p = t.partner.unwrap_or([0; 3]);
            terms.push(TranslatedTerm {
                values,
                sx: lattice.shape[0],
                sxy: lattice.plane(),
                at: at.map(|v| v as usize),
                coef: t.coef,
                has_partner: t.partner.is_some(),
                partner_offset: p,
                partner_index: p[0] as isize + nx * (p[1] as isize + ny * p[2] as isize),
            });
        });
        DivergenceKernel { method, vel, dims, terms: Some(terms) }
    }

    /// The divergence at cell `c` (1/s), bit for bit [`divergence`].
    #[inline]
    pub fn at(&self, ctx: &OpContext, c: Cell) -> f64 {
        let n = self.dims.n();
        let Some(terms) = self.terms.as_ref() else {
            return divergence(self.method, ctx, self.vel, c);
        };
        assert!(
            ctx.dims.n() == n && self.dims.contains(c),
            "divergence kernel: cell {c:?} or classes of a {:?} grid for a {n:?} one",
            ctx.dims.n()
        );
        let ci = self.dims.index(c) as isize;
        if (0..3).all(|d| c[d] >= 1 && c[d] + 2 <= n[d] as i64) {
            // An interior cell's partners are inside the grid: read their classes by index.
            self.sum(terms, c, |t| ctx.classes.classes[(ci + t.partner_index) as usize] != CellClass::Solid)
        } else {
            self.sum(terms, c, |t| !ctx.solid([0, 1, 2].map(|d| c[d] + t.partner_offset[d])))
        }
    }

    /// The sum of the active terms at cell `c` (a cell's points are inside their lattices),
    /// `open(term)` for a term with a partner cell saying it is not solid.
    #[inline(always)]
    fn sum(&self, terms: &[TranslatedTerm], c: Cell, open: impl Fn(&TranslatedTerm) -> bool) -> f64 {
        let cu = c.map(|v| v as usize);
        let mut s = -0.0;
        for t in terms {
            if !t.has_partner || open(t) {
                let i = (cu[0] + t.at[0]) + t.sx * (cu[1] + t.at[1]) + t.sxy * (cu[2] + t.at[2]);
                s += t.coef * t.values[i];
            }
        }
        s
    }
}
