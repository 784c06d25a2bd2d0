//! The scanner: JFlex semantics (longest match, the earlier rule on ties, trailing context
//! counted in the match length but given back) over the rules of `PTBLexer.flex` 3.4.1 with
//! the options the COCO caption evaluator uses (`-preserveLines -lowerCase`: PTB3
//! escaping, LaTeX quotes, newlines as tokens).

use super::automata::{self, Alphabet, Automata, Walk};
use super::rules::{Act, RULES};
use std::borrow::Cow;

/// A token of the scanner's output stream.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Piece<'a> {
    /// A token (already normalised, not yet lower-cased); borrowed from the input when
    /// the rule keeps its text.
    Word(Cow<'a, str>),
    /// A line break.
    Newline,
}

/// Per-call scratch space of the automata.
struct Caches<A: Walk> {
    all: A::Cache,
    parts: Vec<Option<(A::Cache, A::Cache)>>,
}

fn remove_soft_hyphens(s: Cow<'_, str>) -> Cow<'_, str> {
    if !s.contains('\u{AD}') {
        return s;
    }
    let out: String = s.chars().filter(|&c| c != '\u{AD}').collect();
    Cow::Owned(if out.is_empty() { "-".to_string() } else { out })
}

fn latex_quotes(tok: &str, left: bool) -> String {
    let (single, double) = if left { ("`", "``") } else { ("'", "''") };
    // The entity patterns are case-sensitive regexes in the original.
    let mut s = tok
        .replace("&apos;", single)
        .replace('\'', single)
        .replace("&quot;", double)
        .replace('"', double);
    s = s
        .chars()
        .map(|c| match c {
            '\u{91}' | '\u{2018}' | '\u{201B}' | '\u{2039}' => "`".to_string(),
            '\u{92}' | '\u{2019}' | '\u{203A}' => "'".to_string(),
            '\u{93}' | '\u{201C}' | '\u{AB}' => "``".to_string(),
            '\u{94}' | '\u{201D}' | '\u{BB}' => "''".to_string(),
            c => c.to_string(),
        })
        .collect();
    s
}

fn replace_amp(s: Cow<'_, str>) -> Cow<'_, str> {
    // `(?i:&amp;)` -> `&`
    let lower = s.to_ascii_lowercase();
    if !lower.contains("&amp;") {
        return s;
    }
    let mut out = String::with_capacity(s.len());
    let mut i = 0;
    while i < s.len() {
        if lower[i..].starts_with("&amp;") {
            out.push('&');
            i += 5;
        } else {
            let c = s[i..].chars().next().unwrap_or(' ');
            out.push(c);
            i += c.len_utf8();
        }
    }
    Cow::Owned(out)
}

fn parens(s: &str) -> String {
    s.replace('(', "-LRB-").replace(')', "-RRB-")
}

/// Supplementary characters are two UTF-16 units to the Java scanner, and neither unit is
/// a letter, digit or symbol. They are replaced by two private-use characters with the same
/// classes here (none of the patterns names a private-use character), and put back in
/// the tokens.
struct Utf16View<'t> {
    text: Cow<'t, str>,
    /// Byte offsets (in `text`) of the first private-use character of each pair.
    pairs: Vec<usize>,
}

const HI_BASE: u32 = 0xE000;
const LO_BASE: u32 = 0xE400;

impl<'t> Utf16View<'t> {
    fn new(s: &'t str) -> Self {
        // Supplementary characters are the four-byte sequences, lead bytes 0xF0 and up.
        if !s.bytes().any(|b| b >= 0xF0) {
            return Utf16View {
                text: Cow::Borrowed(s),
                pairs: Vec::new(),
            };
        }
        let mut text = String::with_capacity(s.len() + 8);
        let mut pairs = Vec::new();
        for c in s.chars() {
            let v = c as u32;
            if v > 0xFFFF {
                let u = v - 0x10000;
                pairs.push(text.len());
                text.push(char::from_u32(HI_BASE + (u >> 10)).unwrap_or('\u{E000}'));
                text.push(char::from_u32(LO_BASE + (u & 0x3FF)).unwrap_or('\u{E400}'));
            } else {
                text.push(c);
            }
        }
        Utf16View {
            text: Cow::Owned(text),
            pairs,
        }
    }

    /// The original text of `text[start..end]`.
    fn original(&self, start: usize, end: usize) -> Cow<'_, str> {
        let slice = &self.text[start..end];
        let first = self.pairs.partition_point(|&p| p < start);
        if self.pairs.get(first).is_none_or(|&p| p >= end) {
            return Cow::Borrowed(slice);
        }
        let mut out = String::with_capacity(slice.len());
        let mut it = slice.char_indices().peekable();
        while let Some((i, c)) = it.next() {
            let at = start + i;
            if self.pairs.binary_search(&at).is_ok() {
                if let Some(&(_, lo)) = it.peek() {
                    let hi = c as u32 - HI_BASE;
                    let lo = lo as u32 - LO_BASE;
                    if let Some(orig) = char::from_u32(0x10000 + (hi << 10) + lo) {
                        out.push(orig);
                        it.next();
                        continue;
                    }
                }
            }
            out.push(c);
        }
        Cow::Owned(out)
    }
}

/// The words the assimilation rules split (`can not`, `gon na`, ...).
fn is_assimilation(word: &[u8]) -> bool {
    ["cannot", "gonna", "gotta", "lemme", "gimme", "wanna"]
        .iter()
        .any(|w| word.eq_ignore_ascii_case(w.as_bytes()))
}

/// Readies the scanner of ASCII text now (it is otherwise readied on first use), e.g. on
/// a thread while input is read; the Unicode one is built when a text needs it.
pub fn prepare() {
    automata::ascii();
}

/// Runs the scanner over `text` and returns its tokens and line breaks.
pub fn scan(text: &str) -> Vec<Piece<'static>> {
    let mut out = Vec::new();
    scan_with(text, |p| {
        out.push(match p {
            Piece::Word(w) => Piece::Word(Cow::Owned(w.into_owned())),
            Piece::Newline => Piece::Newline,
        })
    });
    out
}

/// Runs the scanner over `text`, handing each token and line break to `emit` in order.
pub fn scan_with(text: &str, emit: impl FnMut(Piece<'_>)) {
    let t = Text::new(text);
    t.scan_span(0, t.len(), emit);
}

/// [`scan_with`] with a chosen scanner (`Ascii` only for ASCII text); tests compare the two.
pub fn scan_in(alphabet: Alphabet, text: &str, emit: impl FnMut(Piece<'_>)) {
    let t = Text::with(alphabet, text);
    t.scan_span(0, t.len(), emit);
}

/// A text readied for scanning: which automata it needs, and its form as the Java scanner
/// sees it (see [`Utf16View`]); spans are byte offsets in that form.
pub struct Text<'t> {
    alphabet: Alphabet,
    view: Utf16View<'t>,
}

impl<'t> Text<'t> {
    /// Readies `text`, choosing the ASCII scanner when it applies.
    pub fn new(text: &'t str) -> Self {
        let alphabet = if text.is_ascii() {
            Alphabet::Ascii
        } else {
            Alphabet::Unicode
        };
        Text::with(alphabet, text)
    }

    fn with(alphabet: Alphabet, text: &'t str) -> Self {
        assert!(
            alphabet == Alphabet::Unicode || text.is_ascii(),
            "the ASCII scanner only reads ASCII text"
        );
        Text {
            alphabet,
            view: Utf16View::new(text),
        }
    }

    /// Length of the scanned form.
    pub fn len(&self) -> usize {
        self.view.text.len()
    }

    /// True for the empty text.
    pub fn is_empty(&self) -> bool {
        self.view.text.is_empty()
    }

    /// The scanned form's bytes.
    pub fn bytes(&self) -> &[u8] {
        self.view.text.as_bytes()
    }

    /// Scans tokens from `start`, which must be where a scan of the whole text starts a
    /// token, for as long as they start before `stop`, seeing the whole text (rules look
    /// ahead); returns where the next token starts (`stop` or beyond).
    pub fn scan_span(&self, start: usize, stop: usize, emit: impl FnMut(Piece<'_>)) -> usize {
        match self.alphabet {
            Alphabet::Unicode => scan_by(automata::unicode(), &self.view, start, stop, emit),
            Alphabet::Ascii => scan_by(automata::ascii(), &self.view, start, stop, emit),
        }
    }
}

fn scan_by<A: Walk>(
    c: &Automata<A>,
    view: &Utf16View<'_>,
    start: usize,
    stop: usize,
    mut emit: impl FnMut(Piece<'_>),
) -> usize {
    let hay: &str = &view.text;
    let mut caches: Caches<A> = Caches {
        all: c.all.cache(),
        parts: (0..c.rules()).map(|_| None).collect(),
    };
    let mut pos = start;
    let bytes = hay.as_bytes();
    while pos < stop.min(hay.len()) {
        // Fast path for the two commonest cases, decided as the rules decide them: runs of
        // ASCII spaces are skipped (only the whitespace rule starts with a space), and a
        // run of ASCII letters followed by an ASCII space is a token of its own: no rule
        // that could match further starts like that, except the assimilations
        // (`cannot`, `gonna`, ...), which are left to the scanner. The rules that also match
        // it with the space as trailing context (ACRO, ABBREV4) give the same token.
        if bytes[pos] == b' ' {
            pos += bytes[pos..].iter().take_while(|&&b| b == b' ').count();
            continue;
        }
        if bytes[pos].is_ascii_alphabetic() {
            let len = bytes[pos..]
                .iter()
                .take_while(|b| b.is_ascii_alphabetic())
                .count();
            if bytes.get(pos + len) == Some(&b' ') && !is_assimilation(&bytes[pos..pos + len]) {
                emit(Piece::Word(Cow::Borrowed(&hay[pos..pos + len])));
                pos += len;
                continue;
            }
        }
        let Some((rule_index, end)) = c.all.longest(&mut caches.all, hay, pos) else {
            // The catch-all rule: an untokenizable character is deleted.
            let width = hay[pos..].chars().next().map_or(1, char::len_utf8);
            pos += width;
            continue;
        };
        let rule = &RULES[rule_index];
        let mut text_end = end;
        if let Some((m, a)) = c.parts(rule_index) {
            let (mc, ac) = caches.parts[rule_index].get_or_insert_with(|| (m.cache(), a.cache()));
            // The longest main part after which the trailing context fills the match.
            let mut ends = Vec::new();
            m.walk(mc, hay, pos, end, |e, _| ends.push(e));
            for &k in ends.iter().rev() {
                let mut fits = false;
                a.walk(ac, hay, k, end, |e, _| fits |= e == end);
                if fits && k > pos {
                    text_end = k;
                    break;
                }
            }
        }
        let original = view.original(pos, text_end);
        let mut next = text_end;
        let owned = |s: String| Some(Cow::Owned(s));
        let token: Option<Cow<'_, str>> = match rule.act {
            Act::Keep => Some(original),
            Act::GiveBack(n) => {
                let keep = original.len() - n;
                next = pos + keep;
                owned(original[..keep].to_string())
            }
            Act::Sgml | Act::Frac => owned(original.replace(' ', "\u{A0}")),
            Act::Dash => Some(Cow::Borrowed("--")),
            Act::Amp => Some(replace_amp(original)),
            Act::SoftHyphen => Some(remove_soft_hyphens(original)),
            Act::QuoteRight => owned(latex_quotes(&original, false)),
            Act::QuoteLeft => owned(latex_quotes(&original, true)),
            Act::FracChar => owned(
                original
                    .replace('\u{BC}', "1/4")
                    .replace('\u{BD}', "1/2")
                    .replace('\u{BE}', "3/4")
                    .replace('\u{2153}', "1/3")
                    .replace('\u{2154}', "2/3"),
            ),
            Act::Currency => owned(
                original
                    .replace('\u{A2}', "cents")
                    .replace('\u{A3}', "#")
                    .replace(['\u{80}', '\u{A4}', '\u{20A0}', '\u{20AC}'], "$"),
            ),
            Act::Acronym => {
                // The period is returned again as a token of its own, except after a
                // one-letter candidate ("I."), which loses it to the next token.
                let trimmed =
                    original.trim_end_matches([' ', '\t', '\n', '\x0B', '\x0C', '\r', '\u{85}']);
                let len = trimmed.len();
                if len == 2 {
                    next = pos + 1;
                    owned(trimmed[..1].to_string())
                } else {
                    next = pos + len - 1;
                    owned(trimmed.to_string())
                }
            }
            Act::AbbrevEnd => {
                next = text_end - 1;
                Some(original)
            }
            Act::Phone => owned(parens(&original.replace(' ', "\u{A0}"))),
            Act::Smiley => owned(parens(&original)),
            Act::Replace(s) => Some(Cow::Borrowed(s)),
            Act::Hyphens => {
                if (3..=4).contains(&original.chars().count()) {
                    Some(Cow::Borrowed("--"))
                } else {
                    Some(original)
                }
            }
            Act::Ellipsis => Some(Cow::Borrowed("...")),
            Act::Newline => {
                emit(Piece::Newline);
                None
            }
            Act::Skip => None,
        };
        if let Some(t) = token {
            emit(Piece::Word(t));
        }
        pos = next;
    }
    pos
}
