//! Fitting the prior: count the answer templates of every question template over a train
//! split, and the context tables ([`super::context`]) over its graphs.

use super::template::{self, description_key, Lexicon};
use super::{Candidate, FittedOn, PriorFile, TemplateStats, FORMAT, VERSION};
use crate::dataset::DriveLmData;
use std::collections::{BTreeMap, HashMap};

/// Candidates kept per template: more than the longest multiple-choice list of the
/// challenge (21 behaviour sentences, `convert_data.py`), so that a multiple-choice question
/// finds the most frequent of whichever options it offers.
pub const CANDIDATES: usize = 32;

/// The `k` most frequent answers, most frequent first, ties in text order.
pub(super) fn ranked_top(counts: HashMap<String, u64>, k: usize) -> Vec<Candidate> {
    let mut v = ranked(counts);
    v.truncate(k);
    v
}

fn ranked(counts: HashMap<String, u64>) -> Vec<Candidate> {
    let mut v: Vec<Candidate> = counts
        .into_iter()
        .map(|(answer, count)| Candidate { answer, count })
        .collect();
    v.sort_by(|a, b| b.count.cmp(&a.count).then_with(|| a.answer.cmp(&b.answer)));
    v
}

/// Fits a prior on `data` (read from `file`).
pub fn fit(data: &DriveLmData, file: &str) -> anyhow::Result<PriorFile> {
    let descriptions: Vec<String> = data
        .values()
        .flat_map(|s| s.key_frames.values())
        .flat_map(|f| f.key_object_infos.iter().flatten())
        .map(|(_, o)| description_key(&o.visual_description))
        .collect();
    let lexicon = Lexicon::new(descriptions)?;
    let mut counts: BTreeMap<String, HashMap<String, u64>> = BTreeMap::new();
    let (mut frames, mut qas) = (0u64, 0u64);
    for scene in data.values() {
        for frame in scene.key_frames.values() {
            frames += 1;
            for (_, _, qa) in frame.qa.in_order() {
                qas += 1;
                let (t, slots) = template::question_template(&qa.q, &lexicon);
                let a = template::answer_template(&qa.a, &slots, &lexicon);
                *counts.entry(t).or_default().entry(a).or_default() += 1;
            }
        }
    }
    anyhow::ensure!(qas > 0, "{file}: no QAs to fit a prior on");
    let mut overall: HashMap<String, u64> = HashMap::new();
    let templates = counts
        .into_iter()
        .map(|(t, answers)| {
            for (a, n) in &answers {
                if template::free_slots(a) == 0 && !a.contains("<C") && !a.contains("<D") {
                    *overall.entry(a.clone()).or_default() += n;
                }
            }
            let count = answers.values().sum();
            let all = ranked(answers);
            let slot_free = all
                .iter()
                .find(|c| template::free_slots(&c.answer) == 0)
                .filter(|c| !all.iter().take(CANDIDATES).any(|k| k.answer == c.answer))
                .cloned();
            let candidates = all.into_iter().take(CANDIDATES).collect();
            (
                t,
                TemplateStats {
                    count,
                    candidates,
                    slot_free,
                },
            )
        })
        .collect();
    let graphs = crate::agent::select::frames(data, &crate::agent::select::Selection::All)?;
    let (context, unordered) = super::context::fit_tables(&graphs, &lexicon, CANDIDATES);
    let fallback = ranked(overall)
        .into_iter()
        .next()
        .map(|c| c.answer)
        .unwrap_or_default();
    Ok(PriorFile {
        format: FORMAT.to_string(),
        version: VERSION,
        fitted_on: FittedOn {
            file: file.to_string(),
            frames,
            qas,
            unordered,
        },
        descriptions: lexicon.words().to_vec(),
        templates,
        context,
        fallback,
    })
}
