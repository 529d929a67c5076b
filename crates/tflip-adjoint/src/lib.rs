//! The projection as an explicit linear map, and its exact derivatives by the adjoint method.
//!
//! For a fixed tensor field and cell classes the projection of a consistent method is
//! `u' = N u − G p̃`, `A p̃ = −D N u`, `A = −D G` (N zeroes Neumann components, G is the
//! T-gradient on free components, D the divergence on fluid cells; all three are built here
//! from the same `tflip-ops` definitions the projection uses, and `A` is checked against the
//! assembled matrix). For a scalar loss `L(u', p)` with `ḡ = ∂L/∂u'`, `p̄ = ∂L/∂p`:
//!
//! * one adjoint solve `Aᵀ λ = Gᵀ ḡ − (ρ/Δt) p̄`;
//! * `∂L/∂u = N (ḡ + Dᵀ λ)`;
//! * with `w = ḡ + Dᵀ λ`, `∂L/∂T_cell[c][d] = −Σ_{free (m, c), cell ∈ m} w_(m,c) (∂_d p̃)_m / n_m`
//!   (`n_m` incident cells, `∂_d p̃` the untensored gradient at point m), since
//!   `T_m = mean of the incident tensors`. Solid cells carry T = I and get no gradient.
//!
//! The face method (chapter 3) is linear in `u` too but its matrix is the Φ-mapped mask, not
//! `−D G`: its tensor gradient is `−ḡ·dG p̃ + λᵀ dA p̃` with `dA` from the mask, which is
//! linear in the six neighbours' tensors.
pub mod design;
mod linearized;

pub use linearized::{flatten, Gradients, Linearized};
