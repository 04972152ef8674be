//! Scene errors: the file, the key path, the line where known, and the reason. A module of its
//! own: the scene reader and the application's phases (`skill`), which the scene reader builds,
//! both report them, and neither need import the other for it.

use std::fmt;
use std::path::PathBuf;

/// A scene that cannot be used.
#[derive(Debug)]
pub struct SceneError {
    /// The scene file.
    pub file: PathBuf,
    /// The key path, e.g. `levels[2].tasks[0].lower` (empty for whole-file problems).
    pub key: String,
    /// The 1-based line, where the TOML parser gives one.
    pub line: Option<usize>,
    /// What is wrong.
    pub reason: String,
}

impl SceneError {
    pub(crate) fn new(
        file: &std::path::Path,
        key: impl Into<String>,
        reason: impl Into<String>,
    ) -> SceneError {
        SceneError {
            file: file.to_path_buf(),
            key: key.into(),
            line: None,
            reason: reason.into(),
        }
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if !self.key.is_empty() {
            write!(f, ": {}", self.key)?;
        }
        write!(f, ": {}", self.reason)
    }
}

impl std::error::Error for SceneError {}
