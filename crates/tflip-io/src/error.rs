//! The error of tflip-io's public functions: every variant names the file.
use crate::atomic::OutputError;
use std::fmt;
use std::path::{Path, PathBuf};

#[derive(Debug)]
pub enum IoError {
    /// A write failed (the path, what was being done, the OS error).
    Output(OutputError),
    /// A file could not be read.
    Read { path: PathBuf, source: std::io::Error },
    /// A file holds something other than what tflip writes there (cut, damaged, another
    /// format, another scene's checkpoint): what is wrong.
    Content { path: PathBuf, message: String },
    /// Serialising a file's content failed before anything was written.
    Encode { path: PathBuf, message: String },
}

impl IoError {
    pub fn content(path: &Path, message: impl Into<String>) -> IoError {
        IoError::Content { path: path.to_path_buf(), message: message.into() }
    }
    pub fn read(path: &Path) -> impl FnOnce(std::io::Error) -> IoError + '_ {
        move |source| IoError::Read { path: path.to_path_buf(), source }
    }
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            IoError::Output(e) => &e.path,
            IoError::Read { path, .. } | IoError::Content { path, .. } | IoError::Encode { path, .. } => path,
        }
    }
}

impl fmt::Display for IoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            IoError::Output(e) => e.fmt(f),
            IoError::Read { path, source } => write!(f, "{}: {source}", path.display()),
            IoError::Content { path, message } | IoError::Encode { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}

impl std::error::Error for IoError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            IoError::Output(e) => Some(e),
            IoError::Read { source, .. } => Some(source),
            IoError::Content { .. } | IoError::Encode { .. } => None,
        }
    }
}

impl From<OutputError> for IoError {
    fn from(e: OutputError) -> IoError {
        IoError::Output(e)
    }
}

/// For the command line and the harness, whose errors are messages.
impl From<IoError> for String {
    fn from(e: IoError) -> String {
        e.to_string()
    }
}
