//! The language part of the challenge: one call of the COCO caption evaluator over all
//! scored tag-2 answers (BLEU-1..4, ROUGE_L, CIDEr), with its tokenisation.

use super::ngrams::{Grams, NgramCounts, Scratch, Vocab};
use super::npmean::np_mean;
use super::{bleu, cider, ptb, rouge};
use rayon::prelude::*;
use serde::Serialize;

/// Corpus scores, in the evaluator's key order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LanguageScores {
    /// BLEU-1..4.
    #[serde(rename = "Bleu")]
    pub bleu: [f64; 4],
    /// ROUGE-L.
    #[serde(rename = "ROUGE_L")]
    pub rouge_l: f64,
    /// CIDEr(-D).
    #[serde(rename = "CIDEr")]
    pub cider: f64,
}

/// One caption's own scores (the evaluator's `imgToEval`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaptionScores {
    /// The tokenised prediction.
    pub tokens: String,
    /// The tokenised reference.
    pub reference_tokens: String,
    /// Sentence BLEU-1..4.
    pub bleu: [f64; 4],
    /// ROUGE-L.
    pub rouge_l: f64,
    /// CIDEr of this caption within the corpus.
    pub cider: f64,
}

/// Corpus and per-caption scores.
#[derive(Debug, Clone, PartialEq)]
pub struct LanguageEval {
    /// The corpus figures.
    pub scores: LanguageScores,
    /// Per caption, in input order.
    pub captions: Vec<CaptionScores>,
    /// Lines the tokenizer produced beyond one per caption (line breaks inside captions,
    /// which shift later captions, as in the reference).
    pub extra_lines: [usize; 2],
}

/// The ground-truth rewrite of the evaluator (bckim92 `language_evaluation`): `_UNK` ->
/// `_UNKNOWN`, a plain substring replacement.
pub fn rewrite_reference(gt: &str) -> String {
    gt.replace("_UNK", "_UNKNOWN")
}

/// Scores `predictions` against one reference each.
pub fn evaluate(predictions: &[&str], references: &[&str]) -> Result<LanguageEval, String> {
    if predictions.is_empty() {
        return Err(
            "no scored language answers (tag 2): the caption evaluator needs at least one".into(),
        );
    }
    assert_eq!(
        predictions.len(),
        references.len(),
        "one reference per prediction"
    );
    let refs: Vec<String> = references.iter().map(|r| rewrite_reference(r)).collect();
    let (gts, res) = rayon::join(
        || ptb::coco_tokenize(&refs),
        || ptb::coco_tokenize(predictions),
    );
    let ((gts, gt_lines), (res, res_lines)) = (gts?, res?);
    // ROUGE (its own interned tokens: it splits on single spaces, not `split()`) runs
    // beside the n-gram pipeline of BLEU and CIDEr; ids only need to be consistent within
    // each, so the two vocabularies may differ.
    let (rouge_each, ((bleu_corpus, bleu_each), (cider_corpus, cider_each))) = rayon::join(
        || {
            let mut vocab = Vocab::default();
            let mut split_ids =
                |c: &str| -> Vec<u32> { c.split(' ').map(|w| vocab.id(w)).collect() };
            let gt_rouge: Vec<Vec<u32>> = gts.iter().map(|c| split_ids(c)).collect();
            let res_rouge: Vec<Vec<u32>> = res.iter().map(|c| split_ids(c)).collect();
            res_rouge
                .par_iter()
                .zip(gt_rouge.par_iter())
                .map(|(h, r)| rouge::rouge_l_ids(h, std::slice::from_ref(r)))
                .collect::<Vec<f64>>()
        },
        || {
            let mut vocab = Vocab::default();
            let gt_words: Vec<Vec<u32>> = gts.iter().map(|c| vocab.words(c)).collect();
            let res_words: Vec<Vec<u32>> = res.iter().map(|c| vocab.words(c)).collect();
            let mut grams = Grams::default();
            let gt_counts: Vec<NgramCounts> = gt_words.iter().map(|w| grams.count(w)).collect();
            let res_counts: Vec<NgramCounts> = res_words.iter().map(|w| grams.count(w)).collect();
            let n_grams = grams.len();
            rayon::join(
                || {
                    let mut scratch = Scratch::new(n_grams);
                    let stats: Vec<bleu::BleuStats> = res_counts
                        .iter()
                        .zip(&gt_counts)
                        .map(|(h, r)| bleu::stats(h, &[r], &mut scratch))
                        .collect();
                    bleu::corpus(&stats)
                },
                || {
                    let refs_counts: Vec<Vec<NgramCounts>> =
                        gt_counts.iter().map(|c| vec![c.clone()]).collect();
                    cider::cider(&res_counts, &refs_counts, n_grams)
                },
            )
        },
    );
    let captions = (0..res.len())
        .map(|i| CaptionScores {
            tokens: res[i].clone(),
            reference_tokens: gts[i].clone(),
            bleu: bleu_each[i],
            rouge_l: rouge_each[i],
            cider: cider_each[i],
        })
        .collect();
    Ok(LanguageEval {
        scores: LanguageScores {
            bleu: bleu_corpus,
            rouge_l: np_mean(&rouge_each),
            cider: cider_corpus,
        },
        captions,
        extra_lines: [gt_lines - references.len(), res_lines - predictions.len()],
    })
}
