//! The `.pvd` collection ParaView opens as a time series.
use std::fmt::Write;
use std::path::Path;

/// Datasets by time; `write` rewrites the whole index (cheap, so it is valid after every frame).
#[derive(Default)]
pub struct Pvd {
    entries: Vec<(f64, String)>,
}

impl Pvd {
    pub fn push(&mut self, time: f64, file: impl Into<String>) {
        self.entries.push((time, file.into()));
    }
    pub fn write(&self, path: &Path) -> Result<(), String> {
        let mut s = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n");
        for (t, f) in &self.entries {
            writeln!(s, "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{f}\"/>").unwrap();
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        std::fs::write(path, s).map_err(|e| format!("{}: {e}", path.display()))
    }
}
