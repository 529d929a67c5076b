//! Output formats, one module each: VTK XML files ParaView and meshio read, the `.pvd`
//! time-series index, CSV metrics, run checkpoints — all written so that a file is complete
//! or absent ([`atomic`]). Public functions fail with [`IoError`], which names the file.
pub mod appended;
pub mod atomic;
pub mod checkpoint;
pub mod csv;
mod error;
pub use error::IoError;
pub mod frame;
pub mod pvd;
pub mod vtk;
