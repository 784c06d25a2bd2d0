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
    let mut out = String::with_capacity(pair.question.len() + pair.answer.len() + 8);
    out.push_str("Q: ");
    push_flat(&mut out, pair.question);
    out.push_str(" A: ");
    push_flat(&mut out, pair.answer);
    out
}

/// The prompt of `question` after `context` (in the order given).
pub fn build(context: &[ContextPair<'_>], question: &str) -> String {
    let lines: Vec<String> = context.iter().map(context_line).collect();
    let refs: Vec<&str> = lines.iter().map(String::as_str).collect();
    build_from_lines(&refs, question)
}

/// The prompt of `question` after context lines made by [`context_line`]: a runner that
/// shows one parent to many children flattens its line once.
pub fn build_from_lines(lines: &[&str], question: &str) -> String {
    build_from_iter(lines.iter().copied(), question)
}

/// [`build_from_lines`] over any re-iterable lines (read twice: once to size the prompt,
/// once to write it, so the runner needs no list of them per question).
pub fn build_from_iter<'a, I>(lines: I, question: &str) -> String
where
    I: Iterator<Item = &'a str> + Clone,
{
    if lines.clone().next().is_none() {
        return question.to_string();
    }
    let body: usize = lines.clone().map(|l| l.len() + 1).sum();
    let mut out =
        String::with_capacity(body + question.len() + CONTEXT_PREFIX.len() + QUESTION_PREFIX.len());
    out.push_str(CONTEXT_PREFIX);
    for (i, line) in lines.enumerate() {
        if i > 0 {
            out.push('\n');
        }
        out.push_str(line);
    }
    out.push('\n');
    out.push_str(QUESTION_PREFIX);
    out.push_str(question);
    out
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
}
