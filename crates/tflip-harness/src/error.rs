//! The error of the harness's public functions: the typed errors of the crates below it kept
//! as sources, and the harness's own refusals as messages.
use std::fmt;

#[derive(Debug)]
pub enum HarnessError {
    /// A scene file was refused.
    Scene(tflip_scene::SceneError),
    /// A step failed (a solve, a non-finite value).
    Sim(tflip_sim::SimError),
    /// Reading or writing a file failed (the error names the file).
    Io(tflip_io::IoError),
    /// The harness's own refusal: bad arguments, inputs that do not fit together, a picture
    /// that could not be drawn.
    Invalid(String),
}

impl fmt::Display for HarnessError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            HarnessError::Scene(e) => e.fmt(f),
            HarnessError::Sim(e) => e.fmt(f),
            HarnessError::Io(e) => e.fmt(f),
            HarnessError::Invalid(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for HarnessError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            HarnessError::Scene(e) => Some(e),
            HarnessError::Sim(e) => Some(e),
            HarnessError::Io(e) => Some(e),
            HarnessError::Invalid(_) => None,
        }
    }
}

impl From<tflip_scene::SceneError> for HarnessError {
    fn from(e: tflip_scene::SceneError) -> Self {
        HarnessError::Scene(e)
    }
}
impl From<tflip_sim::SimError> for HarnessError {
    fn from(e: tflip_sim::SimError) -> Self {
        HarnessError::Sim(e)
    }
}
impl From<tflip_io::IoError> for HarnessError {
    fn from(e: tflip_io::IoError) -> Self {
        HarnessError::Io(e)
    }
}
impl From<tflip_io::atomic::OutputError> for HarnessError {
    fn from(e: tflip_io::atomic::OutputError) -> Self {
        HarnessError::Io(e.into())
    }
}
impl From<String> for HarnessError {
    fn from(m: String) -> Self {
        HarnessError::Invalid(m)
    }
}
impl From<&str> for HarnessError {
    fn from(m: &str) -> Self {
        HarnessError::Invalid(m.to_string())
    }
}

/// For the command line, whose errors are messages.
impl From<HarnessError> for String {
    fn from(e: HarnessError) -> String {
        e.to_string()
    }
}
