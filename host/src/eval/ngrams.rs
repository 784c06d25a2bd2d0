//! Words and n-gram counts of tokenised captions, shared by BLEU and CIDEr (both split
//! captions with Python's `str.split()`). Words are interned to integers, and n-grams of
//! the whole corpus to dense ids, so that per-caption lookups are array accesses.

use super::ptb::py_split;
use rustc_hash::FxHashMap as HashMap;

/// Highest n-gram order of BLEU-4 and CIDEr.
pub const MAX_N: usize = 4;

/// Dense id of an n-gram of the corpus.
pub type GramId = u32;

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

    /// Adds the words of `other` (interned apart, e.g. on another thread) and returns,
    /// for each id of `other`, the id of the same word here.
    pub fn merge(&mut self, other: &Vocab) -> Vec<u32> {
        let mut by_id: Vec<&str> = vec![""; other.ids.len()];
        for (w, &id) in &other.ids {
            by_id[id as usize] = w;
        }
        by_id.into_iter().map(|w| self.id(w)).collect()
    }
}

/// The n-gram counts of one caption (`precook` of the COCO scorers): for each order, the
/// n-grams in order of first occurrence with their counts.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct NgramCounts {
    /// Number of words.
    pub len: usize,
    /// `by_order[k]`: the (k+1)-grams and counts, first occurrence first.
    pub by_order: [Vec<(GramId, u32)>; MAX_N],
}

impl NgramCounts {
    /// Every n-gram of every order.
    pub fn grams(&self) -> impl Iterator<Item = &(GramId, u32)> {
        self.by_order.iter().flatten()
    }

    /// Renames the gram ids through `map` (see [`Grams::merge`]).
    pub fn remap(&mut self, map: &[GramId]) {
        for (g, _) in self.by_order.iter_mut().flatten() {
            *g = map[*g as usize];
        }
    }
}

/// The n-grams of a corpus. A (k+1)-gram is keyed by the id of its k-gram prefix and its
/// last word (one `u64`), so each window costs one lookup whatever its order.
#[derive(Debug, Default)]
pub struct Grams {
    ids: HashMap<u64, GramId>,
    /// Unigram ids by word id (`GramId::MAX`: none yet): words are dense, no hashing needed.
    unigrams: Vec<GramId>,
    /// Per gram, its key (prefix id, last word), to merge corpora counted apart.
    keys: Vec<u64>,
    /// Per gram: (caption stamp, index in that caption's list), to count within a caption.
    seen: Vec<(u32, u32)>,
    stamp: u32,
    /// Gram ids of the current caption's windows, reused.
    prefix: Vec<GramId>,
}

impl Grams {
    /// Number of distinct n-grams so far.
    pub fn len(&self) -> usize {
        self.seen.len()
    }

    /// True before any n-gram.
    pub fn is_empty(&self) -> bool {
        self.seen.is_empty()
    }

    fn intern(&mut self, prefix: GramId, word: u32) -> GramId {
        let key = (u64::from(prefix) << 32) | u64::from(word);
        let next = self.seen.len() as GramId;
        let id = if prefix == GramId::MAX {
            let w = word as usize;
            if w >= self.unigrams.len() {
                self.unigrams.resize(w + 1, GramId::MAX);
            }
            if self.unigrams[w] == GramId::MAX {
                self.unigrams[w] = next;
            }
            self.unigrams[w]
        } else {
            *self.ids.entry(key).or_insert(next)
        };
        if id == next {
            self.seen.push((0, 0));
            self.keys.push(key);
        }
        id
    }

    /// Adds the n-grams of `other` (counted apart over the same word ids) and returns, for
    /// each gram id of `other`, the id of the same n-gram here. A gram's prefix is always
    /// interned before it, so one pass in id order translates prefixes as it goes.
    pub fn merge(&mut self, other: &Grams) -> Vec<GramId> {
        let mut map: Vec<GramId> = Vec::with_capacity(other.keys.len());
        for &key in &other.keys {
            let prefix = (key >> 32) as GramId;
            let prefix = if prefix == GramId::MAX {
                prefix
            } else {
                map[prefix as usize]
            };
            map.push(self.intern(prefix, key as u32));
        }
        map
    }

    /// Counts the n-grams of `words`, orders 1 to 4.
    pub fn count(&mut self, words: &[u32]) -> NgramCounts {
        self.stamp += 1;
        let mut c = NgramCounts {
            len: words.len(),
            ..Default::default()
        };
        // `prefix[i]`: the id of the k-gram starting at word i, for the current k.
        let mut prefix = std::mem::take(&mut self.prefix);
        prefix.clear();
        prefix.resize(words.len(), GramId::MAX);
        for k in 1..=MAX_N {
            if words.len() < k {
                break;
            }
            let list = &mut c.by_order[k - 1];
            list.reserve(words.len() + 1 - k);
            for i in 0..=words.len() - k {
                let id = self.intern(prefix[i], words[i + k - 1]);
                prefix[i] = id;
                let slot = &mut self.seen[id as usize];
                if slot.0 == self.stamp {
                    list[slot.1 as usize].1 += 1;
                } else {
                    *slot = (self.stamp, list.len() as u32);
                    list.push((id, 1));
                }
            }
        }
        self.prefix = prefix;
        c
    }
}

/// A dense map from gram id to a value, reset after each use by touching only what was set.
#[derive(Debug, Clone)]
pub struct Scratch<T: Copy + Default> {
    values: Vec<T>,
    touched: Vec<GramId>,
}

impl<T: Copy + Default> Scratch<T> {
    /// A map over `n` gram ids.
    pub fn new(n: usize) -> Self {
        Scratch {
            values: vec![T::default(); n],
            touched: Vec::new(),
        }
    }

    /// Sets `id` to `f(old value)`.
    pub fn update(&mut self, id: GramId, f: impl FnOnce(T) -> T) {
        let v = &mut self.values[id as usize];
        *v = f(*v);
        self.touched.push(id);
    }

    /// The value of `id` (the default when unset).
    pub fn get(&self, id: GramId) -> T {
        self.values[id as usize]
    }

    /// Resets every value set since the last clear.
    pub fn clear(&mut self) {
        for &id in &self.touched {
            self.values[id as usize] = T::default();
        }
        self.touched.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_in_first_occurrence_order() {
        let mut v = Vocab::default();
        let mut g = Grams::default();
        let c = g.count(&v.words("a b a b c"));
        let ids = |list: &[(GramId, u32)]| list.iter().map(|x| x.1).collect::<Vec<_>>();
        assert_eq!(c.len, 5);
        assert_eq!(ids(&c.by_order[0]), [2, 2, 1], "a, b, c");
        assert_eq!(ids(&c.by_order[1]), [2, 1, 1], "a b, b a, b c");
        assert_eq!(c.by_order[3].len(), 2);
        // The same n-gram in another caption has the same id.
        let d = g.count(&v.words("b c"));
        assert_eq!(d.by_order[1][0].0, c.by_order[1][2].0);
        assert_eq!(g.count(&[]).grams().count(), 0);
    }
}
