//! Anisotropic pressure projection (thesis chapters 3 and 4).
//!
//! [`assemble`] builds the T-Poisson system on fluid cells; [`ProjectionBackend`] is the one
//! trait every method implements, and [`ProjectionMethod`] registers them.
//!
//! Units and signs: velocities in m/s, `dt` in s, `rho` in kg/m³, pressure in Pa. The system
//! solved is `A p̃ = −d` with `A = −(divergence ∘ T-gradient)` (positive diagonal, SPD for
//! symmetric cases), `d` the cell divergence and `p̃ = (Δt/ρ) p`; the update is
//! `u ← u − ∇_T p̃` on free components.
mod assembly;
mod backend;
mod stats;

pub use assembly::{assemble, assemble_cached, assemble_with, AssemblyOptions, MaskCache, TPoissonSystem};
pub use backend::{
    CachedProjection, ProjectionBackend, ProjectionError, ProjectionMethod, ProjectionReport, ProjectionSettings, StencilProjection,
    Timings,
};
pub use stats::{divergence_field, neumann_to_solid, DivergenceStats, SolidRest};
pub use tflip_ops::Method;
