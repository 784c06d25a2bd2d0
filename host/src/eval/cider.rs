//! CIDEr-D as pycocoevalcap 1.2 computes it (`cider_scorer.py`, n = 4, sigma = 6):
//! document frequencies over the references of the whole corpus, tf-idf vectors, clipped
//! similarity, the Gaussian length penalty on bigram counts computed as a power of e (not
//! `exp`: the last bit differs), numpy means.

use super::ngrams::{GramId, NgramCounts, Scratch, MAX_N};
use super::npmean::np_mean;
use rayon::prelude::*;

const SIGMA: f64 = 6.0;

/// A caption's tf-idf vector, aligned with its [`NgramCounts`] (same order, same index).
struct TfIdf<'a> {
    counts: &'a NgramCounts,
    vec: [Vec<f64>; MAX_N],
    norm: [f64; MAX_N],
    length: u64,
}

fn counts2vec<'a>(c: &'a NgramCounts, df: &[f64], ref_len: f64) -> TfIdf<'a> {
    let mut vec: [Vec<f64>; MAX_N] = Default::default();
    let mut norm = [0.0f64; MAX_N];
    let mut length = 0u64;
    for (n, grams) in c.by_order.iter().enumerate() {
        vec[n].reserve(grams.len());
        for &(g, tf) in grams {
            let d = df[g as usize].max(1.0).ln();
            let v = f64::from(tf) * (ref_len - d);
            vec[n].push(v);
            norm[n] += v.powf(2.0);
            if n == 1 {
                length += u64::from(tf);
            }
        }
    }
    TfIdf {
        counts: c,
        vec,
        norm: norm.map(f64::sqrt),
        length,
    }
}

/// Cosine similarities per order with the length penalty; `r_weights` holds the
/// reference's weights by gram id.
// Orders index four parallel arrays of the two vectors; a range loop reads best.
#[allow(clippy::needless_range_loop)]
fn sim(h: &TfIdf, r: &TfIdf, r_weights: &Scratch<f64>) -> [f64; MAX_N] {
    let delta = h.length as f64 - r.length as f64;
    let mut val = [0.0f64; MAX_N];
    for n in 0..MAX_N {
        for (&(g, _), hv) in h.counts.by_order[n].iter().zip(&h.vec[n]) {
            let rv = r_weights.get(g);
            val[n] += hv.min(rv) * rv;
        }
        if h.norm[n] != 0.0 && r.norm[n] != 0.0 {
            val[n] /= h.norm[n] * r.norm[n];
        }
        val[n] *= std::f64::consts::E.powf(-(delta.powf(2.0)) / (2.0 * SIGMA.powf(2.0)));
    }
    val
}

/// Corpus CIDEr-D and the per-caption scores, for hypotheses and their references;
/// `grams` is the number of distinct gram ids of the corpus.
pub fn cider<R: AsRef<[NgramCounts]> + Sync>(
    hyps: &[NgramCounts],
    refs: &[R],
    grams: usize,
) -> (f64, Vec<f64>) {
    // Document frequency: each n-gram counted once per image, over its references.
    let mut df = vec![0.0f64; grams];
    let mut seen: Vec<usize> = vec![usize::MAX; grams];
    for (image, image_refs) in refs.iter().enumerate() {
        for r in image_refs.as_ref() {
            for &(g, _) in r.grams() {
                if seen[g as usize] != image {
                    seen[g as usize] = image;
                    df[g as usize] += 1.0;
                }
            }
        }
    }
    let ref_len = (refs.len() as f64).ln();
    let scores: Vec<f64> = hyps
        .par_iter()
        .zip(refs.par_iter())
        .map_init(
            || Scratch::<f64>::new(grams),
            |weights, (h, image_refs)| {
                let hv = counts2vec(h, &df, ref_len);
                let image_refs = image_refs.as_ref();
                let mut score = [0.0f64; MAX_N];
                for r in image_refs {
                    let rv = counts2vec(r, &df, ref_len);
                    for (n, list) in r.by_order.iter().enumerate() {
                        for (&(g, _), &w) in list.iter().zip(&rv.vec[n]) {
                            weights.update(g as GramId, |_| w);
                        }
                    }
                    let s = sim(&hv, &rv, weights);
                    weights.clear();
                    for n in 0..MAX_N {
                        score[n] += s[n];
                    }
                }
                let mut avg = np_mean(&score);
                avg /= image_refs.len() as f64;
                avg *= 10.0;
                avg
            },
        )
        .collect();
    (np_mean(&scores), scores)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::ngrams::{Grams, Vocab};

    #[test]
    fn identical_captions_in_a_corpus_score_ten_times_the_idf_weight() {
        let mut v = Vocab::default();
        let mut g = Grams::default();
        let caps = [
            "a red car turns left",
            "the bus stops here",
            "a truck goes straight",
        ];
        let counts: Vec<NgramCounts> = caps.iter().map(|c| g.count(&v.words(c))).collect();
        let refs: Vec<Vec<NgramCounts>> = counts.iter().map(|c| vec![c.clone()]).collect();
        let (score, per) = cider(&counts, &refs, g.len());
        // Each hypothesis equals its reference: cosine 1 for every order, no length penalty.
        for s in &per {
            assert!((s - 10.0).abs() < 1e-12, "{s}");
        }
        assert!((score - 10.0).abs() < 1e-12);
        // A single image: idf is ln(1) - ln(1) = 0 everywhere, so the score is 0.
        let (one, _) = cider(&counts[..1], &refs[..1], g.len());
        assert_eq!(one, 0.0);
    }
}
