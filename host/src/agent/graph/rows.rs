//! Sets of QA positions as fixed-width rows of bits: a frame holds tens of QAs, so a set
//! is a word or two, and the graph joins, masks and counts its edge sets with word
//! operations. The width is a const parameter chosen per frame ([`super::build`]): rows
//! of a known length are copied, combined and scanned without loops over a slice or
//! bounds checks, which is most of what the graph does.

use std::ops::{BitAnd, BitAndAssign, BitOr, BitOrAssign, Not};

/// Bits per word.
const WORD: usize = u64::BITS as usize;

/// A set of QA positions `0..64 * W`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Row<const W: usize>([u64; W]);

impl<const W: usize> Row<W> {
    /// The empty set.
    pub(super) const EMPTY: Row<W> = Row([0; W]);

    /// How many positions a row holds.
    pub(super) const CAPACITY: usize = W * WORD;

    /// The set `0..n` (all of the capacity when `n` is past it).
    pub(super) fn prefix(n: usize) -> Row<W> {
        let mut r = Row::EMPTY;
        for (k, w) in r.0.iter_mut().enumerate() {
            let below = n.saturating_sub(k * WORD);
            *w = if below >= WORD {
                u64::MAX
            } else {
                (1u64 << below) - 1
            };
        }
        r
    }

    /// Adds `i` (positions past the capacity are ignored: the builder never makes them).
    pub(super) fn insert(&mut self, i: usize) {
        if let Some(w) = self.0.get_mut(i / WORD) {
            *w |= 1 << (i % WORD);
        }
    }

    /// Takes `i` out.
    pub(super) fn remove(&mut self, i: usize) {
        if let Some(w) = self.0.get_mut(i / WORD) {
            *w &= !(1 << (i % WORD));
        }
    }

    /// Whether `i` is a member.
    pub(super) fn holds(&self, i: usize) -> bool {
        self.0
            .get(i / WORD)
            .is_some_and(|w| w & (1 << (i % WORD)) != 0)
    }

    /// How many members.
    pub(super) fn count(&self) -> usize {
        self.0.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Whether there is no member.
    pub(super) fn is_empty(&self) -> bool {
        self.0.iter().all(|&w| w == 0)
    }

    /// The smallest member.
    pub(super) fn first(&self) -> Option<usize> {
        let (k, w) = self.0.iter().enumerate().find(|(_, w)| **w != 0)?;
        Some(k * WORD + w.trailing_zeros() as usize)
    }

    /// The members, ascending.
    pub(super) fn members(self) -> Members<W> {
        Members { rest: self.0, k: 0 }
    }
}

/// The members of a row, ascending ([`Row::members`]).
pub(super) struct Members<const W: usize> {
    rest: [u64; W],
    k: usize,
}

impl<const W: usize> Iterator for Members<W> {
    type Item = usize;

    fn next(&mut self) -> Option<usize> {
        while let Some(w) = self.rest.get_mut(self.k) {
            if *w != 0 {
                let bit = w.trailing_zeros() as usize;
                *w &= *w - 1;
                return Some(self.k * WORD + bit);
            }
            self.k += 1;
        }
        None
    }
}

impl<const W: usize> BitOr for Row<W> {
    type Output = Row<W>;
    fn bitor(mut self, o: Row<W>) -> Row<W> {
        self |= o;
        self
    }
}

impl<const W: usize> BitOrAssign for Row<W> {
    fn bitor_assign(&mut self, o: Row<W>) {
        self.0.iter_mut().zip(o.0).for_each(|(a, b)| *a |= b);
    }
}

impl<const W: usize> BitAnd for Row<W> {
    type Output = Row<W>;
    fn bitand(mut self, o: Row<W>) -> Row<W> {
        self &= o;
        self
    }
}

impl<const W: usize> BitAndAssign for Row<W> {
    fn bitand_assign(&mut self, o: Row<W>) {
        self.0.iter_mut().zip(o.0).for_each(|(a, b)| *a &= b);
    }
}

impl<const W: usize> Not for Row<W> {
    type Output = Row<W>;
    fn not(mut self) -> Row<W> {
        self.0.iter_mut().for_each(|w| *w = !*w);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::BTreeSet;

    fn of<const W: usize>(set: &BTreeSet<usize>) -> Row<W> {
        let mut r = Row::<W>::EMPTY;
        set.iter().for_each(|&i| r.insert(i));
        r
    }

    fn check<const W: usize>(
        a: &BTreeSet<usize>,
        b: &BTreeSet<usize>,
    ) -> Result<(), TestCaseError> {
        let (ra, rb) = (of::<W>(a), of::<W>(b));
        let list = |r: Row<W>| r.members().collect::<Vec<_>>();
        prop_assert_eq!(list(ra), a.iter().copied().collect::<Vec<_>>());
        prop_assert_eq!(ra.count(), a.len());
        prop_assert_eq!(ra.first(), a.first().copied());
        prop_assert_eq!(ra.is_empty(), a.is_empty());
        prop_assert_eq!(list(ra | rb), a.union(b).copied().collect::<Vec<_>>());
        prop_assert_eq!(
            list(ra & rb),
            a.intersection(b).copied().collect::<Vec<_>>()
        );
        prop_assert_eq!(list(ra & !rb), a.difference(b).copied().collect::<Vec<_>>());
        for i in 0..Row::<W>::CAPACITY {
            prop_assert_eq!(ra.holds(i), a.contains(&i));
            prop_assert_eq!(Row::<W>::prefix(i).count(), i);
            prop_assert_eq!(Row::<W>::prefix(i), of::<W>(&(0..i).collect()));
        }
        let mut removed = ra;
        if let Some(&i) = a.first() {
            removed.remove(i);
            prop_assert_eq!(removed.count(), a.len() - 1);
        }
        Ok(())
    }

    proptest! {
        #[test]
        fn rows_are_sets(
            a in proptest::collection::btree_set(0usize..256, 0..80),
            b in proptest::collection::btree_set(0usize..256, 0..80),
        ) {
            let narrow = |s: &BTreeSet<usize>, cap: usize| s.iter().copied().filter(|&i| i < cap).collect::<BTreeSet<_>>();
            check::<1>(&narrow(&a, 64), &narrow(&b, 64))?;
            check::<2>(&narrow(&a, 128), &narrow(&b, 128))?;
            check::<4>(&a, &b)?;
        }
    }
}
