//! The judge's on-disk cache: one small JSON file per (model, system message, user
//! message), named by the SHA-256 of `model NUL system NUL user`, holding the three keys
//! and the reply. A rerun with the same judge costs nothing, and fixed scores can be
//! injected by writing entries (the conformance script does so for the reference too).

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// A cache entry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CacheEntry {
    /// The model asked.
    pub model: String,
    /// The system message.
    pub system: String,
    /// The user message.
    pub user: String,
    /// The model's reply, as received.
    pub reply: String,
}

/// A cache folder.
#[derive(Debug, Clone)]
pub struct JudgeCache {
    dir: PathBuf,
}

/// The hex SHA-256 key of a request.
pub fn cache_key(model: &str, system: &str, user: &str) -> String {
    let mut h = Sha256::new();
    h.update(model.as_bytes());
    h.update([0u8]);
    h.update(system.as_bytes());
    h.update([0u8]);
    h.update(user.as_bytes());
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

impl JudgeCache {
    /// A cache in `dir` (created on first write).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        JudgeCache { dir: dir.into() }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where the entry of a request lives: `DIR/ab/abcd....json`.
    pub fn path(&self, model: &str, system: &str, user: &str) -> PathBuf {
        let key = cache_key(model, system, user);
        self.dir.join(&key[..2]).join(format!("{key}.json"))
    }

    /// The cached reply, if any. An unreadable entry, or one whose keys differ from the
    /// request, is an error (it would otherwise be silently ignored).
    pub fn get(&self, model: &str, system: &str, user: &str) -> Result<Option<String>, String> {
        let path = self.path(model, system, user);
        if !path.exists() {
            return Ok(None);
        }
        let e: CacheEntry = crate::json::read(&path).map_err(|e| e.to_string())?;
        if e.model != model || e.system != system || e.user != user {
            return Err(format!(
                "{}: cache entry is for another request",
                path.display()
            ));
        }
        Ok(Some(e.reply))
    }

    /// Stores a reply (atomically).
    pub fn put(&self, model: &str, system: &str, user: &str, reply: &str) -> anyhow::Result<()> {
        let entry = CacheEntry {
            model: model.into(),
            system: system.into(),
            user: user.into(),
            reply: reply.into(),
        };
        crate::atomic::write_json_atomic(&self.path(model, system, user), &entry)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_key_check() {
        let dir = tempfile::tempdir().unwrap();
        let c = JudgeCache::new(dir.path());
        assert_eq!(c.get("m", "s", "u").unwrap(), None);
        c.put("m", "s", "u", "62").unwrap();
        assert_eq!(c.get("m", "s", "u").unwrap().as_deref(), Some("62"));
        assert_eq!(c.get("other", "s", "u").unwrap(), None);
        // The key of a known request: Python `hashlib.sha256(b"m\0s\0u").hexdigest()`.
        assert_eq!(
            cache_key("m", "s", "u"),
            "291182764658a2d8e1faf8ceb429882f515a4eeb8b3966f920d972df2f654bdf"
        );
        // A tampered entry is reported.
        let p = c.path("m", "s", "u");
        std::fs::write(&p, r#"{"model":"x","system":"s","user":"u","reply":"1"}"#).unwrap();
        assert!(c.get("m", "s", "u").is_err());
    }
}
