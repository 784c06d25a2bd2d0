//! Greedy decoding constrained to the trajectory grammar: after the conditioning tokens,
//! SOT, then exactly 12 bin tokens alternating x and y (the argmax over that axis's bins
//! only), then EOT. The output therefore always parses.

use super::arena::Parts;
use super::model::{ModelError, MotionModel};
use super::prefix::Prefix;
use crate::tokenizer::EncodedTrajectory;
use crate::trajectory::{Axis, HORIZON};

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
pub(crate) fn decode(
    model: &MotionModel<'_>,
    prefix: &Prefix,
    parts: &mut Parts<'_>,
) -> Result<([u32; TOKENS], [[u16; 2]; HORIZON]), ModelError> {
    let layout = model.tokenizer().layout();
    let mut pos = 0;
    for &t in prefix.iter() {
        model.step(t, pos, parts)?;
        pos += 1;
    }
    model.step(layout.sot(), pos, parts)?;
    pos += 1;
    let mut tokens = [0u32; TOKENS];
    let mut bins = [[0u16; 2]; HORIZON];
    if let Some(first) = tokens.first_mut() {
        *first = layout.sot();
    }
    for i in 0..2 * HORIZON {
        let axis = if i % 2 == 0 { Axis::X } else { Axis::Y };
        let n = model.head(axis, parts)?;
        let bin = argmax(parts.logits.get(..n).unwrap_or(&[])) as u16;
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
        }
    }
    if let Some(last) = tokens.last_mut() {
        *last = layout.eot();
    }
    Ok((tokens, bins))
}
