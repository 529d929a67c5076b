//! Discrete operators of the anisotropic projection, each defined once.
//!
//! * [`Method`]: the four discretizations (face + edge of chapter 4, its faces-only variant of
//!   §5.2.2(b), the face-based method of chapter 3, and the classic isotropic 7-point one).
//! * [`gradient`]: the T-gradient at a face or edge as a linear form over cell pressures
//!   (eqs. 3.13–3.14, 4.2–4.5), including the boundary rules (Dirichlet in empty cells,
//!   Neumann at solid faces and edges, and the zero-gradient rule for solid neighbours).
//! * [`divergence`]: the cell divergence from face (and edge) velocities (eqs. 3.10, 4.12).
//! * [`mask`]: the 27-weight T-Laplacian mask of a cell. For the consistent methods it *is*
//!   the composition divergence ∘ T-gradient, so the matrix, the velocity update and the
//!   divergence check share one definition; for the face method it is the thesis's Φ-mapped
//!   36-face pulse mask (eqs. 3.5–3.11), which is not that composition.
//!
//! Sign conventions: gradients point uphill (`∂p/∂x > 0` gives a positive x component);
//! divergence is outflow per unit volume; the masks approximate `∇·(T∇)` (centre weight
//! negative), in units of 1/h².
pub mod divergence;
pub mod gradient;
pub mod linform;
pub mod mask;
mod method;
pub mod point;

pub use linform::LinForm;
pub use method::{FaceReading, MaskScale, Method, TangentialAverage};
pub use point::{BlockView, CellView, ComponentStatus, OpContext, Point};
