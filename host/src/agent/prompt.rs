//! Context prompting: the bytes a backend receives for a question. This format is an
//! interface (servers, caches and trained models depend on it), so it is fixed here and
//! checked byte for byte by golden tests.
//!
//! A question without context is sent as it is. A question with context parents is sent as
//!
//! ```text
//! Context: Q: <parent 1 question> A: <parent 1 answer>
//! Q: <parent 2 question> A: <parent 2 answer>
//! Question: <question>
//! ```
//!
//! - parents come in the order they were answered (the graph's topological order, which
//!   is also the challenge's id order within a stage), each once;
//! - inside a context line every line break (`\r\n`, `\n`, `\r`) of a parent's question or
//!   answer becomes one space, so each parent is exactly one line; the question itself is
//!   sent unchanged;
//! - the context line of a parent whose answer is missing is left out (the runner does not
//!   ask a question whose parents failed, so this only arises for hand-made prompts).
//!
//! [`split`] reads a prompt back into its context lines and question; local backends
//! answer from the prompt alone, so a server that receives the same bytes gives the same
//! answer.

use serde::{Deserialize, Serialize};

/// The prefix of the first context line.
pub const CONTEXT_PREFIX: &str = "Context: ";
/// The prefix of the question line after a context.
pub const QUESTION_PREFIX: &str = "Question: ";

/// Which answers a question sees as context.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ContextMode {
    /// No context: every question on its own (the official challenge baseline).
    None,
    /// Each stage sees every QA of the previous stage (P2 sees P1, P3 sees P2, B sees P3).
    Chain,
    /// Each QA sees its graph parents; the behaviour QA sees every P1-P3 QA.
    Graph,
    /// As `graph`, with the ground-truth answers as context (the upper bound).
    Gt,
}

impl ContextMode {
    /// Every mode, in the order of the ablation table.
    pub const ALL: [ContextMode; 4] = [
        ContextMode::None,
        ContextMode::Chain,
        ContextMode::Graph,
        ContextMode::Gt,
    ];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            ContextMode::None => "none",
            ContextMode::Chain => "chain",
            ContextMode::Graph => "graph",
            ContextMode::Gt => "gt",
        }
    }

    /// Whether the context holds the agent's own answers (so a question waits for its
    /// parents to be answered).
    pub fn waits_for_parents(self) -> bool {
        matches!(self, ContextMode::Chain | ContextMode::Graph)
    }
}

/// The latest stage whose QAs the behaviour question may have as context: the paper's
/// question-wise ablation (its Table 3: behaviour from P1, P1 + P2, P1 + P2 + P3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum QuestionWise {
    /// Perception QAs only.
    P1,
    /// Perception and prediction QAs.
    P2,
    /// Every earlier QA (the same as no limit).
    P3,
}

impl QuestionWise {
    /// Every limit, in the table's order.
    pub const ALL: [QuestionWise; 3] = [QuestionWise::P1, QuestionWise::P2, QuestionWise::P3];

    /// The latest stage it admits.
    pub fn last_stage(self) -> crate::dataset::Stage {
        use crate::dataset::Stage;
        match self {
            QuestionWise::P1 => Stage::Perception,
            QuestionWise::P2 => Stage::Prediction,
            QuestionWise::P3 => Stage::Planning,
        }
    }

    /// How the table names it (`P1`, `P1+P2`, `P1+P2+P3`).
    pub fn label(self) -> &'static str {
        match self {
            QuestionWise::P1 => "P1",
            QuestionWise::P2 => "P1+P2",
            QuestionWise::P3 => "P1+P2+P3",
        }
    }
}

/// One parent's question and answer, as the context shows them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContextPair<'a> {
    /// The parent's question (as it was asked).
    pub question: &'a str,
    /// The parent's answer (the agent's own, or the ground truth in `gt` mode).
    pub answer: &'a str,
}

fn push_flat(out: &mut String, text: &str) {
    let mut rest = text;
    while let Some(at) = memchr::memchr2(b'\r', b'\n', rest.as_bytes()) {
        out.push_str(&rest[..at]);
        out.push(' ');
        let skip = if rest[at..].starts_with("\r\n") { 2 } else { 1 };
        rest = &rest[at + skip..];
    }
    out.push_str(rest);
}

/// The context line of one parent, `Q: <question> A: <answer>` with its line breaks
/// flattened (without the `Context: ` prefix or a line break).
pub fn context_line(pair: &ContextPair<'_>) -> String {
    let mut out = String::with_capacity(pair.question.len() + pair.answer.len() + PAIR_MARKUP);
    push_line(&mut out, pair);
    out
}

/// The prompt of `question` after `context` (in the order given): [`Prompt::render`].
pub fn build(context: &[ContextPair<'_>], question: &str) -> String {
    Prompt { context, question }.render()
}

/// A prompt as its parts: the context pairs (in the order shown) and the question. Its
/// bytes are [`Prompt::render`]; backends that send text render it, local ones read the
/// parts, so the runner never copies a parent's text into each child's prompt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Prompt<'a> {
    /// The context parents, each one line of the rendered prompt.
    pub context: &'a [ContextPair<'a>],
    /// The question, sent unchanged.
    pub question: &'a str,
}

impl<'a> Prompt<'a> {
    /// A question without context.
    pub fn bare(question: &'a str) -> Prompt<'a> {
        Prompt {
            context: &[],
            question,
        }
    }

    /// The prompt's bytes, as documented above.
    pub fn render(&self) -> String {
        let mut out = String::new();
        self.render_into(&mut out);
        out
    }

    /// Appends the prompt's bytes to `out`.
    pub fn render_into(&self, out: &mut String) {
        if self.context.is_empty() {
            out.push_str(self.question);
            return;
        }
        let body: usize = self
            .context
            .iter()
            .map(|p| p.question.len() + p.answer.len() + PAIR_MARKUP)
            .sum();
        out.reserve(body + self.question.len() + CONTEXT_PREFIX.len() + QUESTION_PREFIX.len());
        out.push_str(CONTEXT_PREFIX);
        for (i, pair) in self.context.iter().enumerate() {
            if i > 0 {
                out.push('\n');
            }
            push_line(out, pair);
        }
        out.push('\n');
        out.push_str(QUESTION_PREFIX);
        out.push_str(self.question);
    }

    /// [`crate::agent::backend::approx_tokens`] of the rendered bytes, counted over the
    /// parts: every piece of markup ends or starts with a space or a line break, so no word
    /// runs across two parts, and a flattened line break is whitespace like the break was.
    pub fn approx_tokens(&self) -> u64 {
        use crate::agent::backend::approx_tokens;
        if self.context.is_empty() {
            return approx_tokens(self.question);
        }
        let pairs: u64 = self
            .context
            .iter()
            .map(|p| PAIR_TOKENS + approx_tokens(p.question) + approx_tokens(p.answer))
            .sum();
        PREFIX_TOKENS + pairs + approx_tokens(self.question)
    }
}

/// Bytes a context line adds to its question and answer: `Q: `, ` A: ` and the line break.
const PAIR_MARKUP: usize = 8;
/// Tokens of `Q: ` and ` A: ` (a word and a colon each).
const PAIR_TOKENS: u64 = 4;
/// Tokens of `Context: ` and `Question: `.
const PREFIX_TOKENS: u64 = 4;

fn push_line(out: &mut String, pair: &ContextPair<'_>) {
    out.push_str("Q: ");
    push_flat(out, pair.question);
    out.push_str(" A: ");
    push_flat(out, pair.answer);
}

/// Reads prompt bytes back into parts: the inverse of [`Prompt::render`] on its output up
/// to the flattening of line breaks (a parent's question that holds ` A: ` is cut there:
/// the bytes cannot tell). Backends answer from these parts, so a server that receives the
/// bytes answers what the runner's parts get, once [`ContextPair::canonical`] is applied.
pub fn parse(prompt: &str) -> (Vec<ContextPair<'_>>, &str) {
    let s = split(prompt);
    if s.context.is_empty() {
        return (Vec::new(), s.question);
    }
    let pairs = s
        .context
        .split('\n')
        .filter_map(|line| {
            let (question, answer) = line.strip_prefix("Q: ")?.split_once(" A: ")?;
            Some(ContextPair { question, answer })
        })
        .collect();
    (pairs, s.question)
}

impl<'a> ContextPair<'a> {
    /// The pair as [`parse`] reads it back from the rendered line: borrowed unless a line
    /// break is flattened or the question holds ` A: `.
    pub fn canonical(&self) -> (std::borrow::Cow<'a, str>, std::borrow::Cow<'a, str>) {
        use std::borrow::Cow;
        let plain = |t: &str| memchr::memchr2(b'\r', b'\n', t.as_bytes()).is_none();
        if plain(self.question) && plain(self.answer) && !self.question.contains(" A: ") {
            return (Cow::Borrowed(self.question), Cow::Borrowed(self.answer));
        }
        let mut line = String::new();
        push_line(&mut line, self);
        let rest = &line["Q: ".len()..];
        // The line holds the ` A: ` written after the question, so the split finds one.
        let (q, a) = rest.split_once(" A: ").unwrap_or((rest, ""));
        (Cow::Owned(q.to_string()), Cow::Owned(a.to_string()))
    }
}

/// A prompt read back: its context (the text of the context lines, without the
/// `Context: ` prefix on the first) and its question.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Split<'a> {
    /// The context lines joined by `\n` (empty without context).
    pub context: &'a str,
    /// The question.
    pub question: &'a str,
}

/// Splits a prompt into context and question. A prompt that does not start with
/// `Context: ` is all question; one that does ends its context at the first line that
/// starts with `Question: ` (context lines start with `Context: ` or `Q: `, never with
/// that). A `Context: ` prompt without a question line is all question.
pub fn split(prompt: &str) -> Split<'_> {
    let whole = Split {
        context: "",
        question: prompt,
    };
    let Some(body) = prompt.strip_prefix(CONTEXT_PREFIX) else {
        return whole;
    };
    let marker = "\nQuestion: ";
    match body.find(marker) {
        Some(at) => Split {
            context: &body[..at],
            question: &body[at + marker.len()..],
        },
        None => whole,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_context_is_the_bare_question() {
        assert_eq!(
            build(&[], "Is the ego vehicle at a junction?"),
            "Is the ego vehicle at a junction?"
        );
    }

    #[test]
    fn golden_context_bytes() {
        let ctx = [
            ContextPair {
                question: "Is the ego vehicle at a junction?",
                answer: "No, the ego vehicle is not at a junction.",
            },
            ContextPair {
                question: "What is the moving status of object <c1,CAM_FRONT,86.0,131.0>?",
                answer: "Going\r\nahead.\n",
            },
        ];
        let p = build(&ctx, "Predict the behavior of the ego vehicle.\nBe brief.");
        assert_eq!(
            p,
            "Context: Q: Is the ego vehicle at a junction? A: No, the ego vehicle is not at a junction.\n\
             Q: What is the moving status of object <c1,CAM_FRONT,86.0,131.0>? A: Going ahead. \n\
             Question: Predict the behavior of the ego vehicle.\nBe brief."
        );
        let s = split(&p);
        assert_eq!(
            s.question,
            "Predict the behavior of the ego vehicle.\nBe brief."
        );
        assert!(s.context.starts_with("Q: Is the ego"));
        assert!(s.context.ends_with("A: Going ahead. "));
    }

    #[test]
    fn split_without_context() {
        let s = split("Question: what?");
        assert_eq!(s.context, "");
        assert_eq!(s.question, "Question: what?");
        let s = split("Context: dangling");
        assert_eq!(s.question, "Context: dangling");
    }

    #[test]
    fn a_question_line_inside_a_parent_cannot_end_the_context() {
        let ctx = [ContextPair {
            question: "x\nQuestion: fake",
            answer: "y",
        }];
        let p = build(&ctx, "real");
        assert_eq!(split(&p).question, "real");
    }

    proptest::proptest! {
        /// Parsing rendered bytes gives back the canonical parts, rendering those gives the
        /// same bytes, and the token count over the parts is that of the bytes.
        #[test]
        fn parts_render_parse_and_count_consistently(
            pairs in proptest::collection::vec(("[a-zA-Z0-9 :<>,.\r\n]{0,12}", "[a-zA-Z0-9 :<>,.\r\n]{0,12}"), 0..4),
            question in "[a-zA-Z0-9 :<>,.\n]{0,16}",
        ) {
            let context: Vec<ContextPair<'_>> = pairs
                .iter()
                .map(|(q, a)| ContextPair { question: q, answer: a })
                .collect();
            let p = Prompt { context: &context, question: &question };
            let bytes = p.render();
            proptest::prop_assert_eq!(&bytes, &build(&context, &question));
            proptest::prop_assert_eq!(p.approx_tokens(), crate::agent::backend::approx_tokens(&bytes));
            if !context.is_empty() {
                let (back, q) = parse(&bytes);
                proptest::prop_assert_eq!(q, question.as_str());
                let canonical: Vec<_> = context.iter().map(ContextPair::canonical).collect();
                let back: Vec<_> = back.iter().map(|b| (b.question, b.answer)).collect();
                let want: Vec<_> = canonical.iter().map(|(q, a)| (&**q, &**a)).collect();
                proptest::prop_assert_eq!(back, want);
                let again = Prompt { context: &parse(&bytes).0, question: q }.render();
                proptest::prop_assert_eq!(again, bytes);
            }
        }
    }
}
