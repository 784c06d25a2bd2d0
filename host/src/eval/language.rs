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

/// Whether `caption.split(" ")` and `caption.split()` give the same words: it is not
/// empty, and its only whitespace is single spaces between words.
fn splits_alike(caption: &str) -> bool {
    let b = caption.as_bytes();
    if b.is_empty() || b[0] == b' ' || b[b.len() - 1] == b' ' {
        return false;
    }
    if caption.is_ascii() {
        // ASCII whitespace to Python: 9..=13, 28..=31 and the space.
        let mut space = false;
        b.iter().all(|&c| {
            let ok = if c == b' ' {
                !space
            } else {
                !matches!(c, 9..=13 | 28..=31)
            };
            space = c == b' ';
            ok
        })
    } else {
        !caption.contains("  ") && !caption.chars().any(|c| c != ' ' && ptb::is_py_space(c))
    }
}

/// Where to cut `items` into at most `pieces` (at least 1) runs of about equal `weight`:
/// the boundaries, from 0 to `items.len()`, without repeats. Cut `j` follows the first item
/// after cut `j - 1` at which the running weight reaches `j / pieces` of the total, so an
/// item heavier than a share delays the following cuts by one item each.
fn cuts<T>(items: &[T], pieces: usize, weight: impl Fn(&T) -> usize) -> Vec<usize> {
    let total: usize = items.iter().map(&weight).sum();
    let mut cuts = vec![0];
    let mut acc = 0;
    for (i, x) in items.iter().enumerate() {
        acc += weight(x);
        if cuts.len() < pieces && acc * pieces >= total * cuts.len() {
            cuts.push(i + 1);
        }
    }
    cuts.push(items.len());
    cuts.dedup();
    cuts
}

/// A caption's ROUGE tokens, and its BLEU words when they differ from those.
type Split = (Vec<u32>, Option<Vec<u32>>);

/// Interns the captions' words, each half on its own thread and vocabulary, the second
/// then renamed into the first.
fn intern(captions: &[&str]) -> Vec<Split> {
    let split_all = |caps: &[&str]| {
        let mut vocab = Vocab::default();
        let split: Vec<Split> = caps
            .iter()
            .map(|c| {
                let rouge: Vec<u32> = c.split(' ').map(|w| vocab.id(w)).collect();
                let words = (!splits_alike(c)).then(|| vocab.words(c));
                (rouge, words)
            })
            .collect();
        (vocab, split)
    };
    let halfway = cuts(captions, 2, |c| c.len()).get(1).copied().unwrap_or(0);
    let (first, second) = captions.split_at(halfway);
    let ((mut vocab, mut a), (other, mut b)) =
        rayon::join(|| split_all(first), || split_all(second));
    let map = vocab.merge(&other);
    b.par_iter_mut().for_each(|(rouge, words)| {
        for w in rouge.iter_mut().chain(words.iter_mut().flatten()) {
            *w = map[*w as usize];
        }
    });
    a.append(&mut b);
    a
}

/// Pieces the n-gram counting is cut into: more than the two cores, so that the pool
/// balances them with ROUGE, which runs beside.
const GRAM_PIECES: usize = 4;

/// The n-gram counts of the captions' words and the number of distinct n-grams: pieces of
/// about equal size counted on the thread pool, each with its own n-gram ids, then renamed
/// into the first piece's.
fn count_grams(words: &[&[u32]]) -> (Vec<NgramCounts>, usize) {
    let mut pieces: Vec<(Grams, Vec<NgramCounts>)> = cuts(words, GRAM_PIECES, |w| w.len())
        .par_windows(2)
        .map(|span| {
            let mut grams = Grams::default();
            let counts: Vec<NgramCounts> = words[span[0]..span[1]]
                .iter()
                .map(|w| grams.count(w))
                .collect();
            (grams, counts)
        })
        .collect();
    if pieces.is_empty() {
        return (Vec::new(), 0);
    }
    let (mut grams, mut all) = pieces.remove(0);
    for (other, mut counts) in pieces {
        let map = grams.merge(&other);
        counts.par_iter_mut().for_each(|c| c.remap(&map));
        all.append(&mut counts);
    }
    (all, grams.len())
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
    // One interning pass gives ROUGE its tokens (`split(" ")`) and BLEU and CIDEr theirs
    // (`split()`): the same list whenever the two splits agree, as they do on nearly every
    // tokenised caption (words joined by single spaces). Ids are shared, which is harmless:
    // each metric only compares ids of its own lists.
    let captions: Vec<&str> = gts.iter().chain(&res).map(String::as_str).collect();
    let split = intern(&captions);
    let (gt_split, res_split) = split.split_at(gts.len());
    let (rouge_each, ((bleu_corpus, bleu_each), (cider_corpus, cider_each))) = rayon::join(
        || {
            res_split
                .par_iter()
                .zip(gt_split.par_iter())
                .map(|(h, r)| rouge::rouge_l_ids(&h.0, std::slice::from_ref(&r.0)))
                .collect::<Vec<f64>>()
        },
        || {
            let words: Vec<&[u32]> = split
                .iter()
                .map(|w| w.1.as_deref().unwrap_or(&w.0))
                .collect();
            let (counts, n_grams) = count_grams(&words);
            let (gt_counts, res_counts) = counts.split_at(gts.len());
            rayon::join(
                || {
                    let mut scratch = Scratch::new(n_grams);
                    let stats: Vec<bleu::BleuStats> = res_counts
                        .iter()
                        .zip(gt_counts)
                        .map(|(h, r)| bleu::stats(h, &[r], &mut scratch))
                        .collect();
                    bleu::corpus(&stats)
                },
                || {
                    let refs_counts: Vec<&[NgramCounts]> =
                        gt_counts.iter().map(std::slice::from_ref).collect();
                    cider::cider(res_counts, &refs_counts, n_grams)
                },
            )
        },
    );
    let captions = res
        .into_iter()
        .zip(gts)
        .enumerate()
        .map(|(i, (tokens, reference_tokens))| CaptionScores {
            tokens,
            reference_tokens,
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

#[cfg(test)]
mod split_tests {
    use super::{cuts, splits_alike};
    use proptest::prelude::*;

    #[test]
    fn cuts_at_the_first_item_that_reaches_each_share() {
        assert_eq!(cuts(&[1, 1, 1, 1], 2, |w| *w), [0, 2, 4]);
        assert_eq!(cuts(&[3, 1, 1, 1], 2, |w| *w), [0, 1, 4]);
        assert_eq!(cuts(&[1, 1, 1, 1, 1, 1, 1, 1], 4, |w| *w), [0, 2, 4, 6, 8]);
        // A heavy item passes several shares: the later cuts follow one item each, and
        // pieces run out at the end (never empty ones).
        assert_eq!(cuts(&[1, 9, 1, 1], 4, |w| *w), [0, 2, 3, 4]);
        assert_eq!(cuts(&[1, 9, 1, 1, 1, 1], 4, |w| *w), [0, 2, 3, 4, 6]);
        assert_eq!(cuts(&[0, 0], 2, |w| *w), [0, 1, 2]);
        assert_eq!(cuts::<usize>(&[], 4, |w| *w), [0]);
    }

    proptest! {
        /// The boundaries start at 0, end at the length, increase strictly, and give at
        /// most the asked number of pieces.
        #[test]
        fn cuts_cover_the_items_in_order(
            w in prop::collection::vec(0usize..50, 0..40),
            pieces in 1usize..6,
        ) {
            let c = cuts(&w, pieces, |x| *x);
            prop_assert_eq!(c[0], 0);
            prop_assert_eq!(*c.last().unwrap(), w.len());
            prop_assert!(c.windows(2).all(|p| p[0] < p[1]));
            prop_assert!(c.len() <= pieces + 1);
        }

        #[test]
        fn splits_alike_exactly_when_the_two_splits_agree(
            s in "[ a\t\n\x0b\x0c\r\x1c\x1fb\u{a0}\u{2003}\u{85}]{0,8}"
        ) {
            let by_space: Vec<&str> = s.split(' ').collect();
            let by_py: Vec<&str> = crate::eval::ptb::py_split(&s).collect();
            prop_assert_eq!(splits_alike(&s), by_space == by_py, "{:?}", s);
        }
    }
}
