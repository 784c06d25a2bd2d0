//! ROUGE-L as pycocoevalcap 1.2 computes it (`rouge.py`): tokens by `split(" ")` (an empty
//! caption is one empty token), longest common subsequence, best precision and best recall
//! over the references taken separately, F with beta = 1.2; the corpus score is numpy's mean.

/// ROUGE-L of one candidate against its references.
pub fn rouge_l(candidate: &str, refs: &[&str]) -> f64 {
    let c: Vec<&str> = candidate.split(' ').collect();
    let refs: Vec<Vec<&str>> = refs.iter().map(|r| r.split(' ').collect()).collect();
    rouge_l_tokens(&c, &refs)
}

/// ROUGE-L of interned tokens (already split with `split(" ")`).
pub fn rouge_l_ids<R: AsRef<[u32]>>(c: &[u32], refs: &[R]) -> f64 {
    rouge_with(c, refs, lcs_bits)
}

/// ROUGE-L of tokens (already split with `split(" ")`; any comparable token type).
pub fn rouge_l_tokens<T: PartialEq, R: AsRef<[T]>>(c: &[T], refs: &[R]) -> f64 {
    rouge_with(c, refs, |a, b| lcs(a, b))
}

fn rouge_with<T, R: AsRef<[T]>>(c: &[T], refs: &[R], lcs: impl Fn(&[T], &[T]) -> usize) -> f64 {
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

/// Length of the longest common subsequence of interned tokens, 64 positions per machine
/// word (the bit-vector recurrence of Crochemore et al. 2001: V' = (V + (V & M)) | (V & !M),
/// the LCS is the number of zero bits of V). Exact, like the table.
pub fn lcs_bits(a: &[u32], b: &[u32]) -> usize {
    let (short, long) = if a.len() <= b.len() { (a, b) } else { (b, a) };
    let m = short.len();
    if m == 0 {
        return 0;
    }
    let words = m.div_ceil(64);
    let mut masks: rustc_hash::FxHashMap<u32, Vec<u64>> = Default::default();
    for (i, t) in short.iter().enumerate() {
        masks.entry(*t).or_insert_with(|| vec![0; words])[i / 64] |= 1 << (i % 64);
    }
    let mut v = vec![!0u64; words];
    for t in long {
        let Some(mask) = masks.get(t) else { continue };
        let mut carry = false;
        for (vw, mw) in v.iter_mut().zip(mask) {
            let u = *vw & mw;
            let (s1, c1) = vw.overflowing_add(u);
            let (s2, c2) = s1.overflowing_add(u64::from(carry));
            carry = c1 || c2;
            *vw = s2 | (*vw & !mw);
        }
    }
    let ones: usize = v.iter().map(|w| w.count_ones() as usize).sum();
    // Bits past `m` in the last word stay set (they never match).
    let padding = words * 64 - m;
    m - (ones - padding)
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
    fn bit_vector_lcs_equals_the_table() {
        // Deterministic pseudo-random sequences over small alphabets, lengths across the
        // 64-bit word boundaries.
        let mut x = 12345u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for case in 0..400 {
            let la = (next() % 150) as usize;
            let lb = (next() % 150) as usize;
            let alpha = 2 + (case % 7) as u64;
            let a: Vec<u32> = (0..la).map(|_| (next() % alpha) as u32).collect();
            let b: Vec<u32> = (0..lb).map(|_| (next() % alpha) as u32).collect();
            assert_eq!(lcs_bits(&a, &b), lcs(&a, &b), "{a:?} {b:?}");
        }
    }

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
