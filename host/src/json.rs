//! Reading JSON with errors that name the file, the JSON path and the position.

use serde::de::{Deserialize, DeserializeOwned};
use std::fmt;
use std::path::{Path, PathBuf};

/// A JSON file that could not be read or did not match its schema.
#[derive(Debug)]
pub struct JsonError {
    /// The file.
    pub file: PathBuf,
    /// JSON path of the offending value (`trajectories[2].plan`), empty at the top.
    pub path: String,
    /// What went wrong, with line and column when known.
    pub message: String,
}

impl fmt::Display for JsonError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() || self.path == "." {
            write!(f, "{}: {}", self.file.display(), self.message)
        } else {
            write!(
                f,
                "{}: at `{}`: {}",
                self.file.display(),
                self.path,
                self.message
            )
        }
    }
}

impl std::error::Error for JsonError {}

/// Parses `bytes` as `T`, reporting the JSON path of the first mismatch.
pub fn from_slice<T: DeserializeOwned>(file: &Path, bytes: &[u8]) -> Result<T, JsonError> {
    from_slice_borrowed(file, bytes)
}

/// Parses `bytes` as `T`, which may borrow strings from `bytes` (zero-copy), reporting
/// the JSON path of the first mismatch.
pub fn from_slice_borrowed<'a, T: Deserialize<'a>>(
    file: &Path,
    bytes: &'a [u8],
) -> Result<T, JsonError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(JsonError {
            file: file.to_path_buf(),
            path: String::new(),
            message: "the file is empty (expected JSON)".into(),
        });
    }
    // Tracking the path costs time on every value: parse without it, and only when that
    // fails parse again to name the path of the error.
    if let Ok(v) = serde_json::from_slice(bytes) {
        return Ok(v);
    }
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).map_err(|e| JsonError {
        file: file.to_path_buf(),
        path: e.path().to_string(),
        message: e.inner().to_string(),
    })
}

/// Reads and parses a JSON file.
pub fn read<T: DeserializeOwned>(file: &Path) -> Result<T, JsonError> {
    from_slice(file, &read_bytes(file)?)
}

/// Reads a file's bytes, with the error type of this module.
pub fn read_bytes(file: &Path) -> Result<Vec<u8>, JsonError> {
    std::fs::read(file).map_err(|e| JsonError {
        file: file.to_path_buf(),
        path: String::new(),
        message: format!("cannot read: {e}"),
    })
}
