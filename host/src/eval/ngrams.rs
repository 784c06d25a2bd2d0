//! Words and n-gram counts of tokenised captions, shared by BLEU and CIDEr (both split
//! captions with Python's `str.split()`). Words are interned to integers so that n-grams
//! are small fixed arrays.

use super::ptb::py_split;
use rustc_hash::FxHashMap as HashMap;

/// Highest n-gram order of BLEU-4 and CIDEr.
pub const MAX_N: usize = 4;

/// An n-gram of interned words; slots past its order hold `u32::MAX`.
pub type Gram = [u32; MAX_N];

/// Interned words.
#[derive(Debug, Default)]
pub struct Vocab {
    ids: HashMap<String, u32>,
}

impl Vocab {
    /// The words of `caption` (`caption.split()`), interned.
    pub fn words(&mut self, caption: &str) -> Vec<u32> {
        py_split(caption).map(|w| self.id(w)).collect()
    }

    /// The id of one word.
    pub fn id(&mut self, w: &str) -> u32 {
        if let Some(&id) = self.ids.get(w) {
            return id;
        }
        let id = self.ids.len() as u32;
        self.ids.insert(w.to_string(), id);
        id
    }
}

/// The n-gram counts of one caption (`precook` of the COCO scorers): for each order, the
/// n-grams in order of first occurrence with their counts.
#[derive(Debug, Clone, Default)]
pub struct NgramCounts {
    /// Number of words.
    pub len: usize,
    /// `by_order[k]`: the (k+1)-grams and counts, first occurrence first.
    pub by_order: [Vec<(Gram, u32)>; MAX_N],
    index: HashMap<Gram, usize>,
}

impl NgramCounts {
    /// Counts the n-grams of `words`, orders 1 to 4.
    pub fn new(words: &[u32]) -> Self {
        let mut c = NgramCounts {
            len: words.len(),
            index: HashMap::with_capacity_and_hasher(words.len() * MAX_N, Default::default()),
            ..Default::default()
        };
        for k in 1..=MAX_N {
            if words.len() < k {
                break;
            }
            for w in words.windows(k) {
                let mut g = [u32::MAX; MAX_N];
                g[..k].copy_from_slice(w);
                match c.index.get(&g) {
                    Some(&i) => c.by_order[k - 1][i].1 += 1,
                    None => {
                        c.index.insert(g, c.by_order[k - 1].len());
                        c.by_order[k - 1].push((g, 1));
                    }
                }
            }
        }
        c
    }

    /// Where `g` is in `by_order` (its order is implied by the gram).
    pub fn position(&self, g: &Gram) -> Option<usize> {
        self.index.get(g).copied()
    }

    /// The count of `g` (0 when absent).
    pub fn get(&self, g: &Gram) -> u32 {
        let order = g.iter().take_while(|&&w| w != u32::MAX).count();
        match (self.index.get(g), order.checked_sub(1)) {
            (Some(&i), Some(k)) => self.by_order[k][i].1,
            _ => 0,
        }
    }

    /// Every n-gram of every order.
    pub fn grams(&self) -> impl Iterator<Item = &(Gram, u32)> {
        self.by_order.iter().flatten()
    }
}
