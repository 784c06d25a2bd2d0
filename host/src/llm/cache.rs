//! The agent's response cache: one JSON file per request, `DIR/ab/<hex>.json`, named by
//! the SHA-256 of the exact request body bytes (model, every message with its base64
//! images, the sampling parameters), so any change to what is sent is a new entry and a
//! rerun of the same requests asks the server nothing.
//!
//! An entry holds its key, the model, the texts sent (not the images: they would make the
//! files as large as the frames) and the raw reply, so it can be read and checked by hand.

use super::message::{ChatReply, ChatRequest, RoleText};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// One cache file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResponseEntry {
    /// The hex SHA-256 of the request body; equal to the file's name.
    pub key: String,
    /// The model asked.
    pub model: String,
    /// The texts of the request, in order, with their roles.
    pub prompt: Vec<RoleText>,
    /// The reply, as received.
    pub reply: ChatReply,
}

/// A cache folder.
#[derive(Debug, Clone)]
pub struct ResponseCache {
    dir: PathBuf,
}

/// The key of a request body: its SHA-256, in lowercase hex.
pub fn body_key(body: &[u8]) -> String {
    Sha256::digest(body)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl ResponseCache {
    /// A cache in `dir` (created on the first write).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        ResponseCache { dir: dir.into() }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Where the entry of `key` lives: `DIR/ab/abcd....json`.
    pub fn path(&self, key: &str) -> PathBuf {
        let fan = key.get(..2).unwrap_or(key);
        self.dir.join(fan).join(format!("{key}.json"))
    }

    /// The cached reply of `key`, if any. An unreadable entry, or one whose stored key
    /// differs from its file name, is an error naming the file: ignoring it would ask the
    /// server again and hide the damage.
    pub fn get(&self, key: &str) -> Result<Option<ChatReply>, String> {
        let path = self.path(key);
        match std::fs::metadata(&path) {
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => {
                return Err(format!(
                    "{}: cannot read the cache entry: {e}",
                    path.display()
                ))
            }
        }
        let entry: ResponseEntry = crate::json::read(&path).map_err(|e| e.to_string())?;
        if entry.key != key {
            return Err(format!(
                "{}: the cache entry's key {:?} differs from its file name",
                path.display(),
                entry.key
            ));
        }
        Ok(Some(entry.reply))
    }

    /// Stores the reply to `request` (whose body hashes to `key`), atomically.
    pub fn put(&self, key: &str, request: &ChatRequest, reply: &ChatReply) -> anyhow::Result<()> {
        let entry = ResponseEntry {
            key: key.to_string(),
            model: request.model.clone(),
            prompt: request.texts(),
            reply: reply.clone(),
        };
        crate::atomic::write_json_atomic(&self.path(key), &entry)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::llm::message::{Message, Role};

    #[test]
    fn round_trip_and_damage() {
        let dir = tempfile::tempdir().unwrap();
        let c = ResponseCache::new(dir.path());
        let req = ChatRequest {
            model: "m".into(),
            messages: vec![Message::text(Role::User, "q")],
            temperature: 0.0,
            top_p: None,
            max_tokens: 1,
        };
        let key = body_key(req.to_body().unwrap().as_bytes());
        // Python: hashlib.sha256(b"abc").hexdigest()
        assert_eq!(
            body_key(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(c.get(&key).unwrap(), None);
        let reply = ChatReply {
            content: "a".into(),
            prompt_tokens: Some(2),
            completion_tokens: None,
        };
        c.put(&key, &req, &reply).unwrap();
        assert_eq!(c.get(&key).unwrap(), Some(reply));
        let path = c.path(&key);
        assert!(path.starts_with(dir.path().join(&key[..2])));
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::write(&path, text.replace(&key, &"0".repeat(64))).unwrap();
        let e = c.get(&key).unwrap_err();
        assert!(
            e.contains(&path.display().to_string()) && e.contains("differs"),
            "{e}"
        );
        std::fs::write(&path, "{").unwrap();
        let e = c.get(&key).unwrap_err();
        assert!(e.contains(&path.display().to_string()), "{e}");
    }
}
