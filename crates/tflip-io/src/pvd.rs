//! The `.pvd` collection ParaView opens as a time series.
use crate::atomic::{write_atomic, OutputError};
use crate::IoError;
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
    /// Parse an index written by [`Pvd::to_xml`] (one `DataSet` element per line).
    pub fn parse(text: &str) -> Result<Pvd, String> {
        let attr = |line: &str, name: &str| -> Option<String> {
            let start = line.find(&format!(" {name}=\""))? + name.len() + 3;
            let len = line[start..].find('"')?;
            Some(line[start..start + len].to_string())
        };
        let mut p = Pvd::default();
        for (n, line) in text.lines().enumerate().filter(|(_, l)| l.contains("<DataSet ")) {
            let bad = |what: &str| format!("line {}: {what}", n + 1);
            let t = attr(line, "timestep").ok_or_else(|| bad("no timestep"))?;
            let t: f64 = t.parse().map_err(|_| bad(&format!("timestep '{t}' is not a number")))?;
            p.push(t, attr(line, "file").ok_or_else(|| bad("no file"))?);
        }
        Ok(p)
    }
    /// Read and parse an index file.
    pub fn read(path: &Path) -> Result<Pvd, IoError> {
        let text = std::fs::read_to_string(path).map_err(IoError::read(path))?;
        Pvd::parse(&text).map_err(|e| IoError::content(path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_index_parses_back() {
        let mut p = Pvd::default();
        p.push(0.0, "particles_00000.vtu");
        p.push(1.0 / 30.0, "particles_00001.vtu");
        p.push(12.5, "particles_00375.vtu");
        assert_eq!(Pvd::parse(&p.to_xml()).unwrap(), p);
        let bad = p.to_xml().replace("timestep=\"12.5\"", "timestep=\"x\"");
        assert!(Pvd::parse(&bad).unwrap_err().contains("timestep 'x' is not a number"));
    }
}
