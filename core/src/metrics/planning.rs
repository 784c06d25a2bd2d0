//! UniAD-style planning metrics over the standard 3 s horizon: L2 at 1, 2 and 3 s and
//! collision rates at the same times, for the oriented-box check and for UniAD's grid
//! (`obj_col`, `obj_box_col`), plus
//! - `avg_l2`: the mean of the three L2 figures (UniAD's and the papers' "Avg." column);
//! - `ade`: the mean L2 over all six waypoints, the usual average displacement error;
//! - `fde`: the L2 at the last waypoint (3 s).
//!
//! Two ways to read a figure "at t" ([`Averaging`]): UniAD's (the value at the step t, as
//! `PlanningMetric.compute` divides its per-step sums) and ST-P3's (the mean over the
//! steps up to t, which UniAD later added as an option and VAD-style tables report).
//!
//! Sums are integers (L2 in nanometres), so accumulators merged in any order, on any
//! machine, give bit-identical reports.

use crate::collision::uniad::UniadCollisions;
use crate::trajectory::{Trajectory, HORIZON};

/// Seconds at which the report is read (steps 2, 4 and 6 of 0.5 s).
pub const REPORT_SECONDS: [u32; 3] = [1, 2, 3];
/// Waypoint indices of [`REPORT_SECONDS`].
const REPORT_STEPS: [usize; 3] = [1, 3, 5];
const NM_PER_M: f64 = 1.0e9;

/// What one frame contributes: the plan, its ground truth and its collision flags.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanningFrame<'a> {
    /// Predicted trajectory.
    pub plan: &'a Trajectory<HORIZON>,
    /// Ground-truth trajectory.
    pub truth: &'a Trajectory<HORIZON>,
    /// Oriented-box collision of the plan at each step.
    pub box_collision: [bool; HORIZON],
    /// UniAD grid flags, when occupancy is available.
    pub uniad: Option<UniadCollisions<HORIZON>>,
}

/// Mergeable sums of planning errors and collisions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PlanningAccumulator {
    /// Frames recorded.
    pub frames: u64,
    /// Sum of the L2 error at each step, nanometres.
    pub l2_nm: [u64; HORIZON],
    /// Frames whose plan collides (oriented boxes) at each step.
    pub box_collisions: [u64; HORIZON],
    /// Frames scored on the UniAD grid.
    pub uniad_frames: u64,
    /// UniAD `obj_col` counts per step.
    pub uniad_point: [u64; HORIZON],
    /// UniAD `obj_box_col` counts per step.
    pub uniad_box: [u64; HORIZON],
    /// Steps excluded because the ground truth collides on the grid.
    pub uniad_excluded: [u64; HORIZON],
}

/// How a figure "at t seconds" is read from the per-step values.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Averaging {
    /// The value at the step t (UniAD's planning metric).
    #[default]
    Uniad,
    /// The mean of the values at the steps up to and including t (ST-P3's).
    Stp3,
}

impl Averaging {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            Averaging::Uniad => "uniad",
            Averaging::Stp3 => "stp3",
        }
    }

    /// Parses [`Averaging::name`].
    pub fn from_name(s: &str) -> Option<Averaging> {
        match s {
            "uniad" => Some(Averaging::Uniad),
            "stp3" => Some(Averaging::Stp3),
            _ => None,
        }
    }

    /// The three report figures of a per-step series.
    fn read(self, per_step: &[f64; HORIZON]) -> [f64; 3] {
        REPORT_STEPS.map(|i| match self {
            Averaging::Uniad => per_step.get(i).copied().unwrap_or(0.0),
            Averaging::Stp3 => {
                let upto = per_step.get(..=i).unwrap_or(&[]);
                upto.iter().sum::<f64>() / upto.len().max(1) as f64
            }
        })
    }
}

/// The figures read from a [`PlanningAccumulator`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct PlanningReport {
    /// Frames.
    pub frames: u64,
    /// How the figures at 1, 2, 3 s were read.
    pub averaging: Averaging,
    /// L2 error at 1, 2, 3 s, metres.
    pub l2: [f64; 3],
    /// Mean of `l2` (UniAD's "Avg.").
    pub avg_l2: f64,
    /// Mean L2 error over all six waypoints.
    pub ade: f64,
    /// L2 at the last waypoint (3 s).
    pub fde: f64,
    /// Oriented-box collision rate at 1, 2, 3 s.
    pub collision: [f64; 3],
    /// Mean of `collision`.
    pub collision_mean: f64,
    /// UniAD `obj_col` rate at 1, 2, 3 s (of all UniAD-scored frames, as UniAD divides).
    pub uniad_point: Option<[f64; 3]>,
    /// UniAD `obj_box_col` rate at 1, 2, 3 s.
    pub uniad_box: Option<[f64; 3]>,
    /// Mean of `uniad_box`.
    pub uniad_box_mean: Option<f64>,
}

fn add(a: &mut [u64; HORIZON], b: &[u64; HORIZON]) {
    for (x, y) in a.iter_mut().zip(b) {
        *x = x.saturating_add(*y);
    }
}

fn count(a: &mut [u64; HORIZON], flags: &[bool; HORIZON]) {
    for (x, f) in a.iter_mut().zip(flags) {
        *x = x.saturating_add(u64::from(*f));
    }
}

fn mean3(v: &[f64; 3]) -> f64 {
    (v[0] + v[1] + v[2]) / 3.0
}

fn rates(counts: &[u64; HORIZON], n: u64) -> [f64; HORIZON] {
    counts.map(|c| c as f64 / n as f64)
}

impl PlanningAccumulator {
    /// An empty accumulator.
    pub const fn new() -> Self {
        PlanningAccumulator {
            frames: 0,
            l2_nm: [0; HORIZON],
            box_collisions: [0; HORIZON],
            uniad_frames: 0,
            uniad_point: [0; HORIZON],
            uniad_box: [0; HORIZON],
            uniad_excluded: [0; HORIZON],
        }
    }

    /// Adds one frame.
    pub fn record(&mut self, frame: &PlanningFrame<'_>) {
        self.frames = self.frames.saturating_add(1);
        for (sum, (p, g)) in self
            .l2_nm
            .iter_mut()
            .zip(frame.plan.points().iter().zip(frame.truth.points()))
        {
            // Coordinates are bounded by 1e4 m, so the nanometre count fits comfortably.
            let nm = libm::round(p.distance_f64(*g) * NM_PER_M) as u64;
            *sum = sum.saturating_add(nm);
        }
        count(&mut self.box_collisions, &frame.box_collision);
        if let Some(u) = &frame.uniad {
            self.uniad_frames = self.uniad_frames.saturating_add(1);
            count(&mut self.uniad_point, &u.point);
            count(&mut self.uniad_box, &u.boxed);
            count(&mut self.uniad_excluded, &u.excluded);
        }
    }

    /// Adds the sums of `other`: associative and commutative, so parallel shards merge
    /// to exactly the single-pass result.
    pub fn merge(&mut self, other: &PlanningAccumulator) {
        self.frames = self.frames.saturating_add(other.frames);
        add(&mut self.l2_nm, &other.l2_nm);
        add(&mut self.box_collisions, &other.box_collisions);
        self.uniad_frames = self.uniad_frames.saturating_add(other.uniad_frames);
        add(&mut self.uniad_point, &other.uniad_point);
        add(&mut self.uniad_box, &other.uniad_box);
        add(&mut self.uniad_excluded, &other.uniad_excluded);
    }

    /// Mean L2 error at every step, metres.
    pub fn l2_per_step(&self) -> Option<[f64; HORIZON]> {
        (self.frames > 0).then(|| self.l2_nm.map(|s| s as f64 / NM_PER_M / self.frames as f64))
    }

    /// The report read UniAD's way, or `None` before any frame.
    pub fn report(&self) -> Option<PlanningReport> {
        self.report_with(Averaging::Uniad)
    }

    /// The report with the figures at 1, 2, 3 s read as `averaging` says.
    pub fn report_with(&self, averaging: Averaging) -> Option<PlanningReport> {
        let per_step = self.l2_per_step()?;
        let l2 = averaging.read(&per_step);
        let collision = averaging.read(&rates(&self.box_collisions, self.frames));
        let uniad = self.uniad_frames > 0;
        let uniad_point =
            uniad.then(|| averaging.read(&rates(&self.uniad_point, self.uniad_frames)));
        let uniad_box = uniad.then(|| averaging.read(&rates(&self.uniad_box, self.uniad_frames)));
        Some(PlanningReport {
            frames: self.frames,
            averaging,
            l2,
            avg_l2: mean3(&l2),
            ade: per_step.iter().sum::<f64>() / HORIZON as f64,
            fde: per_step.last().copied().unwrap_or(0.0),
            collision,
            collision_mean: mean3(&collision),
            uniad_point,
            uniad_box,
            uniad_box_mean: uniad_box.as_ref().map(mean3),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::Vec2;

    fn line(dx: f32, dy: f32) -> Trajectory {
        Trajectory::new(core::array::from_fn(|i| {
            let k = i as f32 + 1.0;
            Vec2::new(dx * k, dy * k)
        }))
        .unwrap()
    }

    #[test]
    fn l2_is_read_at_the_step_not_averaged() {
        let truth = line(0.0, 2.0);
        let plan = line(1.0, 2.0); // lateral error (i + 1) m at step i
        let mut acc = PlanningAccumulator::new();
        acc.record(&PlanningFrame {
            plan: &plan,
            truth: &truth,
            box_collision: [false, true, false, false, false, true],
            uniad: None,
        });
        let r = acc.report().unwrap();
        assert_eq!(r.l2, [2.0, 4.0, 6.0]);
        assert_eq!(r.avg_l2, 4.0);
        assert_eq!(r.ade, 3.5, "(1 + 2 + ... + 6) / 6");
        assert_eq!(r.fde, 6.0);
        assert_eq!(r.collision, [1.0, 0.0, 1.0]);
        assert_eq!(r.collision_mean, 2.0 / 3.0);
        assert_eq!(r.uniad_box, None);
        // ST-P3 reads the mean up to each time: L2 (1+2)/2, (1..4)/4, (1..6)/6.
        let s = acc.report_with(Averaging::Stp3).unwrap();
        assert_eq!(s.l2, [1.5, 2.5, 3.5]);
        assert_eq!(s.collision, [0.5, 0.25, 2.0 / 6.0]);
        assert_eq!(
            (s.ade, s.fde),
            (r.ade, r.fde),
            "ADE and FDE do not depend on it"
        );
    }

    #[test]
    fn merge_is_order_independent() {
        let truth = line(0.0, 2.0);
        let frames: [Trajectory; 5] =
            core::array::from_fn(|i| line(0.1 * i as f32 + 0.013, 2.0 + 0.37 * i as f32));
        let mut single = PlanningAccumulator::new();
        let mut parts = [PlanningAccumulator::new(); 3];
        for (i, plan) in frames.iter().enumerate() {
            let f = PlanningFrame {
                plan,
                truth: &truth,
                box_collision: [i % 2 == 0; HORIZON],
                uniad: None,
            };
            single.record(&f);
            parts[i % 3].record(&f);
        }
        let mut a = parts[2];
        a.merge(&parts[0]);
        a.merge(&parts[1]);
        let mut b = parts[0];
        b.merge(&parts[1]);
        b.merge(&parts[2]);
        assert_eq!(a, single);
        assert_eq!(b, single);
        assert_eq!(a.report(), single.report());
    }

    #[test]
    fn uniad_rates_divide_by_all_scored_frames() {
        let t = line(0.0, 1.0);
        let mut acc = PlanningAccumulator::new();
        for hit in [true, false, false, false] {
            acc.record(&PlanningFrame {
                plan: &t,
                truth: &t,
                box_collision: [false; HORIZON],
                uniad: Some(UniadCollisions {
                    point: [false; HORIZON],
                    boxed: [hit; HORIZON],
                    excluded: [!hit; HORIZON],
                }),
            });
        }
        let r = acc.report().unwrap();
        assert_eq!(r.uniad_box, Some([0.25, 0.25, 0.25]));
        assert_eq!(r.uniad_box_mean, Some(0.25));
    }
}
