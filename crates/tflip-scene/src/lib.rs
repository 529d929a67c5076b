//! Scenes: TOML files deserialized with `deny_unknown_fields` into [`SceneFile`], validated
//! into a [`Scene`] before anything runs, and built into a simulation state and the
//! pipeline of the stages the scene enables.
//!
//! Errors name the file, the key and what was expected ([`SceneError`]).
mod build;
mod config;
mod fields;

pub use build::{build, build_with_solver, Simulation};
pub use config::*;
pub use fields::build_tensor_field;

use std::fmt;
use std::path::Path;

/// A scene that failed to load: the file, the key path, what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    pub file: String,
    pub key: String,
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}: `{}`: {}", self.file, self.key, self.message)
        }
    }
}
impl std::error::Error for SceneError {}

/// Read, parse and validate a scene file.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| SceneError { file: file.clone(), key: String::new(), message: e.to_string() })?;
    parse(&text, &file)
}

/// Parse and validate scene text (`file` names it in errors).
pub fn parse(text: &str, file: &str) -> Result<Scene, SceneError> {
    let raw: SceneFile = toml::from_str(text).map_err(|e| SceneError {
        file: file.to_string(),
        key: String::new(),
        message: e.to_string().trim_end().replace('\n', " "),
    })?;
    raw.validate(file)
}
