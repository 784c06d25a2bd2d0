//! The local model's answering pass without candle: the network of a [`VlmNet`], its weights
//! copied into contiguous `f32` buffers, run as `gemm` products and plain loops.
//!
//! Why a second pass: a decoding step of this model is about a million multiply-accumulates,
//! which a core does in well under a millisecond, but candle's CPU backend spent about 10 ms
//! per step allocating and dispatching the step's ~60 ops and copying the KV cache
//! (`Tensor::cat`) for every token. Here the keys and values grow in place, the visual
//! prefix is shared by reference by every question of a key frame, and a step costs its
//! arithmetic. The candle net stays the training pass and the reference: the tests hold this
//! pass to its logits.
//!
//! Layout: every activation is row-major `(tokens, width)`; a weight is `(out, in)` as in
//! the checkpoint, so a product is `x . W^T`.

use super::config::VlmConfig;
use super::kernels::{
    gelu, gemm_into, matmul_t, patches, rms_norm, row_major, softmax_prefix, transposed,
};
use super::net::{tensor_shapes, VlmNet};
use anyhow::{bail, Context, Result};
use drivelm_core::motion::config::{layer_tensor_name, LayerTensor};
use drivelm_core::quant::{q4_0, q8_0, DType, MatrixView, BLOCK};

/// Queries whose attention scores are computed at once: a block of 64 rows over the
/// longest context (2,560 keys) is 640 KB of scores, which stays in the L2 cache.
const QUERY_BLOCK: usize = 64;

/// A weight matrix `(out, in)`: f32 products through `gemm`, or ggml Q8_0 / Q4_0 bytes
/// whose products are the core's kernels (the input quantized to Q8_0 per token, as ggml
/// and the onboard motion stage do).
enum Linear {
    F32(Vec<f32>),
    Quantized {
        dtype: DType,
        rows: usize,
        cols: usize,
        bytes: Vec<u8>,
    },
}

impl Linear {
    /// The matrix `(rows, cols)` of `values` in `dtype` (F32 keeps the values).
    fn new(values: Vec<f32>, rows: usize, cols: usize, dtype: DType) -> Result<Linear> {
        let quantize = match dtype {
            DType::F32 => return Ok(Linear::F32(values)),
            DType::Q8_0 => q8_0::quantize_into,
            DType::Q4_0 => q4_0::quantize_into,
            other => bail!("the local model's weights are f32, Q8_0 or Q4_0, not {other:?}"),
        };
        // Blocks must not straddle rows: the kernels read a row as whole blocks.
        if !cols.is_multiple_of(BLOCK) || values.len() != rows * cols {
            bail!("{rows} x {cols}: not whole {dtype:?} blocks of {BLOCK} per row");
        }
        let n = dtype
            .bytes_for(values.len())
            .with_context(|| format!("{rows} x {cols}: too large for {dtype:?}"))?;
        let mut bytes = vec![0u8; n];
        quantize(&values, &mut bytes).map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(Linear::Quantized {
            dtype,
            rows,
            cols,
            bytes,
        })
    }

    /// `out (tokens, rows) [+]= x (tokens, cols) . W^T`; `scratch` holds a quantized input.
    fn apply(
        &self,
        x: &[f32],
        tokens: usize,
        out: &mut [f32],
        add: bool,
        scratch: &mut Scratch,
    ) -> Result<()> {
        match self {
            Linear::F32(w) => {
                let n = out.len() / tokens.max(1);
                matmul_t(x, tokens, w, n, x.len() / tokens.max(1), out, add);
            }
            Linear::Quantized {
                dtype,
                rows,
                cols,
                bytes,
            } => {
                let m = MatrixView::new(*dtype, *rows, *cols, bytes)
                    .map_err(|e| anyhow::anyhow!("{e}"))?;
                scratch.bytes.resize(m.scratch_bytes(), 0);
                scratch.row.resize(*rows, 0.0);
                for (xi, oi) in x.chunks_exact(*cols).zip(out.chunks_exact_mut(*rows)) {
                    m.matvec(xi, &mut scratch.bytes, &mut scratch.row)
                        .map_err(|e| anyhow::anyhow!("{e}"))?;
                    if add {
                        oi.iter_mut().zip(&scratch.row).for_each(|(o, v)| *o += v);
                    } else {
                        oi.copy_from_slice(&scratch.row);
                    }
                }
            }
        }
        Ok(())
    }
}

/// Buffers of the quantized products, reused across them.
#[derive(Default)]
struct Scratch {
    bytes: Vec<u8>,
    row: Vec<f32>,
}

/// One decoder layer's weights.
struct Layer {
    attn_norm: Vec<f32>,
    /// `(3 d, d)`: queries, keys, values.
    wqkv: Linear,
    wo: Linear,
    mlp_norm: Vec<f32>,
    w1: Linear,
    w2: Linear,
}

/// The model's weights, ready to answer.
pub struct CpuNet {
    cfg: VlmConfig,
    patch_w: Vec<f32>,
    patch_b: Vec<f32>,
    visual_pos: Vec<f32>,
    projector: Linear,
    /// The token embeddings, read by id.
    tok_embeddings: Vec<f32>,
    /// The same matrix as the tied output head.
    head: Linear,
    text_pos: Vec<f32>,
    layers: Vec<Layer>,
    norm: Vec<f32>,
    /// The type of the matrices above (the image's patch embedding, run once per key
    /// frame, stays f32, as do the embeddings, positions and norms).
    dtype: DType,
}

/// The keys and values of a key frame's visual prefix, per layer `(visual_tokens, d)`:
/// read by every question of the frame, never copied.
pub struct Prefix {
    keys: Vec<Vec<f32>>,
    values: Vec<Vec<f32>>,
}

/// One question's state: the keys and values of the text fed so far, per layer
/// `(len, d)`, after its frame's prefix.
pub struct TextCache<'p> {
    prefix: &'p Prefix,
    keys: Vec<Vec<f32>>,
    values: Vec<Vec<f32>>,
    len: usize,
}

impl TextCache<'_> {
    /// Text tokens fed so far.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no text was fed yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// One head's slice of a keys or values buffer `(keys, d)`, as `gemm` strides.
struct HeadView<'a> {
    data: &'a [f32],
    keys: usize,
}

/// Scaled dot-product attention of `rows` queries `q` `(rows, d)` over the keys and values
/// of `segments` (read in order as one sequence), each query `i` seeing the first
/// `visible(i)` keys; adds nothing, writes `out` `(rows, d)`.
fn attend(
    cfg: &VlmConfig,
    q: &[f32],
    rows: usize,
    segments: &[(&[f32], &[f32], usize)],
    visible: impl Fn(usize) -> usize,
    out: &mut [f32],
) {
    let (d, h, dh) = (cfg.d_model, cfg.n_heads, cfg.head_dim());
    let total: usize = segments.iter().map(|s| s.2).sum();
    let scale = 1.0 / (dh as f32).sqrt();
    let block = QUERY_BLOCK.min(rows.max(1));
    let mut scores = vec![0f32; block * total];
    for head in 0..h {
        for start in (0..rows).step_by(QUERY_BLOCK) {
            let bt = QUERY_BLOCK.min(rows - start);
            let qh = &q[start * d + head * dh..];
            // Scores of the block against each segment's keys.
            let mut col = 0;
            for &(keys, _, n) in segments {
                let kh = HeadView {
                    data: &keys[head * dh..],
                    keys: n,
                };
                scores_block(qh, bt, d, dh, &kh, &mut scores[col..], total, scale);
                col += n;
            }
            for i in 0..bt {
                let row = &mut scores[i * total..(i + 1) * total];
                softmax_prefix(row, visible(start + i).min(total));
            }
            // Weighted values, segment by segment, into the block's output rows.
            let oh = &mut out[start * d + head * dh..];
            let mut col = 0;
            for (s, &(_, values, n)) in segments.iter().enumerate() {
                let vh = HeadView {
                    data: &values[head * dh..],
                    keys: n,
                };
                values_block(&scores[col..], bt, total, &vh, d, dh, oh, s > 0);
                col += n;
            }
        }
    }
}

/// `scores (bt, ..total) = scale * q_h (bt, dh) . k_h^T` for one head's keys.
#[allow(clippy::too_many_arguments)]
fn scores_block(
    qh: &[f32],
    bt: usize,
    d: usize,
    dh: usize,
    kh: &HeadView<'_>,
    scores: &mut [f32],
    total: usize,
    scale: f32,
) {
    let q = row_major(qh, d);
    // k_h^T (dh, keys): element (c, j) is the head's c-th value of key row j.
    let kt = transposed(kh.data, d);
    gemm_into((bt, kh.keys, dh), scores, total, false, q, kt, scale);
}

/// `out_h (bt, dh) [+]= p (bt, keys) . v_h (keys, dh)` for one head's values.
#[allow(clippy::too_many_arguments)]
fn values_block(
    p: &[f32],
    bt: usize,
    total: usize,
    vh: &HeadView<'_>,
    d: usize,
    dh: usize,
    oh: &mut [f32],
    add: bool,
) {
    if vh.keys == 0 && !add {
        // No keys: a zero weighted sum (gemm would not write it).
        for i in 0..bt {
            oh[i * d..i * d + dh].fill(0.0);
        }
        return;
    }
    let weights = row_major(p, total);
    let v = row_major(vh.data, d);
    gemm_into((bt, dh, vh.keys), oh, d, add, weights, v, 1.0);
}

/// The attention keys of one decoder pass: the frame's prefix (and the text before) for
/// text tokens, the visual tokens themselves for the prefix.
enum Keys<'a, 'p> {
    /// The visual prefix attends to itself in both directions.
    Visual,
    /// Text after the cache's tokens attends to the prefix and causally to the text.
    Text(&'a mut TextCache<'p>),
}

impl CpuNet {
    /// The weights of a candle net, copied.
    pub fn new(net: &VlmNet) -> Result<CpuNet> {
        CpuNet::with_weights(net, DType::F32)
    }

    /// The weights of a candle net with its matrices quantized to `dtype` (F32, Q8_0 or
    /// Q4_0).
    pub fn with_weights(net: &VlmNet, dtype: DType) -> Result<CpuNet> {
        let cfg = *net.config();
        let tensors = net.tensors();
        let take = |name: &str| -> Result<Vec<f32>> {
            let t = tensors
                .get(name)
                .with_context(|| format!("the model has no tensor {name}"))?;
            Ok(t.flatten_all()?.to_vec1::<f32>()?)
        };
        // The names and their order are the net's; a shape mismatch would be its bug.
        for (name, shape) in tensor_shapes(&cfg) {
            let n: usize = shape.iter().product();
            let got = tensors.get(&name).map(|t| t.elem_count());
            if got != Some(n) {
                bail!("tensor {name}: {got:?} values, the configuration asks for {n}");
            }
        }
        let (d, ff) = (cfg.d_model, cfg.d_ff);
        let linear = |name: &str, rows: usize, cols: usize| -> Result<Linear> {
            Linear::new(take(name)?, rows, cols, dtype).with_context(|| format!("tensor {name}"))
        };
        let layer = |l: usize| -> Result<Layer> {
            let name = |tt: LayerTensor| layer_tensor_name(l, tt);
            Ok(Layer {
                attn_norm: take(&name(LayerTensor::AttnNorm))?,
                wqkv: linear(&name(LayerTensor::Wqkv), 3 * d, d)?,
                wo: linear(&name(LayerTensor::Wo), d, d)?,
                mlp_norm: take(&name(LayerTensor::MlpNorm))?,
                w1: linear(&name(LayerTensor::W1), ff, d)?,
                w2: linear(&name(LayerTensor::W2), d, ff)?,
            })
        };
        Ok(CpuNet {
            cfg,
            patch_w: take("vision.patch.weight")?,
            patch_b: take("vision.patch.bias")?,
            visual_pos: take("vision.positions")?,
            projector: linear("projector.weight", d, d)?,
            tok_embeddings: take("tok_embeddings")?,
            head: linear("tok_embeddings", cfg.vocab, d)?,
            text_pos: take("text.positions")?,
            layers: (0..cfg.n_layers).map(layer).collect::<Result<_>>()?,
            norm: take("norm")?,
            dtype,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VlmConfig {
        &self.cfg
    }

    /// The type of the weight matrices.
    pub fn dtype(&self) -> DType {
        self.dtype
    }

    /// The visual tokens of one image `(3, H, W)` (as [`super::image::bev_tensor`] gives it,
    /// flattened): `(visual_tokens, d)`.
    fn visual_tokens(&self, image: &[f32]) -> Result<Vec<f32>> {
        let cfg = &self.cfg;
        let patches = patches(cfg, image)?;
        let (n, d, pv) = (cfg.visual_tokens(), cfg.d_model, cfg.patch_values());
        let mut x = vec![0f32; n * d];
        for row in x.chunks_exact_mut(d) {
            row.copy_from_slice(&self.patch_b);
        }
        matmul_t(&patches, n, &self.patch_w, d, pv, &mut x, true);
        gelu(&mut x);
        x.iter_mut()
            .zip(&self.visual_pos)
            .for_each(|(v, p)| *v += p);
        let mut out = vec![0f32; n * d];
        self.projector
            .apply(&x, n, &mut out, false, &mut Scratch::default())?;
        Ok(out)
    }

    /// The visual prefix of one image: the keys and values every question of the key frame
    /// reads.
    pub fn encode_image(&self, image: &[f32]) -> Result<Prefix> {
        let mut x = self.visual_tokens(image)?;
        let mut prefix = Prefix {
            keys: Vec::with_capacity(self.cfg.n_layers),
            values: Vec::with_capacity(self.cfg.n_layers),
        };
        for l in 0..self.cfg.n_layers {
            let (k, v) = self.layer(l, &mut x, Keys::Visual)?;
            prefix.keys.push(k);
            prefix.values.push(v);
        }
        Ok(prefix)
    }

    /// A question's state at the start of its text, after `prefix`.
    pub fn start<'p>(&self, prefix: &'p Prefix) -> TextCache<'p> {
        let layers = self.cfg.n_layers;
        TextCache {
            prefix,
            keys: vec![Vec::new(); layers],
            values: vec![Vec::new(); layers],
            len: 0,
        }
    }

    /// Feeds text tokens; returns the next-token logits after the last of them `(vocab)`.
    /// The tokens are checked before anything is computed; a cache whose feed failed after
    /// that (a product's error) is not to be fed again.
    pub fn feed(&self, cache: &mut TextCache<'_>, ids: &[u32]) -> Result<Vec<f32>> {
        let cfg = &self.cfg;
        let (t, d) = (ids.len(), cfg.d_model);
        if t == 0 {
            bail!("no tokens to feed");
        }
        if cache.len + t > cfg.max_text {
            bail!(
                "{} text tokens exceed the model's context of {} after the image",
                cache.len + t,
                cfg.max_text
            );
        }
        if let Some(bad) = ids.iter().find(|&&i| i as usize >= cfg.vocab) {
            bail!(
                "token id {bad} is outside the vocabulary ({} tokens)",
                cfg.vocab
            );
        }
        let mut x = vec![0f32; t * d];
        for (i, (row, &id)) in x.chunks_exact_mut(d).zip(ids).enumerate() {
            let tok = &self.tok_embeddings[id as usize * d..][..d];
            let pos = &self.text_pos[(cache.len + i) * d..][..d];
            for ((o, a), b) in row.iter_mut().zip(tok).zip(pos) {
                *o = a + b;
            }
        }
        for l in 0..cfg.n_layers {
            self.layer(l, &mut x, Keys::Text(&mut *cache))?;
        }
        cache.len += t;
        // Only the last position's logits are read (greedy decoding).
        let last = &x[(t - 1) * d..];
        let mut hn = vec![0f32; d];
        rms_norm(last, &self.norm, &mut hn);
        let mut logits = vec![0f32; cfg.vocab];
        self.head
            .apply(&hn, 1, &mut logits, false, &mut Scratch::default())?;
        Ok(logits)
    }

    /// Decoder layer `l` over `x` `(rows, d)` in place. For the visual prefix it returns the
    /// layer's keys and values; for text it appends them to the cache (whose length the
    /// caller advances after the last layer) and returns empty ones.
    fn layer(&self, l: usize, x: &mut [f32], keys: Keys<'_, '_>) -> Result<(Vec<f32>, Vec<f32>)> {
        let cfg = &self.cfg;
        let w = &self.layers[l];
        let d = cfg.d_model;
        let rows = x.len() / d;
        let mut hn = vec![0f32; rows * d];
        rms_norm(x, &w.attn_norm, &mut hn);
        let mut scratch = Scratch::default();
        let mut qkv = vec![0f32; rows * 3 * d];
        w.wqkv.apply(&hn, rows, &mut qkv, false, &mut scratch)?;
        let mut q = vec![0f32; rows * d];
        let mut k = vec![0f32; rows * d];
        let mut v = vec![0f32; rows * d];
        for (r, row) in qkv.chunks_exact(3 * d).enumerate() {
            q[r * d..][..d].copy_from_slice(&row[..d]);
            k[r * d..][..d].copy_from_slice(&row[d..2 * d]);
            v[r * d..][..d].copy_from_slice(&row[2 * d..]);
        }
        let mut att = vec![0f32; rows * d];
        let returned = match keys {
            Keys::Visual => {
                attend(cfg, &q, rows, &[(&k, &v, rows)], |_| rows, &mut att);
                (k, v)
            }
            Keys::Text(cache) => {
                let from = cache.len;
                cache.keys[l].extend_from_slice(&k);
                cache.values[l].extend_from_slice(&v);
                let prefix = cache.prefix;
                let p = prefix.keys[l].len() / d;
                let segments = [
                    (&prefix.keys[l][..], &prefix.values[l][..], p),
                    (&cache.keys[l][..], &cache.values[l][..], from + rows),
                ];
                attend(cfg, &q, rows, &segments, |i| p + from + i + 1, &mut att);
                (Vec::new(), Vec::new())
            }
        };
        w.wo.apply(&att, rows, x, true, &mut scratch)?;
        rms_norm(x, &w.mlp_norm, &mut hn);
        let mut ff = vec![0f32; rows * cfg.d_ff];
        w.w1.apply(&hn, rows, &mut ff, false, &mut scratch)?;
        gelu(&mut ff);
        w.w2.apply(&ff, rows, x, true, &mut scratch)?;
        Ok(returned)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vlm::fixtures;
    use candle_core::{Device, Tensor};

    fn image(cfg: &VlmConfig, seed: u32) -> Vec<f32> {
        fixtures::pixels(cfg.image_size, seed)
    }

    #[test]
    fn logits_equal_the_candle_nets_for_prompts_and_decoding_steps() {
        let tok = fixtures::tokenizer();
        let mut cfg = fixtures::config(tok.vocab_size(), 32, 2, 200);
        cfg.image_size = 32;
        cfg.patch = 8;
        let net = VlmNet::new(cfg, 11).unwrap();
        let cpu = CpuNet::new(&net).unwrap();
        let pixels = image(&cfg, 3);
        let img = Tensor::from_vec(
            pixels.clone(),
            (3, cfg.image_size, cfg.image_size),
            &Device::Cpu,
        )
        .unwrap();
        let mut reference = net.encode_image(&img).unwrap();
        let prefix = cpu.encode_image(&pixels).unwrap();
        let mut cache = cpu.start(&prefix);
        // A prompt longer than one query block, then single tokens.
        let prompt: Vec<u32> = (0..150).map(|i| (i * 7 % cfg.vocab) as u32).collect();
        let mut feeds: Vec<Vec<u32>> = vec![prompt];
        feeds.extend((0..5).map(|i| vec![(i * 13 % cfg.vocab) as u32]));
        for ids in feeds {
            let want = net.feed(&mut reference, &ids).unwrap();
            let want: Vec<f32> = want.get(ids.len() - 1).unwrap().to_vec1().unwrap();
            let got = cpu.feed(&mut cache, &ids).unwrap();
            let diff = want
                .iter()
                .zip(&got)
                .map(|(a, b)| (a - b).abs())
                .fold(0f32, f32::max);
            assert!(diff < 1e-4, "logits differ by {diff}");
        }
        assert_eq!(cache.len(), reference.text_len());
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(16))]
        /// The KV cache makes feeding a text in pieces the same as feeding it at once.
        #[test]
        fn feeding_in_pieces_equals_feeding_at_once(
            ids in proptest::collection::vec(0u32..200, 2..90),
            cuts in proptest::collection::vec(1usize..89, 0..4),
        ) {
            let tok = fixtures::tokenizer();
            let cfg = fixtures::config(tok.vocab_size(), 32, 2, 100);
            let net = VlmNet::new(cfg, 2).unwrap();
            let cpu = CpuNet::new(&net).unwrap();
            let prefix = cpu.encode_image(&image(&cfg, 5)).unwrap();
            let whole = cpu.feed(&mut cpu.start(&prefix), &ids).unwrap();
            let mut bounds: Vec<usize> = cuts.into_iter().filter(|&c| c < ids.len()).collect();
            bounds.push(0);
            bounds.push(ids.len());
            bounds.sort_unstable();
            bounds.dedup();
            let mut cache = cpu.start(&prefix);
            let mut last = Vec::new();
            for w in bounds.windows(2) {
                last = cpu.feed(&mut cache, &ids[w[0]..w[1]]).unwrap();
            }
            let diff = whole.iter().zip(&last).map(|(a, b)| (a - b).abs()).fold(0f32, f32::max);
            proptest::prop_assert!(diff < 1e-4, "differ by {}", diff);
            proptest::prop_assert_eq!(cache.len(), ids.len());
        }
    }

    #[test]
    fn quantized_weights_stay_near_the_float_logits() {
        let tok = fixtures::tokenizer();
        let cfg = fixtures::config(tok.vocab_size(), 64, 2, 40);
        let net = VlmNet::new(cfg, 4).unwrap();
        let pixels = image(&cfg, 9);
        let ids: Vec<u32> = (0..30).map(|i| (i * 11 % cfg.vocab) as u32).collect();
        let logits = |dtype| {
            let cpu = CpuNet::with_weights(&net, dtype).unwrap();
            assert_eq!(cpu.dtype(), dtype);
            let prefix = cpu.encode_image(&pixels).unwrap();
            cpu.feed(&mut cpu.start(&prefix), &ids).unwrap()
        };
        let float = logits(DType::F32);
        let spread =
            crate::vlm::kernels::max(&float) - float.iter().copied().fold(f32::INFINITY, f32::min);
        for (dtype, bound) in [(DType::Q8_0, 0.05), (DType::Q4_0, 0.3)] {
            let q = logits(dtype);
            let diff = q
                .iter()
                .zip(&float)
                .map(|(a, b)| (a - b).abs())
                .fold(0f32, f32::max);
            // Not equal (the products are quantized), and near in the logits' own scale.
            assert!(
                diff > 0.0 && diff < bound * spread,
                "{dtype:?}: {diff} of {spread}"
            );
        }
        assert!(CpuNet::with_weights(&net, DType::F16).is_err());
        // Rows of 16 values are not whole 32-value blocks: refused when the model is built,
        // not at every product.
        let narrow = VlmNet::new(fixtures::config(tok.vocab_size(), 16, 1, 8), 1).unwrap();
        let e = CpuNet::with_weights(&narrow, DType::Q8_0).err().unwrap();
        assert!(format!("{e:#}").contains("per row"), "{e:#}");
    }

    #[test]
    fn bad_feeds_are_errors() {
        let tok = fixtures::tokenizer();
        let cfg = fixtures::config(tok.vocab_size(), 16, 1, 8);
        let net = VlmNet::new(cfg, 1).unwrap();
        let cpu = CpuNet::new(&net).unwrap();
        let prefix = cpu.encode_image(&image(&cfg, 1)).unwrap();
        let mut cache = cpu.start(&prefix);
        assert!(cpu.feed(&mut cache, &[]).is_err());
        let e = cpu.feed(&mut cache, &[cfg.vocab as u32]).unwrap_err();
        assert!(e.to_string().contains("outside the vocabulary"), "{e}");
        let e = cpu.feed(&mut cache, &[1; 9]).unwrap_err();
        assert!(e.to_string().contains("context of 8"), "{e}");
        assert!(cache.is_empty());
        assert!(cpu.encode_image(&[0.0; 5]).is_err());
    }
}
