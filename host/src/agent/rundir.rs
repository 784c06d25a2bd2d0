//! The run folder: `run.json` (the run's settings), `frames.jsonl` (one [`FrameRecord`] per
//! line, appended and flushed after every chunk), and the outputs written once every frame
//! is answered ([`super::outputs`]).
//!
//! A run is resumable: opening a folder that holds a run with the same settings keeps its
//! complete frames and answers only the rest (frames whose record is incomplete are asked
//! again, and the later record replaces the earlier). A last line cut short by a crash is
//! dropped; any other unreadable line is an error naming the line.

use super::prompt::ContextMode;
use super::record::FrameRecord;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

/// The format name of `run.json`.
pub const FORMAT: &str = "drivelm-run";
/// Its version.
pub const VERSION: u32 = 1;
/// The records file.
pub const FRAMES: &str = "frames.jsonl";
/// The settings file.
pub const CONFIG: &str = "run.json";

/// The settings a run's records depend on; a resumed run must have the same.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunConfig {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The data file.
    pub data: String,
    /// The backend (its name).
    pub backend: String,
    /// The context mode.
    pub context: ContextMode,
    /// The question selection.
    pub questions: String,
    /// The motion container, if M runs.
    pub container: Option<String>,
    /// The system message sent to chat backends.
    pub system: Option<String>,
    /// How image paths are resolved.
    pub images: String,
    /// Whether every question had the ego-state pair (absent in runs without it).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub ego_state: bool,
    /// The limit of the behaviour question's context (absent without one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub behavior_context: Option<crate::agent::prompt::QuestionWise>,
}

/// An open run folder.
pub struct RunDir {
    path: PathBuf,
    frames: File,
}

/// The frames recorded so far: the last record of each frame id, in the order the frames
/// first appear in the file.
pub type Recorded = indexmap::IndexMap<String, FrameRecord>;

impl RunDir {
    /// Opens (creating or resuming) the run in `path` for `config`; returns it and the
    /// records already there.
    pub fn open(path: &Path, config: &RunConfig) -> Result<(RunDir, Recorded)> {
        std::fs::create_dir_all(path)
            .with_context(|| format!("{}: cannot create the run folder", path.display()))?;
        let config_path = path.join(CONFIG);
        let recorded = if config_path.exists() {
            let old: RunConfig = crate::json::read(&config_path)?;
            if old != *config {
                bail!(
                    "{}: this folder holds a run with other settings ({}); pass another --out \
                     or delete the folder",
                    path.display(),
                    differences(&old, config)
                );
            }
            let records = read_records(&path.join(FRAMES))?;
            drop_torn_tail(&path.join(FRAMES))?;
            records
        } else {
            if path.join(FRAMES).exists() {
                bail!(
                    "{}: has {FRAMES} but no {CONFIG}; not a run folder this version wrote",
                    path.display()
                );
            }
            crate::atomic::write_json_atomic(&config_path, config)?;
            Recorded::new()
        };
        let frames = OpenOptions::new()
            .create(true)
            .append(true)
            .open(path.join(FRAMES))
            .with_context(|| format!("{}: cannot open", path.join(FRAMES).display()))?;
        Ok((
            RunDir {
                path: path.to_path_buf(),
                frames,
            },
            recorded,
        ))
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Appends records and makes them durable.
    pub fn append(&mut self, records: &[FrameRecord]) -> Result<()> {
        let mut buf = Vec::with_capacity(records.len() * 4096);
        for r in records {
            serde_json::to_writer(&mut buf, r)?;
            buf.push(b'\n');
        }
        let file = self.path.join(FRAMES);
        self.frames
            .write_all(&buf)
            .and_then(|()| self.frames.sync_data())
            .with_context(|| format!("{}: cannot append", file.display()))
    }

    /// Rewrites `frames.jsonl` atomically with exactly `records` (one per frame, in data
    /// order), dropping the records later ones replaced.
    pub fn compact(&mut self, records: &[&FrameRecord]) -> Result<()> {
        let file = self.path.join(FRAMES);
        crate::atomic::write_atomic(&file, |w| {
            for r in records {
                serde_json::to_writer(&mut *w, r)?;
                w.write_all(b"\n")?;
            }
            Ok(())
        })?;
        self.frames = OpenOptions::new()
            .append(true)
            .open(&file)
            .with_context(|| format!("{}: cannot open", file.display()))?;
        Ok(())
    }
}

fn differences(old: &RunConfig, new: &RunConfig) -> String {
    let (a, b) = (
        serde_json::to_value(old).unwrap_or_default(),
        serde_json::to_value(new).unwrap_or_default(),
    );
    let mut out = Vec::new();
    if let (Some(a), Some(b)) = (a.as_object(), b.as_object()) {
        let null = serde_json::Value::Null;
        // Settings left out when off appear on one side only.
        let keys = a.keys().chain(b.keys().filter(|k| !a.contains_key(*k)));
        for k in keys {
            let (there, now) = (a.get(k).unwrap_or(&null), b.get(k).unwrap_or(&null));
            if there != now {
                out.push(format!("{k}: {there} there, {now} now"));
            }
        }
    }
    out.join("; ")
}

/// Cuts a records file back to its last complete line, so that appending after a crash
/// does not glue a new record to a torn one.
fn drop_torn_tail(path: &Path) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let keep = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    if keep < bytes.len() {
        let f = OpenOptions::new()
            .write(true)
            .open(path)
            .with_context(|| format!("{}: cannot open", path.display()))?;
        f.set_len(keep as u64)
            .and_then(|()| f.sync_data())
            .with_context(|| format!("{}: cannot truncate", path.display()))?;
    }
    Ok(())
}

/// Reads a records file: the last record of each frame.
pub fn read_records(path: &Path) -> Result<Recorded> {
    let mut out = Recorded::new();
    if !path.exists() {
        return Ok(out);
    }
    let file = File::open(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = BufReader::new(file).split(b'\n').enumerate().peekable();
    while let Some((n, line)) = lines.next() {
        let line = line.with_context(|| format!("{}: cannot read", path.display()))?;
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        match serde_json::from_slice::<FrameRecord>(&line) {
            Ok(r) => {
                out.insert(r.id(), r);
            }
            // The last line, cut short by a crash: its frame is asked again.
            Err(e) if lines.peek().is_none() && e.is_eof() => {
                eprintln!(
                    "warning: {}: line {} is incomplete (an interrupted write); its frame is asked again",
                    path.display(),
                    n + 1
                );
            }
            Err(e) => bail!("{}: line {}: {e}", path.display(), n + 1),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differences_name_settings_that_are_left_out_when_off() {
        let old = RunConfig {
            format: FORMAT.into(),
            version: VERSION,
            data: "val.json".into(),
            backend: "prior".into(),
            context: ContextMode::Graph,
            questions: "all".into(),
            container: None,
            system: None,
            images: "root .".into(),
            ego_state: false,
            behavior_context: None,
        };
        let new = RunConfig {
            ego_state: true,
            ..old.clone()
        };
        assert_eq!(differences(&old, &old), "");
        assert_eq!(differences(&old, &new), "ego_state: null there, true now");
        assert_eq!(differences(&new, &old), "ego_state: true there, null now");
    }
}
