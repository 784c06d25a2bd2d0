//! The two automata behind the scanner, over the same rules: for ASCII text, dense DFAs
//! compiled by the build script (no build cost at run time); for any other text, lazy DFAs
//! built from the full Unicode patterns on first use. Both are walked the same way.

use super::rules::rule_patterns;
use regex_automata::dfa::{dense, Automaton};
use regex_automata::hybrid::dfa::{Cache, DFA};
use regex_automata::util::syntax;
use regex_automata::{Anchored, Input, MatchKind};
use std::sync::OnceLock;

/// Which automata a scan uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Alphabet {
    /// Every character: lazy DFAs of the full patterns (the scanner of record).
    Unicode,
    /// ASCII text only: the precompiled tables of the patterns cut down to ASCII, which
    /// give the same tokens on ASCII text.
    Ascii,
}

/// Bytes aligned as the dense DFA's transition table needs (`u32`).
#[repr(C, align(4))]
pub struct Aligned<B: ?Sized>(pub B);

/// A serialized table in the binary.
type Bytes = &'static Aligned<[u8]>;

mod tables {
    use super::{Aligned, Bytes};
    include!(concat!(env!("OUT_DIR"), "/ptb_ascii_tables.rs"));
}

/// A DFA the scanner walks from a token start, anchored, reporting every match end.
pub trait Walk {
    /// Scratch space of one scan.
    type Cache;
    /// A fresh scratch space.
    fn cache(&self) -> Self::Cache;
    /// Calls `each(offset, earliest_rule)` for every offset in `start..=end` where a match
    /// of `hay[start..offset]` ends, in increasing order, and stops at the first dead state.
    fn walk(
        &self,
        cache: &mut Self::Cache,
        hay: &str,
        start: usize,
        end: usize,
        each: impl FnMut(usize, usize),
    );

    /// The longest non-empty match from `start` and its earliest rule: `(rule, end)`.
    fn longest(&self, cache: &mut Self::Cache, hay: &str, start: usize) -> Option<(usize, usize)> {
        let mut best = None;
        self.walk(cache, hay, start, hay.len(), |at, rule| {
            if at > start {
                best = Some((rule, at));
            }
        });
        best
    }
}

/// Of the rules matching in a state, the first (they come in no particular order).
fn earliest(n: usize, pattern: impl Fn(usize) -> usize) -> Option<usize> {
    (0..n).map(pattern).min()
}

impl Walk for DFA {
    type Cache = Cache;

    fn cache(&self) -> Cache {
        self.create_cache()
    }

    /// Matches of a DFA are reported one byte late. A lazy DFA only fails when its cache
    /// thrashes, which the large capacity and the disabled give-up rule rule out; a
    /// failure ends the walk.
    fn walk(
        &self,
        cache: &mut Cache,
        hay: &str,
        start: usize,
        end: usize,
        mut each: impl FnMut(usize, usize),
    ) {
        let input = Input::new(&hay[..end])
            .range(start..end)
            .anchored(Anchored::Yes);
        let Ok(mut sid) = self.start_state_forward(cache, &input) else {
            return;
        };
        let mut report = |dfa: &DFA, cache: &Cache, at, sid| {
            let n = dfa.match_len(cache, sid);
            if let Some(rule) = earliest(n, |i| dfa.match_pattern(cache, sid, i).as_usize()) {
                each(at, rule);
            }
        };
        for (at, &byte) in hay.as_bytes()[..end].iter().enumerate().skip(start) {
            sid = match self.next_state(cache, sid, byte) {
                Ok(s) => s,
                Err(_) => return,
            };
            if sid.is_tagged() {
                if sid.is_match() {
                    report(self, cache, at, sid);
                } else if sid.is_dead() || sid.is_quit() {
                    return;
                }
            }
        }
        if let Ok(eoi) = self.next_eoi_state(cache, sid) {
            if eoi.is_match() {
                report(self, cache, end, eoi);
            }
        }
    }
}

/// A precompiled table, borrowed from the binary.
pub type Table = dense::DFA<&'static [u32]>;

impl Walk for Table {
    type Cache = ();

    fn cache(&self) {}

    fn walk(
        &self,
        _: &mut (),
        hay: &str,
        start: usize,
        end: usize,
        mut each: impl FnMut(usize, usize),
    ) {
        let input = Input::new(&hay[..end])
            .range(start..end)
            .anchored(Anchored::Yes);
        let Ok(mut sid) = self.start_state_forward(&input) else {
            return;
        };
        let report = |at, sid, each: &mut dyn FnMut(usize, usize)| {
            if let Some(rule) = earliest(self.match_len(sid), |i| {
                self.match_pattern(sid, i).as_usize()
            }) {
                each(at, rule);
            }
        };
        for (at, &byte) in hay.as_bytes()[..end].iter().enumerate().skip(start) {
            sid = self.next_state(sid, byte);
            if self.is_special_state(sid) {
                if self.is_match_state(sid) {
                    report(at, sid, &mut each);
                } else if self.is_dead_state(sid) || self.is_quit_state(sid) {
                    return;
                }
            }
        }
        let eoi = self.next_eoi_state(sid);
        if self.is_match_state(eoi) {
            report(end, eoi, &mut each);
        }
    }

    /// Only the last match state matters (the rules of the others are never asked), so
    /// the walk remembers it and reads its rules once.
    fn longest(&self, _: &mut (), hay: &str, start: usize) -> Option<(usize, usize)> {
        let input = Input::new(hay).range(start..).anchored(Anchored::Yes);
        let mut sid = self.start_state_forward(&input).ok()?;
        let mut last = None;
        for (at, &byte) in hay.as_bytes().iter().enumerate().skip(start) {
            sid = self.next_state(sid, byte);
            if self.is_special_state(sid) {
                if self.is_match_state(sid) {
                    if at > start {
                        last = Some((at, sid));
                    }
                } else if self.is_dead_state(sid) || self.is_quit_state(sid) {
                    break;
                }
            }
        }
        if !self.is_dead_state(sid) && !self.is_quit_state(sid) {
            let eoi = self.next_eoi_state(sid);
            if self.is_match_state(eoi) && hay.len() > start {
                last = Some((hay.len(), eoi));
            }
        }
        let (at, sid) = last?;
        let rule = earliest(self.match_len(sid), |i| {
            self.match_pattern(sid, i).as_usize()
        })?;
        Some((rule, at))
    }
}

/// The automata of one alphabet: all rules at once, and per trailing-context rule its
/// pattern and its context alone (made on first use: most of those rules never win).
pub struct Automata<A> {
    /// Every rule, pattern and trailing context concatenated.
    pub all: A,
    parts: Vec<Option<Part<A>>>,
}

/// How a trailing-context rule's two automata are made, and once made, the automata.
struct Part<A> {
    make: Box<dyn Fn() -> (A, A) + Send + Sync>,
    made: OnceLock<(A, A)>,
}

impl<A> Automata<A> {
    /// The pattern and trailing-context automata of `rule`, when it has a context.
    pub fn parts(&self, rule: usize) -> Option<&(A, A)> {
        let part = self.parts.get(rule)?.as_ref()?;
        Some(part.made.get_or_init(&part.make))
    }

    /// How many rules there are.
    pub fn rules(&self) -> usize {
        self.parts.len()
    }
}

fn lazy(patterns: &[&str]) -> DFA {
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

/// The lazy automata of the full patterns, built on first use.
pub fn unicode() -> &'static Automata<DFA> {
    static A: OnceLock<Automata<DFA>> = OnceLock::new();
    A.get_or_init(|| {
        let pats = rule_patterns();
        let all: Vec<&str> = pats.all.iter().map(String::as_str).collect();
        Automata {
            all: lazy(&all),
            parts: pats
                .parts
                .into_iter()
                .map(|p| {
                    p.map(|(main, after)| Part {
                        make: Box::new(move || (lazy(&[&main]), lazy(&[&after])))
                            as Box<dyn Fn() -> (DFA, DFA) + Send + Sync>,
                        made: OnceLock::new(),
                    })
                })
                .collect(),
        }
    })
}

/// Reads a table the build script wrote. They come from this build, so a failure is a
/// build fault, not an input fault.
fn table(bytes: Bytes) -> Table {
    match dense::DFA::from_bytes(&bytes.0) {
        Ok((dfa, _)) => dfa,
        Err(e) => panic!("the PTB tables of the build are invalid: {e}"),
    }
}

/// The precompiled automata of ASCII text.
pub fn ascii() -> &'static Automata<Table> {
    static A: OnceLock<Automata<Table>> = OnceLock::new();
    A.get_or_init(|| Automata {
        all: table(tables::ALL),
        parts: tables::PARTS
            .iter()
            .map(|p| {
                p.map(|(main, after)| Part {
                    make: Box::new(move || (table(main), table(after)))
                        as Box<dyn Fn() -> (Table, Table) + Send + Sync>,
                    made: OnceLock::new(),
                })
            })
            .collect(),
    })
}
