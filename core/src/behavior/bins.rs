//! The five speed bins and five steering bins of DriveLM behaviour, and the threshold table
//! that maps a trajectory's mean per-step displacement to them.

use crate::trajectory::Trajectory;

/// Speed bin, from the mean forward displacement per 0.5 s step.
///
/// Names are the DriveLM paper's (fast_2 is the fastest, slow_2 is standing still).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SpeedBin {
    /// "driving very fast"
    #[cfg_attr(feature = "serde", serde(rename = "fast_2"))]
    Fast2,
    /// "driving fast"
    #[cfg_attr(feature = "serde", serde(rename = "fast_1"))]
    Fast1,
    /// "driving with normal speed"
    Moderate,
    /// "driving slowly"
    #[cfg_attr(feature = "serde", serde(rename = "slow_1"))]
    Slow1,
    /// "not moving"
    #[cfg_attr(feature = "serde", serde(rename = "slow_2"))]
    Slow2,
}

/// Steering bin, from the mean lateral displacement per 0.5 s step (+x is to the right).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum SteerBin {
    /// "steering to the left"
    #[cfg_attr(feature = "serde", serde(rename = "left_2"))]
    Left2,
    /// "slightly steering to the left"
    #[cfg_attr(feature = "serde", serde(rename = "left_1"))]
    Left1,
    /// "going straight"
    Straight,
    /// "slightly steering to the right"
    #[cfg_attr(feature = "serde", serde(rename = "right_1"))]
    Right1,
    /// "steering to the right"
    #[cfg_attr(feature = "serde", serde(rename = "right_2"))]
    Right2,
}

impl SpeedBin {
    /// All bins, fastest first.
    pub const ALL: [SpeedBin; 5] = [
        SpeedBin::Fast2,
        SpeedBin::Fast1,
        SpeedBin::Moderate,
        SpeedBin::Slow1,
        SpeedBin::Slow2,
    ];

    /// Position in [`SpeedBin::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The bin at a position of [`SpeedBin::ALL`].
    pub fn from_index(i: usize) -> Option<SpeedBin> {
        SpeedBin::ALL.get(i).copied()
    }

    /// The paper's name: `fast_2`, `fast_1`, `moderate`, `slow_1`, `slow_2`.
    pub const fn name(self) -> &'static str {
        match self {
            SpeedBin::Fast2 => "fast_2",
            SpeedBin::Fast1 => "fast_1",
            SpeedBin::Moderate => "moderate",
            SpeedBin::Slow1 => "slow_1",
            SpeedBin::Slow2 => "slow_2",
        }
    }

    /// The DriveLM phrase that follows "The ego vehicle is ".
    pub const fn phrase(self) -> &'static str {
        match self {
            SpeedBin::Fast2 => "driving very fast",
            SpeedBin::Fast1 => "driving fast",
            SpeedBin::Moderate => "driving with normal speed",
            SpeedBin::Slow1 => "driving slowly",
            SpeedBin::Slow2 => "not moving",
        }
    }
}

impl SteerBin {
    /// All bins, leftmost first.
    pub const ALL: [SteerBin; 5] = [
        SteerBin::Left2,
        SteerBin::Left1,
        SteerBin::Straight,
        SteerBin::Right1,
        SteerBin::Right2,
    ];

    /// Position in [`SteerBin::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The bin at a position of [`SteerBin::ALL`].
    pub fn from_index(i: usize) -> Option<SteerBin> {
        SteerBin::ALL.get(i).copied()
    }

    /// The paper's name: `left_2`, `left_1`, `straight`, `right_1`, `right_2`.
    pub const fn name(self) -> &'static str {
        match self {
            SteerBin::Left2 => "left_2",
            SteerBin::Left1 => "left_1",
            SteerBin::Straight => "straight",
            SteerBin::Right1 => "right_1",
            SteerBin::Right2 => "right_2",
        }
    }

    /// The DriveLM phrase that follows "The ego vehicle is ".
    pub const fn phrase(self) -> &'static str {
        match self {
            SteerBin::Left2 => "steering to the left",
            SteerBin::Left1 => "slightly steering to the left",
            SteerBin::Straight => "going straight",
            SteerBin::Right1 => "slightly steering to the right",
            SteerBin::Right2 => "steering to the right",
        }
    }
}

/// A DriveLM behaviour: one speed bin and one steering bin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Behavior {
    /// Speed bin.
    pub speed: SpeedBin,
    /// Steering bin.
    pub steer: SteerBin,
}

impl Behavior {
    /// Number of distinct behaviours (5 x 5).
    pub const COUNT: usize = 25;

    /// A behaviour from its bins.
    pub const fn new(speed: SpeedBin, steer: SteerBin) -> Self {
        Behavior { speed, steer }
    }

    /// Dense index `speed * 5 + steer`, in `0..25`.
    pub const fn index(self) -> usize {
        self.speed.index() * 5 + self.steer.index()
    }

    /// Inverse of [`Behavior::index`].
    pub fn from_index(i: usize) -> Option<Behavior> {
        Some(Behavior::new(
            SpeedBin::from_index(i / 5)?,
            SteerBin::from_index(i % 5)?,
        ))
    }

    /// Every behaviour in index order.
    pub fn all() -> impl Iterator<Item = Behavior> {
        (0..Self::COUNT).filter_map(Behavior::from_index)
    }
}

/// Why a threshold table was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ThresholdError {
    /// A threshold is NaN or infinite.
    NonFinite,
    /// Thresholds are not strictly decreasing, so some bin would be empty.
    NotDecreasing,
}

impl core::error::Error for ThresholdError {}

impl core::fmt::Display for ThresholdError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            ThresholdError::NonFinite => "behaviour thresholds must be finite",
            ThresholdError::NotDecreasing => "behaviour thresholds must be strictly decreasing",
        })
    }
}

/// The table that maps a mean per-step displacement (metres per 0.5 s) to bins.
///
/// A value falls in the first bin whose lower bound it strictly exceeds; below the last
/// bound it falls in the last bin. Defaults are those of the closest published DriveLM-Agent
/// code (OpenDriveLab/DriveLM), stated in the foundation issue.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct BehaviorThresholds {
    /// Lower bounds of fast_2, fast_1, moderate, slow_1 on the mean dy (metres per step).
    pub speed: [f32; 4],
    /// Lower bounds of right_2, right_1, straight, left_1 on the mean dx (metres per step).
    pub steer: [f32; 4],
}

impl Default for BehaviorThresholds {
    fn default() -> Self {
        BehaviorThresholds::DRIVELM
    }
}

impl BehaviorThresholds {
    /// The DriveLM-Agent thresholds: speed 4.0 / 3.0 / 1.5 / 0.5, steering 1.0 / 0.2 /
    /// -0.2 / -1.0 metres per 0.5 s step.
    pub const DRIVELM: BehaviorThresholds = BehaviorThresholds {
        speed: [4.0, 3.0, 1.5, 0.5],
        steer: [1.0, 0.2, -0.2, -1.0],
    };

    /// A validated table (finite, strictly decreasing bounds).
    pub fn new(speed: [f32; 4], steer: [f32; 4]) -> Result<Self, ThresholdError> {
        let t = BehaviorThresholds { speed, steer };
        t.validate()?;
        Ok(t)
    }

    /// Checks that every bound is finite and that bounds strictly decrease.
    pub fn validate(&self) -> Result<(), ThresholdError> {
        for table in [&self.speed, &self.steer] {
            if table.iter().any(|v| !v.is_finite()) {
                return Err(ThresholdError::NonFinite);
            }
            if table.windows(2).any(|w| matches!(w, [a, b] if a <= b)) {
                return Err(ThresholdError::NotDecreasing);
            }
        }
        Ok(())
    }

    /// Speed bin of a mean forward displacement per step. NaN falls in the slowest bin.
    pub fn speed_bin(&self, dy: f64) -> SpeedBin {
        let [a, b, c, d] = self.speed;
        if dy > f64::from(a) {
            SpeedBin::Fast2
        } else if dy > f64::from(b) {
            SpeedBin::Fast1
        } else if dy > f64::from(c) {
            SpeedBin::Moderate
        } else if dy > f64::from(d) {
            SpeedBin::Slow1
        } else {
            SpeedBin::Slow2
        }
    }

    /// Steering bin of a mean lateral displacement per step. NaN falls in left_2.
    pub fn steer_bin(&self, dx: f64) -> SteerBin {
        let [a, b, c, d] = self.steer;
        if dx > f64::from(a) {
            SteerBin::Right2
        } else if dx > f64::from(b) {
            SteerBin::Right1
        } else if dx > f64::from(c) {
            SteerBin::Straight
        } else if dx > f64::from(d) {
            SteerBin::Left1
        } else {
            SteerBin::Left2
        }
    }

    /// Behaviour of a mean per-step displacement `(dx, dy)`.
    pub fn classify_step(&self, dx: f64, dy: f64) -> Behavior {
        Behavior::new(self.speed_bin(dy), self.steer_bin(dx))
    }

    /// Behaviour of a future trajectory: bins of [`Trajectory::mean_step`].
    pub fn classify<const N: usize>(&self, trajectory: &Trajectory<N>) -> Behavior {
        let (dx, dy) = trajectory.mean_step();
        self.classify_step(dx, dy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec2;
    use crate::trajectory::HORIZON;

    /// A trajectory whose mean step is exactly (dx, dy) when both are dyadic-friendly.
    fn constant_step(dx: f32, dy: f32) -> Trajectory {
        let mut pts = [Vec2::ZERO; HORIZON];
        for (i, p) in pts.iter_mut().enumerate() {
            let k = i as f32 + 1.0;
            *p = Vec2::new(dx * k, dy * k);
        }
        Trajectory::new(pts).unwrap()
    }

    fn next_up(v: f32) -> f32 {
        f32::from_bits(if v >= 0.0 {
            v.to_bits() + 1
        } else {
            v.to_bits() - 1
        })
    }
    fn next_down(v: f32) -> f32 {
        f32::from_bits(if v > 0.0 {
            v.to_bits() - 1
        } else {
            v.to_bits() + 1
        })
    }

    #[test]
    fn speed_edges_exactly_at_just_above_and_just_below() {
        let t = BehaviorThresholds::DRIVELM;
        let above = [
            SpeedBin::Fast2,
            SpeedBin::Fast1,
            SpeedBin::Moderate,
            SpeedBin::Slow1,
        ];
        let at = [
            SpeedBin::Fast1,
            SpeedBin::Moderate,
            SpeedBin::Slow1,
            SpeedBin::Slow2,
        ];
        for (i, edge) in t.speed.iter().enumerate() {
            let e = f64::from(*edge);
            assert_eq!(t.speed_bin(e), at[i], "exactly at {edge}");
            assert_eq!(
                t.speed_bin(f64::from(next_up(*edge))),
                above[i],
                "just above {edge}"
            );
            assert_eq!(
                t.speed_bin(f64::from(next_down(*edge))),
                at[i],
                "just below {edge}"
            );
            assert_eq!(t.speed_bin(e + 1e-9), above[i]);
            assert_eq!(t.speed_bin(e - 1e-9), at[i]);
        }
    }

    #[test]
    fn steer_edges_exactly_at_just_above_and_just_below() {
        let t = BehaviorThresholds::DRIVELM;
        let above = [
            SteerBin::Right2,
            SteerBin::Right1,
            SteerBin::Straight,
            SteerBin::Left1,
        ];
        let at = [
            SteerBin::Right1,
            SteerBin::Straight,
            SteerBin::Left1,
            SteerBin::Left2,
        ];
        for (i, edge) in t.steer.iter().enumerate() {
            let e = f64::from(*edge);
            assert_eq!(t.steer_bin(e), at[i], "exactly at {edge}");
            assert_eq!(
                t.steer_bin(f64::from(next_up(*edge))),
                above[i],
                "just above {edge}"
            );
            assert_eq!(
                t.steer_bin(f64::from(next_down(*edge))),
                at[i],
                "just below {edge}"
            );
        }
    }

    #[test]
    fn trajectories_on_edges_classify_like_their_mean_step() {
        let t = BehaviorThresholds::DRIVELM;
        // Steps of exactly 4.0 and 1.0 m: both at a threshold, so the slower / lefter bin.
        let b = t.classify(&constant_step(1.0, 4.0));
        assert_eq!(b, Behavior::new(SpeedBin::Fast1, SteerBin::Right1));
        let b = t.classify(&constant_step(-1.0, 0.5));
        assert_eq!(b, Behavior::new(SpeedBin::Slow2, SteerBin::Left2));
        let b = t.classify(&constant_step(0.0, 0.0));
        assert_eq!(b, Behavior::new(SpeedBin::Slow2, SteerBin::Straight));
    }

    #[test]
    fn every_speed_steer_combination_is_reachable() {
        let t = BehaviorThresholds::DRIVELM;
        let speeds = [5.0f32, 3.5, 2.0, 1.0, 0.0];
        let steers = [-2.0f32, -0.5, 0.0, 0.5, 2.0];
        for (si, dy) in speeds.iter().enumerate() {
            for (ki, dx) in steers.iter().enumerate() {
                let b = t.classify(&constant_step(*dx, *dy));
                assert_eq!(b.speed, SpeedBin::ALL[si]);
                assert_eq!(b.steer, SteerBin::ALL[ki]);
                assert_eq!(Behavior::from_index(b.index()), Some(b));
            }
        }
        assert_eq!(Behavior::all().count(), 25);
    }

    #[test]
    fn custom_tables_are_validated() {
        assert!(BehaviorThresholds::new([4.0, 3.0, 1.5, 0.5], [1.0, 0.2, -0.2, -1.0]).is_ok());
        assert_eq!(
            BehaviorThresholds::new([4.0, 4.0, 1.5, 0.5], [1.0, 0.2, -0.2, -1.0]),
            Err(ThresholdError::NotDecreasing)
        );
        assert_eq!(
            BehaviorThresholds::new([4.0, 3.0, 1.5, 0.5], [1.0, f32::NAN, -0.2, -1.0]),
            Err(ThresholdError::NonFinite)
        );
        let custom = BehaviorThresholds::new([8.0, 6.0, 3.0, 1.0], [2.0, 0.4, -0.4, -2.0]).unwrap();
        assert_eq!(custom.speed_bin(5.0), SpeedBin::Moderate);
    }
}
