//! The `prior` backend: the "blind language model" baseline of VQA papers. Fitted on a
//! train split, it answers each question with the most frequent training answer of its
//! question template ([`template`]: c-tags and object descriptions become slots), put back
//! for the objects the question names. It never looks at the image, and reads nothing but
//! the prompt, so `drivelm serve --backend prior` answers exactly as the backend does.
//!
//! Answering a prompt:
//! 1. the question (after any context, [`crate::agent::prompt::parse`]) gives the template
//!    and its slots; a multiple-choice question is looked up without its options;
//! 2. the template's candidate answers are tried from the most frequent: the first whose
//!    slots can all be filled wins (free c-tag slots take the context's c-tags that the
//!    question does not name, in order of appearance); for multiple choice, the first
//!    candidate that is one of the options, answered with its letter;
//! 3. a template never seen in training borrows the candidates of the most similar known
//!    template (Jaccard similarity of their word sets);
//! 4. when no candidate fits, the most frequent slot-free answer of the template, else of
//!    the whole training set (multiple choice: option A).
//!
//! With context in the prompt, the candidates given the answer of the most informative
//! context parent ([`context`]) are tried before step 2's.

pub mod context;
mod fit;
pub mod template;

pub use fit::fit;

use super::{answer_in_parallel, Backend, BackendError, Query, Reply};
use crate::agent::prompt;
use crate::eval::convert::parse_options;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use template::{Lexicon, Slots};

/// The format name written in prior files.
pub const FORMAT: &str = "drivelm-prior";
/// The version of the prior file format.
pub const VERSION: u32 = 1;

/// An answer template and how often training gave it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Candidate {
    /// The answer template.
    pub answer: String,
    /// Training QAs of the question template with this answer.
    pub count: u64,
}

/// What training saw of one question template.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TemplateStats {
    /// Training QAs with this template.
    pub count: u64,
    /// The most frequent answer templates, most frequent first (ties in text order).
    pub candidates: Vec<Candidate>,
    /// The most frequent answer template without free slots, when the list above lacks one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slot_free: Option<Candidate>,
}

/// Where a prior was fitted.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FittedOn {
    /// The data file.
    pub file: String,
    /// Key frames read.
    pub frames: u64,
    /// QAs read.
    pub qas: u64,
    /// The frames whose graph could not order their QAs, and why (their QAs count for the
    /// templates, not for the context tables; the agent does not ask such a frame).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unordered: Vec<String>,
}

/// A fitted prior: the file written by `drivelm fit-prior`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PriorFile {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The training data.
    pub fitted_on: FittedOn,
    /// Object descriptions (lower case) matched as slots.
    pub descriptions: Vec<String>,
    /// Question template -> statistics, in template order.
    pub templates: BTreeMap<String, TemplateStats>,
    /// Question template -> its context tables, best first.
    pub context: BTreeMap<String, Vec<context::ContextTable>>,
    /// The most frequent slot-free answer of all training.
    pub fallback: String,
}

/// A prior ready to answer.
#[derive(Debug, Clone)]
pub struct Prior {
    file: PriorFile,
    lexicon: Lexicon,
    /// Word sets of the known templates, for the nearest-template fallback.
    words: Vec<(String, Vec<String>)>,
    /// Nearest known template of each unseen one asked so far.
    nearest: std::sync::Arc<std::sync::Mutex<HashMap<String, Option<String>>>>,
}

fn word_set(template: &str) -> Vec<String> {
    let mut w: Vec<String> = template
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_lowercase)
        .collect();
    w.sort();
    w.dedup();
    w
}

fn jaccard(a: &[String], b: &[String]) -> f64 {
    let (mut i, mut j, mut both) = (0, 0, 0usize);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                both += 1;
                i += 1;
                j += 1;
            }
        }
    }
    let union = a.len() + b.len() - both;
    if union == 0 {
        0.0
    } else {
        both as f64 / union as f64
    }
}

const LETTERS: [&str; 4] = ["A", "B", "C", "D"];

impl Prior {
    /// A prior from a fitted file's contents.
    pub fn new(file: PriorFile) -> anyhow::Result<Prior> {
        anyhow::ensure!(
            file.format == FORMAT && file.version == VERSION,
            "not a {FORMAT} file of version {VERSION} (format {:?}, version {})",
            file.format,
            file.version
        );
        let lexicon = Lexicon::new(file.descriptions.clone())?;
        let words = file
            .templates
            .keys()
            .map(|t| (t.clone(), word_set(t)))
            .collect();
        Ok(Prior {
            file,
            lexicon,
            words,
            nearest: Default::default(),
        })
    }

    /// Reads a prior file written by `drivelm fit-prior`.
    pub fn read(path: &Path) -> anyhow::Result<Prior> {
        let file: PriorFile = crate::json::read(path)?;
        Prior::new(file).map_err(|e| e.context(path.display().to_string()))
    }

    /// The fitted file.
    pub fn file(&self) -> &PriorFile {
        &self.file
    }

    fn stats_for(&self, template: &str) -> Option<&TemplateStats> {
        if let Some(s) = self.file.templates.get(template) {
            return Some(s);
        }
        let known = {
            let cache = self.nearest.lock().ok()?;
            cache.get(template).cloned()
        };
        let nearest = match known {
            Some(n) => n,
            None => {
                let w = word_set(template);
                // Highest similarity; ties to the more frequent, then the smaller template.
                let best = self
                    .words
                    .iter()
                    .map(|(t, tw)| (jaccard(&w, tw), t))
                    .filter(|(s, _)| *s > 0.0)
                    .max_by(|a, b| {
                        a.0.total_cmp(&b.0)
                            .then_with(|| {
                                let ca = self.file.templates[a.1].count;
                                let cb = self.file.templates[b.1].count;
                                ca.cmp(&cb)
                            })
                            .then_with(|| b.1.cmp(a.1))
                    })
                    .map(|(_, t)| t.clone());
                if let Ok(mut cache) = self.nearest.lock() {
                    cache.insert(template.to_string(), best.clone());
                }
                best
            }
        };
        nearest.and_then(|t| self.file.templates.get(&t))
    }

    /// The prior's answer to prompt bytes ([`crate::agent::prompt`]).
    pub fn answer_prompt(&self, prompt_text: &str) -> String {
        let (context, question) = prompt::parse(prompt_text);
        self.answer_parts(&prompt::Prompt {
            context: &context,
            question,
        })
    }

    /// The prior's answer to a prompt's parts: the same as to its rendered bytes. A bare
    /// question is read as bytes (it may itself hold a context); context pairs are read
    /// as [`prompt::parse`] would read their lines.
    pub fn answer_parts(&self, p: &prompt::Prompt<'_>) -> String {
        if p.context.is_empty() {
            let (context, question) = prompt::parse(p.question);
            if !context.is_empty() {
                return self.answer_prompt(p.question);
            }
            return self.answer_read(&[], question);
        }
        let owned: Vec<_> = p.context.iter().map(|c| c.canonical()).collect();
        let pairs: Vec<(&str, &str)> = owned.iter().map(|(q, a)| (&**q, &**a)).collect();
        self.answer_read(&pairs, p.question)
    }

    /// The answer to `question` after the context pairs read from the prompt.
    fn answer_read(&self, context: &[(&str, &str)], question: &str) -> String {
        let (question, options) = match parse_options(question) {
            Some((base, opts)) => (base, Some(opts)),
            None => (question, None),
        };
        let (template, slots) = template::question_template(question, &self.lexicon);
        // The context's c-tags in order of appearance: no tag holds a space, so none runs
        // across the markup between the parts, and the rendered text has the same tags.
        let context_tags =
            crate::agent::ctag::distinct_in(context.iter().flat_map(|(q, a)| [*q, *a]))
                .unwrap_or_default();
        let free: Vec<&str> = context_tags
            .into_iter()
            .filter(|t| !slots.tags.iter().any(|s| s == t))
            .collect();
        let stats = self.stats_for(&template);
        let given = self
            .file
            .context
            .get(&template)
            .and_then(|tables| context::conditioned(tables, context, &self.lexicon));
        match options {
            Some(opts) => self.choose_option(given, stats, &slots, &free, &opts),
            None => self.open_answer(given, stats, &slots, &free),
        }
    }

    /// Rendered candidates: those given the context first, then the template's.
    fn renderings<'a>(
        &'a self,
        given: Option<&'a [Candidate]>,
        stats: Option<&'a TemplateStats>,
        slots: &'a Slots,
        free: &'a [&'a str],
    ) -> impl Iterator<Item = String> + 'a {
        given
            .into_iter()
            .flatten()
            .chain(
                stats
                    .into_iter()
                    .flat_map(|s| s.candidates.iter().chain(s.slot_free.iter())),
            )
            .filter_map(move |c| template::render(&c.answer, slots, free))
    }

    fn open_answer(
        &self,
        given: Option<&[Candidate]>,
        stats: Option<&TemplateStats>,
        slots: &Slots,
        free: &[&str],
    ) -> String {
        self.renderings(given, stats, slots, free)
            .next()
            .unwrap_or_else(|| self.file.fallback.clone())
    }

    fn choose_option(
        &self,
        given: Option<&[Candidate]>,
        stats: Option<&TemplateStats>,
        slots: &Slots,
        free: &[&str],
        options: &[&str; 4],
    ) -> String {
        self.renderings(given, stats, slots, free)
            .find_map(|a| options.iter().position(|o| *o == a))
            .map_or(LETTERS[0], |i| LETTERS[i])
            .to_string()
    }
}

impl Backend for Prior {
    fn name(&self) -> String {
        "prior".to_string()
    }

    fn needs_images(&self) -> bool {
        false
    }

    fn batches_across_frames(&self) -> bool {
        // A table look-up per question: nothing to gain from a chunk-wide batch.
        false
    }

    fn answer(&self, queries: &[Query<'_>]) -> Vec<Result<Reply, BackendError>> {
        answer_in_parallel(queries, |q| Ok(self.answer_parts(&q.prompt)))
    }
}

#[cfg(test)]
mod tests;
