//! Grids and fields for tflip, with no I/O.
//!
//! * [`GridDims`]: an `nx × ny × nz` block of cubic cells of side `h` (metres). Cell `(i, j, k)`
//!   occupies `[i h, (i+1) h] × [j h, (j+1) h] × [k h, (k+1) h]`; linear cell index is
//!   `i + nx (j + ny k)` (x fastest, the VTK order).
//! * [`CellClasses`]: fluid / empty / solid per cell. Anything outside the grid is solid.
//! * [`TensorField`]: one validated SPD 3x3 tensor per cell ([`Tensor`], thesis §2.2, eq. 2.1).
//! * [`FaceField`] and [`EdgeField`]: MAC face velocities and the edge-extended MAC grid of
//!   chapter 4 (each edge stores the two components of the plane it lies in).
//! * [`layout`]: the staggered layout defined once — [`Lattice`] (shape, sample positions,
//!   storage order), the stored components of a layout, and [`PointStencil`], the trilinear
//!   weights of a point on every lattice.
mod cells;
mod dims;
mod fields;
pub mod lanes;
pub mod layout;
mod tensor;

pub use cells::{CellClass, CellClasses, RowExtents};
pub use dims::{offset, Axis, Cell, GridDims};
pub use fields::{EdgeField, FaceField, StaggeredVelocity};
pub use lanes::{Lanes, Real, LANES};
pub use layout::{staggered_cell, InteriorBlock, LaneBlock, LaneStencil, Lattice, Layout, Offset27, PointStencil, Stencil, StencilGrid};
pub use tensor::{Tensor, TensorError, TensorField, WestinMeasures};
