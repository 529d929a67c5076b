//! Files that are complete or absent: every output of tflip is written to a temporary name
//! in the destination folder, every write and the final sync are checked, and only then is
//! it renamed over the destination. A failed write removes the temporary file and returns an
//! [`OutputError`] naming the path and the OS error.
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A write that failed: which file, what was being done, the OS error.
#[derive(Debug)]
pub struct OutputError {
    pub path: PathBuf,
    pub action: &'static str,
    pub source: std::io::Error,
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {} failed: {}", self.path.display(), self.action, self.source)
    }
}
impl std::error::Error for OutputError {}

impl From<OutputError> for String {
    fn from(e: OutputError) -> String {
        e.to_string()
    }
}

/// The temporary name used for `path`: hidden, in the same folder (so the rename is atomic),
/// keeping the extension (plotters and vtkio choose the format from it).
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = match name.rsplit_once('.') {
        Some((stem, ext)) => format!(".{stem}.tmp-{}.{ext}", std::process::id()),
        None => format!(".{name}.tmp-{}", std::process::id()),
    };
    path.with_file_name(tmp)
}

fn err<'a>(path: &'a Path, action: &'static str) -> impl FnOnce(std::io::Error) -> OutputError + 'a {
    move |source| OutputError { path: path.to_path_buf(), action, source }
}

/// Write `bytes` to `path` atomically (temporary file, checked write, sync, rename).
pub fn write_atomic(path: &Path, bytes: impl AsRef<[u8]>) -> Result<(), OutputError> {
    let tmp = temp_path(path);
    let res = (|| {
        let mut f = std::fs::File::create(&tmp).map_err(err(path, "create"))?;
        f.write_all(bytes.as_ref()).map_err(err(path, "write"))?;
        f.sync_all().map_err(err(path, "sync"))?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(err(path, "rename"))
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Let `produce` write the file at a temporary path (for writers that only take a path),
/// check that it exists, sync it and rename it to `path`. On any failure the temporary file
/// is removed and nothing is left at `path` that was not there before.
pub fn produce_atomic(path: &Path, produce: impl FnOnce(&Path) -> Result<(), String>) -> Result<(), crate::IoError> {
    let tmp = temp_path(path);
    let res = (|| -> Result<(), crate::IoError> {
        produce(&tmp).map_err(|message| crate::IoError::Encode { path: path.to_path_buf(), message })?;
        let f = std::fs::File::open(&tmp).map_err(err(path, "reopen"))?;
        f.sync_all().map_err(err(path, "sync"))?;
        drop(f);
        std::fs::rename(&tmp, path).map_err(err(path, "rename"))?;
        Ok(())
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// A log that only ever grows by whole records (e.g. `metrics.csv`): lines are buffered and
/// appended by [`AppendLog::commit`], which writes, flushes and syncs them; if that fails, the
/// file is cut back to its last committed length, so it never ends in a partial record.
pub struct AppendLog {
    path: PathBuf,
    file: std::fs::File,
    committed: u64,
    pending: Vec<u8>,
}

impl AppendLog {
    /// Create (truncating) the log and commit `header`.
    pub fn create(path: &Path, header: &str) -> Result<Self, OutputError> {
        let file = std::fs::File::create(path).map_err(err(path, "create"))?;
        let mut log = AppendLog { path: path.to_path_buf(), file, committed: 0, pending: Vec::new() };
        log.push(header);
        log.commit()?;
        Ok(log)
    }
    /// Open an existing log and cut it to `len` bytes (resume from a checkpoint that had
    /// committed `len` bytes).
    pub fn reopen_at(path: &Path, len: u64) -> Result<Self, OutputError> {
        let file = std::fs::OpenOptions::new().write(true).open(path).map_err(err(path, "open"))?;
        let have = file.metadata().map_err(err(path, "stat"))?.len();
        if have < len {
            return Err(OutputError {
                path: path.to_path_buf(),
                action: "resume",
                source: std::io::Error::other(format!("has {have} bytes, the checkpoint needs {len}")),
            });
        }
        file.set_len(len).map_err(err(path, "truncate"))?;
        Ok(AppendLog { path: path.to_path_buf(), file, committed: len, pending: Vec::new() })
    }
    /// Buffer one line (a newline is added).
    pub fn push(&mut self, line: &str) {
        self.pending.extend_from_slice(line.as_bytes());
        self.pending.push(b'\n');
    }
    /// Bytes committed so far.
    pub fn committed(&self) -> u64 {
        self.committed
    }
    /// Append the buffered lines durably, or cut back and fail.
    pub fn commit(&mut self) -> Result<(), OutputError> {
        use std::io::{Seek, SeekFrom};
        if self.pending.is_empty() {
            return Ok(());
        }
        let path = self.path.clone();
        let res = (|| {
            self.file.seek(SeekFrom::Start(self.committed)).map_err(err(&path, "seek"))?;
            self.file.write_all(&self.pending).map_err(err(&path, "write"))?;
            self.file.sync_data().map_err(err(&path, "sync"))
        })();
        match res {
            Ok(()) => {
                self.committed += self.pending.len() as u64;
                self.pending.clear();
                Ok(())
            }
            Err(e) => {
                let _ = self.file.set_len(self.committed);
                Err(e)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temporary() {
        let d = std::env::temp_dir().join(format!("tflip-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("a.txt");
        write_atomic(&p, "one").unwrap();
        write_atomic(&p, "two").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "two");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1, "a temporary file was left behind");
        // A destination in a missing folder fails with the path named, and creates nothing.
        let bad = d.join("missing").join("b.txt");
        let e = write_atomic(&bad, "x").unwrap_err();
        assert!(e.to_string().contains("missing/b.txt"), "{e}");
        let e = produce_atomic(&d.join("c.png"), |_| Err("renderer failed".into())).unwrap_err();
        assert!(matches!(&e, crate::IoError::Encode { message, .. } if message == "renderer failed"), "{e:?}");
        assert!(e.to_string().contains("c.png"), "{e}");
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 1);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn append_log_commits_whole_lines_and_resumes_at_a_length() {
        let d = std::env::temp_dir().join(format!("tflip-log-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let p = d.join("m.csv");
        let mut log = AppendLog::create(&p, "h").unwrap();
        log.push("1");
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "h\n", "uncommitted lines must not be in the file");
        log.commit().unwrap();
        let at = log.committed();
        log.push("2");
        log.commit().unwrap();
        drop(log);
        let mut log = AppendLog::reopen_at(&p, at).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "h\n1\n");
        log.push("3");
        log.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "h\n1\n3\n");
        assert!(AppendLog::reopen_at(&p, 1000).is_err());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
