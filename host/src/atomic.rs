//! Output files appear whole or not at all: data is written to a temporary file in the
//! destination's folder and renamed over the destination only after a successful flush.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::Path;

/// Writes `path` atomically with `fill`, which receives a buffered writer. On any error the
/// temporary file is removed and `path` is left as it was.
pub fn write_atomic<F>(path: &Path, fill: F) -> anyhow::Result<()>
where
    F: FnOnce(&mut BufWriter<&mut fs::File>) -> anyhow::Result<()>,
{
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("{}: cannot create folder: {e}", dir.display()))?;
    let mut builder = tempfile::Builder::new();
    builder.prefix(".drivelm-").suffix(".tmp");
    // A temporary file is private (0600) by default; the output is an ordinary file, so it
    // gets the usual 0644 (the umask still applies at creation).
    #[cfg(unix)]
    builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644));
    let mut tmp = builder
        .tempfile_in(dir)
        .map_err(|e| anyhow::anyhow!("{}: cannot create a temporary file: {e}", dir.display()))?;
    {
        let mut w = BufWriter::new(tmp.as_file_mut());
        fill(&mut w).map_err(|e| e.context(format!("writing {}", path.display())))?;
        w.flush()
            .map_err(|e| anyhow::anyhow!("{}: write failed: {e}", path.display()))?;
    }
    tmp.as_file()
        .sync_all()
        .map_err(|e| anyhow::anyhow!("{}: sync failed: {e}", path.display()))?;
    tmp.persist(path)
        .map_err(|e| anyhow::anyhow!("{}: cannot replace: {}", path.display(), e.error))?;
    Ok(())
}

/// Writes `value` as pretty JSON (4-space indent, as the DriveLM release files are) to
/// `path`, atomically.
pub fn write_json_atomic<T: serde::Serialize>(path: &Path, value: &T) -> anyhow::Result<()> {
    write_atomic(path, |w| {
        let fmt = serde_json::ser::PrettyFormatter::with_indent(b"    ");
        let mut ser = serde_json::Serializer::with_formatter(&mut *w, fmt);
        value.serialize(&mut ser)?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failure_leaves_the_old_file_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.json");
        fs::write(&path, "old").unwrap();
        let err = write_atomic(&path, |w| {
            w.write_all(b"half")?;
            anyhow::bail!("boom")
        });
        assert!(err.is_err());
        assert_eq!(fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(
            fs::read_dir(dir.path()).unwrap().count(),
            1,
            "temporary removed"
        );
        write_json_atomic(&path, &serde_json::json!({"a": [1]})).unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = fs::metadata(&path).unwrap().permissions().mode() & 0o777;
            // The process umask (Linux reports it in /proc), which creation applies.
            let umask = fs::read_to_string("/proc/self/status")
                .ok()
                .and_then(|s| {
                    let line = s.lines().find(|l| l.starts_with("Umask:"))?;
                    u32::from_str_radix(line[6..].trim(), 8).ok()
                })
                .unwrap_or(0o022);
            assert_eq!(mode, 0o644 & !umask, "mode {mode:o}, umask {umask:o}");
        }
        assert_eq!(
            fs::read_to_string(&path).unwrap(),
            "{\n    \"a\": [\n        1\n    ]\n}"
        );
    }
}
