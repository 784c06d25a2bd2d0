//! The token classes of the Stanford PTB tokenizer 3.4.1 (CoreNLP `PTBLexer.flex`, the
//! version bundled in `stanford-corenlp-3.4.1.jar` that the COCO caption evaluator runs),
//! written as Rust regular expressions. Source: stanfordnlp/CoreNLP, tag `v3.4.1`,
//! `src/edu/stanford/nlp/process/PTBLexer.flex` (the macro section); the rules and their
//! actions are in `lexer.rs`.
//!
//! The JFlex scanner is `%caseless`: ASCII letters written outside a character class match
//! either case, letters inside a class match only as written. [`caseless`] applies that
//! rule to these patterns. Java sees text as UTF-16 code units, so Unicode classes are
//! limited to the Basic Multilingual Plane (see `lexer.rs` for supplementary characters).

/// `[:letter:]` (Java `Character.isLetter`), BMP only.
pub const JLETTER: &str = r"[\p{L}&&[\x{0}-\x{FFFF}]]";
/// `[:digit:]` (Java `Character.isDigit`), BMP only.
pub const JDIGIT: &str = r"[\p{Nd}&&[\x{0}-\x{FFFF}]]";
/// `[:uppercase:]` (Java `Character.isUpperCase`), BMP only.
pub const JUPPER: &str = r"[\p{Uppercase}&&[\x{0}-\x{FFFF}]]";

/// Extra code points the scanner counts as letters (combining marks and the like).
const LETTER_EXTRA: &str = r"\x{00AD}\x{0237}-\x{024F}\x{02C2}-\x{02C5}\x{02D2}-\x{02DF}\x{02E5}-\x{02FF}\x{0300}-\x{036F}\x{0370}-\x{037D}\x{0384}\x{0385}\x{03CF}\x{03F6}\x{03FC}-\x{03FF}\x{0483}-\x{0487}\x{04CF}\x{04F6}-\x{04FF}\x{0510}-\x{0525}\x{055A}-\x{055F}\x{0591}-\x{05BD}\x{05BF}\x{05C1}\x{05C2}\x{05C4}\x{05C5}\x{05C7}\x{0615}-\x{061A}\x{063B}-\x{063F}\x{064B}-\x{065E}\x{0670}\x{06D6}-\x{06EF}\x{06FA}-\x{06FF}\x{070F}\x{0711}\x{0730}-\x{074F}\x{0750}-\x{077F}\x{07A6}-\x{07B1}\x{07CA}-\x{07F5}\x{07FA}\x{0900}-\x{0903}\x{093C}\x{093E}-\x{094E}\x{0951}-\x{0955}\x{0962}-\x{0963}\x{0981}-\x{0983}\x{09BC}-\x{09C4}\x{09C7}\x{09C8}\x{09CB}-\x{09CD}\x{09D7}\x{09E2}\x{09E3}\x{0A01}-\x{0A03}\x{0A3C}\x{0A3E}-\x{0A4F}\x{0A81}-\x{0A83}\x{0ABC}-\x{0ACF}\x{0B82}\x{0BBE}-\x{0BC2}\x{0BC6}-\x{0BC8}\x{0BCA}-\x{0BCD}\x{0C01}-\x{0C03}\x{0C3E}-\x{0C56}\x{0D3E}-\x{0D44}\x{0D46}-\x{0D48}\x{0E30}-\x{0E3A}\x{0E47}-\x{0E4E}\x{0EB1}-\x{0EBC}\x{0EC8}-\x{0ECD}";

/// Named pieces, expanded in order by [`expand`] (`{NAME}` refers to an earlier piece).
/// Unions of classes are written as one class where the original has an alternation of
/// classes (same language, a much smaller automaton).
pub const MACROS: &[(&str, &str)] = &[
    ("L", JLETTER),
    ("D0", JDIGIT),
    ("UPPER", JUPPER),
    ("LETTER_EXTRA", LETTER_EXTRA),
    // LETTER without its entity alternative, and with DIGIT: single classes.
    ("LETTER_CLASS", r"[{L}{LETTER_EXTRA}]"),
    (
        "LETTER_DIGIT_CLASS",
        r"[{L}{D0}{LETTER_EXTRA}\x{7C0}-\x{7C9}]",
    ),
    (
        "SGML",
        r#"<(?:[!?][A-Za-z\-][^>\r\n]*|[A-Za-z][A-Za-z0-9_:.\-]*(?:[ ]+(?:[A-Za-z][A-Za-z0-9_:.\-]*|[A-Za-z][A-Za-z0-9_:.\-]*[ ]*=[ ]*(?:'[^']*'|"[^"]*")))*[ ]*/?|/[A-Za-z][A-Za-z0-9_:.\-]*)[ ]*>"#,
    ),
    (
        "SPMDASH",
        r"(?:&(?:MD|mdash|ndash);|[\x{96}\x{97}\x{2013}\x{2014}\x{2015}])",
    ),
    ("SPAMP", r"&amp;"),
    ("SPPUNC", r"&(?:HT|TL|UR|LR|QC|QL|QR|odq|cdq|#[0-9]+);"),
    ("SPLET", r"&[aeiouAEIOU](?:acute|grave|uml);"),
    ("SPACE", r"[ \t\x{A0}\x{2000}-\x{200A}\x{3000}]"),
    ("SPACES", r"{SPACE}+"),
    (
        "NEWLINE",
        r"(?:\r|\r?\n|\x{2028}|\x{2029}|\x{0B}|\x{0C}|\x{85})",
    ),
    ("SPACENL", r"(?:{SPACE}|{NEWLINE})"),
    ("SPACENLS", r"{SPACENL}+"),
    ("SENTEND", r"{SPACENL}(?:{SPACENL}|{UPPER}|{SGML})"),
    ("DIGIT", r"[{D0}\x{7C0}-\x{7C9}]"),
    ("DATE", r"{DIGIT}{1,2}[\-/]{DIGIT}{1,2}[\-/]{DIGIT}{2,4}"),
    (
        "NUM",
        r"(?:{DIGIT}+|{DIGIT}*(?:[.:,\x{AD}\x{66B}\x{66C}]{DIGIT}+)+)",
    ),
    ("NUMBER", r"[\-+]?{NUM}"),
    (
        "SUBSUPNUM",
        r"[\x{207A}\x{207B}\x{208A}\x{208B}]?(?:[\x{2070}\x{B9}\x{B2}\x{B3}\x{2074}-\x{2079}]+|[\x{2080}-\x{2089}]+)",
    ),
    (
        "FRAC",
        r"(?:{DIGIT}{1,4}[\- \x{A0}])?{DIGIT}{1,4}(?:\\?/|\x{2044}){DIGIT}{1,4}",
    ),
    ("FRAC2", r"[\x{BC}\x{BD}\x{BE}\x{2153}-\x{215E}]"),
    ("DOLSIGN", r"(?:[A-Z]*\$|#)"),
    (
        "DOLSIGN2",
        r"[\x{A2}\x{A3}\x{A4}\x{A5}\x{80}\x{20A0}\x{20AC}\x{60B}\x{E3F}\x{20A4}\x{FFE0}\x{FFE1}\x{FFE5}\x{FFE6}]",
    ),
    ("LETTER", r"(?:{LETTER_CLASS}|{SPLET})"),
    ("LETTER_OR_DIGIT", r"(?:{LETTER_DIGIT_CLASS}|{SPLET})"),
    (
        "WORD",
        r"{LETTER}{LETTER_OR_DIGIT}*(?:[.!?]{LETTER}{LETTER_OR_DIGIT}*)*",
    ),
    (
        "FILENAME_EXT",
        r"(?:bat|bmp|c|class|cgi|cpp|dll|doc|docx|exe|gif|gz|h|htm|html|jar|java|jpeg|jpg|mov|mp3|pdf|php|pl|png|ppt|ps|py|sql|tar|txt|wav|x|xml|zip)",
    ),
    (
        "FILENAME",
        r"{LETTER_OR_DIGIT}+(?:[.]{LETTER_OR_DIGIT}+)*(?:[.]{FILENAME_EXT})",
    ),
    ("APOS", r"(?:['\x{92}\x{2019}]|&apos;)"),
    ("APOSETCETERA", r"(?:{APOS}|[`\x{91}\x{2018}\x{201B}])"),
    ("HYPHEN", r"[\-_\x{58A}\x{2010}\x{2011}]"),
    ("LD", r"[{L}{D0}]"),
    (
        "THING",
        r"(?:[dDoOlL]{APOSETCETERA}{LD})?{LD}+(?:{HYPHEN}(?:[dDoOlL]{APOSETCETERA}{LD})?{LD}+)*",
    ),
    ("THINGA", r"[A-Z]+(?:(?:[+&]|{SPAMP})[A-Z]+)+"),
    (
        "THING3",
        r"[A-Za-z0-9]+(?:-[A-Za-z]+){0,2}(?:\\?/[A-Za-z0-9]+(?:-[A-Za-z]+){0,2}){1,2}",
    ),
    (
        "ACRO_SPECIAL",
        r"(?:Canada|Sino|Korean|EU|Japan|non)-U\.S|U\.S\.-(?:U\.K|U\.S\.S\.R)",
    ),
    ("ACRO", r"(?:[A-Za-z](?:\.[A-Za-z])*|{ACRO_SPECIAL})"),
    ("ACRO2", r"(?:[A-Za-z](?:\.[A-Za-z])+|{ACRO_SPECIAL})"),
    (
        "HTHING",
        r"[A-Za-z0-9][A-Za-z0-9.,\x{AD}]*(?:-(?:[A-Za-z0-9\x{AD}]+|{ACRO2}\.))+",
    ),
    ("REDAUX", r"{APOS}(?:[msdMSD]|re|ve|ll)"),
    ("SWORD", r"[A-Za-z\x{AD}]*[A-MO-Za-mo-z]\x{AD}*"),
    ("SREDAUX", r"n{APOSETCETERA}t"),
    (
        "APOWORD",
        r"(?:{APOS}n{APOS}?|[lLdDjJ]{APOS}|Dunkin{APOS}|somethin{APOS}|ol{APOS}|{APOS}em|[A-HJ-XZn]{APOSETCETERA}{L}{L}{L}*|{APOS}[2-9]0s|{APOS}till?|{L}{L}*[aeiouyAEIOUY]{APOSETCETERA}[aeiouA-Z]{L}*|{APOS}cause|cont'd\.?|'twas|nor'easter|c'mon|e'er|s'mores|ev'ry|li'l|nat'l|O{APOSETCETERA}o)",
    ),
    ("APOWORD2", r"y{APOS}"),
    (
        "FULLURL",
        r#"https?://[^ \t\n\x{0C}\r"<>|(){}]+[^ \t\n\x{0C}\r"<>|.!?(){},\-]"#,
    ),
    // `,-_` in the original class is a range (0x2C..=0x5F), kept as such.
    (
        "LIKELYURL",
        r#"(?:(?:www\.(?:[^ \t\n\x{0C}\r"<>|.!?(){},]+\.)+[a-zA-Z]{2,4})|(?:(?:[^ \t\n\x{0C}\r"`'<>|.!?(){}\x{2C}-\x{5F}$]+\.)+(?:com|net|org|edu)))(?:/[^ \t\n\x{0C}\r"<>|()]+[^ \t\n\x{0C}\r"<>|.!?(){},\-])?"#,
    ),
    (
        "EMAIL",
        r#"(?:&lt;|<)?[a-zA-Z0-9][^ \t\n\x{0C}\r"<>|()\x{A0}{}]*@(?:[^ \t\n\x{0C}\r"<>|(){}.\x{A0}]+\.)*(?:[^ \t\n\x{0C}\r"<>|(){}.\x{A0}]+)(?:&gt;|>)?"#,
    ),
    ("TWITTER", r"(?:@[a-zA-Z_][a-zA-Z_0-9]*|#{LETTER}+)"),
    (
        "ABMONTH",
        r"(?:Jan|Feb|Mar|Apr|Jun|Jul|Aug|Sep|Sept|Oct|Nov|Dec)",
    ),
    ("ABDAYS", r"(?:Mon|Tue|Tues|Wed|Thu|Thurs|Fri)"),
    (
        "ABSTATE",
        r"(?:Ala|Ariz|[A]z|[A]rk|Calif|Colo|Conn|Ct|Dak|[D]el|Fla|Ga|[I]ll|Ind|Kans?|Ky|[L]a|[M]ass|Md|Mich|Minn|[M]iss|Mo|Mont|Neb|Nev|Okla|[O]re|[P]a|Penn|Tenn|[T]ex|Va|Vt|[W]ash|Wisc?|Wyo)",
    ),
    (
        "ABCOMP",
        r"(?:Inc|Cos?|Corp|Pp?t[ye]s?|Ltd|Plc|Rt|Bancorp|Bhd|Assn|Univ|Intl|Sys)",
    ),
    ("ABNUM", r"(?:tel|est|ext|sq)"),
    ("ABPTIT", r"(?:Jr|Sr|Bros|(?:Ed|Ph)\.D|Blvd|Rd|Esq)"),
    (
        "ABBREV1",
        r"(?:{ABMONTH}|{ABDAYS}|{ABSTATE}|{ABCOMP}|{ABNUM}|{ABPTIT}|etc|al|seq|Bldg)\.",
    ),
    (
        "ABTITLE",
        r"(?:Mr|Mrs|Ms|[M]iss|Drs?|Profs?|Sens?|Reps?|Attys?|Lt|Col|Gen|Messrs|Govs?|Adm|Rev|Maj|Sgt|Cpl|Pvt|Capt|Ste?|Ave|Pres|Lieut|Hon|Brig|Co?mdr|Pfc|Spc|Supts?|Det|Mt|Ft|Adj|Adv|Asst|Assoc|Ens|Insp|Mlle|Mme|Msgr|Sfc)",
    ),
    ("ABCOMP2", r"(?:Invt|Elec|Natl|M[ft]g|Dept)"),
    (
        "ABBREV4",
        r"(?:{ABTITLE}|vs|Alex|Wm|Jos|Cie|a\.k\.a|cf|TREAS|Ph|{ACRO}|{ABCOMP2})",
    ),
    ("ABBREV2", r"{ABBREV4}\."),
    ("ACRONYM", r"{ACRO}\."),
    ("ABBREV3", r"(?:ca|figs?|prop|nos?|art|bldg|prop|pp|op)\."),
    (
        "PHONE",
        r"(?:\([0-9]{2,3}\)[ \x{A0}]?|(?:\+\+?)?(?:[0-9]{2,4}[\- \x{A0}])?[0-9]{2,4}[\- \x{A0}])[0-9]{3,4}[\- \x{A0}]?[0-9]{3,5}|(?:(?:\+\+?)?[0-9]{2,4}\.)?[0-9]{2,4}\.[0-9]{3,4}\.[0-9]{3,5}",
    ),
    ("FAKEDUCKFEET", r"(?:<<|>>)"),
    ("LESSTHAN", r"(?:<|&lt;)"),
    ("GREATERTHAN", r"(?:>|&gt;)"),
    ("HYPHENS", r"\-+"),
    (
        "LDOTS",
        r"(?:\.{3,5}|(?:\.[ \x{A0}]){2,4}\.|[\x{85}\x{2026}])",
    ),
    ("FNMARKS", r"(?:@+|#+|_+)"),
    ("ASTS", r"(?:\*+|(?:\\\*){1,3})"),
    ("INSENTP", r"[,;:\x{3001}]"),
    (
        "QUOTES",
        r"(?:{APOS}|''|[`\x{2018}\x{2019}\x{201A}\x{201B}\x{201C}\x{201D}\x{91}\x{92}\x{93}\x{94}\x{201E}\x{201F}\x{2039}\x{203A}\x{AB}\x{BB}]{1,2})",
    ),
    ("DBLQUOT", r#"(?:"|&quot;)"#),
    (
        "TBSPEC",
        r"(?:-(?:RRB|LRB|RCB|LCB|RSB|LSB)-|C\.D\.s|pro-|anti-|S(?:&|&amp;)P-500|S(?:&|&amp;)Ls|Cap{APOS}n|c{APOS}est)",
    ),
    ("TBSPEC2", r"{APOS}[0-9][0-9]"),
    ("SMILEY", r"[<>]?[:;=][\-o\*']?[\(\)DPdpO\\{@\|\[\]]"),
    // The first alternative escapes its second bracket in the original, so it is literal text.
    (
        "ASIANSMILEY",
        r"(?:[\^x=~<>]\.\[\^x=~<>\]|[\-\^x=~<>']_[\-\^x=~<>']|\([\-\^x=~<>'][_.]?[\-\^x=~<>']\)|\([\^x=~<>']-[\^x=~<>'`]\))",
    ),
    (
        "MISCSYMBOL",
        r"[+%&~\^|\\\x{A6}\x{A7}\x{A8}\x{A9}\x{AC}\x{AE}\x{AF}\x{B0}-\x{B3}\x{B4}-\x{BA}\x{D7}\x{F7}\x{387}\x{5BE}\x{5C0}\x{5C3}\x{5C6}\x{5F3}\x{5F4}\x{600}-\x{603}\x{606}-\x{60A}\x{60C}\x{614}\x{61B}\x{61E}\x{66A}\x{66D}\x{703}-\x{70D}\x{7F6}\x{7F7}\x{7F8}\x{964}\x{965}\x{E4F}\x{1FBD}\x{2016}\x{2017}\x{2020}-\x{2023}\x{2030}-\x{2038}\x{203B}\x{203E}-\x{2042}\x{2044}\x{207A}-\x{207F}\x{208A}-\x{208E}\x{2100}-\x{214F}\x{2190}-\x{21FF}\x{2200}-\x{2BFF}\x{3012}\x{30FB}\x{FF01}-\x{FF0F}\x{FF1A}-\x{FF20}\x{FF3B}-\x{FF40}\x{FF5B}-\x{FF65}]",
    ),
    (
        "ACRONYM_NEXT",
        r"(?:[A]bout|[A]ccording|[A]dditionally|[A]fter|[A]n|[A]|[A]s|[A]t|[B]ut|[E]arlier|[H]e|[H]er|[H]ere|[H]owever|[I]f|[I]n|[I]t|[L]ast|[M]any|[M]ore|[M]r\.|[M]s\.|[N]ow|[O]nce|[O]ne|[O]ther|[O]ur|[S]he|[S]ince|[S]o|[S]ome|[S]uch|[T]hat|[T]he|[T]heir|[T]hen|[T]here|[T]hese|[T]hey|[T]his|[W]e|[W]hen|[W]hile|[W]hat|[Y]et|[Y]ou|{SGML})",
    ),
];

/// Expands `{NAME}` references to earlier macros: wrapped in a group outside character
/// classes, inserted as they are inside one (where they must be class items).
pub fn expand(pattern: &str, defined: &[(String, String)]) -> String {
    let chars: Vec<char> = pattern.chars().collect();
    let mut out = String::with_capacity(pattern.len() * 2);
    let mut depth = 0usize;
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        match c {
            '\\' => {
                // An escape, with its `{...}` argument for `\x{..}` and `\p{..}`.
                out.push(c);
                if let Some(&n) = chars.get(i + 1) {
                    out.push(n);
                    i += 2;
                    if matches!(n, 'x' | 'p' | 'P') && chars.get(i) == Some(&'{') {
                        while let Some(&e) = chars.get(i) {
                            out.push(e);
                            i += 1;
                            if e == '}' {
                                break;
                            }
                        }
                    }
                    continue;
                }
            }
            '[' => {
                depth += 1;
                out.push(c);
            }
            ']' if depth > 0 => {
                depth -= 1;
                out.push(c);
            }
            '{' => {
                let close = chars[i..].iter().position(|&e| e == '}').map(|p| i + p);
                let name: Option<String> = close.map(|e| chars[i + 1..e].iter().collect());
                let body = name
                    .as_ref()
                    .and_then(|n| defined.iter().find(|(d, _)| d == n))
                    .map(|(_, b)| b);
                match (body, close) {
                    (Some(b), Some(e)) => {
                        if depth > 0 {
                            out.push_str(b);
                        } else {
                            out.push_str("(?:");
                            out.push_str(b);
                            out.push(')');
                        }
                        i = e + 1;
                        continue;
                    }
                    // `{2,4}` repetitions are not references.
                    _ => out.push(c),
                }
            }
            c => out.push(c),
        }
        i += 1;
    }
    out
}

/// Applies JFlex's `%caseless` rule: every ASCII letter outside a character class (and
/// outside an escape) becomes a two-letter class; classes and escapes are copied as written.
pub fn caseless(pattern: &str) -> String {
    let chars: Vec<char> = pattern.chars().collect();
    let mut out = String::with_capacity(pattern.len() * 3);
    let mut i = 0;
    let mut depth = 0usize; // nesting of `[...]`
    while i < chars.len() {
        let c = chars[i];
        if c == '\\' {
            out.push(c);
            if let Some(&n) = chars.get(i + 1) {
                out.push(n);
                i += 2;
                if matches!(n, 'x' | 'p' | 'P') && chars.get(i) == Some(&'{') {
                    while let Some(&e) = chars.get(i) {
                        out.push(e);
                        i += 1;
                        if e == '}' {
                            break;
                        }
                    }
                }
                continue;
            }
            i += 1;
            continue;
        }
        match c {
            '[' => {
                depth += 1;
                out.push(c);
                // A `]` or `^]` right after the opening bracket is a literal in Rust too.
            }
            ']' if depth > 0 => {
                depth -= 1;
                out.push(c);
            }
            '(' if depth == 0 && chars.get(i + 1) == Some(&'?') => {
                // Group flags `(?:` are syntax, not letters.
                out.push_str("(?");
                i += 2;
                while let Some(&f) = chars.get(i) {
                    out.push(f);
                    i += 1;
                    if f == ':' || f == ')' {
                        break;
                    }
                }
                continue;
            }
            c if depth == 0 && c.is_ascii_alphabetic() => {
                out.push('[');
                out.push(c.to_ascii_lowercase());
                out.push(c.to_ascii_uppercase());
                out.push(']');
            }
            c => out.push(c),
        }
        i += 1;
    }
    out
}
