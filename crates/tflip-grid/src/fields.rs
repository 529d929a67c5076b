//! Staggered velocity storage: MAC faces and the edge-extended MAC grid (chapter 4).
//!
//! Face `(a, [i, j, k])` is the face normal to axis `a` on the *lower* side of cell
//! `(i, j, k)`, i.e. between cells `c − e_a` and `c`; along `a` the index runs `0..=n_a`.
//! It stores the velocity component along `a` (m/s, positive along `+e_a`).
//!
//! Edge `(e, [i, j, k])` is the edge parallel to axis `e` at the lower-lower corner of cell
//! `(i, j, k)` in the plane of the other two axes `(a, b) = e.others()`, i.e. shared by cells
//! `c`, `c − e_a`, `c − e_b`, `c − e_a − e_b`; along `a` and `b` the index runs `0..=n`.
//! It stores the two components `(u_a, u_b)` (eq. 4.13, 4.15).
use crate::dims::{Axis, Cell, GridDims};
use crate::layout::{staggered_cell, staggered_index, velocity_components, Lattice, Layout, Storage};

/// Normal velocity at every MAC face, one array per axis.
#[derive(Debug, PartialEq)]
pub struct FaceField {
    pub dims: GridDims,
    /// `face_u[a]` holds the `a` component at faces normal to `a`.
    pub face_u: [Vec<f64>; 3],
}

impl FaceField {
    pub fn zeros(dims: GridDims) -> Self {
        let face_u = Axis::ALL.map(|a| vec![0.0; Self::shape_of(&dims, a).iter().product()]);
        FaceField { dims, face_u }
    }
    #[inline]
    pub fn shape_of(dims: &GridDims, a: Axis) -> [usize; 3] {
        Lattice::faces(dims, a).shape
    }
    /// Linear index of face `(a, c)` in `face_u[a]`, `None` outside.
    #[inline]
    pub fn index(&self, a: Axis, c: Cell) -> Option<usize> {
        staggered_index(Self::shape_of(&self.dims, a), c)
    }
    /// Face coordinates of a linear index of `face_u[a]`.
    pub fn cell_of(&self, a: Axis, idx: usize) -> Cell {
        staggered_cell(Self::shape_of(&self.dims, a), idx)
    }
    #[inline]
    pub fn get(&self, a: Axis, c: Cell) -> f64 {
        self.index(a, c).map_or(0.0, |i| self.face_u[a.index()][i])
    }
    pub fn set(&mut self, a: Axis, c: Cell, v: f64) {
        let i = self.index(a, c).expect("face outside the grid");
        self.face_u[a.index()][i] = v;
    }
    pub fn len(&self) -> usize {
        self.face_u.iter().map(Vec::len).sum()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The two in-plane velocity components at every cell edge, per edge direction.
#[derive(Debug, PartialEq)]
pub struct EdgeField {
    pub dims: GridDims,
    /// `edge_u[e][s]` holds component `e.others().s` at edges parallel to `e`.
    pub edge_u: [[Vec<f64>; 2]; 3],
}

impl EdgeField {
    pub fn zeros(dims: GridDims) -> Self {
        let edge_u = Axis::ALL.map(|e| {
            let n: usize = Self::shape_of(&dims, e).iter().product();
            [vec![0.0; n], vec![0.0; n]]
        });
        EdgeField { dims, edge_u }
    }
    #[inline]
    pub fn shape_of(dims: &GridDims, e: Axis) -> [usize; 3] {
        Lattice::edges(dims, e).shape
    }
    #[inline]
    pub fn index(&self, e: Axis, c: Cell) -> Option<usize> {
        staggered_index(Self::shape_of(&self.dims, e), c)
    }
    pub fn cell_of(&self, e: Axis, idx: usize) -> Cell {
        staggered_cell(Self::shape_of(&self.dims, e), idx)
    }
    /// Slot (0 or 1) of component `comp` at an edge parallel to `e`; `None` if `comp == e`.
    #[inline]
    pub fn slot(e: Axis, comp: Axis) -> Option<usize> {
        let (a, b) = e.others();
        if comp == a {
            Some(0)
        } else if comp == b {
            Some(1)
        } else {
            None
        }
    }
    #[inline]
    pub fn get(&self, e: Axis, comp: Axis, c: Cell) -> f64 {
        match (self.index(e, c), Self::slot(e, comp)) {
            (Some(i), Some(s)) => self.edge_u[e.index()][s][i],
            _ => 0.0,
        }
    }
    pub fn set(&mut self, e: Axis, comp: Axis, c: Cell, v: f64) {
        let i = self.index(e, c).expect("edge outside the grid");
        let s = Self::slot(e, comp).expect("edge does not store that component");
        self.edge_u[e.index()][s][i] = v;
    }
}

/// The velocity a projection acts on: MAC faces, plus the edges for the face + edge method,
/// plus the cell corners (all three components, `corners[a]` on the corner lattice) for the
/// 27-point method.
#[derive(Debug, PartialEq)]
pub struct StaggeredVelocity {
    pub faces: FaceField,
    /// Present only for methods that store edge velocities (chapter 4).
    pub edges: Option<EdgeField>,
    /// Present only for the 27-point method (docs/deviations.md S19).
    pub corners: Option<[Vec<f64>; 3]>,
}

// `Clone` by hand for `clone_from`: a derived one replaces the arrays with fresh copies,
// these copy into the existing ones (the simulator saves the grid into the same field every
// step).
impl Clone for FaceField {
    fn clone(&self) -> Self {
        FaceField { dims: self.dims, face_u: self.face_u.clone() }
    }
    fn clone_from(&mut self, o: &Self) {
        self.dims = o.dims;
        self.face_u.clone_from(&o.face_u);
    }
}

impl Clone for EdgeField {
    fn clone(&self) -> Self {
        EdgeField { dims: self.dims, edge_u: self.edge_u.clone() }
    }
    fn clone_from(&mut self, o: &Self) {
        self.dims = o.dims;
        self.edge_u.clone_from(&o.edge_u);
    }
}

impl Clone for StaggeredVelocity {
    fn clone(&self) -> Self {
        StaggeredVelocity { faces: self.faces.clone(), edges: self.edges.clone(), corners: self.corners.clone() }
    }
    fn clone_from(&mut self, o: &Self) {
        self.faces.clone_from(&o.faces);
        self.edges.clone_from(&o.edges);
        self.corners.clone_from(&o.corners);
    }
}

impl StaggeredVelocity {
    /// Zero velocity of a layout.
    pub fn zeros(dims: GridDims, layout: Layout) -> Self {
        let n = Lattice::corners(&dims).len();
        StaggeredVelocity {
            faces: FaceField::zeros(dims),
            edges: layout.has_edges().then(|| EdgeField::zeros(dims)),
            corners: layout.has_corners().then(|| [vec![0.0; n], vec![0.0; n], vec![0.0; n]]),
        }
    }
    /// The layout stored.
    pub fn layout(&self) -> Layout {
        match (&self.edges, &self.corners) {
            (_, Some(_)) => Layout::FacesEdgesCorners,
            (Some(_), None) => Layout::FacesEdges,
            (None, None) => Layout::Faces,
        }
    }
    /// Fill every stored value from `f(position, axis)`, where `position` is the point's
    /// location in metres (cell `(i, j, k)` centred at `((i+½)h, (j+½)h, (k+½)h)`).
    pub fn from_fn(dims: GridDims, layout: Layout, f: impl Fn([f64; 3], Axis) -> f64) -> Self {
        let mut v = Self::zeros(dims, layout);
        for c in velocity_components(&dims, layout) {
            for (idx, u) in v.component_mut(c.storage).iter_mut().enumerate() {
                *u = f(c.lattice.position(idx), c.comp);
            }
        }
        v
    }
    /// The stored array of one component (see [`velocity_components`]).
    pub fn component(&self, s: Storage) -> &[f64] {
        match s {
            Storage::Face(a) => &self.faces.face_u[a.index()],
            Storage::Edge { along, slot } => &self.edges.as_ref().expect("layout without edges").edge_u[along.index()][slot],
            Storage::Corner(a) => &self.corners.as_ref().expect("layout without corners")[a.index()],
        }
    }
    pub fn component_mut(&mut self, s: Storage) -> &mut [f64] {
        match s {
            Storage::Face(a) => &mut self.faces.face_u[a.index()],
            Storage::Edge { along, slot } => &mut self.edges.as_mut().expect("layout without edges").edge_u[along.index()][slot],
            Storage::Corner(a) => &mut self.corners.as_mut().expect("layout without corners")[a.index()],
        }
    }
    /// The arrays of the components stored at the points of `pl`, mutable at once, in the
    /// order of `pl.components` (one at a face, two at an edge, three at a corner).
    pub fn point_arrays_mut(&mut self, pl: &crate::layout::PointLattice) -> Vec<&mut [f64]> {
        let out: Vec<&mut [f64]> = match pl.components[0].storage {
            Storage::Face(a) => vec![&mut self.faces.face_u[a.index()]],
            Storage::Edge { along, .. } => {
                self.edges.as_mut().expect("layout without edges").edge_u[along.index()].iter_mut().map(|v| v.as_mut_slice()).collect()
            }
            Storage::Corner(_) => self.corners.as_mut().expect("layout without corners").iter_mut().map(|v| v.as_mut_slice()).collect(),
        };
        // The arrays above are in storage order (edge slots 0, 1; corners x, y, z), as are
        // the components of a point lattice (`velocity_points`).
        assert_eq!(out.len(), pl.components.len(), "point lattice of {:?}", pl.components[0].storage);
        out
    }
    /// Largest absolute difference between two velocities of the same layout.
    pub fn max_abs_diff(&self, other: &Self) -> f64 {
        assert_eq!(self.layout(), other.layout(), "velocities of different layouts");
        let mut m: f64 = 0.0;
        for c in velocity_components(&self.faces.dims, self.layout()) {
            for (x, y) in self.component(c.storage).iter().zip(other.component(c.storage)) {
                m = m.max((x - y).abs());
            }
        }
        m
    }
    /// Largest absolute stored value.
    pub fn max_abs(&self) -> f64 {
        self.max_abs_diff(&Self::zeros(self.faces.dims, self.layout()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `clone_from` makes a copy equal to the source, into the destination's arrays where
    /// their layout matches (the saved grid of every step), and across layouts.
    #[test]
    fn clone_from_copies_into_the_existing_arrays() {
        let dims = GridDims::new([4, 3, 5], 0.1);
        let mut src = StaggeredVelocity::zeros(dims, Layout::FacesEdgesCorners);
        let mut k = 0.0;
        for c in crate::layout::velocity_components(&dims, src.layout()) {
            src.component_mut(c.storage).iter_mut().for_each(|u| {
                k += 1.0;
                *u = k;
            });
        }
        let mut dst = StaggeredVelocity::zeros(dims, Layout::FacesEdgesCorners);
        let before = dst.faces.face_u[0].as_ptr();
        let edge_before = dst.edges.as_ref().unwrap().edge_u[2][1].as_ptr();
        dst.clone_from(&src);
        assert_eq!(dst, src);
        assert_eq!(dst.faces.face_u[0].as_ptr(), before);
        assert_eq!(dst.edges.as_ref().unwrap().edge_u[2][1].as_ptr(), edge_before);
        for layout in [Layout::Faces, Layout::FacesEdges] {
            let mut other = StaggeredVelocity::zeros(dims, layout);
            other.clone_from(&src);
            assert_eq!(other, src);
            let mut back = src.clone();
            back.clone_from(&StaggeredVelocity::zeros(dims, layout));
            assert_eq!(back, StaggeredVelocity::zeros(dims, layout));
        }
    }
}
