//! HTML escaping. Every text of the page comes from data files or model answers, which can
//! hold `<`, `&` and quotes; one escape for element text and attribute values (both quote
//! kinds are escaped, so it is safe inside either) keeps the page well formed.

use std::fmt;

/// Writes `s` with `&`, `<`, `>`, `"` and `'` replaced by character references.
pub fn escape_into(out: &mut impl fmt::Write, s: &str) -> fmt::Result {
    let mut from = 0;
    for (i, b) in s.bytes().enumerate() {
        let rep = match b {
            b'&' => "&amp;",
            b'<' => "&lt;",
            b'>' => "&gt;",
            b'"' => "&quot;",
            b'\'' => "&#39;",
            _ => continue,
        };
        // The replaced bytes are ASCII, so `i` is always a character boundary.
        out.write_str(&s[from..i])?;
        out.write_str(rep)?;
        from = i + 1;
    }
    out.write_str(&s[from..])
}

/// `s` escaped, as a new string.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let _ = escape_into(&mut out, s);
    out
}

/// Displays its text escaped: `write!(out, "<td>{}</td>", Esc(text))`.
#[derive(Debug, Clone, Copy)]
pub struct Esc<'a>(pub &'a str);

impl fmt::Display for Esc<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        escape_into(f, self.0)
    }
}

/// An element id made of `s`: ASCII letters, digits, `-` and `_` kept, anything else
/// replaced by `-`, so that it is valid in `id` and in a `#fragment` without escaping.
pub fn anchor(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_quotes_and_keeps_the_rest() {
        assert_eq!(
            escape(r#"<c1,CAM_FRONT,1.0,2.0> & "a" 'b' > é"#),
            "&lt;c1,CAM_FRONT,1.0,2.0&gt; &amp; &quot;a&quot; &#39;b&#39; &gt; é"
        );
        assert_eq!(escape("plain"), "plain");
        assert_eq!(escape(""), "");
        assert_eq!(format!("<td>{}</td>", Esc("a<b")), "<td>a&lt;b</td>");
        // Already-escaped text is escaped again: the page shows what the data holds.
        assert_eq!(escape("&amp;"), "&amp;amp;");
    }

    #[test]
    fn anchors_are_id_safe() {
        assert_eq!(anchor("ab12_cd-3"), "ab12_cd-3");
        assert_eq!(anchor("a b/\"c\"<é>"), "a-b--c----");
    }
}
