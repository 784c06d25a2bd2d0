//! The scanner: JFlex semantics (longest match, the earlier rule on ties, trailing context
//! counted in the match length but given back) over the rules of `PTBLexer.flex` 3.4.1 with
//! the options the COCO caption evaluator uses (`-preserveLines -lowerCase`: PTB3
//! escaping, LaTeX quotes, newlines as tokens).

use super::patterns::{caseless, expand, MACROS};
use regex_automata::hybrid::dfa::{Cache, DFA};
use regex_automata::util::syntax;
use regex_automata::{Anchored, Input, MatchKind};
use std::borrow::Cow;
use std::sync::OnceLock;

/// What a rule does with the text it matched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Act {
    /// The text is the token.
    Keep,
    /// Give back the last `n` characters; the rest is the token (`cannot` -> `can`).
    GiveBack(usize),
    /// SGML tag: spaces become non-breaking spaces.
    Sgml,
    /// A dash entity or character: `--`.
    Dash,
    /// `&amp;` becomes `&`.
    Amp,
    /// Soft hyphens removed.
    SoftHyphen,
    /// LaTeX quotes, the quote probably closing.
    QuoteRight,
    /// LaTeX quotes, the quote probably opening.
    QuoteLeft,
    /// A fraction: spaces become non-breaking spaces.
    Frac,
    /// A vulgar fraction character: `1/2` etc.
    FracChar,
    /// Currency signs normalised.
    Currency,
    /// An acronym before a sentence start (`U.S. The`).
    Acronym,
    /// An abbreviation that also ends the sentence: the token, then its period again.
    AbbrevEnd,
    /// A phone number: spaces and parentheses normalised.
    Phone,
    /// A smiley: parentheses normalised.
    Smiley,
    /// A fixed replacement.
    Replace(&'static str),
    /// Three or four hyphens are a dash.
    Hyphens,
    /// Dots: `...`.
    Ellipsis,
    /// A line break: ends the output line.
    Newline,
    /// Whitespace and other ignored text.
    Skip,
}

/// One rule: the pattern, its trailing context, its action.
struct Rule {
    main: &'static str,
    after: Option<&'static str>,
    act: Act,
}

const fn r(main: &'static str, act: Act) -> Rule {
    Rule {
        main,
        after: None,
        act,
    }
}

const fn rt(main: &'static str, after: &'static str, act: Act) -> Rule {
    Rule {
        main,
        after: Some(after),
        act,
    }
}

/// The rules in the order of `PTBLexer.flex` 3.4.1 (state YyTraditionalTreebank3).
const RULES: &[Rule] = &[
    r(r"c[+][+]", Act::Keep),
    r(r"(?:c|f)#", Act::Keep),
    r(r"cannot", Act::GiveBack(3)),
    r(r"'twas", Act::GiveBack(3)),
    r(r"'tis", Act::GiveBack(2)),
    r(r"(?:gonna|gotta|lemme|gimme|wanna)", Act::GiveBack(2)),
    r(r"{SGML}", Act::Sgml),
    r(r"{SPMDASH}", Act::Dash),
    r(r"{SPAMP}", Act::Amp),
    r(r"{SPPUNC}", Act::Keep),
    rt(r"{WORD}", r"{REDAUX}", Act::SoftHyphen),
    rt(r"{SWORD}", r"{SREDAUX}", Act::SoftHyphen),
    r(r"{WORD}", Act::SoftHyphen),
    r(r"{APOWORD}", Act::Keep),
    rt(r"{APOWORD2}", r"{L}", Act::Keep),
    r(r"{FULLURL}", Act::Keep),
    r(r"{LIKELYURL}", Act::Keep),
    r(r"{EMAIL}", Act::Keep),
    r(r"{TWITTER}", Act::Keep),
    rt(r"{REDAUX}", r"[^A-Za-z]", Act::QuoteRight),
    rt(r"{SREDAUX}", r"[^A-Za-z]", Act::QuoteRight),
    r(r"{DATE}", Act::Keep),
    r(r"{NUMBER}", Act::SoftHyphen),
    r(r"{SUBSUPNUM}", Act::Keep),
    r(r"{FRAC}", Act::Frac),
    r(r"{FRAC2}", Act::FracChar),
    r(r"{TBSPEC}", Act::Amp),
    r(r"{THING3}", Act::Keep),
    r(r"{DOLSIGN}", Act::Keep),
    r(r"{DOLSIGN2}", Act::Currency),
    rt(
        r"{ACRONYM}",
        r"{SPACENLS}{ACRONYM_NEXT}{SPACENL}",
        Act::Acronym,
    ),
    rt(r"{ABBREV3}", r"{SPACENL}?{D0}", Act::Keep),
    rt(r"(?:pt[eyEY]|co)\.", r"{SPACE}(?:ltd|lim)", Act::Keep),
    rt(r"{ABBREV1}", r"{SENTEND}", Act::AbbrevEnd),
    rt(
        r"{ABBREV1}",
        r"[\x{0}-\x{10FFFF}][\x{0}-\x{10FFFF}]",
        Act::Keep,
    ),
    r(r"{ABBREV1}", Act::AbbrevEnd),
    r(r"{ABBREV2}", Act::Keep),
    rt(r"{ABBREV4}", r"{SPACE}", Act::Keep),
    rt(r"{ACRO}", r"{SPACENL}", Act::Keep),
    rt(r"{TBSPEC2}", r"{SPACENL}", Act::Keep),
    rt(r"{FILENAME}", r"(?:{SPACENL}|[.?!,])", Act::Keep),
    rt(r"{WORD}\.", r"{INSENTP}", Act::SoftHyphen),
    r(r"{PHONE}", Act::Phone),
    rt(r"{DBLQUOT}", r"[A-Za-z0-9$]", Act::QuoteLeft),
    r(r"{DBLQUOT}", Act::QuoteRight),
    r(r"\x{7F}", Act::Skip),
    r(r"{LESSTHAN}", Act::Replace("<")),
    r(r"{GREATERTHAN}", Act::Replace(">")),
    rt(r"{SMILEY}", r"[^A-Za-z0-9]", Act::Smiley),
    r(r"{ASIANSMILEY}", Act::Smiley),
    r(r"\{", Act::Replace("-LCB-")),
    r(r"\}", Act::Replace("-RCB-")),
    r(r"\[", Act::Replace("-LSB-")),
    r(r"\]", Act::Replace("-RSB-")),
    r(r"\(", Act::Replace("-LRB-")),
    r(r"\)", Act::Replace("-RRB-")),
    r(r"{HYPHENS}", Act::Hyphens),
    r(r"{LDOTS}", Act::Ellipsis),
    r(r"{FNMARKS}", Act::Keep),
    r(r"{ASTS}", Act::Keep),
    r(r"{INSENTP}", Act::Keep),
    r(r"[?!]+", Act::Keep),
    r(
        r"[.\x{A1}\x{BF}\x{37E}\x{589}\x{61F}\x{6D4}\x{700}-\x{702}\x{7FA}\x{3002}]",
        Act::Keep,
    ),
    r(r"=", Act::Keep),
    r(r"/", Act::Keep),
    rt(r"{HTHING}\.", r"{INSENTP}", Act::SoftHyphen),
    r(r"{HTHING}", Act::SoftHyphen),
    rt(r"{THING}\.", r"{INSENTP}", Act::Keep),
    r(r"{THING}", Act::Keep),
    rt(r"{THINGA}\.", r"{INSENTP}", Act::Amp),
    r(r"{THINGA}", Act::Amp),
    rt(r"'", r"[A-Za-z][^ \t\n\r\x{A0}]", Act::QuoteLeft),
    r(r"{REDAUX}", Act::QuoteRight),
    r(r"{SREDAUX}", Act::QuoteRight),
    r(r"{QUOTES}", Act::QuoteRight),
    r(r"{FAKEDUCKFEET}", Act::Keep),
    r(r"{MISCSYMBOL}", Act::Keep),
    r(
        r"(?:\x{0}|{SPACES}|[\x{200B}\x{200E}-\x{200F}\x{FEFF}])",
        Act::Skip,
    ),
    r(r"{NEWLINE}", Act::Newline),
    r(r"&nbsp;", Act::Skip),
];

/// The compiled scanner: one lazy DFA over every rule (main pattern and trailing context
/// concatenated, as JFlex measures the match), and for trailing-context rules the two parts
/// alone, to find where the context starts (built on first use: most rules never win).
struct Compiled {
    all: DFA,
    parts: Vec<Option<Parts>>,
}

/// The two patterns of a trailing-context rule and, once built, their DFAs.
type Parts = (String, String, OnceLock<(DFA, DFA)>);

fn build(patterns: &[String]) -> DFA {
    DFA::builder()
        .configure(
            DFA::config()
                .match_kind(MatchKind::All)
                .cache_capacity(64 << 20)
                .skip_cache_capacity_check(true),
        )
        .syntax(syntax::Config::new().unicode(true).utf8(true))
        .thompson(
            regex_automata::nfa::thompson::Config::new()
                .which_captures(regex_automata::nfa::thompson::WhichCaptures::None),
        )
        .build_many(patterns)
        .unwrap_or_else(|e| panic!("PTB lexer patterns must compile: {e}"))
}

fn compiled() -> &'static Compiled {
    static C: OnceLock<Compiled> = OnceLock::new();
    C.get_or_init(|| {
        let mut defined: Vec<(String, String)> = Vec::new();
        for (name, body) in MACROS {
            let body = expand(body, &defined);
            defined.push((name.to_string(), body));
        }
        let pat = |p: &str| caseless(&expand(p, &defined));
        let all: Vec<String> = RULES
            .iter()
            .map(|rule| match rule.after {
                Some(after) => format!("(?:{})(?:{})", pat(rule.main), pat(after)),
                None => pat(rule.main),
            })
            .collect();
        let parts = RULES
            .iter()
            .map(|rule| {
                rule.after
                    .map(|after| (pat(rule.main), pat(after), OnceLock::new()))
            })
            .collect();
        Compiled {
            all: build(&all),
            parts,
        }
    })
}

/// Walks `dfa` anchored at `start` over `hay[start..end]` and calls `each(offset, state)`
/// for every offset where a match ends. Matches of a DFA are reported one byte late, and
/// the walk stops at the first dead state. A lazy DFA only fails when its cache thrashes,
/// which the large capacity and disabled give-up rule rule out; a failure ends the walk.
fn walk(
    dfa: &DFA,
    cache: &mut Cache,
    hay: &str,
    start: usize,
    end: usize,
    mut each: impl FnMut(usize, &DFA, &Cache, regex_automata::hybrid::LazyStateID),
) {
    let input = Input::new(&hay[..end])
        .range(start..end)
        .anchored(Anchored::Yes);
    let Ok(mut sid) = dfa.start_state_forward(cache, &input) else {
        return;
    };
    for (at, &byte) in hay.as_bytes()[..end].iter().enumerate().skip(start) {
        sid = match dfa.next_state(cache, sid, byte) {
            Ok(s) => s,
            Err(_) => return,
        };
        if sid.is_tagged() {
            if sid.is_match() {
                each(at, dfa, cache, sid);
            } else if sid.is_dead() || sid.is_quit() {
                return;
            }
        }
    }
    if let Ok(eoi) = dfa.next_eoi_state(cache, sid) {
        if eoi.is_match() {
            each(end, dfa, cache, eoi);
        }
    }
}

/// The longest match of any rule at `start`, and on equal length the earliest rule
/// (the patterns of a match state come in no particular order).
fn longest(dfa: &DFA, cache: &mut Cache, hay: &str, start: usize) -> Option<(usize, usize)> {
    let mut best = None;
    walk(dfa, cache, hay, start, hay.len(), |at, dfa, cache, sid| {
        if at > start {
            let rule = (0..dfa.match_len(cache, sid))
                .map(|i| dfa.match_pattern(cache, sid, i).as_usize())
                .min();
            if let Some(rule) = rule {
                best = Some((rule, at));
            }
        }
    });
    best
}

/// A token of the scanner's output stream.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Piece<'a> {
    /// A token (already normalised, not yet lower-cased); borrowed from the input when
    /// the rule keeps its text.
    Word(Cow<'a, str>),
    /// A line break.
    Newline,
}

/// Per-call scratch space of the lazy DFAs.
struct Caches {
    all: Cache,
    parts: Vec<Option<(Cache, Cache)>>,
}

fn remove_soft_hyphens(s: &str) -> String {
    if !s.contains('\u{AD}') {
        return s.to_string();
    }
    let out: String = s.chars().filter(|&c| c != '\u{AD}').collect();
    if out.is_empty() {
        "-".to_string()
    } else {
        out
    }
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

fn replace_amp(s: &str) -> String {
    // `(?i:&amp;)` -> `&`
    let lower = s.to_ascii_lowercase();
    if !lower.contains("&amp;") {
        return s.to_string();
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
    out
}

fn parens(s: &str) -> String {
    s.replace('(', "-LRB-").replace(')', "-RRB-")
}

/// Supplementary characters are two UTF-16 units to the Java scanner, and neither unit is
/// a letter, digit or symbol. They are replaced by two private-use characters with the same
/// classes here (none of the patterns names a private-use character), and put back in
/// the tokens.
struct Utf16View {
    text: String,
    /// Byte offsets (in `text`) of the first private-use character of each pair.
    pairs: Vec<usize>,
}

const HI_BASE: u32 = 0xE000;
const LO_BASE: u32 = 0xE400;

impl Utf16View {
    fn new(s: &str) -> Self {
        if s.chars().all(|c| (c as u32) <= 0xFFFF) {
            return Utf16View {
                text: s.to_string(),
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
        Utf16View { text, pairs }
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

/// Compiles the scanner now (it is otherwise compiled on first use), e.g. on a thread
/// while input is read.
pub fn prepare() {
    compiled();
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
pub fn scan_with(text: &str, mut emit: impl FnMut(Piece<'_>)) {
    let c = compiled();
    let view = Utf16View::new(text);
    let hay = view.text.as_str();
    let mut caches = Caches {
        all: c.all.create_cache(),
        parts: (0..c.parts.len()).map(|_| None).collect(),
    };
    let mut pos = 0;
    let bytes = hay.as_bytes();
    while pos < hay.len() {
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
        let Some((rule_index, end)) = longest(&c.all, &mut caches.all, hay, pos) else {
            // The catch-all rule: an untokenizable character is deleted.
            let width = hay[pos..].chars().next().map_or(1, char::len_utf8);
            pos += width;
            continue;
        };
        let rule = &RULES[rule_index];
        let mut text_end = end;
        if let Some((main, after, dfas)) = &c.parts[rule_index] {
            let (m, a) = dfas.get_or_init(|| {
                (
                    build(std::slice::from_ref(main)),
                    build(std::slice::from_ref(after)),
                )
            });
            let (mc, ac) = caches.parts[rule_index]
                .get_or_insert_with(|| (m.create_cache(), a.create_cache()));
            // The longest main part after which the trailing context fills the match.
            let mut ends = Vec::new();
            walk(m, mc, hay, pos, end, |e, _, _, _| ends.push(e));
            for &k in ends.iter().rev() {
                let mut fits = false;
                walk(a, ac, hay, k, end, |e, _, _, _| fits |= e == end);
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
            Act::Amp => owned(replace_amp(&original)),
            Act::SoftHyphen => owned(remove_soft_hyphens(&original)),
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
}
