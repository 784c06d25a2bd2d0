//! The caller-provided memory of a planner: the KV cache and every activation, as one f32
//! slice and one byte slice (activation quantization), so the runtime allocates nothing.
//! Sizes follow from the configuration: [`f32_len`] and [`byte_len`] are `const fn`, so a
//! firmware can size static arrays at compile time.

use super::config::MotionConfig;
use crate::quant::activation::activation_bytes;

/// Tokens the prefill feeds through the layers at once (the activations below have a slot
/// for each): the quantized products then read and unpack each weight block once per
/// pair of tokens. Two is what the Cortex-M4's registers hold (two sets of eight lanes).
pub const BATCH: usize = 2;

/// f32 entries the arena of `cfg` needs, with `max_bins` the larger tokenizer axis.
pub const fn f32_len(cfg: &MotionConfig, max_bins: usize) -> usize {
    let d = cfg.d_model;
    let kv = 2 * cfg.n_layers * positions(cfg) * d;
    // Per slot: x, normed x, q|k|v, attention output, projection output, MLP hidden; then
    // scores and logits.
    kv + BATCH * (d + d + 3 * d + d + d + cfg.d_ff) + positions(cfg) + max_bins
}

/// Bytes of activation-quantization scratch the arena of `cfg` needs (a slot per batched
/// token).
pub const fn byte_len(cfg: &MotionConfig) -> usize {
    let widest = if cfg.d_ff > cfg.d_model {
        cfg.d_ff
    } else {
        cfg.d_model
    };
    BATCH * activation_bytes(widest)
}

const fn positions(cfg: &MotionConfig) -> usize {
    super::config::EGO_TOKENS
        + super::config::AGENT_TOKENS * cfg.agent_slots
        + 2 * crate::trajectory::HORIZON
}

/// The arena: memory lent to a planner for one request at a time.
pub struct Arena<'a> {
    pub(crate) f: &'a mut [f32],
    pub(crate) b: &'a mut [u8],
}

impl<'a> Arena<'a> {
    /// An arena over caller memory (checked against the model when planning).
    pub fn new(f: &'a mut [f32], b: &'a mut [u8]) -> Self {
        Arena { f, b }
    }
}

/// The arena cut into named parts for one model. The activations hold [`BATCH`] slots,
/// token `t` of a batched step in the `t`-th (a single step uses the first).
pub(crate) struct Parts<'a> {
    pub k: &'a mut [f32],
    pub v: &'a mut [f32],
    pub x: &'a mut [f32],
    pub h: &'a mut [f32],
    pub qkv: &'a mut [f32],
    pub att: &'a mut [f32],
    pub o: &'a mut [f32],
    pub ff: &'a mut [f32],
    pub scores: &'a mut [f32],
    pub logits: &'a mut [f32],
    pub scratch: &'a mut [u8],
}

fn take<'a>(rest: &mut &'a mut [f32], n: usize) -> Option<&'a mut [f32]> {
    let all = core::mem::take(rest);
    let (head, tail) = all.split_at_mut_checked(n)?;
    *rest = tail;
    Some(head)
}

impl<'a> Parts<'a> {
    /// Cuts `arena`, or `None` when it is too small.
    pub(crate) fn cut(
        arena: &'a mut Arena<'_>,
        cfg: &MotionConfig,
        max_bins: usize,
    ) -> Option<Parts<'a>> {
        let d = cfg.d_model;
        let kv = cfg.n_layers * positions(cfg) * d;
        let mut rest: &'a mut [f32] = &mut *arena.f;
        let need_b = byte_len(cfg);
        let scratch = arena.b.get_mut(..need_b)?;
        Some(Parts {
            k: take(&mut rest, kv)?,
            v: take(&mut rest, kv)?,
            x: take(&mut rest, BATCH * d)?,
            h: take(&mut rest, BATCH * d)?,
            qkv: take(&mut rest, BATCH * 3 * d)?,
            att: take(&mut rest, BATCH * d)?,
            o: take(&mut rest, BATCH * d)?,
            ff: take(&mut rest, BATCH * cfg.d_ff)?,
            scores: take(&mut rest, positions(cfg))?,
            logits: take(&mut rest, max_bins)?,
            scratch,
        })
    }
}
