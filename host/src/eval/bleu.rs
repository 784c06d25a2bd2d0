//! Corpus BLEU-1..4 as pycocoevalcap 1.2 computes it (`bleu_scorer.py`, option
//! "closest"): clipped n-gram counts and lengths summed over the corpus as integers, the
//! tiny and small epsilons (1e-15, 1e-9), and the brevity penalty on the summed lengths.

use super::ngrams::{NgramCounts, Scratch, MAX_N};

/// What one hypothesis contributes (`cook_test`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BleuStats {
    /// Hypothesis length in words.
    pub testlen: usize,
    /// The reference length closest to it (ties to the shorter).
    pub reflen: usize,
    /// Hypothesis n-grams per order, `max(0, len - k + 1)`.
    pub guess: [u64; MAX_N],
    /// Clipped matches per order.
    pub correct: [u64; MAX_N],
}

const TINY: f64 = 1e-15;
const SMALL: f64 = 1e-9;

/// Statistics of `hyp` against its references; `scratch` spans the corpus's gram ids.
pub fn stats(hyp: &NgramCounts, refs: &[&NgramCounts], scratch: &mut Scratch<u32>) -> BleuStats {
    let testlen = hyp.len;
    // min over (|l - testlen|, l): the closest length, the shorter on a tie.
    let reflen = refs
        .iter()
        .map(|r| (r.len.abs_diff(testlen), r.len))
        .min()
        .map_or(0, |(_, l)| l);
    // The highest count of each n-gram over the references.
    for r in refs {
        for &(g, count) in r.grams() {
            scratch.update(g, |old| old.max(count));
        }
    }
    let mut guess = [0u64; MAX_N];
    let mut correct = [0u64; MAX_N];
    for k in 0..MAX_N {
        guess[k] = (testlen + 1).saturating_sub(k + 1) as u64;
        for &(g, count) in &hyp.by_order[k] {
            correct[k] += u64::from(scratch.get(g).min(count));
        }
    }
    scratch.clear();
    BleuStats {
        testlen,
        reflen,
        guess,
        correct,
    }
}

/// BLEU for summed statistics, also used per sentence.
pub fn score(
    testlen: usize,
    reflen: usize,
    guess: &[u64; MAX_N],
    correct: &[u64; MAX_N],
) -> [f64; MAX_N] {
    let mut bleus = [0.0; MAX_N];
    let mut bleu = 1.0f64;
    for k in 0..MAX_N {
        bleu *= (correct[k] as f64 + TINY) / (guess[k] as f64 + SMALL);
        bleus[k] = bleu.powf(1.0 / (k + 1) as f64);
    }
    let ratio = (testlen as f64 + TINY) / (reflen as f64 + SMALL);
    if ratio < 1.0 {
        let bp = (1.0 - 1.0 / ratio).exp();
        for b in &mut bleus {
            *b *= bp;
        }
    }
    bleus
}

/// Corpus BLEU-1..4 and the per-sentence values (`bleu_list`).
pub fn corpus(stats: &[BleuStats]) -> ([f64; MAX_N], Vec<[f64; MAX_N]>) {
    let (mut testlen, mut reflen) = (0usize, 0usize);
    let mut guess = [0u64; MAX_N];
    let mut correct = [0u64; MAX_N];
    for s in stats {
        testlen += s.testlen;
        reflen += s.reflen;
        for k in 0..MAX_N {
            guess[k] += s.guess[k];
            correct[k] += s.correct[k];
        }
    }
    let per = stats
        .iter()
        .map(|s| score(s.testlen, s.reflen, &s.guess, &s.correct))
        .collect();
    (score(testlen, reflen, &guess, &correct), per)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::ngrams::{Grams, Vocab};

    struct Corpus {
        v: Vocab,
        g: Grams,
    }

    fn corpus_of() -> Corpus {
        Corpus {
            v: Vocab::default(),
            g: Grams::default(),
        }
    }

    fn counts(c: &mut Corpus, s: &str) -> NgramCounts {
        let w = c.v.words(s);
        c.g.count(&w)
    }

    fn stats(h: &NgramCounts, refs: &[&NgramCounts]) -> BleuStats {
        super::stats(h, refs, &mut Scratch::new(1000))
    }

    #[test]
    fn perfect_match_is_one_and_empty_is_tiny() {
        let mut v = corpus_of();
        let a = counts(&mut v, "the car turns left now");
        let s = stats(&a, &[&a]);
        assert_eq!(s.correct, [5, 4, 3, 2]);
        let (b, _) = corpus(&[s]);
        for x in b {
            // The 1e-9 in the denominators keeps it just below 1 (5 / (5 + 1e-9) ...).
            assert!((x - 1.0).abs() < 1e-8, "{x}");
        }
        let e = counts(&mut v, "");
        let (b, _) = corpus(&[stats(&e, &[&a])]);
        assert!(b[0] < 1e-10);
    }

    #[test]
    fn closest_reference_length_ties_to_the_shorter() {
        let mut v = corpus_of();
        let h = counts(&mut v, "a b c d");
        let r3 = counts(&mut v, "a b c");
        let r5 = counts(&mut v, "a b c d e");
        assert_eq!(stats(&h, &[&r5, &r3]).reflen, 3);
        // Clipping: "a a a" against "a" counts one match.
        let h = counts(&mut v, "a a a");
        let r = counts(&mut v, "a");
        assert_eq!(stats(&h, &[&r]).correct[0], 1);
    }
}
