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
        key: e.span().map(|s| key_at(text, s.start)).unwrap_or_default(),
        message: e.to_string().trim_end().replace('\n', " "),
    })?;
    raw.validate(file)
}

/// The dotted key of the TOML line holding byte `at`, for errors of the parser and of the
/// typed fields: `section.key`, `array[i].key` in the i-th `[[array]]` table (the spelling
/// of the validation's keys), or the table alone for an error reported at its header.
fn key_at(text: &str, at: usize) -> String {
    let at = at.min(text.len());
    let line_start = text[..at].rfind('\n').map_or(0, |i| i + 1);
    let raw_line = text[line_start..].lines().next().unwrap_or("");
    let line = raw_line.trim();
    // The table the line belongs to: the last header at or before it.
    let upto = &text[..line_start + raw_line.len()];
    let header = upto.lines().rev().map(str::trim).find(|l| l.starts_with('['));
    let table = header.map(|h| {
        let name = h.trim_matches(|c| c == '[' || c == ']').trim();
        if h.starts_with("[[") {
            let i = upto.lines().filter(|l| l.trim() == h).count().saturating_sub(1);
            format!("{name}[{i}]")
        } else {
            name.to_string()
        }
    });
    let key = line.split_once('=').map(|(k, _)| k.trim().trim_matches('"')).filter(|k| !k.is_empty() && !line.starts_with('['));
    match (table, key) {
        (Some(t), Some(k)) => format!("{t}.{k}"),
        (None, Some(k)) => k.to_string(),
        (Some(t), None) => t,
        (None, None) => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A value of the wrong kind is refused with the key it sits under and the spellings
    /// allowed; the spellings are the ones `FromStr` takes (one for TOML and the CLI).
    #[test]
    fn typed_fields_name_their_key_and_the_expected_spellings() {
        let base = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/scenes/discontinuous_small.toml")).unwrap();
        assert!(parse(&base, "s.toml").is_ok());
        let method = base.lines().find(|l| l.trim_start().starts_with("method")).unwrap();
        let e = parse(&base.replace(method, "method = \"fast\""), "s.toml").unwrap_err();
        assert_eq!(e.key, "projection.method", "{e}");
        assert!(e.message.contains("unknown projection method 'fast'") && e.message.contains("face-edge"), "{e}");
        let e = parse(&base.replace(method, &format!("{method}\nsolver = \"gmres\"")), "s.toml").unwrap_err();
        assert_eq!(e.key, "projection.solver", "{e}");
        assert!(e.message.contains("unknown solver 'gmres'"), "{e}");
        for m in ["face-edge", "faces-only", "face", "face-literal", "isotropic"] {
            let s = parse(&base.replace(method, &format!("method = \"{m}\"")), "s.toml").unwrap();
            assert_eq!(s.projection.method, m.parse().unwrap());
        }
    }

    #[test]
    fn keys_of_lines() {
        let t = "name = 1\n[grid]\nsize = [1]\n\n[[tensors]]\nkind = \"box\"\n  [[tensors]]\nkind = \"layer\"\naxis = \"w\"\n";
        assert_eq!(key_at(t, 2), "name");
        assert_eq!(key_at(t, t.find("size").unwrap() + 8), "grid.size");
        assert_eq!(key_at(t, t.find("\"w\"").unwrap()), "tensors[1].axis");
        assert_eq!(key_at(t, t.find("\"box\"").unwrap()), "tensors[0].kind");
        assert_eq!(key_at(t, t.find("[grid]").unwrap() + 1), "grid");
        assert_eq!(key_at(t, t.rfind("[[tensors]]").unwrap()), "tensors[1]");
    }
}
