//! A tiny allocation-free word scanner shared by the behaviour parsers.
//!
//! Words are maximal runs of bytes that are neither ASCII whitespace nor one of the
//! punctuation bytes `.` and `,`; those punctuation bytes are tokens of their own. Every
//! token carries its byte offset so that errors can point into the input.

/// One token of the input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Tok<'a> {
    /// A word and its byte offset.
    Word(&'a [u8], usize),
    /// A `.` or `,` and its byte offset.
    Punct(u8, usize),
    /// End of input (offset = input length).
    End(usize),
}

impl Tok<'_> {
    /// Byte offset of the token.
    pub(crate) fn offset(&self) -> usize {
        match *self {
            Tok::Word(_, o) | Tok::Punct(_, o) | Tok::End(o) => o,
        }
    }
}

/// Cursor over the tokens of a byte string. `Copy`, so that parsers can backtrack.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scanner<'a> {
    s: &'a [u8],
    pos: usize,
}

fn is_punct(b: u8) -> bool {
    b == b'.' || b == b','
}

impl<'a> Scanner<'a> {
    /// A scanner at the start of `s`.
    pub(crate) fn new(s: &'a [u8]) -> Self {
        Scanner { s, pos: 0 }
    }

    /// A scanner starting at byte `pos` of `s` (clamped to the end).
    pub(crate) fn at(s: &'a [u8], pos: usize) -> Self {
        Scanner {
            s,
            pos: pos.min(s.len()),
        }
    }

    /// Returns the next token and advances past it.
    pub(crate) fn next_tok(&mut self) -> Tok<'a> {
        while let Some(b) = self.s.get(self.pos) {
            if b.is_ascii_whitespace() {
                self.pos += 1;
            } else {
                break;
            }
        }
        let start = self.pos;
        match self.s.get(start) {
            None => Tok::End(start),
            Some(&b) if is_punct(b) => {
                self.pos += 1;
                Tok::Punct(b, start)
            }
            Some(_) => {
                let mut end = start;
                while let Some(&b) = self.s.get(end) {
                    if b.is_ascii_whitespace() || is_punct(b) {
                        break;
                    }
                    end += 1;
                }
                self.pos = end;
                Tok::Word(self.s.get(start..end).unwrap_or(&[]), start)
            }
        }
    }

    /// The next token without advancing.
    pub(crate) fn peek(&self) -> Tok<'a> {
        let mut copy = *self;
        copy.next_tok()
    }

    /// Consumes `words` (compared ignoring ASCII case) when they come next; otherwise leaves
    /// the scanner where it was and returns `false`.
    pub(crate) fn eat_words(&mut self, words: &[&str]) -> bool {
        let mut probe = *self;
        for w in words {
            match probe.next_tok() {
                Tok::Word(got, _) if got.eq_ignore_ascii_case(w.as_bytes()) => {}
                _ => return false,
            }
        }
        *self = probe;
        true
    }

    /// Consumes the punctuation byte `p` when it comes next.
    pub(crate) fn eat_punct(&mut self, p: u8) -> bool {
        let mut probe = *self;
        match probe.next_tok() {
            Tok::Punct(got, _) if got == p => {
                *self = probe;
                true
            }
            _ => false,
        }
    }
}
