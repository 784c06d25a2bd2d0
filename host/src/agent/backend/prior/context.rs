//! Context tables of the prior: how a question's answer depends on the answer of one of
//! its context parents, counted over the training graphs (ground-truth answers, graph and
//! chain parents both). A table is kept only when knowing the parent's answer predicts the
//! child's answer better than the child's template alone did on the same training QAs.
//!
//! When a prompt has context, the prior looks for the parents whose question templates
//! have tables for the child's template, best table first, and takes the candidates of the
//! first parent answer the table has seen. This stays a blind language-only model: it reads
//! nothing but the prompt. In `none` mode nothing changes; with the agent's own answers as
//! context the prior inherits their mistakes, with ground-truth context it gains from
//! them, as the paper's Table 2 and its GT-context rows show for DriveLM-Agent.

use super::template::{self, Lexicon};
use super::{fit::ranked_top, Candidate};
use crate::agent::frame::AgentFrame;
use crate::agent::graph::QaGraph;
use crate::agent::prompt::ContextMode;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};

/// Tables kept per child template, best first: enough for the few informative parents a
/// question has (the behaviour question's best parents are the braking and safe-action
/// questions); more only cost look-ups.
pub const TABLES_PER_TEMPLATE: usize = 8;

/// A parent answer's candidates for the child.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ContextTable {
    /// The parent's question template.
    pub parent: String,
    /// Training QAs with such a parent.
    pub support: u64,
    /// Share of them the table gets right, leave-one-out.
    pub accuracy: f64,
    /// Share the child's template alone gets right on the same QAs.
    pub base_accuracy: f64,
    /// Parent answer template -> the child's answer templates, most frequent first.
    pub values: BTreeMap<String, Vec<Candidate>>,
}

/// A QA's template, slots and answer template.
struct Normalised {
    template: String,
    answer: String,
}

type PairCounts = HashMap<(String, String), HashMap<String, HashMap<String, u64>>>;

/// Counts child answers per parent answer over the training frames' graphs. Also returns
/// the frames whose graph could not order their QAs (too many QAs, or links in a cycle), with why:
/// their QAs count for the templates but give no context tables.
pub fn fit_tables(
    frames: &[AgentFrame],
    lexicon: &Lexicon,
    candidates: usize,
) -> (BTreeMap<String, Vec<ContextTable>>, Vec<String>) {
    let mut counts: PairCounts = HashMap::new();
    let mut unordered = Vec::new();
    for f in frames {
        let norm: Vec<Normalised> = f
            .qas
            .iter()
            .map(|q| {
                let (template, slots) = template::question_template(&q.question, lexicon);
                let answer = template::answer_template(&q.truth, &slots, lexicon);
                Normalised { template, answer }
            })
            .collect();
        let g = QaGraph::build(f);
        if let Some(why) = g.not_asked() {
            unordered.push(format!("{}: {why}; its QAs give no context tables", f.id()));
            continue;
        }
        let graph = g.context(f, ContextMode::Graph);
        let chain = g.context(f, ContextMode::Chain);
        for c in 0..f.qas.len() {
            let mut parents: Vec<usize> = graph[c].iter().chain(&chain[c]).copied().collect();
            parents.sort_unstable();
            parents.dedup();
            // One count per parent template: several parents of one template (one per
            // object) would otherwise weigh a QA several times.
            let mut seen: Vec<&str> = Vec::new();
            for p in parents {
                if seen.contains(&norm[p].template.as_str()) {
                    continue;
                }
                seen.push(&norm[p].template);
                *counts
                    .entry((norm[c].template.clone(), norm[p].template.clone()))
                    .or_default()
                    .entry(norm[p].answer.clone())
                    .or_default()
                    .entry(norm[c].answer.clone())
                    .or_default() += 1;
            }
        }
    }
    let mut out: BTreeMap<String, Vec<ContextTable>> = BTreeMap::new();
    for ((child, parent), values) in counts {
        if let Some(t) = table(parent, values, candidates) {
            out.entry(child).or_default().push(t);
        }
    }
    for tables in out.values_mut() {
        tables.sort_by(|a, b| {
            (b.accuracy - b.base_accuracy)
                .total_cmp(&(a.accuracy - a.base_accuracy))
                .then_with(|| b.support.cmp(&a.support))
                .then_with(|| a.parent.cmp(&b.parent))
        });
        tables.truncate(TABLES_PER_TEMPLATE);
    }
    (out, unordered)
}

/// Parent answers seen fewer times than this are left out of a table: one example says
/// nothing about the next (the leave-one-out estimate below treats them as unseen).
pub const MIN_VALUE_SUPPORT: u64 = 2;

/// The table of one (child, parent) template pair, when it beats the child's template alone.
///
/// Tables are judged by their leave-one-out accuracy: each training QA is predicted from
/// the counts of the others. A parent answer that is nearly unique per frame (a list of the
/// frame's objects) would otherwise look perfect by memorising its training frames.
fn table(
    parent: String,
    values: HashMap<String, HashMap<String, u64>>,
    candidates: usize,
) -> Option<ContextTable> {
    let mut overall: HashMap<&str, u64> = HashMap::new();
    let mut support = 0u64;
    for answers in values.values() {
        for (a, n) in answers {
            *overall.entry(a.as_str()).or_default() += n;
            support += n;
        }
    }
    // The child's answer without the table: the most frequent, ties in text order.
    let base = overall
        .iter()
        .max_by(|a, b| a.1.cmp(b.1).then_with(|| b.0.cmp(a.0)))
        .map(|(a, n)| (a.to_string(), *n))?;
    let mut hits = 0u64;
    for answers in values.values() {
        let total: u64 = answers.values().sum();
        if total < MIN_VALUE_SUPPORT {
            // Unseen once this QA is left out: the base answer predicts it.
            hits += answers.get(&base.0).copied().unwrap_or(0);
            continue;
        }
        let mut ranked: Vec<(&String, u64)> = answers.iter().map(|(a, n)| (a, *n)).collect();
        ranked.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(b.0)));
        let (top, c1) = ranked[0];
        // Left out, a QA with the top answer is still predicted by it unless the runner-up
        // then overtakes it (ties go to the text order); QAs with other answers are missed.
        let keeps = match ranked.get(1) {
            None => true,
            Some((second, c2)) => c1 - 1 > *c2 || (c1 - 1 == *c2 && top < *second),
        };
        if keeps {
            hits += c1;
        }
    }
    if hits <= base.1 || support == 0 {
        return None;
    }
    let accuracy = hits as f64 / support as f64;
    let base_accuracy = base.1 as f64 / support as f64;
    let values = values
        .into_iter()
        .filter(|(_, answers)| answers.values().sum::<u64>() >= MIN_VALUE_SUPPORT)
        .map(|(v, answers)| (v, ranked_top(answers, candidates)))
        .collect();
    Some(ContextTable {
        parent,
        support,
        accuracy,
        base_accuracy,
        values,
    })
}

/// The candidates the best applicable table gives for a child with these `tables`, from
/// the prompt's context pairs.
pub fn conditioned<'t>(
    tables: &'t [ContextTable],
    context: &[(&str, &str)],
    lexicon: &Lexicon,
) -> Option<&'t [Candidate]> {
    if context.is_empty() || tables.is_empty() {
        return None;
    }
    // Normalise each context pair once, lazily: most prompts need one or two.
    let mut normalised: Vec<Option<(String, String)>> = vec![None; context.len()];
    for t in tables {
        for (i, (q, a)) in context.iter().enumerate() {
            let (qt, at) = normalised[i].get_or_insert_with(|| {
                let (qt, slots) = template::question_template(q, lexicon);
                let at = template::answer_template(a, &slots, lexicon);
                (qt, at)
            });
            if *qt == t.parent {
                if let Some(c) = t.values.get(at.as_str()) {
                    return Some(c);
                }
            }
        }
    }
    None
}
