//! The motion model's weights, as views into a validated container, and one transformer
//! step. Everything is plain f32 arithmetic around the quantized matrix-vector products,
//! with `libm` for `sqrt` and `exp`, so a step gives identical bits on every target.

use super::arena::{byte_len, f32_len, Parts, BATCH};
use super::config::{
    layer_tensor_name, ConfigError, LayerTensor, MotionConfig, FINAL_NORM, MAX_LAYERS,
    POS_EMBEDDINGS, TOK_EMBEDDINGS,
};
use super::softmax;
use super::vocab;
use super::weights::Weights;
use crate::container::{Container, ContainerError, NameBuf};

use crate::quant::{Kernel, MatrixView, QuantError, VectorView};
use crate::tokenizer::TrajectoryTokenizer;
use crate::trajectory::Axis;

/// Why a model cannot be loaded or run.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ModelError {
    /// The container is invalid or lacks a tensor or parameter.
    Container(ContainerError),
    /// The configuration is invalid.
    Config(ConfigError),
    /// A tensor's shape does not match the configuration.
    Shape {
        /// The tensor.
        tensor: NameBuf,
        /// What the configuration needs.
        expected: &'static str,
    },
    /// The tokenizer's ids do not start where the vocabulary puts them.
    TokenizerOffset(u32),
    /// The arena is smaller than the model needs.
    ArenaTooSmall {
        /// f32 entries needed.
        f32_len: usize,
        /// Bytes needed.
        byte_len: usize,
    },
    /// A quantized product failed (a shape bug, never input data).
    Quant(QuantError),
    /// A token or position outside the model's range.
    OutOfRange,
}

impl From<ContainerError> for ModelError {
    fn from(e: ContainerError) -> Self {
        ModelError::Container(e)
    }
}

impl From<QuantError> for ModelError {
    fn from(e: QuantError) -> Self {
        ModelError::Quant(e)
    }
}

impl core::error::Error for ModelError {}

impl core::fmt::Display for ModelError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ModelError::Container(e) => write!(f, "{e}"),
            ModelError::Config(e) => write!(f, "{e}"),
            ModelError::Shape { tensor, expected } => {
                write!(f, "tensor `{tensor}` must be {expected}")
            }
            ModelError::TokenizerOffset(o) => write!(
                f,
                "tokenizer ids start at {o}, the motion vocabulary puts them at {}",
                vocab::TRAJECTORY_OFFSET
            ),
            ModelError::ArenaTooSmall { f32_len, byte_len } => {
                write!(
                    f,
                    "arena too small: {f32_len} f32 and {byte_len} bytes needed"
                )
            }
            ModelError::Quant(e) => write!(f, "{e}"),
            ModelError::OutOfRange => f.write_str("token or position out of range"),
        }
    }
}

/// One layer's weights.
#[derive(Clone, Copy, Debug)]
struct Layer<'a> {
    attn_norm: VectorView<'a>,
    wqkv: Weights<'a>,
    wo: Weights<'a>,
    mlp_norm: VectorView<'a>,
    w1: Weights<'a>,
    w2: Weights<'a>,
}

impl<'a> Layer<'a> {
    fn matrices(&self) -> [&Weights<'a>; 4] {
        [&self.wqkv, &self.wo, &self.w1, &self.w2]
    }

    fn pack<'b>(&self, buf: &mut &'b mut [u8]) -> Result<Layer<'b>, QuantError>
    where
        'a: 'b,
    {
        Ok(Layer {
            attn_norm: self.attn_norm,
            wqkv: self.wqkv.pack(buf)?,
            wo: self.wo.pack(buf)?,
            mlp_norm: self.mlp_norm,
            w1: self.w1.pack(buf)?,
            w2: self.w2.pack(buf)?,
        })
    }
}

/// What a step must leave behind after the last layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Output {
    /// The residual stream of every token (a head reads it, or the next token's step).
    Residual,
    /// Only the keys and values of the last layer, for the positions after these.
    KeysValues,
}

/// A loaded motion model: configuration, tokenizer and weight views (nothing copied).
#[derive(Clone, Debug)]
pub struct MotionModel<'a> {
    cfg: MotionConfig,
    tokenizer: TrajectoryTokenizer,
    tok: MatrixView<'a>,
    pos: MatrixView<'a>,
    layers: heapless::Vec<Layer<'a>, MAX_LAYERS>,
    final_norm: VectorView<'a>,
    /// The tied output head of each axis: its bins' rows of `tok`.
    head_x: Weights<'a>,
    head_y: Weights<'a>,
    kernel: Kernel,
}

fn matrix<'a>(
    c: &Container<'a>,
    name: &str,
    rows: usize,
    cols: usize,
    what: &'static str,
) -> Result<MatrixView<'a>, ModelError> {
    let m = c.tensor(name)?.as_matrix()?;
    if m.rows() != rows || m.cols() != cols {
        return Err(ModelError::Shape {
            tensor: crate::container::name_buf(name),
            expected: what,
        });
    }
    Ok(m)
}

fn plain(m: MatrixView<'_>) -> Weights<'_> {
    Weights::Plain(m)
}

fn vector<'a>(c: &Container<'a>, name: &str, len: usize) -> Result<VectorView<'a>, ModelError> {
    let v = c.tensor(name)?.as_vector()?;
    if v.len() != len {
        return Err(ModelError::Shape {
            tensor: crate::container::name_buf(name),
            expected: "a d_model vector",
        });
    }
    Ok(v)
}

/// `out = x / sqrt(mean(x^2) + eps) * w`.
fn rms_norm(x: &[f32], w: &VectorView<'_>, eps: f32, out: &mut [f32]) {
    let mut ss = 0.0f32;
    for v in x {
        ss += v * v;
    }
    let norm = libm::sqrtf(ss / x.len().max(1) as f32 + eps);
    match w.f32_bytes() {
        Some(wb) => {
            for (o, (v, b)) in out.iter_mut().zip(x.iter().zip(wb)) {
                *o = v / norm * f32::from_le_bytes(*b);
            }
        }
        None => {
            for (i, (o, v)) in out.iter_mut().zip(x).enumerate() {
                *o = v / norm * w.get(i).unwrap_or(0.0);
            }
        }
    }
}

/// Positions whose attention scores are summed side by side.
const SCORE_LANES: usize = 8;

/// `out[j] = (q . k_j) x scale` for the keys `k_j = keys[j x stride ..][.. q.len()]`, each
/// dot product summed in element order from 0 (the plain loop's bits), and their maximum.
/// Several positions run at once: their additions are independent chains, which a core
/// with pipelined or several FP adders overlaps, where one dot product is a chain of
/// dependent additions.
fn attention_scores(
    q: &[f32],
    keys: &[f32],
    stride: usize,
    scale: f32,
    out: &mut [f32],
) -> Result<f32, ModelError> {
    let n = q.len();
    let key = |j: usize| {
        keys.get(j * stride..j * stride + n)
            .ok_or(ModelError::OutOfRange)
    };
    let mut max = f32::NEG_INFINITY;
    let mut chunks = out.chunks_exact_mut(SCORE_LANES);
    let mut j0 = 0;
    for chunk in &mut chunks {
        let mut rows: [&[f32]; SCORE_LANES] = [&[]; SCORE_LANES];
        for (t, r) in rows.iter_mut().enumerate() {
            *r = key(j0 + t)?;
        }
        let mut acc = [0.0f32; SCORE_LANES];
        for (i, a) in q.iter().enumerate() {
            for (s, r) in acc.iter_mut().zip(&rows) {
                *s += a * r.get(i).copied().unwrap_or(0.0);
            }
        }
        for (o, s) in chunk.iter_mut().zip(acc) {
            *o = s * scale;
            max = max.max(*o);
        }
        j0 += SCORE_LANES;
    }
    for (t, o) in chunks.into_remainder().iter_mut().enumerate() {
        let mut s = 0.0f32;
        for (a, b) in q.iter().zip(key(j0 + t)?) {
            s += a * b;
        }
        *o = s * scale;
        max = max.max(*o);
    }
    Ok(max)
}

/// `out = sum_j weights[j] x v_j` for the values `v_j = values[j x stride ..][.. out.len()]`,
/// each output summed over `j` in order from 0.0 (the plain loop's bits). Eight outputs
/// stay in registers while the positions stream past, instead of a load and a store of
/// the output per product.
fn attention_values(
    weights: &[f32],
    values: &[f32],
    stride: usize,
    out: &mut [f32],
) -> Result<(), ModelError> {
    let value = |j: usize, from: usize, n: usize| {
        let at = j * stride + from;
        values.get(at..at + n).ok_or(ModelError::OutOfRange)
    };
    // Fixed-size chunks, so that the accumulators are registers, not memory.
    let mut chunks = out.chunks_exact_mut(SCORE_LANES);
    let mut from = 0;
    for chunk in &mut chunks {
        let mut acc = [0.0f32; SCORE_LANES];
        for (j, w) in weights.iter().enumerate() {
            let v: &[f32; SCORE_LANES] = value(j, from, SCORE_LANES)?
                .try_into()
                .map_err(|_| ModelError::OutOfRange)?;
            for (a, vv) in acc.iter_mut().zip(v) {
                *a += w * vv;
            }
        }
        for (o, a) in chunk.iter_mut().zip(acc) {
            *o = a;
        }
        from += SCORE_LANES;
    }
    for (i, o) in chunks.into_remainder().iter_mut().enumerate() {
        let mut acc = 0.0f32;
        for (j, w) in weights.iter().enumerate() {
            acc += w * value(j, from + i, 1)?.first().copied().unwrap_or(0.0);
        }
        *o = acc;
    }
    Ok(())
}

/// Slot `t` (`d` wide) of a batched activation buffer.
fn slot(buf: &mut [f32], d: usize, t: usize) -> Result<&mut [f32], ModelError> {
    buf.get_mut(t * d..(t + 1) * d)
        .ok_or(ModelError::OutOfRange)
}

fn add_assign(x: &mut [f32], y: &[f32]) {
    for (a, b) in x.iter_mut().zip(y) {
        *a += b;
    }
}

impl<'a> MotionModel<'a> {
    /// Loads a model from a container: reads the configuration, checks every tensor's
    /// presence and shape, and picks the fastest kernel of this target.
    pub fn from_container(c: &Container<'a>) -> Result<Self, ModelError> {
        let cfg = MotionConfig::from_container(c)?;
        cfg.validate().map_err(ModelError::Config)?;
        let tokenizer = c.tokenizer();
        if tokenizer.layout().offset != vocab::TRAJECTORY_OFFSET {
            return Err(ModelError::TokenizerOffset(tokenizer.layout().offset));
        }
        let d = cfg.d_model;
        let vocab_size = (vocab::TRAJECTORY_OFFSET + tokenizer.layout().len()) as usize;
        let tok = matrix(c, TOK_EMBEDDINGS, vocab_size, d, "vocab x d_model")?;
        let pos = matrix(c, POS_EMBEDDINGS, cfg.positions(), d, "positions x d_model")?;
        let mut layers = heapless::Vec::new();
        for l in 0..cfg.n_layers {
            let n = |t| layer_tensor_name(l, t);
            let layer = Layer {
                attn_norm: vector(c, &n(LayerTensor::AttnNorm), d)?,
                wqkv: plain(matrix(
                    c,
                    &n(LayerTensor::Wqkv),
                    3 * d,
                    d,
                    "3 d_model x d_model",
                )?),
                wo: plain(matrix(c, &n(LayerTensor::Wo), d, d, "d_model x d_model")?),
                mlp_norm: vector(c, &n(LayerTensor::MlpNorm), d)?,
                w1: plain(matrix(
                    c,
                    &n(LayerTensor::W1),
                    cfg.d_ff,
                    d,
                    "d_ff x d_model",
                )?),
                w2: plain(matrix(
                    c,
                    &n(LayerTensor::W2),
                    d,
                    cfg.d_ff,
                    "d_model x d_ff",
                )?),
            };
            let _ = layers.push(layer);
        }
        let final_norm = vector(c, FINAL_NORM, d)?;
        let layout = tokenizer.layout();
        let bins = |first: u32, count: u16| {
            tok.rows_view(first as usize, usize::from(count))
                .map(Weights::Plain)
                .ok_or(ModelError::OutOfRange)
        };
        let head_x = bins(layout.x_token(0), layout.x_bins)?;
        let head_y = bins(layout.y_token(0), layout.y_bins)?;
        Ok(MotionModel {
            cfg,
            tokenizer,
            tok,
            pos,
            layers,
            final_norm,
            head_x,
            head_y,
            kernel: Kernel::best(),
        })
    }

    /// Bytes [`MotionModel::pack_into`] needs: room for a packed copy of every quantized
    /// matrix (0 when there is none).
    pub fn packed_bytes(&self) -> usize {
        let layers = self.layers.iter().flat_map(|l| l.matrices());
        layers
            .chain([&self.head_x, &self.head_y])
            .map(Weights::packed_bytes)
            .fold(0, usize::saturating_add)
    }

    /// This model with its quantized matrices repacked into `buf` (at least
    /// [`MotionModel::packed_bytes`] long), for the kernels that read the packed layout
    /// fastest (see [`Kernel::prefers_packed`]). Outputs are bit-identical; the embedding
    /// rows are still read from the container.
    pub fn pack_into<'b>(&self, buf: &'b mut [u8]) -> Result<MotionModel<'b>, ModelError>
    where
        'a: 'b,
    {
        let mut rest = buf;
        let mut layers = heapless::Vec::new();
        for l in &self.layers {
            let _ = layers.push(l.pack(&mut rest)?);
        }
        Ok(MotionModel {
            cfg: self.cfg,
            tokenizer: self.tokenizer,
            tok: self.tok,
            pos: self.pos,
            layers,
            final_norm: self.final_norm,
            head_x: self.head_x.pack(&mut rest)?,
            head_y: self.head_y.pack(&mut rest)?,
            kernel: self.kernel,
        })
    }

    /// Uses `kernel` for the quantized products (results are identical; speed differs).
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }

    /// The configuration.
    pub fn config(&self) -> &MotionConfig {
        &self.cfg
    }

    /// The trajectory tokenizer.
    pub fn tokenizer(&self) -> &TrajectoryTokenizer {
        &self.tokenizer
    }

    /// The larger tokenizer axis (the logits buffer's size).
    pub fn max_bins(&self) -> usize {
        let l = self.tokenizer.layout();
        usize::from(l.x_bins.max(l.y_bins))
    }

    /// Arena sizes this model needs: (f32 entries, bytes).
    pub fn arena_len(&self) -> (usize, usize) {
        (f32_len(&self.cfg, self.max_bins()), byte_len(&self.cfg))
    }

    /// Feeds `token` at position `pos`: the KV cache gains the position and the first slot
    /// of `parts.x` holds the residual stream after the last layer.
    pub(crate) fn step(&self, token: u32, pos: usize, p: &mut Parts<'_>) -> Result<(), ModelError> {
        self.step_batch(&[token], pos, Output::Residual, p)
    }

    /// Feeds `tokens` (1 to [`BATCH`]) at positions `pos ..`, token `t` in slot `t` of the
    /// activations, layer by layer: the quantized products take both tokens at once, the
    /// attention runs per token (token `t` sees the positions up to `pos + t`, whose keys
    /// and values the layer wrote just before). Each token's arithmetic is that of a
    /// single step, so the bits do not depend on the batching; `output` says whether the
    /// residual stream after the last layer is wanted or only the keys and values.
    pub(crate) fn step_batch(
        &self,
        tokens: &[u32],
        pos: usize,
        output: Output,
        p: &mut Parts<'_>,
    ) -> Result<(), ModelError> {
        let n = tokens.len();
        if n == 0 || n > BATCH || pos + n > self.cfg.positions() {
            return Err(ModelError::OutOfRange);
        }
        let d = self.cfg.d_model;
        for (t, &token) in tokens.iter().enumerate() {
            self.embed(token, pos + t, slot(p.x, d, t)?, slot(p.o, d, t)?)?;
        }
        for (l, layer) in self.layers.iter().enumerate() {
            for t in 0..n {
                rms_norm(
                    slot(p.x, d, t)?,
                    &layer.attn_norm,
                    self.cfg.rms_eps,
                    slot(p.h, d, t)?,
                );
            }
            if output == Output::KeysValues && l + 1 == self.layers.len() {
                return self.keys_values(l, layer, pos, n, p);
            }
            self.batched(&layer.wqkv, p.h, d, p.qkv, 3 * d, n, p.scratch)?;
            for t in 0..n {
                self.attend(l, pos + t, t, p)?;
            }
            self.batched(&layer.wo, p.att, d, p.o, d, n, p.scratch)?;
            for t in 0..n {
                add_assign(slot(p.x, d, t)?, slot(p.o, d, t)?);
                rms_norm(
                    slot(p.x, d, t)?,
                    &layer.mlp_norm,
                    self.cfg.rms_eps,
                    slot(p.h, d, t)?,
                );
            }
            self.batched(&layer.w1, p.h, d, p.ff, self.cfg.d_ff, n, p.scratch)?;
            // ReLU as a compare (no libm `fmaxf` call on targets without a float max);
            // it differs from `max(v, 0)` only on -0, which quantizes like +0 below.
            for v in p.ff.iter_mut().take(n * self.cfg.d_ff) {
                *v = if *v > 0.0 { *v } else { 0.0 };
            }
            self.batched(&layer.w2, p.ff, self.cfg.d_ff, p.o, d, n, p.scratch)?;
            for t in 0..n {
                add_assign(slot(p.x, d, t)?, slot(p.o, d, t)?);
            }
        }
        Ok(())
    }

    /// The last layer of tokens whose residual stream nothing reads (the conditioning
    /// tokens before SOT): only the key and value rows of the QKV product (rows `d ..
    /// 3d`), into the cache. The rest of that layer (their queries, attention, output
    /// projection and MLP) would feed only their own, unread, output.
    fn keys_values(
        &self,
        l: usize,
        layer: &Layer<'_>,
        pos: usize,
        n: usize,
        p: &mut Parts<'_>,
    ) -> Result<(), ModelError> {
        let d = self.cfg.d_model;
        let wkv = layer
            .wqkv
            .rows_view(d, 2 * d)
            .ok_or(ModelError::OutOfRange)?;
        self.batched(&wkv, p.h, d, p.qkv, 2 * d, n, p.scratch)?;
        for t in 0..n {
            let kv = p
                .qkv
                .get(t * 2 * d..(t + 1) * 2 * d)
                .ok_or(ModelError::OutOfRange)?;
            let (k, v) = kv.split_at_checked(d).ok_or(ModelError::OutOfRange)?;
            self.store(l, pos + t, k, v, p.k, p.v)?;
        }
        Ok(())
    }

    /// Key `k` and value `v` of position `pos` into layer `l`'s cache.
    fn store(
        &self,
        l: usize,
        pos: usize,
        k: &[f32],
        v: &[f32],
        keys: &mut [f32],
        values: &mut [f32],
    ) -> Result<(), ModelError> {
        let d = self.cfg.d_model;
        let cache = (l * self.cfg.positions() + pos) * d;
        // Element-wise copies: `copy_from_slice` would keep a length-mismatch panic path.
        let kc = keys
            .get_mut(cache..cache + d)
            .ok_or(ModelError::OutOfRange)?;
        kc.iter_mut().zip(k).for_each(|(a, b)| *a = *b);
        let vc = values
            .get_mut(cache..cache + d)
            .ok_or(ModelError::OutOfRange)?;
        vc.iter_mut().zip(v).for_each(|(a, b)| *a = *b);
        Ok(())
    }

    /// `x = tok[token] + pos[position]` (`o` is scratch).
    fn embed(
        &self,
        token: u32,
        position: usize,
        x: &mut [f32],
        o: &mut [f32],
    ) -> Result<(), ModelError> {
        self.tok
            .row(token as usize)
            .ok_or(ModelError::OutOfRange)?
            .to_f32(x)?;
        self.pos
            .row(position)
            .ok_or(ModelError::OutOfRange)?
            .to_f32(o)?;
        add_assign(x, o);
        Ok(())
    }

    /// `out` slot `t` = `w x x` slot `t` for the first `n` slots (inputs `cols` wide,
    /// outputs `rows`): one batched product for two tokens.
    #[allow(clippy::too_many_arguments)]
    fn batched(
        &self,
        w: &Weights<'_>,
        x: &[f32],
        cols: usize,
        out: &mut [f32],
        rows: usize,
        n: usize,
        scratch: &mut [u8],
    ) -> Result<(), ModelError> {
        let x = x.get(..n * cols).ok_or(ModelError::OutOfRange)?;
        let out = out.get_mut(..n * rows).ok_or(ModelError::OutOfRange)?;
        if n == 2 {
            let (x0, x1) = x.split_at_checked(cols).ok_or(ModelError::OutOfRange)?;
            let (out0, out1) = out
                .split_at_mut_checked(rows)
                .ok_or(ModelError::OutOfRange)?;
            w.matvec2_with(self.kernel, [x0, x1], scratch, [out0, out1])?;
        } else {
            w.matvec_with(self.kernel, x, scratch, out)?;
        }
        Ok(())
    }

    /// Attention of layer `l` for the token in slot `t` at position `pos`: its key and
    /// value into the cache, then per head the softmax-weighted values of the positions up
    /// to `pos` into slot `t` of `parts.att`.
    fn attend(&self, l: usize, pos: usize, t: usize, p: &mut Parts<'_>) -> Result<(), ModelError> {
        let d = self.cfg.d_model;
        let positions = self.cfg.positions();
        let qkv = p
            .qkv
            .get(t * 3 * d..(t + 1) * 3 * d)
            .ok_or(ModelError::OutOfRange)?;
        let (q, kv) = qkv.split_at_checked(d).ok_or(ModelError::OutOfRange)?;
        let (k, v) = kv.split_at_checked(d).ok_or(ModelError::OutOfRange)?;
        self.store(l, pos, k, v, p.k, p.v)?;
        let dh = self.cfg.head_dim();
        let scale = 1.0 / libm::sqrtf(dh as f32);
        let layer_keys = l * positions * d;
        let att = slot(p.att, d, t)?;
        for head in 0..self.cfg.n_heads {
            let hs = head * dh;
            let qh = q.get(hs..hs + dh).ok_or(ModelError::OutOfRange)?;
            let keys = p.k.get(layer_keys + hs..).ok_or(ModelError::OutOfRange)?;
            let scores = p.scores.get_mut(..=pos).ok_or(ModelError::OutOfRange)?;
            let max = attention_scores(qh, keys, d, scale, scores)?;
            let sum = softmax::exp_shifted(scores, max);
            for s in scores.iter_mut() {
                *s /= sum;
            }
            let out = att.get_mut(hs..hs + dh).ok_or(ModelError::OutOfRange)?;
            let values = p.v.get(layer_keys + hs..).ok_or(ModelError::OutOfRange)?;
            attention_values(scores, values, d, out)?;
        }
        Ok(())
    }

    /// Logits of the bins of `axis` from the current residual stream: the final norm, then
    /// the tied head (the bins' embedding rows). Returns them in `parts.logits`.
    pub(crate) fn head(
        &self,
        axis: Axis,
        t: usize,
        p: &mut Parts<'_>,
    ) -> Result<usize, ModelError> {
        let d = self.cfg.d_model;
        rms_norm(
            slot(p.x, d, t)?,
            &self.final_norm,
            self.cfg.rms_eps,
            slot(p.h, d, 0)?,
        );
        let h = slot(p.h, d, 0)?;
        let layout = self.tokenizer.layout();
        let (rows, count) = match axis {
            Axis::X => (&self.head_x, usize::from(layout.x_bins)),
            Axis::Y => (&self.head_y, usize::from(layout.y_bins)),
        };
        let logits = p.logits.get_mut(..count).ok_or(ModelError::OutOfRange)?;
        rows.matvec_with(self.kernel, h, p.scratch, logits)?;
        Ok(count)
    }
}
