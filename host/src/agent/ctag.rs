//! c-tags: DriveLM's references to an object of the key frame, `<cN,CAMERA,x,y>` (object
//! number, camera, pixel centre of its box in that camera; issues #153 and #157 of the
//! DriveLM repository). QAs that name the same c-tag are about the same object, which is
//! what the graph's object-level edges join.

/// A c-tag found in a text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CTag<'a> {
    /// The whole tag, `<c1,CAM_FRONT,86.0,131.0>`.
    pub text: &'a str,
    /// Byte offset of its `<`.
    pub offset: usize,
}

/// Something that starts like a c-tag (`<c` and a digit) but is not one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("malformed c-tag at byte {offset}: `{snippet}` (expected <cN,CAMERA,x,y>)")]
pub struct MalformedCTag {
    /// Byte offset of its `<`.
    pub offset: usize,
    /// The text from there to the next `>` (at most 40 bytes).
    pub snippet: String,
}

/// The length of the c-tag at the start of `b`, if one is there. The grammar is
/// `<c` digits `,` camera `,` number `,` number `>`, with a camera `[A-Z][A-Z0-9_]*` and a
/// number `-?[0-9]+(\.[0-9]+)?`. Scanned by hand rather than by a regex: the graph and the
/// prior read every question's tags, and an anchored regex search per tag cost more than
/// the rest of the graph.
fn tag_len(b: &[u8]) -> Option<usize> {
    fn digits(b: &[u8], at: usize) -> usize {
        b[at.min(b.len())..]
            .iter()
            .take_while(|c| c.is_ascii_digit())
            .count()
    }
    fn number(b: &[u8], mut at: usize) -> Option<usize> {
        if b.get(at) == Some(&b'-') {
            at += 1;
        }
        let n = digits(b, at);
        if n == 0 {
            return None;
        }
        at += n;
        if b.get(at) == Some(&b'.') {
            let f = digits(b, at + 1);
            if f > 0 {
                at += 1 + f;
            }
        }
        Some(at)
    }
    let expect = |at: usize, c: u8| (b.get(at) == Some(&c)).then_some(at + 1);
    let mut at = expect(expect(0, b'<')?, b'c')?;
    let n = digits(b, at);
    if n == 0 {
        return None;
    }
    at = expect(at + n, b',')?;
    if !b.get(at).is_some_and(u8::is_ascii_uppercase) {
        return None;
    }
    at += 1 + b[at + 1..]
        .iter()
        .take_while(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || **c == b'_')
        .count();
    at = expect(at, b',')?;
    at = expect(number(b, at)?, b',')?;
    expect(number(b, at)?, b'>')
}

/// Longest snippet a malformed-tag error quotes.
const SNIPPET_BYTES: usize = 40;

/// Every c-tag of `text` in order, or the first malformed one.
pub fn find(text: &str) -> Result<Vec<CTag<'_>>, MalformedCTag> {
    scan(text).collect()
}

/// The c-tags of `text` in order, without collecting them (the graph reads every
/// question's tags, and a list per question was a good part of its time); after a
/// malformed tag the scan ends with its error.
pub fn scan(text: &str) -> Tags<'_> {
    Tags { text, from: 0 }
}

/// The iterator of [`scan`].
#[derive(Debug, Clone)]
pub struct Tags<'a> {
    text: &'a str,
    /// Where the search goes on; past the end once an error was given.
    from: usize,
}

impl<'a> Iterator for Tags<'a> {
    type Item = Result<CTag<'a>, MalformedCTag>;

    fn next(&mut self) -> Option<Self::Item> {
        let text = self.text;
        let bytes = text.as_bytes();
        // A byte search for `<`, then a look at what follows: most questions hold no `<`
        // at all, and a substring finder costs more to set up than such a short text
        // takes to scan.
        while let Some(k) = memchr::memchr(b'<', bytes.get(self.from..)?) {
            let at = self.from + k;
            if bytes.get(at + 1) != Some(&b'c')
                || !bytes.get(at + 2).is_some_and(u8::is_ascii_digit)
            {
                self.from = at + 1;
                continue;
            }
            return Some(match tag_len(&bytes[at..]) {
                Some(len) => {
                    self.from = at + len;
                    Ok(CTag {
                        text: &text[at..at + len],
                        offset: at,
                    })
                }
                None => {
                    self.from = usize::MAX;
                    Err(malformed(text, at))
                }
            });
        }
        self.from = usize::MAX;
        None
    }
}

/// The error for the bad tag at byte `at` of `text`.
fn malformed(text: &str, at: usize) -> MalformedCTag {
    let rest = &text[at..];
    let mut end = rest
        .find('>')
        .map_or(rest.len(), |e| e + 1)
        .min(SNIPPET_BYTES);
    while !rest.is_char_boundary(end) {
        end -= 1;
    }
    MalformedCTag {
        offset: at,
        snippet: rest[..end].to_string(),
    }
}

/// The distinct c-tags of `text` in order of first appearance, or the first malformed one.
pub fn distinct(text: &str) -> Result<Vec<&str>, MalformedCTag> {
    let mut out: Vec<&str> = Vec::new();
    for t in find(text)? {
        if !out.contains(&t.text) {
            out.push(t.text);
        }
    }
    Ok(out)
}

/// [`distinct`] over several texts read as one, in order.
pub fn distinct_in<'a>(
    texts: impl IntoIterator<Item = &'a str>,
) -> Result<Vec<&'a str>, MalformedCTag> {
    let mut out: Vec<&str> = Vec::new();
    for text in texts {
        for t in scan(text) {
            let t = t?.text;
            if !out.contains(&t) {
                out.push(t);
            }
        }
    }
    Ok(out)
}

/// The c-tags a key frame's questions name, as small ids of the frame's distinct tags:
/// read once when the frame is loaded, so that every graph built over the frame (one per
/// run and context mode) joins QAs by id instead of scanning their texts again.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct TagIndex {
    /// Each question's tag ids in order of appearance: `ids[starts[q]..starts[q + 1]]`.
    ids: Vec<u32>,
    starts: Vec<u32>,
    /// How many distinct tags the questions name (ids are `0..distinct`).
    distinct: usize,
    /// The first malformed tag of each question that has one, by position; such a
    /// question has no ids (it is asked without object edges).
    errors: Vec<(usize, MalformedCTag)>,
}

impl TagIndex {
    /// The index of `questions`, in order.
    pub fn new<'a>(questions: impl Iterator<Item = &'a str>) -> TagIndex {
        let mut names = TagNames::default();
        let mut index = TagIndex {
            starts: vec![0],
            ..TagIndex::default()
        };
        for (q, text) in questions.enumerate() {
            let start = index.ids.len();
            for found in scan(text) {
                match found {
                    Ok(t) => index.ids.push(names.id(t.text)),
                    Err(e) => {
                        index.ids.truncate(start);
                        index.errors.push((q, e));
                    }
                }
            }
            // A frame holds far fewer than 2^32 tags.
            index.starts.push(index.ids.len() as u32);
        }
        index.distinct = names.names.len();
        index
    }

    /// The tag ids of question `q` (none past the last question).
    pub fn tags(&self, q: usize) -> &[u32] {
        match (self.starts.get(q), self.starts.get(q + 1)) {
            (Some(&a), Some(&b)) => &self.ids[a as usize..b as usize],
            _ => &[],
        }
    }

    /// The index of a frame's questions.
    pub fn of(qas: &[crate::agent::frame::AgentQa]) -> TagIndex {
        TagIndex::new(qas.iter().map(|q| &*q.question))
    }

    /// How many questions the index holds.
    pub fn len(&self) -> usize {
        self.starts.len().saturating_sub(1)
    }

    /// Whether it holds no question.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// How many distinct tags the questions name.
    pub fn distinct(&self) -> usize {
        self.distinct
    }

    /// The malformed tags: the question's position and the first bad tag in it.
    pub fn errors(&self) -> &[(usize, MalformedCTag)] {
        &self.errors
    }
}

/// Distinct c-tags, as small ids. Tags are compared by a key of their length and bytes
/// first: the tags of one frame share their start (`<c1,CAM_`), and a string comparison
/// per tag and candidate was a large part of the graph's time when it read them.
#[derive(Default)]
struct TagNames<'a> {
    names: Vec<(u64, &'a str)>,
}

impl<'a> TagNames<'a> {
    fn key(tag: &str) -> u64 {
        let b = tag.as_bytes();
        // The 8 bytes from `at` (zeros past the end).
        let word = |at: usize| {
            let mut w = [0u8; 8];
            let part = b.get(at..).unwrap_or_default();
            let k = part.len().min(8);
            w[..k].copy_from_slice(&part[..k]);
            u64::from_le_bytes(w)
        };
        word(b.len().saturating_sub(8)) ^ word(2).rotate_left(17) ^ b.len() as u64
    }

    fn id(&mut self, tag: &'a str) -> u32 {
        let key = Self::key(tag);
        let at = self
            .names
            .iter()
            .position(|&(k, n)| k == key && n == tag)
            .unwrap_or_else(|| {
                self.names.push((key, tag));
                self.names.len() - 1
            });
        // A frame's texts hold far fewer than 2^32 tags.
        at as u32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_tags_in_order() {
        let t = "Will <c1,CAM_BACK,1088.3,497.5> be in the moving direction of <c2,CAM_BACK,864.2,468.3>? <c1,CAM_BACK,1088.3,497.5>";
        let tags = find(t).unwrap();
        assert_eq!(tags.len(), 3);
        assert_eq!(tags[0].text, "<c1,CAM_BACK,1088.3,497.5>");
        assert_eq!(tags[0].offset, 5);
        assert_eq!(distinct(t).unwrap().len(), 2);
        assert!(find("a <cat> and <c>").unwrap().is_empty());
        assert_eq!(find("<c12,CAM_FRONT,-3,7>").unwrap().len(), 1);
    }

    proptest::proptest! {
        /// The hand scanner accepts exactly the language of the grammar's regex, with the
        /// same length: on well-formed tags, and on tags cut short or with one byte changed.
        #[test]
        fn scanner_matches_the_grammar(
            tag in r"<c[0-9]{1,2},[A-Z][A-Z0-9_]{0,6},-?[0-9]{1,3}(\.[0-9]{1,2})?,-?[0-9]{1,3}(\.[0-9]{1,2})?>",
            cut in 0usize..40,
            at in 0usize..40,
            with in proptest::sample::select(b"<c,.-_>0aZ x".to_vec()),
            change in 0u8..3,
        ) {
            let mut text = tag.into_bytes();
            match change {
                0 => text.truncate(cut),
                1 => {
                    let k = at % text.len();
                    text[k] = with;
                }
                _ => text.extend_from_slice(b">x"),
            }
            let text = String::from_utf8(text).unwrap();
            let re = regex::Regex::new(
                r"^<c[0-9]+,[A-Z][A-Z0-9_]*,-?[0-9]+(?:\.[0-9]+)?,-?[0-9]+(?:\.[0-9]+)?>",
            )
            .unwrap();
            proptest::prop_assert_eq!(tag_len(text.as_bytes()), re.find(&text).map(|m| m.end()));
        }
    }

    #[test]
    fn the_index_numbers_a_frames_distinct_tags() {
        let a = "<c1,CAM_FRONT,1.0,2.0>";
        let b = "<c2,CAM_BACK,3.0,4.0>";
        let questions = [
            format!("Is {a} near {b}?"),
            "No tag.".to_string(),
            format!("And {b} or {a}, {b}?"),
            "A bad <c3,CAM_FRONT,1.0> tag after <c4,CAM_FRONT,1.0,2.0>".to_string(),
        ];
        let index = TagIndex::new(questions.iter().map(String::as_str));
        assert_eq!(index.len(), 4);
        assert_eq!(index.tags(0), [0, 1]);
        assert_eq!(index.tags(1), [] as [u32; 0]);
        assert_eq!(index.tags(2), [1, 0, 1]);
        assert_eq!(index.tags(3), [] as [u32; 0]);
        assert_eq!(index.tags(4), [] as [u32; 0]);
        assert_eq!(index.distinct(), 2);
        assert_eq!(index.errors().len(), 1);
        assert_eq!((index.errors()[0].0, index.errors()[0].1.offset), (3, 6));
    }

    #[test]
    fn malformed_tags_are_reported_with_their_offset() {
        let e = find("What about <c1,CAM_FRONT,86.0>?").unwrap_err();
        assert_eq!(e.offset, 11);
        assert_eq!(e.snippet, "<c1,CAM_FRONT,86.0>");
        assert!(e.to_string().contains("byte 11"));
        let e = find("x <c3,CAM_FRONT,1.0,2.0").unwrap_err();
        assert_eq!(e.snippet, "<c3,CAM_FRONT,1.0,2.0");
    }
}
