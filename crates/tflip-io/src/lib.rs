//! Output formats, one module each: VTK XML files ParaView and meshio read, the `.pvd`
//! time-series index, and CSV metrics.
pub mod csv;
pub mod frame;
pub mod pvd;
pub mod vtk;
