//! Rows of bits over a frame's QA positions: sets of QAs, one row per QA, tag or stage.
//! A frame holds tens of QAs, so a row is a word or two; the graph joins, intersects and
//! counts its edge sets with word operations instead of sorting and deduplicating edge
//! lists (which cost more than the rest of the runner with a fast backend).

/// `rows` sets over `0..width`, stored row-major in 64-bit words.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct QaBits {
    words: usize,
    data: Vec<u64>,
}

const WORD: usize = u64::BITS as usize;

impl QaBits {
    /// `rows` empty sets over `0..width`.
    pub(crate) fn new(rows: usize, width: usize) -> QaBits {
        let words = width.div_ceil(WORD);
        QaBits {
            words,
            data: vec![0; rows * words],
        }
    }

    /// Words per row.
    pub(crate) fn words(&self) -> usize {
        self.words
    }

    /// How many rows.
    pub(crate) fn rows(&self) -> usize {
        self.data.len().checked_div(self.words).unwrap_or(0)
    }

    /// The transpose of a square set of rows: row `i` of the result holds `r` where row
    /// `r` of this holds `i` (parents to children).
    pub(crate) fn transpose(&self) -> QaBits {
        let n = self.rows();
        let mut t = QaBits::new(n, n);
        for r in 0..n {
            for i in members(self.row(r)) {
                t.insert(i, r);
            }
        }
        t
    }

    /// Whether the row slice `row` holds `i`.
    pub(crate) fn holds(row: &[u64], i: usize) -> bool {
        row.get(i / WORD)
            .is_some_and(|w| w & (1 << (i % WORD)) != 0)
    }

    /// Adds `i` to the row slice `row`.
    pub(crate) fn add_to(row: &mut [u64], i: usize) {
        row[i / WORD] |= 1 << (i % WORD);
    }

    /// Takes `i` out of the row slice `row`.
    pub(crate) fn remove_from(row: &mut [u64], i: usize) {
        row[i / WORD] &= !(1 << (i % WORD));
    }

    /// Row `r`.
    pub(crate) fn row(&self, r: usize) -> &[u64] {
        &self.data[r * self.words..(r + 1) * self.words]
    }

    fn row_mut(&mut self, r: usize) -> &mut [u64] {
        &mut self.data[r * self.words..(r + 1) * self.words]
    }

    /// Adds `i` to row `r`.
    pub(crate) fn insert(&mut self, r: usize, i: usize) {
        self.row_mut(r)[i / WORD] |= 1 << (i % WORD);
    }

    /// Whether row `r` holds `i`.
    pub(crate) fn contains(&self, r: usize, i: usize) -> bool {
        self.row(r)[i / WORD] & (1 << (i % WORD)) != 0
    }

    /// Row `r` |= `other` & `mask` (slices of this width).
    pub(crate) fn or_masked(&mut self, r: usize, other: &[u64], mask: &[u64]) {
        for ((w, o), m) in self.row_mut(r).iter_mut().zip(other).zip(mask) {
            *w |= o & m;
        }
    }

    /// Row `r` |= `other`.
    pub(crate) fn or(&mut self, r: usize, other: &[u64]) {
        for (w, o) in self.row_mut(r).iter_mut().zip(other) {
            *w |= o;
        }
    }
}

/// The members of a row, ascending.
pub(crate) fn members(row: &[u64]) -> impl Iterator<Item = usize> + '_ {
    row.iter().enumerate().flat_map(|(k, &w)| {
        let mut rest = w;
        std::iter::from_fn(move || {
            (rest != 0).then(|| {
                let bit = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                k * WORD + bit
            })
        })
    })
}

/// How many members a row has.
pub(crate) fn count(row: &[u64]) -> usize {
    row.iter().map(|w| w.count_ones() as usize).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn rows_are_sets(width in 1usize..200, picks in proptest::collection::vec((0usize..3, 0usize..200), 0..300)) {
            let mut bits = QaBits::new(3, width);
            let mut sets = vec![std::collections::BTreeSet::new(); 3];
            for (r, i) in picks {
                let i = i % width;
                bits.insert(r, i);
                sets[r].insert(i);
            }
            for (r, set) in sets.iter().enumerate() {
                prop_assert_eq!(members(bits.row(r)).collect::<Vec<_>>(), set.iter().copied().collect::<Vec<_>>());
                prop_assert_eq!(count(bits.row(r)), set.len());
                for i in 0..width {
                    prop_assert_eq!(bits.contains(r, i), set.contains(&i));
                }
            }
            let (a, b) = (bits.row(0).to_vec(), bits.row(1).to_vec());
            bits.or_masked(2, &a, &b);
            let both: Vec<usize> = sets[0].intersection(&sets[1]).copied().collect();
            let want: std::collections::BTreeSet<usize> = sets[2].iter().copied().chain(both).collect();
            prop_assert_eq!(members(bits.row(2)).collect::<Vec<_>>(), want.into_iter().collect::<Vec<_>>());
        }
    }
}
