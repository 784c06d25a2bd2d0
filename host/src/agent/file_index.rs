//! Which image files exist, from one listing per folder. A run whose backend never opens
//! the images still reports the missing ones; a `stat` per image was half of preparing a
//! frame with the `prior` backend (the `agent_speed` bench), where one listing serves a
//! whole scene's folder. Only a listing's yes is taken: a name it lacks (a file made after
//! the listing, a folder that cannot be listed, another letter case on a case-insensitive
//! file system) is asked of the file system itself, and missing files are rare.

use rustc_hash::{FxHashMap, FxHashSet};
use std::ffi::{OsStr, OsString};
use std::path::Path;
use std::sync::Mutex;

/// The regular files of each folder asked about, listed on first use and kept for the
/// index's life (one run). Keyed by the folder's bytes: hashing a `Path` walks its
/// components, which cost more than the look-up itself.
#[derive(Debug, Default)]
pub struct FileIndex {
    folders: Mutex<FxHashMap<OsString, FxHashSet<OsString>>>,
}

impl FileIndex {
    /// An index that has listed nothing yet.
    pub fn new() -> FileIndex {
        FileIndex::default()
    }

    /// Whether `file` is a regular file (or a link to one): in its folder's listing, or
    /// else as the file system says now.
    pub fn is_file(&self, file: &Path) -> bool {
        let listed = match (file.parent(), file.file_name()) {
            // `a.png/` and `a.png/.` also end in the name `a.png`: only a path that is its
            // folder and name is looked up.
            (Some(folder), Some(name)) if is_folder_and_name(file, folder, name) => {
                self.listed(folder, name)
            }
            _ => false,
        };
        listed || file.is_file()
    }

    /// Whether `name` is in `folder`'s listing (listed now if it was not yet).
    fn listed(&self, folder: &Path, name: &OsStr) -> bool {
        // A thread that panicked while holding the lock left the map whole: keep using it.
        let lock = || self.folders.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(names) = lock().get(folder.as_os_str()) {
            return names.contains(name);
        }
        // Listed outside the lock; two threads listing one folder at once keep the first.
        let names = regular_files(folder);
        lock()
            .entry(folder.as_os_str().to_os_string())
            .or_insert(names)
            .contains(name)
    }
}

/// Whether `file` is exactly `folder`, one separator and `name` (the pieces `parent` and
/// `file_name` gave), the same test as `folder.join(name) == file` without building it.
fn is_folder_and_name(file: &Path, folder: &Path, name: &OsStr) -> bool {
    let (file, folder, name) = (
        file.as_os_str().as_encoded_bytes(),
        folder.as_os_str().as_encoded_bytes(),
        name.as_encoded_bytes(),
    );
    if folder.is_empty() {
        return file == name;
    }
    let sep = usize::from(!folder.ends_with(std::path::MAIN_SEPARATOR_STR.as_bytes()));
    file.len() == folder.len() + sep + name.len()
        && file.starts_with(folder)
        && file.ends_with(name)
        && (sep == 0 || file[folder.len()] == std::path::MAIN_SEPARATOR as u8)
}

/// The names of the regular files in `folder` (none when it cannot be read).
fn regular_files(folder: &Path) -> FxHashSet<OsString> {
    let Ok(entries) = std::fs::read_dir(folder) else {
        return FxHashSet::default();
    };
    entries
        .flatten()
        .filter(|e| match e.file_type() {
            Ok(t) if t.is_symlink() => e.path().is_file(),
            Ok(t) => t.is_file(),
            Err(_) => e.path().is_file(),
        })
        .map(|e| e.file_name())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_folders_and_links_are_told_apart() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a.png");
        std::fs::write(&file, b"x").unwrap();
        std::fs::create_dir(dir.path().join("sub.png")).unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink(&file, dir.path().join("link.png")).unwrap();
        let index = FileIndex::new();
        assert!(index.is_file(&file));
        assert!(!index.is_file(&dir.path().join("sub.png")));
        assert!(!index.is_file(&dir.path().join("b.png")));
        assert!(!index.is_file(&dir.path().join("nowhere/a.png")));
        #[cfg(unix)]
        assert!(index.is_file(&dir.path().join("link.png")));
        // Not a file: a path through a file, or one that ends in a separator or a dot.
        let through = format!("{}/", file.display());
        assert!(!index.is_file(Path::new(&through)));
        assert!(!index.is_file(Path::new(&format!("{through}."))));
        // A file made after its folder was listed is still found.
        std::fs::write(dir.path().join("b.png"), b"x").unwrap();
        assert!(index.is_file(&dir.path().join("b.png")));
    }

    proptest::proptest! {
        // Paths over a small alphabet reach every shape: separators doubled, leading or
        // trailing, `.` and `..` components, names with dots.
        #[test]
        fn folder_and_name_test_is_the_join_test(path in "[a./]{0,10}") {
            let file = Path::new(&path);
            if let (Some(folder), Some(name)) = (file.parent(), file.file_name()) {
                proptest::prop_assert_eq!(
                    is_folder_and_name(file, folder, name),
                    folder.join(name).as_os_str() == file.as_os_str()
                );
            }
        }
    }
}
