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
    std::fs::read(file).map_err(cannot_read(file))
}

/// The error for a file that cannot be opened or read.
fn cannot_read(file: &Path) -> impl Fn(std::io::Error) -> JsonError + Copy + '_ {
    move |e| JsonError {
        file: file.to_path_buf(),
        path: String::new(),
        message: format!("cannot read: {e}"),
    }
}

/// A file's bytes, mapped into memory rather than copied (most of the cost of reading a
/// large file is the copy and the fresh pages it fills); read into memory when the file
/// cannot be mapped (a pipe, a process substitution, a character device).
#[derive(Debug)]
pub enum Mapped {
    /// A regular file, mapped.
    Map(memmap2::Mmap),
    /// Anything else, read to its end.
    Read(Vec<u8>),
}

impl std::ops::Deref for Mapped {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            Mapped::Map(m) => m,
            Mapped::Read(v) => v,
        }
    }
}

/// Maps a file for reading, with the error type of this module. The file must not be
/// changed while mapped (as for any reader, a file rewritten mid-read gives garbage; here
/// it gives it without a copy to hide behind, so tools that write it should rename).
pub fn map_file(file: &Path) -> Result<Mapped, JsonError> {
    let err = cannot_read(file);
    let mut f = std::fs::File::open(file).map_err(err)?;
    let meta = f.metadata().map_err(err)?;
    if !meta.is_file() || meta.len() == 0 {
        // Pipes report length 0 whatever they carry, and an empty file cannot be mapped.
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut f, &mut bytes).map_err(err)?;
        return Ok(Mapped::Read(bytes));
    }
    // SAFETY: the map is read-only and lives as long as `Mapped`; a concurrent writer
    // could change the bytes under us, the documented caveat of file maps.
    let map = unsafe { memmap2::MmapOptions::new().populate().map(&f) }.map_err(err)?;
    Ok(Mapped::Map(map))
}

#[cfg(test)]
mod tests {
    use super::map_file;

    // `/proc/self/fd` names the pipe.
    #[cfg(target_os = "linux")]
    #[test]
    fn maps_files_and_reads_pipes_and_empty_files() {
        let dir = tempfile::tempdir().unwrap();
        let full = dir.path().join("full.json");
        std::fs::write(&full, b"[1, 2]").unwrap();
        assert_eq!(&*map_file(&full).unwrap(), b"[1, 2]");
        let empty = dir.path().join("empty.json");
        std::fs::write(&empty, b"").unwrap();
        assert!(map_file(&empty).unwrap().is_empty());
        // A pipe's metadata says length 0 even while it carries bytes (as with
        // `--pred <(...)`); its contents must still arrive.
        let (reader, mut writer) = std::io::pipe().unwrap();
        let feeder = std::thread::spawn(move || {
            std::io::Write::write_all(&mut writer, &[b'7'; 100_000]).unwrap();
        });
        let path = format!("/proc/self/fd/{}", std::os::fd::AsRawFd::as_raw_fd(&reader));
        let got = map_file(std::path::Path::new(&path)).unwrap();
        feeder.join().unwrap();
        assert_eq!(got.len(), 100_000);
        let missing = dir.path().join("missing.json");
        let e = map_file(&missing).unwrap_err();
        assert!(e.to_string().contains("missing.json"), "{e}");
    }
}
