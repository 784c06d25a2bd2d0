//! Behaviour accuracy as the DriveLM paper reports it: overall (both bins right), speed and
//! steering, with confusion matrices. Counters are integers, so accumulators merged in any
//! order (parallel evaluation) give identical results.

use super::bins::Behavior;
#[cfg(test)]
use super::bins::{SpeedBin, SteerBin};

/// Counts of behaviour predictions against ground truth.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct BehaviorAccuracy {
    /// Predictions scored (including unreadable ones).
    pub total: u64,
    /// Predictions that could not be read as a behaviour (counted wrong).
    pub unreadable: u64,
    /// Both bins right.
    pub both_correct: u64,
    /// Speed bin right.
    pub speed_correct: u64,
    /// Steering bin right.
    pub steer_correct: u64,
    /// `speed_confusion[truth][predicted]`, indices of [`SpeedBin::ALL`].
    pub speed_confusion: [[u64; 5]; 5],
    /// `steer_confusion[truth][predicted]`, indices of [`SteerBin::ALL`].
    pub steer_confusion: [[u64; 5]; 5],
}

/// Ratios of a [`BehaviorAccuracy`], each in `[0, 1]`; `None` when nothing was scored.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct BehaviorAccuracyReport {
    /// Both bins right.
    pub overall: f64,
    /// Speed bin right.
    pub speed: f64,
    /// Steering bin right.
    pub steer: f64,
}

fn bump(counter: &mut u64) {
    *counter = counter.saturating_add(1);
}

impl BehaviorAccuracy {
    /// An empty accumulator.
    pub const fn new() -> Self {
        BehaviorAccuracy {
            total: 0,
            unreadable: 0,
            both_correct: 0,
            speed_correct: 0,
            steer_correct: 0,
            speed_confusion: [[0; 5]; 5],
            steer_confusion: [[0; 5]; 5],
        }
    }

    /// Scores one prediction; `None` is a prediction that could not be read.
    pub fn record(&mut self, predicted: Option<Behavior>, truth: Behavior) {
        bump(&mut self.total);
        let Some(p) = predicted else {
            bump(&mut self.unreadable);
            return;
        };
        if p.speed == truth.speed {
            bump(&mut self.speed_correct);
        }
        if p.steer == truth.steer {
            bump(&mut self.steer_correct);
        }
        if p == truth {
            bump(&mut self.both_correct);
        }
        if let Some(c) = self
            .speed_confusion
            .get_mut(truth.speed.index())
            .and_then(|row| row.get_mut(p.speed.index()))
        {
            bump(c);
        }
        if let Some(c) = self
            .steer_confusion
            .get_mut(truth.steer.index())
            .and_then(|row| row.get_mut(p.steer.index()))
        {
            bump(c);
        }
    }

    /// Adds the counts of `other` (associative and commutative).
    pub fn merge(&mut self, other: &BehaviorAccuracy) {
        self.total = self.total.saturating_add(other.total);
        self.unreadable = self.unreadable.saturating_add(other.unreadable);
        self.both_correct = self.both_correct.saturating_add(other.both_correct);
        self.speed_correct = self.speed_correct.saturating_add(other.speed_correct);
        self.steer_correct = self.steer_correct.saturating_add(other.steer_correct);
        for (mine, theirs) in [
            (&mut self.speed_confusion, &other.speed_confusion),
            (&mut self.steer_confusion, &other.steer_confusion),
        ] {
            for (row, orow) in mine.iter_mut().zip(theirs.iter()) {
                for (c, o) in row.iter_mut().zip(orow.iter()) {
                    *c = c.saturating_add(*o);
                }
            }
        }
    }

    /// The three accuracies, or `None` before anything was recorded.
    pub fn report(&self) -> Option<BehaviorAccuracyReport> {
        if self.total == 0 {
            return None;
        }
        let n = self.total as f64;
        Some(BehaviorAccuracyReport {
            overall: self.both_correct as f64 / n,
            speed: self.speed_correct as f64 / n,
            steer: self.steer_correct as f64 / n,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_each_part() {
        let truth = Behavior::new(SpeedBin::Fast1, SteerBin::Straight);
        let mut acc = BehaviorAccuracy::new();
        assert_eq!(acc.report(), None);
        acc.record(Some(truth), truth);
        acc.record(
            Some(Behavior::new(SpeedBin::Fast2, SteerBin::Straight)),
            truth,
        );
        acc.record(Some(Behavior::new(SpeedBin::Fast1, SteerBin::Left2)), truth);
        acc.record(None, truth);
        let r = acc.report().unwrap();
        assert_eq!((r.overall, r.speed, r.steer), (0.25, 0.5, 0.5));
        assert_eq!(acc.unreadable, 1);
        assert_eq!(acc.speed_confusion[1][0], 1);
        assert_eq!(acc.steer_confusion[2][0], 1);
    }

    #[test]
    fn merge_equals_single_pass() {
        let all: [(Behavior, Behavior); 4] = core::array::from_fn(|i| {
            (
                Behavior::from_index(i * 7 % 25).unwrap(),
                Behavior::from_index(i * 3 % 25).unwrap(),
            )
        });
        let mut one = BehaviorAccuracy::new();
        let (mut a, mut b) = (BehaviorAccuracy::new(), BehaviorAccuracy::new());
        for (i, (p, t)) in all.iter().enumerate() {
            one.record(Some(*p), *t);
            if i % 2 == 0 {
                a.record(Some(*p), *t)
            } else {
                b.record(Some(*p), *t)
            }
        }
        b.merge(&a);
        assert_eq!(one, b);
    }
}
