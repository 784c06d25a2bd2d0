//! The rules of `PTBLexer.flex` 3.4.1 in their order, as patterns over the macros of
//! `patterns.rs`, with what each does with its text. Self-contained (no imports beyond
//! `patterns.rs`) because the build script compiles the same rules into the tables of
//! the ASCII scanner.

use super::patterns::{caseless, expand, MACROS};

/// What a rule does with the text it matched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Act {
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
pub struct Rule {
    /// The pattern of the token.
    pub main: &'static str,
    /// Trailing context: must follow, counted in the match length but not in the token.
    pub after: Option<&'static str>,
    /// What the rule does with its text.
    pub act: Act,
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
pub const RULES: &[Rule] = &[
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

/// The rules as regular expressions (macros expanded, `%caseless` applied): per rule, the
/// whole match (pattern and trailing context concatenated, as JFlex measures it) and, for
/// trailing-context rules, the two parts alone.
pub struct RulePatterns {
    /// One pattern per rule, in rule order.
    pub all: Vec<String>,
    /// Per rule, its pattern and its trailing context when it has one.
    pub parts: Vec<Option<(String, String)>>,
}

/// Expands every rule.
pub fn rule_patterns() -> RulePatterns {
    let mut defined: Vec<(String, String)> = Vec::new();
    for (name, body) in MACROS {
        let body = expand(body, &defined);
        defined.push((name.to_string(), body));
    }
    let pat = |p: &str| caseless(&expand(p, &defined));
    RulePatterns {
        all: RULES
            .iter()
            .map(|rule| match rule.after {
                Some(after) => format!("(?:{})(?:{})", pat(rule.main), pat(after)),
                None => pat(rule.main),
            })
            .collect(),
        parts: RULES
            .iter()
            .map(|rule| rule.after.map(|after| (pat(rule.main), pat(after))))
            .collect(),
    }
}
