//! Shared text: a string slice of a buffer that many texts share. The ids, questions and
//! answers of one key frame live in one buffer, so the run's records share them with one
//! reference count per frame. An `Arc<str>` per text puts a reference count in each text's
//! own heap block, so each record's clones (three per QA) touch as many cold cache lines;
//! here they touch one. (Its effect on the `agent_speed` bench is not measured yet.)

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;
use std::ops::{Deref, Range};
use std::sync::Arc;

/// A string slice of a shared buffer: cloning it counts one more user of the buffer.
#[derive(Clone)]
pub struct SharedStr {
    buf: Arc<str>,
    /// Byte offsets of the slice in `buf`, always on character boundaries.
    start: usize,
    end: usize,
}

impl SharedStr {
    /// One buffer holding every part, and one slice of it per part, in order.
    pub fn join<'a, I>(parts: I) -> Vec<SharedStr>
    where
        I: Iterator<Item = &'a str> + Clone,
    {
        let len: usize = parts.clone().map(str::len).sum();
        let mut text = String::with_capacity(len);
        let mut ranges = Vec::new();
        for p in parts {
            let start = text.len();
            text.push_str(p);
            ranges.push(start..text.len());
        }
        let buf: Arc<str> = Arc::from(text);
        ranges
            .into_iter()
            .map(|r| SharedStr::slice(&buf, r))
            .collect()
    }

    /// The part `range` of `buf`: the bounds of whole parts of it, or all of it.
    fn slice(buf: &Arc<str>, range: Range<usize>) -> SharedStr {
        SharedStr {
            buf: buf.clone(),
            start: range.start,
            end: range.end,
        }
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        let range = self.start..self.end;
        debug_assert!(self.buf.get(range.clone()).is_some());
        // SAFETY: the fields are private and set only by `slice`, whose ranges come from
        // `join` (the bounds of whole parts pushed into the buffer) or cover a whole
        // buffer: always in range and on character boundaries. The checked slice would
        // read the text's first and last bytes to test the boundaries: a cache miss per
        // text where the runner only passes texts on (a third of gathering a wave's
        // queries, measured with the `agent_speed` bench).
        unsafe { self.buf.get_unchecked(range) }
    }
}

impl Deref for SharedStr {
    type Target = str;

    fn deref(&self) -> &str {
        self.as_str()
    }
}

impl AsRef<str> for SharedStr {
    fn as_ref(&self) -> &str {
        self.as_str()
    }
}

impl std::borrow::Borrow<str> for SharedStr {
    fn borrow(&self) -> &str {
        self.as_str()
    }
}

impl From<&str> for SharedStr {
    fn from(s: &str) -> SharedStr {
        SharedStr::from(s.to_string())
    }
}

impl From<String> for SharedStr {
    fn from(s: String) -> SharedStr {
        let buf: Arc<str> = Arc::from(s);
        SharedStr::slice(&buf, 0..buf.len())
    }
}

impl PartialEq for SharedStr {
    fn eq(&self, other: &SharedStr) -> bool {
        self.as_str() == other.as_str()
    }
}

impl Eq for SharedStr {}

impl PartialEq<str> for SharedStr {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<&str> for SharedStr {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl std::hash::Hash for SharedStr {
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        self.as_str().hash(h)
    }
}

impl fmt::Debug for SharedStr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl fmt::Display for SharedStr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for SharedStr {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for SharedStr {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<SharedStr, D::Error> {
        String::deserialize(d).map(SharedStr::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joined_parts_read_back_and_share_one_buffer() {
        let parts = [
            "scene_frame_0",
            "Is the ego vehicle at a junction?",
            "",
            "naïve",
        ];
        let texts = SharedStr::join(parts.iter().copied());
        assert_eq!(texts.len(), 4);
        for (t, p) in texts.iter().zip(parts) {
            assert_eq!(t.as_str(), p);
        }
        assert!(texts.iter().all(|t| Arc::ptr_eq(&t.buf, &texts[0].buf)));
        assert_eq!(Arc::strong_count(&texts[0].buf), 4);
        let json = serde_json::to_string(&texts[3]).unwrap();
        assert_eq!(json, "\"naïve\"");
        let back: SharedStr = serde_json::from_str(&json).unwrap();
        assert_eq!(back, texts[3]);
        assert_eq!(format!("{:?}", texts[1]), format!("{:?}", parts[1]));
    }
}
