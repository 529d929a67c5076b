//! tflip: anisotropic, tensor-field-driven FLIP liquid simulation (umbrella crate).
//!
//! Re-exports the workspace crates in their dependency order:
//! grid and fields → operators → linear solvers → projections.
pub use tflip_grid as grid;
pub use tflip_linsolve as linsolve;
pub use tflip_ops as ops;
pub use tflip_projection as projection;
