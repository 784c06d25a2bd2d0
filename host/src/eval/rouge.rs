//! ROUGE-L as pycocoevalcap 1.2 computes it (`rouge.py`): tokens by `split(" ")` (an empty
//! caption is one empty token), longest common subsequence, best precision and best recall
//! over the references taken separately, F with beta = 1.2; the corpus score is numpy's mean.

/// ROUGE-L of one candidate against its references.
pub fn rouge_l(candidate: &str, refs: &[&str]) -> f64 {
    let c: Vec<&str> = candidate.split(' ').collect();
    let refs: Vec<Vec<&str>> = refs.iter().map(|r| r.split(' ').collect()).collect();
    rouge_l_tokens(&c, &refs)
}

/// ROUGE-L of tokens (already split with `split(" ")`; any comparable token type).
pub fn rouge_l_tokens<T: PartialEq, R: AsRef<[T]>>(c: &[T], refs: &[R]) -> f64 {
    let beta2 = 1.2f64.powf(2.0);
    let mut prec_max = f64::NEG_INFINITY;
    let mut rec_max = f64::NEG_INFINITY;
    for r in refs {
        let r = r.as_ref();
        let lcs = lcs(r, c) as f64;
        prec_max = prec_max.max(lcs / c.len() as f64);
        rec_max = rec_max.max(lcs / r.len() as f64);
    }
    if prec_max != 0.0 && rec_max != 0.0 {
        ((1.0 + beta2) * prec_max * rec_max) / (rec_max + beta2 * prec_max)
    } else {
        0.0
    }
}

/// Length of the longest common subsequence.
pub fn lcs<T: PartialEq>(a: &[T], b: &[T]) -> usize {
    let (long, short) = if a.len() < b.len() { (b, a) } else { (a, b) };
    let mut prev = vec![0usize; short.len() + 1];
    let mut cur = vec![0usize; short.len() + 1];
    for x in long {
        for (j, y) in short.iter().enumerate() {
            cur[j + 1] = if x == y {
                prev[j] + 1
            } else {
                prev[j + 1].max(cur[j])
            };
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[short.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lcs_and_f_measure() {
        assert_eq!(lcs(&["a", "b", "c", "d"], &["a", "c", "d", "x"]), 3);
        assert_eq!(
            rouge_l("a b", "a b".split('|').collect::<Vec<_>>().as_slice()),
            1.0
        );
        // P = 1/2, R = 1/3: F = 2.44 * (1/6) / (1/3 + 1.44 / 2)
        let f = rouge_l("a x", &["a y z"]);
        let (p, r) = (0.5f64, 1.0f64 / 3.0);
        assert_eq!(f, ((1.0 + 1.44) * p * r) / (r + 1.44 * p));
        assert_eq!(rouge_l("", &["a"]), 0.0);
        assert_eq!(
            rouge_l("", &[""]),
            1.0,
            "two empty captions are one equal empty token"
        );
    }
}
