//! Greedy decoding constrained to the trajectory grammar: after the conditioning tokens,
//! SOT, then exactly 12 bin tokens alternating x and y (the argmax over that axis's bins
//! only), then EOT. The output therefore always parses.
//!
//! With a behaviour lock (`BehaviorLock`) the last waypoint's bins are also restricted to
//! those that put the plan's mean step (last minus first waypoint over the 5 steps between
//! them, as `Trajectory::mean_step` computes it) in the commanded speed and steering bins:
//! steering reads the lateral step only, speed the forward one, so each axis's last bin is
//! restricted on its own, and the plan's behaviour is the commanded one by construction.

use super::arena::Parts;
use super::arena::BATCH;
use super::model::{ModelError, MotionModel, Output};
use super::prefix::{Prefix, MAX_PREFIX};
use super::stages::{Clock, Meter};
use crate::behavior::{Behavior, BehaviorThresholds};
use crate::tokenizer::{AxisBins, EncodedTrajectory};
use crate::trajectory::{Axis, HORIZON};

/// Tokens the prefill feeds: the longest prefix and SOT.
const PREFILL_CAPACITY: usize = MAX_PREFIX + 1;

/// Decoding locked to a commanded behaviour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct BehaviorLock {
    /// The behaviour the plan must have.
    pub behavior: Behavior,
    /// The bins' thresholds (the guard's).
    pub thresholds: BehaviorThresholds,
}

impl BehaviorLock {
    /// Whether bin `bin` of `axis` as the last waypoint, with `first` the first waypoint's
    /// coordinate on that axis, gives the commanded bin on that axis.
    fn allows(&self, axis: Axis, bins: &AxisBins, first: f32, bin: u16) -> bool {
        // The same arithmetic as `Trajectory::mean_step`: the telescoped sum of f64
        // differences of f32 values is exactly last - first.
        let step = (f64::from(bins.centre(bin)) - f64::from(first)) / (HORIZON - 1) as f64;
        match axis {
            Axis::X => self.thresholds.steer_bin(step) == self.behavior.steer,
            Axis::Y => self.thresholds.speed_bin(step) == self.behavior.speed,
        }
    }
}

/// The first index of the largest value among those `allowed` keeps (NaN never wins), or
/// `None` when it keeps none.
fn argmax_where(v: &[f32], allowed: impl Fn(usize) -> bool) -> Option<usize> {
    let mut best = None;
    let mut best_v = f32::NEG_INFINITY;
    for (i, x) in v.iter().enumerate() {
        if allowed(i) && (best.is_none() || *x > best_v) && !x.is_nan() {
            best = Some(i);
            best_v = *x;
        }
    }
    best
}

/// Tokens of a decoded trajectory: SOT, 12 bins, EOT.
pub const TOKENS: usize = EncodedTrajectory::<HORIZON>::TOKEN_COUNT;

/// The first index of the largest value (NaN never wins).
fn argmax(v: &[f32]) -> usize {
    let mut best = 0;
    let mut best_v = f32::NEG_INFINITY;
    for (i, x) in v.iter().enumerate() {
        if *x > best_v {
            best = i;
            best_v = *x;
        }
    }
    best
}

/// Decodes a trajectory after `prefix`: returns the token ids and the bins.
pub(crate) fn decode<C: Clock>(
    model: &MotionModel<'_>,
    prefix: &Prefix,
    parts: &mut Parts<'_>,
    lock: Option<&BehaviorLock>,
    meter: &mut Meter<'_, C>,
) -> Result<([u32; TOKENS], [[u16; 2]; HORIZON]), ModelError> {
    let layout = model.tokenizer().layout();
    // The conditioning tokens and SOT, BATCH at a time; `last` is the slot of SOT, whose
    // residual stream the first head reads. Batches before SOT's leave only their keys
    // and values in the last layer: nothing reads their residual stream.
    let mut fed = [0u32; PREFILL_CAPACITY];
    let mut count = 0;
    for t in prefix.iter().copied().chain([layout.sot()]) {
        let slot = fed.get_mut(count).ok_or(ModelError::OutOfRange)?;
        *slot = t;
        count += 1;
    }
    let fed = fed.get(..count).unwrap_or(&[]);
    let batches = count.div_ceil(BATCH);
    let mut pos = 0;
    let mut last = 0;
    for (i, batch) in fed.chunks(BATCH).enumerate() {
        let output = if i + 1 == batches {
            Output::Residual
        } else {
            Output::KeysValues
        };
        model.step_batch(batch, pos, output, parts)?;
        (pos, last) = (pos + batch.len(), batch.len() - 1);
    }
    meter.charge(|c| &mut c.prefill);
    let mut tokens = [0u32; TOKENS];
    let mut bins = [[0u16; 2]; HORIZON];
    if let Some(first) = tokens.first_mut() {
        *first = layout.sot();
    }
    for i in 0..2 * HORIZON {
        let axis = if i % 2 == 0 { Axis::X } else { Axis::Y };
        let n = model.head(axis, last, parts)?;
        let logits = parts.logits.get(..n).unwrap_or(&[]);
        let locked = match lock {
            Some(lock) if i / 2 == HORIZON - 1 => {
                let tokenizer = model.tokenizer();
                let (bins_of_axis, first) = match axis {
                    Axis::X => (tokenizer.x_axis(), bins[0][0]),
                    Axis::Y => (tokenizer.y_axis(), bins[0][1]),
                };
                let first = bins_of_axis.centre(first);
                // No bin reaching the commanded one (outside the axis's range): unlocked.
                argmax_where(logits, |b| lock.allows(axis, bins_of_axis, first, b as u16))
            }
            _ => None,
        };
        let bin = locked.unwrap_or_else(|| argmax(logits)) as u16;
        meter.charge(|c| &mut c.head);
        let token = match axis {
            Axis::X => layout.x_token(bin),
            Axis::Y => layout.y_token(bin),
        };
        if let Some(slot) = bins.get_mut(i / 2).and_then(|b| b.get_mut(i % 2)) {
            *slot = bin;
        }
        if let Some(slot) = tokens.get_mut(i + 1) {
            *slot = token;
        }
        // The last bin is predicted but never fed back: EOT follows by grammar.
        if i + 1 < 2 * HORIZON {
            model.step(token, pos, parts)?;
            pos += 1;
            last = 0;
            meter.charge(|c| &mut c.decode);
        }
    }
    if let Some(last) = tokens.last_mut() {
        *last = layout.eot();
    }
    Ok((tokens, bins))
}
