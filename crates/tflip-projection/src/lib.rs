//! Anisotropic pressure projection (thesis chapters 3 and 4).
//!
//! [`assemble`] builds the T-Poisson system on fluid cells; [`ProjectionBackend`] is the one
//! trait every method implements, and [`backend`] returns a method's backend.
//!
//! Units and signs: velocities in m/s, `dt` in s, `rho` in kg/m³, pressure in Pa. The system
//! solved is `A p̃ = −d` with `A = −(divergence ∘ T-gradient)` (positive diagonal, SPD for
//! symmetric cases), `d` the cell divergence and `p̃ = (Δt/ρ) p`; the update is
//! `u ← u − ∇_T p̃` on free components.
mod assembly;
mod backend;
mod boundary;
mod stats;

pub use assembly::{assemble, assemble_cached, assemble_with, AssemblyOptions, MaskCache, TPoissonSystem};
pub use backend::{
    backend, CachedProjection, ProjectionBackend, ProjectionError, ProjectionReport, ProjectionSettings, StencilProjection, Timings,
};
pub use boundary::{for_each_point, for_each_point_touching, neumann_to_solid, SolidRest};
pub use stats::{divergence_field, DivergenceStats};
pub use tflip_ops::Method;
