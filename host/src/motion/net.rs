//! The motion model in candle, for training and float inference: the same architecture,
//! tensor names and shapes as the onboard runtime (`drivelm_core::motion::model`), so a
//! checkpoint quantizes straight into a device container.
//!
//! candle pitfalls avoided on purpose: the fused `RmsNorm` and `softmax_last_dim` have no
//! backward pass, so the norm and the softmax are written from differentiable ops.

use crate::named_vars::NamedVars;
use candle_core::{DType, Device, IndexOp, Tensor, Var, D};
use drivelm_core::motion::config::{
    layer_tensor_name, LayerTensor, FINAL_NORM, POS_EMBEDDINGS, TOK_EMBEDDINGS,
};
use drivelm_core::motion::{vocab, MotionConfig};
use drivelm_core::tokenizer::TrajectoryTokenizer;
use drivelm_core::HORIZON;
use rand_core::Rng;
use std::collections::BTreeMap;

/// The trainable model: every weight a candle [`Var`], by the core's tensor names.
pub struct MotionNet {
    cfg: MotionConfig,
    tokenizer: TrajectoryTokenizer,
    vars: NamedVars,
    fake_quant: FakeQuant,
}

/// Which quantizer the forward pass sees the weights through (quantization-aware training).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum FakeQuant {
    /// Plain float weights.
    #[default]
    Off,
    /// Every matrix except the token embeddings through a Q4_0 round trip, as in the shipped
    /// Q4_0 container (`--rule tok_embeddings=q8_0`); gradients pass straight through.
    Q4_0,
}

/// ggml's Q4_0 quantize-dequantize round trip of a matrix `(rows, cols)`, `cols` a multiple
/// of 32, in candle ops: per block of 32 the signed value of largest magnitude gives
/// `d = max / -8`, values map to `floor(x / d + 8.5)` clamped to 0..15, and come back as
/// `(q - 8) * d` with `d` rounded to f16 as the block stores it (ggml `quantize_row_q4_0_ref`).
pub fn q4_0_round_trip(w: &Tensor) -> candle_core::Result<Tensor> {
    let (rows, cols) = w.dims2()?;
    let blocks = w.reshape((rows, cols / 32, 32))?;
    let at = blocks.abs()?.argmax_keepdim(D::Minus1)?;
    let d = (blocks.gather(&at, D::Minus1)? / -8.0)?;
    // An all-zero block has d = 0: divide by 1 instead, it dequantizes to zeros either way.
    let safe = (&d + d.eq(0f32)?.to_dtype(DType::F32)?)?;
    let q = (blocks.broadcast_div(&safe)? + 8.5)?
        .floor()?
        .clamp(0f32, 15f32)?;
    let d16 = d.to_dtype(DType::F16)?.to_dtype(DType::F32)?;
    (q - 8.0)?.broadcast_mul(&d16)?.reshape((rows, cols))
}

/// A standard normal sample by Box-Muller from the seeded generator (portable, so that a
/// seed gives the same initial weights everywhere).
/// The trainer's random numbers: PCG-32 (rand's `rand_pcg`) seeded through SplitMix64, the
/// same stream for a seed on every platform, so a seeded run is reproducible.
pub(crate) fn trainer_rng(seed: u64) -> rand_pcg::Pcg32 {
    rand_core::SeedableRng::seed_from_u64(seed)
}

pub(crate) fn normal(rng: &mut rand_pcg::Pcg32) -> f32 {
    let u1 = ((rng.next_u32() >> 8) as f32 + 1.0) / 16_777_217.0;
    let u2 = (rng.next_u32() >> 8) as f32 / 16_777_216.0;
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f32::consts::PI * u2).cos()
}

pub(crate) fn rms_norm(x: &Tensor, w: &Tensor, eps: f32) -> candle_core::Result<Tensor> {
    let ms = x.sqr()?.mean_keepdim(D::Minus1)?;
    let norm = (ms + f64::from(eps))?.sqrt()?;
    x.broadcast_div(&norm)?.broadcast_mul(w)
}

/// Names and shapes of the tensors of `layers` pre-norm decoder layers of width `d`
/// (the motion model's layout, which the local model's decoder shares).
pub(crate) fn layer_shapes(layers: usize, d: usize, d_ff: usize) -> Vec<(String, Vec<usize>)> {
    let mut v = Vec::with_capacity(layers * LayerTensor::ALL.len());
    for l in 0..layers {
        for t in LayerTensor::ALL {
            let shape = match t {
                LayerTensor::AttnNorm | LayerTensor::MlpNorm => vec![d],
                LayerTensor::Wqkv => vec![3 * d, d],
                LayerTensor::Wo => vec![d, d],
                LayerTensor::W1 => vec![d_ff, d],
                LayerTensor::W2 => vec![d, d_ff],
            };
            v.push((layer_tensor_name(l, t).to_string(), shape));
        }
    }
    v
}

/// Shapes of every tensor, in storage order.
pub fn tensor_shapes(cfg: &MotionConfig, tok: &TrajectoryTokenizer) -> Vec<(String, Vec<usize>)> {
    let d = cfg.d_model;
    let vocab_size = (vocab::TRAJECTORY_OFFSET + tok.layout().len()) as usize;
    let mut v = vec![
        (TOK_EMBEDDINGS.to_string(), vec![vocab_size, d]),
        (POS_EMBEDDINGS.to_string(), vec![cfg.positions(), d]),
    ];
    v.extend(layer_shapes(cfg.n_layers, d, cfg.d_ff));
    v.push((FINAL_NORM.to_string(), vec![d]));
    v
}

impl MotionNet {
    /// A freshly initialised model: embeddings N(0, 0.02), projections N(0, 1/sqrt(fan_in))
    /// (output projections scaled by 1/sqrt(2 layers), as GPT-2 does), norms 1.
    pub fn new(
        cfg: MotionConfig,
        tokenizer: TrajectoryTokenizer,
        seed: u64,
    ) -> anyhow::Result<Self> {
        cfg.validate().map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut rng = trainer_rng(seed);
        let mut vars = NamedVars::default();
        for (name, shape) in tensor_shapes(&cfg, &tokenizer) {
            let n: usize = shape.iter().product();
            let std = if shape.len() == 1 {
                0.0
            } else if name == TOK_EMBEDDINGS || name == POS_EMBEDDINGS {
                0.02
            } else {
                let fan_in = shape[1] as f32;
                let out_proj = name.ends_with(".wo") || name.ends_with(".w2");
                fan_in.powf(-0.5)
                    * if out_proj {
                        (2.0 * cfg.n_layers as f32).powf(-0.5)
                    } else {
                        1.0
                    }
            };
            let values: Vec<f32> = if shape.len() == 1 {
                vec![1.0; n]
            } else {
                (0..n).map(|_| normal(&mut rng) * std).collect()
            };
            let t = Tensor::from_vec(values, shape.as_slice(), &Device::Cpu)?;
            vars.insert(name, &t)?;
        }
        Ok(MotionNet {
            cfg,
            tokenizer,
            vars,
            fake_quant: FakeQuant::Off,
        })
    }

    /// A model from named tensors (a checkpoint).
    pub fn from_tensors(
        cfg: MotionConfig,
        tokenizer: TrajectoryTokenizer,
        tensors: &BTreeMap<String, Tensor>,
    ) -> anyhow::Result<Self> {
        let vars = NamedVars::from_checkpoint(tensor_shapes(&cfg, &tokenizer), tensors)?;
        Ok(MotionNet {
            cfg,
            tokenizer,
            vars,
            fake_quant: FakeQuant::Off,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &MotionConfig {
        &self.cfg
    }

    /// The trajectory tokenizer.
    pub fn tokenizer(&self) -> &TrajectoryTokenizer {
        &self.tokenizer
    }

    /// All trainable variables.
    pub fn vars(&self) -> Vec<Var> {
        self.vars.vars()
    }

    /// The weights by name.
    pub fn tensors(&self) -> BTreeMap<String, Tensor> {
        self.vars.tensors()
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.vars.parameter_count()
    }

    /// Switches quantization-aware training on or off.
    pub fn set_fake_quant(&mut self, q: FakeQuant) {
        self.fake_quant = q;
    }

    fn var(&self, name: &str) -> &Tensor {
        self.vars.get(name)
    }

    /// A matrix as the forward pass uses it: through the fake quantizer when it is on (the
    /// straight-through estimator: the value of the round trip, the gradient of identity).
    fn weight(&self, name: &str) -> candle_core::Result<Tensor> {
        let w = self.var(name);
        match self.fake_quant {
            FakeQuant::Q4_0 if name != TOK_EMBEDDINGS && w.rank() == 2 => {
                w + (q4_0_round_trip(w)? - w)?.detach()
            }
            _ => Ok(w.clone()),
        }
    }

    /// The final hidden states of a batch of token sequences `(batch, len)`:
    /// `(batch, len, d_model)`.
    pub fn hidden(&self, ids: &Tensor) -> candle_core::Result<Tensor> {
        let (b, t) = ids.dims2()?;
        let d = self.cfg.d_model;
        let h = self.cfg.n_heads;
        let dh = self.cfg.head_dim();
        let tok = self.var(TOK_EMBEDDINGS);
        let x = tok.embedding(&ids.flatten_all()?)?.reshape((b, t, d))?;
        let pos = self.weight(POS_EMBEDDINGS)?.i(0..t)?;
        let mut x = x.broadcast_add(&pos)?;
        // Causal mask: -inf above the diagonal.
        let mask: Vec<f32> = (0..t)
            .flat_map(|i| (0..t).map(move |j| if j > i { f32::NEG_INFINITY } else { 0.0 }))
            .collect();
        let mask = Tensor::from_vec(mask, (t, t), &Device::Cpu)?;
        let scale = 1.0 / (dh as f64).sqrt();
        for l in 0..self.cfg.n_layers {
            let name = |tt| layer_tensor_name(l, tt).to_string();
            let hn = rms_norm(&x, self.var(&name(LayerTensor::AttnNorm)), self.cfg.rms_eps)?;
            let qkv = hn.broadcast_matmul(&self.weight(&name(LayerTensor::Wqkv))?.t()?)?;
            let split = |k: usize| -> candle_core::Result<Tensor> {
                qkv.narrow(2, k * d, d)?
                    .reshape((b, t, h, dh))?
                    .transpose(1, 2)?
                    .contiguous()
            };
            let (q, k, v) = (split(0)?, split(1)?, split(2)?);
            let att = (q.matmul(&k.t()?)? * scale)?.broadcast_add(&mask)?;
            let att = candle_nn::ops::softmax(&att, D::Minus1)?;
            let o = att.matmul(&v)?.transpose(1, 2)?.reshape((b, t, d))?;
            x = (x + o.broadcast_matmul(&self.weight(&name(LayerTensor::Wo))?.t()?)?)?;
            let hn = rms_norm(&x, self.var(&name(LayerTensor::MlpNorm)), self.cfg.rms_eps)?;
            let ff = hn
                .broadcast_matmul(&self.weight(&name(LayerTensor::W1))?.t()?)?
                .relu()?;
            x = (x + ff.broadcast_matmul(&self.weight(&name(LayerTensor::W2))?.t()?)?)?;
        }
        rms_norm(&x, self.var(FINAL_NORM), self.cfg.rms_eps)
    }

    /// Embedding rows of one axis's bins: the tied output head `(bins, d_model)`.
    fn head(&self, x_axis: bool) -> candle_core::Result<Tensor> {
        let l = self.tokenizer.layout();
        let (first, n) = if x_axis {
            (l.x_token(0), l.x_bins)
        } else {
            (l.y_token(0), l.y_bins)
        };
        self.var(TOK_EMBEDDINGS)
            .narrow(0, first as usize, usize::from(n))
    }

    /// Logits of the 12 bins of full training sequences `(batch, positions)`: x and y,
    /// each `(batch, 6, bins)`.
    pub fn trajectory_logits(&self, ids: &Tensor) -> candle_core::Result<(Tensor, Tensor)> {
        let hidden = self.hidden(ids)?;
        let start = self.cfg.prefix_len();
        // Position start + 2i predicts x_i, start + 2i + 1 predicts y_i.
        let hx = hidden.narrow(1, start, 2 * HORIZON)?.reshape((
            hidden.dim(0)?,
            HORIZON,
            2,
            self.cfg.d_model,
        ))?;
        let hx_x = hx.i((.., .., 0, ..))?.contiguous()?;
        let hx_y = hx.i((.., .., 1, ..))?.contiguous()?;
        Ok((
            hx_x.broadcast_matmul(&self.head(true)?.t()?)?,
            hx_y.broadcast_matmul(&self.head(false)?.t()?)?,
        ))
    }

    /// Mean cross-entropy of the 12 target bins of a batch; `targets` is `(batch, 12)`.
    pub fn loss(&self, ids: &Tensor, targets: &Tensor) -> candle_core::Result<Tensor> {
        let (lx, ly) = self.trajectory_logits(ids)?;
        let b = lx.dim(0)?;
        let t = targets.reshape((b, HORIZON, 2))?;
        let tx = t.i((.., .., 0))?.contiguous()?.flatten_all()?;
        let ty = t.i((.., .., 1))?.contiguous()?.flatten_all()?;
        let nx = lx.dim(2)?;
        let ny = ly.dim(2)?;
        let a = candle_nn::loss::cross_entropy(&lx.reshape((b * HORIZON, nx))?, &tx)?;
        let c = candle_nn::loss::cross_entropy(&ly.reshape((b * HORIZON, ny))?, &ty)?;
        (a + c)? / 2.0
    }

    /// Greedy decoding of a batch of prefixes (each `prefix_len` tokens), constrained to the
    /// trajectory grammar as onboard: returns the 12 bins of each.
    pub fn decode(&self, prefixes: &[Vec<u32>]) -> anyhow::Result<Vec<[[u16; 2]; HORIZON]>> {
        let b = prefixes.len();
        if b == 0 {
            return Ok(Vec::new());
        }
        let layout = self.tokenizer.layout();
        let mut seqs: Vec<Vec<u32>> = prefixes
            .iter()
            .map(|p| {
                let mut s = p.clone();
                s.push(layout.sot());
                s
            })
            .collect();
        let mut bins = vec![[[0u16; 2]; HORIZON]; b];
        let head_x = self.head(true)?;
        let head_y = self.head(false)?;
        for i in 0..2 * HORIZON {
            let t = seqs[0].len();
            let flat: Vec<u32> = seqs.iter().flatten().copied().collect();
            let ids = Tensor::from_vec(flat, (b, t), &Device::Cpu)?;
            let last = self.hidden(&ids)?.i((.., t - 1, ..))?.contiguous()?;
            let head = if i % 2 == 0 { &head_x } else { &head_y };
            let choice: Vec<u32> = last.matmul(&head.t()?)?.argmax(D::Minus1)?.to_vec1()?;
            for (k, c) in choice.iter().enumerate() {
                bins[k][i / 2][i % 2] = *c as u16;
                let tok = if i % 2 == 0 {
                    layout.x_token(*c as u16)
                } else {
                    layout.y_token(*c as u16)
                };
                seqs[k].push(tok);
            }
        }
        Ok(bins)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelm_core::quant::q4_0;

    #[test]
    fn fake_quantizer_matches_the_container_quantizer() {
        let mut rng = trainer_rng(9);
        let (rows, cols) = (8, 64);
        let mut w: Vec<f32> = (0..rows * cols).map(|_| normal(&mut rng) * 0.1).collect();
        w[..32].fill(0.0); // an all-zero block
        w[40] = 3.0; // an outlier sets its block's scale
        let t = Tensor::from_vec(w.clone(), (rows, cols), &Device::Cpu).unwrap();
        let got: Vec<f32> = q4_0_round_trip(&t)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        let mut bytes = vec![0u8; rows * cols / 32 * 18];
        q4_0::quantize_into(&w, &mut bytes).unwrap();
        let mut want = vec![0f32; rows * cols];
        q4_0::dequantize_into(&bytes, &mut want).unwrap();
        // ggml multiplies by 1/d where this divides by d: a value exactly between two levels
        // may round the other way, so allow one level in a rare element.
        let mut off = 0;
        for (i, (g, e)) in got.iter().zip(&want).enumerate() {
            if g != e {
                off += 1;
                let d = (w[i / 32 * 32..i / 32 * 32 + 32]
                    .iter()
                    .fold(0f32, |m, v| m.max(v.abs())))
                    / 8.0;
                assert!((g - e).abs() <= d * 1.001, "element {i}: {g} vs {e}");
            }
        }
        assert!(off <= 2, "{off} elements differ");
    }

    #[test]
    fn fake_quantization_passes_gradients_straight_through() {
        let cfg = MotionConfig::DEFAULT;
        let tok = drivelm_core::tokenizer::TrajectoryTokenizer::DEFAULT;
        let mut net = MotionNet::new(cfg, tok, 3).unwrap();
        net.set_fake_quant(FakeQuant::Q4_0);
        let name = layer_tensor_name(0, LayerTensor::W1);
        let w = net.weight(&name).unwrap();
        assert_ne!(
            w.to_vec2::<f32>().unwrap(),
            net.var(&name).to_vec2::<f32>().unwrap()
        );
        let grads = w.sum_all().unwrap().backward().unwrap();
        let g: Vec<f32> = grads
            .get(net.var(&name))
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        assert!(g.iter().all(|v| *v == 1.0));
    }
}
