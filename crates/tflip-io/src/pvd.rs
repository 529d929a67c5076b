//! The `.pvd` collection ParaView opens as a time series.
use crate::atomic::{write_atomic, OutputError};
use std::fmt::Write;
use std::path::Path;

/// Datasets by time; `write` rewrites the whole index atomically (cheap, so it is valid
/// after every frame and lists only files already in place).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pvd {
    pub entries: Vec<(f64, String)>,
}

impl Pvd {
    pub fn push(&mut self, time: f64, file: impl Into<String>) {
        self.entries.push((time, file.into()));
    }
    pub fn to_xml(&self) -> String {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, f) in &self.entries {
            let _ = writeln!(s, "    <DataSet timestep=\"{t}\" group=\"\" part=\"0\" file=\"{f}\"/>");
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        s
    }
    pub fn write(&self, path: &Path) -> Result<(), OutputError> {
        write_atomic(path, self.to_xml())
    }
}
