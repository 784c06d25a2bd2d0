//! The local model in candle: a patch encoder turns the bird's-eye image into visual
//! tokens, and one decoder-only transformer reads [visual tokens, text tokens] and predicts
//! the next text token. Visual tokens attend to each other in both directions (a prefix);
//! text tokens attend to every visual token and causally to the text before them. So the
//! visual prefix's keys and values depend on the image alone: [`VlmNet::encode_image`]
//! computes them once per key frame, and every question of the frame continues from them
//! ([`Session`], a KV cache).
//!
//! The norm and the softmax are written from differentiable ops (candle's fused ones have
//! no backward pass), as in the motion model.

use super::config::{VlmConfig, RMS_EPS};
use crate::motion::net::{layer_shapes, normal, rms_norm, trainer_rng};
use crate::named_vars::NamedVars;
// The decoder layers have the motion model's layout and names (`layers.{l}.wqkv`, ...).
use anyhow::{bail, Result};
use candle_core::{Device, IndexOp, Tensor, Var, D};
use drivelm_core::motion::config::{layer_tensor_name, LayerTensor};
use std::collections::BTreeMap;

/// Patch embedding `(d_model, 3 * patch * patch)` and its bias.
const PATCH_W: &str = "vision.patch.weight";
const PATCH_B: &str = "vision.patch.bias";
/// Learned positions of the visual tokens `(visual_tokens, d_model)`.
const VISUAL_POS: &str = "vision.positions";
/// The projector from visual features to the decoder's token space `(d_model, d_model)`.
const PROJECTOR: &str = "projector.weight";
/// Text token embeddings `(vocab, d_model)`, tied with the output head.
const TOK_EMBEDDINGS: &str = "tok_embeddings";
/// Learned positions of the text tokens `(max_text, d_model)`.
const TEXT_POS: &str = "text.positions";
const FINAL_NORM: &str = "norm";

/// Every tensor's name and shape, in storage order.
pub fn tensor_shapes(cfg: &VlmConfig) -> Vec<(String, Vec<usize>)> {
    let d = cfg.d_model;
    let mut v = vec![
        (PATCH_W.to_string(), vec![d, cfg.patch_values()]),
        (PATCH_B.to_string(), vec![d]),
        (VISUAL_POS.to_string(), vec![cfg.visual_tokens(), d]),
        (PROJECTOR.to_string(), vec![d, d]),
        (TOK_EMBEDDINGS.to_string(), vec![cfg.vocab, d]),
        (TEXT_POS.to_string(), vec![cfg.max_text, d]),
    ];
    v.extend(layer_shapes(cfg.n_layers, d, cfg.d_ff));
    v.push((FINAL_NORM.to_string(), vec![d]));
    v
}

/// The model: every weight a candle [`Var`], by name.
pub struct VlmNet {
    cfg: VlmConfig,
    vars: NamedVars,
}

/// The keys and values one question continues from: the frame's visual prefix, then the
/// text fed so far.
#[derive(Debug, Clone)]
pub struct Session {
    /// Per layer, keys and values `(1, heads, len, head_dim)`.
    layers: Vec<(Tensor, Tensor)>,
    /// Text tokens fed so far (positions taken).
    text: usize,
}

impl Session {
    /// Text tokens fed so far.
    pub fn text_len(&self) -> usize {
        self.text
    }
}

/// The additive attention mask of `queries` tokens starting at sequence position `from`
/// over keys `0..from + queries`: a query sees every visual token and every token up to
/// its own position.
fn mask(visual: usize, from: usize, queries: usize) -> candle_core::Result<Tensor> {
    let keys = from + queries;
    let m: Vec<f32> = (0..queries)
        .flat_map(|i| {
            let at = from + i;
            (0..keys).map(move |j| {
                if j <= at || j < visual {
                    0.0
                } else {
                    f32::NEG_INFINITY
                }
            })
        })
        .collect();
    Tensor::from_vec(m, (queries, keys), &Device::Cpu)
}

/// Softmax over the last axis from differentiable ops.
fn softmax(x: &Tensor) -> candle_core::Result<Tensor> {
    let e = x.broadcast_sub(&x.max_keepdim(D::Minus1)?)?.exp()?;
    e.broadcast_div(&e.sum_keepdim(D::Minus1)?)
}

impl VlmNet {
    /// A freshly initialised model (seeded): embeddings and positions N(0, 0.02),
    /// projections N(0, 1/sqrt(fan_in)) with output projections scaled by
    /// 1/sqrt(2 layers) (GPT-2's rule), norms 1, the patch bias 0.
    pub fn new(cfg: VlmConfig, seed: u64) -> Result<VlmNet> {
        cfg.validate()?;
        let mut rng = trainer_rng(seed);
        let mut vars = NamedVars::default();
        for (name, shape) in tensor_shapes(&cfg) {
            let n: usize = shape.iter().product();
            let values: Vec<f32> = if name == PATCH_B {
                vec![0.0; n]
            } else if shape.len() == 1 {
                vec![1.0; n]
            } else {
                let std = match name.as_str() {
                    TOK_EMBEDDINGS | TEXT_POS | VISUAL_POS => 0.02,
                    _ => {
                        let out = name.ends_with(".wo") || name.ends_with(".w2");
                        let scale = if out {
                            (2.0 * cfg.n_layers as f32).powf(-0.5)
                        } else {
                            1.0
                        };
                        (shape[1] as f32).powf(-0.5) * scale
                    }
                };
                (0..n).map(|_| normal(&mut rng) * std).collect()
            };
            let t = Tensor::from_vec(values, shape.as_slice(), &Device::Cpu)?;
            vars.insert(name, &t)?;
        }
        Ok(VlmNet { cfg, vars })
    }

    /// A model from named tensors (a checkpoint); a missing or misshapen tensor is named.
    pub fn from_tensors(cfg: VlmConfig, tensors: &BTreeMap<String, Tensor>) -> Result<VlmNet> {
        cfg.validate()?;
        let vars = NamedVars::from_checkpoint(tensor_shapes(&cfg), tensors)?;
        Ok(VlmNet { cfg, vars })
    }

    /// The configuration.
    pub fn config(&self) -> &VlmConfig {
        &self.cfg
    }

    /// All trainable variables.
    pub fn vars(&self) -> Vec<Var> {
        self.vars.vars()
    }

    /// The weights by name.
    pub fn tensors(&self) -> BTreeMap<String, Tensor> {
        self.vars.tensors()
    }

    /// The trainable variables by name.
    pub fn named_vars(&self) -> impl Iterator<Item = (&String, &Var)> {
        self.vars.iter()
    }

    /// Number of parameters.
    pub fn parameter_count(&self) -> usize {
        self.vars.parameter_count()
    }

    fn var(&self, name: &str) -> &Tensor {
        self.vars.get(name)
    }

    /// Visual tokens of images `(batch, 3, H, W)`: `(batch, visual_tokens, d_model)`.
    pub fn visual_tokens(&self, images: &Tensor) -> candle_core::Result<Tensor> {
        let (b, _, _, _) = images.dims4()?;
        let (g, p) = (self.cfg.grid(), self.cfg.patch);
        // (b, 3, g*p, g*p) -> (b, g*g patches, 3*p*p values), channel-major within a patch.
        let patches = images
            .reshape((b * 3 * g, p, g, p))?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((b, 3, g * g, p * p))?
            .transpose(1, 2)?
            .contiguous()?
            .reshape((b, g * g, self.cfg.patch_values()))?;
        let x = patches
            .broadcast_matmul(&self.var(PATCH_W).t()?)?
            .broadcast_add(self.var(PATCH_B))?
            .gelu()?
            .broadcast_add(self.var(VISUAL_POS))?;
        x.broadcast_matmul(&self.var(PROJECTOR).t()?)
    }

    /// Embeddings of text tokens `(batch, len)` at text positions `from..from + len`.
    fn text_embeddings(&self, ids: &Tensor, from: usize) -> Result<Tensor> {
        let (b, t) = ids.dims2()?;
        if from + t > self.cfg.max_text {
            bail!(
                "{} text tokens exceed the model's context of {} after the image",
                from + t,
                self.cfg.max_text
            );
        }
        let vocab = self.cfg.vocab as u32;
        let flat: Vec<u32> = ids.flatten_all()?.to_vec1()?;
        if let Some(bad) = flat.iter().find(|&&i| i >= vocab) {
            bail!("token id {bad} is outside the vocabulary ({vocab} tokens)");
        }
        let x = self
            .var(TOK_EMBEDDINGS)
            .embedding(&ids.flatten_all()?)?
            .reshape((b, t, self.cfg.d_model))?;
        Ok(x.broadcast_add(&self.var(TEXT_POS).i(from..from + t)?)?)
    }

    /// One decoder layer over `x` `(batch, len, d)`, after `past` keys and values; returns
    /// the output and this layer's keys and values (past included).
    fn layer(
        &self,
        l: usize,
        x: &Tensor,
        mask: &Tensor,
        past: Option<&(Tensor, Tensor)>,
    ) -> candle_core::Result<(Tensor, Tensor, Tensor)> {
        let (b, t, d) = x.dims3()?;
        let (h, dh) = (self.cfg.n_heads, self.cfg.head_dim());
        let w = |tt: LayerTensor| self.var(&layer_tensor_name(l, tt));
        let hn = rms_norm(x, w(LayerTensor::AttnNorm), RMS_EPS)?;
        let qkv = hn.broadcast_matmul(&w(LayerTensor::Wqkv).t()?)?;
        let split = |k: usize| -> candle_core::Result<Tensor> {
            qkv.narrow(2, k * d, d)?
                .reshape((b, t, h, dh))?
                .transpose(1, 2)?
                .contiguous()
        };
        let (q, mut k, mut v) = (split(0)?, split(1)?, split(2)?);
        if let Some((pk, pv)) = past {
            k = Tensor::cat(&[pk, &k], 2)?;
            v = Tensor::cat(&[pv, &v], 2)?;
        }
        let scale = 1.0 / (dh as f64).sqrt();
        let att = (q.matmul(&k.t()?)? * scale)?.broadcast_add(mask)?;
        let o = softmax(&att)?
            .matmul(&v)?
            .transpose(1, 2)?
            .reshape((b, t, d))?;
        let x = (x + o.broadcast_matmul(&w(LayerTensor::Wo).t()?)?)?;
        let hn = rms_norm(&x, w(LayerTensor::MlpNorm), RMS_EPS)?;
        let ff = hn.broadcast_matmul(&w(LayerTensor::W1).t()?)?.gelu()?;
        let x = (&x + ff.broadcast_matmul(&w(LayerTensor::W2).t()?)?)?;
        Ok((x, k, v))
    }

    /// Next-token logits over the text tokens: the training pass over a batch of images
    /// `(batch, 3, H, W)` and token sequences `(batch, len)`: `(batch, len, vocab)`.
    pub fn forward(&self, images: &Tensor, ids: &Tensor) -> Result<Tensor> {
        let visual = self.visual_tokens(images)?;
        let p = visual.dim(1)?;
        let text = self.text_embeddings(ids, 0)?;
        let t = text.dim(1)?;
        let mut x = Tensor::cat(&[&visual, &text], 1)?;
        let m = mask(p, 0, p + t)?;
        for l in 0..self.cfg.n_layers {
            x = self.layer(l, &x, &m, None)?.0;
        }
        self.logits(&x.narrow(1, p, t)?)
    }

    /// The training pass of several texts about one image `(3, H, W)`, `ids` `(batch,
    /// len)`: the visual prefix runs once (batch 1) and every text attends to its keys and
    /// values, so a step over a key frame's questions pays for the image once. Equal to
    /// [`VlmNet::forward`] with the image repeated (unit test).
    pub fn forward_shared(&self, image: &Tensor, ids: &Tensor) -> Result<Tensor> {
        let mut visual = self.visual_tokens(&image.unsqueeze(0)?)?;
        let p = visual.dim(1)?;
        let mut text = self.text_embeddings(ids, 0)?;
        let (b, t, _) = text.dims3()?;
        let visual_mask = mask(p, 0, p)?;
        // Text queries over [visual keys, text keys]: every visual key, text causally.
        let text_mask = mask(p, p, t)?;
        let (h, dh) = (self.cfg.n_heads, self.cfg.head_dim());
        for l in 0..self.cfg.n_layers {
            let (y, k, v) = self.layer(l, &visual, &visual_mask, None)?;
            // Copied per text (contiguous): a matmul cannot read a zero batch stride.
            let past = (
                k.broadcast_as((b, h, p, dh))?.contiguous()?,
                v.broadcast_as((b, h, p, dh))?.contiguous()?,
            );
            text = self.layer(l, &text, &text_mask, Some(&past))?.0;
            visual = y;
        }
        self.logits(&text)
    }

    fn logits(&self, x: &Tensor) -> Result<Tensor> {
        let x = rms_norm(x, self.var(FINAL_NORM), RMS_EPS)?;
        Ok(x.broadcast_matmul(&self.var(TOK_EMBEDDINGS).t()?)?)
    }

    /// The visual prefix of one image `(3, H, W)`: the session every question of the key
    /// frame continues from.
    pub fn encode_image(&self, image: &Tensor) -> Result<Session> {
        let visual = self.visual_tokens(&image.unsqueeze(0)?)?;
        let p = visual.dim(1)?;
        let m = mask(p, 0, p)?;
        let mut x = visual;
        let mut layers = Vec::with_capacity(self.cfg.n_layers);
        for l in 0..self.cfg.n_layers {
            let (y, k, v) = self.layer(l, &x, &m, None)?;
            layers.push((k, v));
            x = y;
        }
        Ok(Session { layers, text: 0 })
    }

    /// Feeds text tokens to a session; returns their next-token logits `(len, vocab)`.
    pub fn feed(&self, session: &mut Session, ids: &[u32]) -> Result<Tensor> {
        if ids.is_empty() {
            bail!("no tokens to feed");
        }
        let p = self.cfg.visual_tokens();
        let t = Tensor::from_slice(ids, (1, ids.len()), &Device::Cpu)?;
        let mut x = self.text_embeddings(&t, session.text)?;
        let m = mask(p, p + session.text, ids.len())?;
        for (l, kv) in session.layers.iter_mut().enumerate() {
            let (y, k, v) = self.layer(l, &x, &m, Some(kv))?;
            *kv = (k, v);
            x = y;
        }
        session.text += ids.len();
        Ok(self.logits(&x)?.squeeze(0)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> VlmConfig {
        VlmConfig {
            image_size: 16,
            patch: 8,
            d_model: 16,
            n_layers: 2,
            n_heads: 2,
            d_ff: 32,
            vocab: 40,
            max_text: 12,
        }
    }

    fn image(seed: u64) -> Tensor {
        let mut rng = trainer_rng(seed);
        let v: Vec<f32> = (0..3 * 16 * 16).map(|_| normal(&mut rng) * 0.3).collect();
        Tensor::from_vec(v, (3, 16, 16), &Device::Cpu).unwrap()
    }

    use crate::vlm::fixtures::max_abs_diff as close;

    #[test]
    fn cached_decoding_equals_the_training_pass_and_text_is_causal() {
        let net = VlmNet::new(tiny(), 3).unwrap();
        let ids = [5u32, 17, 2, 33, 9, 0];
        let img = image(1);
        let batch = Tensor::stack(&[&img, &image(2)], 0).unwrap();
        let t = Tensor::from_slice(&ids, (1, 6), &Device::Cpu).unwrap();
        let both = Tensor::cat(&[&t, &t], 0).unwrap();
        let full = net.forward(&batch, &both).unwrap();
        assert_eq!(full.dims(), [2, 6, 40]);
        // The session: the image once, then the text in two chunks.
        let mut s = net.encode_image(&img).unwrap();
        let a = net.feed(&mut s, &ids[..2]).unwrap();
        let b = net.feed(&mut s, &ids[2..]).unwrap();
        let cached = Tensor::cat(&[&a, &b], 0).unwrap();
        assert!(close(&cached, &full.i(0).unwrap()) < 1e-4);
        assert_eq!(s.text_len(), 6);
        // Another image changes the answer; a later token does not change earlier logits.
        assert!(close(&full.i(0).unwrap(), &full.i(1).unwrap()) > 1e-3);
        let mut changed = ids;
        changed[4] = 11;
        let t2 = Tensor::from_slice(&changed, (1, 6), &Device::Cpu).unwrap();
        let other = net.forward(&img.unsqueeze(0).unwrap(), &t2).unwrap();
        let first = |x: &Tensor| x.i((0, 0..4)).unwrap();
        assert!(close(&first(&other), &first(&full)) < 1e-5);
        assert!(close(&other.i((0, 4)).unwrap(), &full.i((0, 4)).unwrap()) > 1e-4);
    }

    #[test]
    fn the_shared_image_pass_equals_the_batched_pass() {
        let net = VlmNet::new(tiny(), 6).unwrap();
        let img = image(3);
        let ids = Tensor::from_slice(&[5u32, 17, 2, 33, 9, 0, 8, 8], (2, 4), &Device::Cpu).unwrap();
        let batch = Tensor::stack(&[&img, &img], 0).unwrap();
        let full = net.forward(&batch, &ids).unwrap();
        let shared = net.forward_shared(&img, &ids).unwrap();
        assert!(close(&full, &shared) < 1e-5);
        let grads = shared.sqr().unwrap().sum_all().unwrap().backward().unwrap();
        assert!(grads.get(net.var(PATCH_W)).is_some());
    }

    #[test]
    fn every_weight_gets_a_gradient() {
        let net = VlmNet::new(tiny(), 4).unwrap();
        let ids = Tensor::from_slice(&[1u32, 2, 3], (1, 3), &Device::Cpu).unwrap();
        let logits = net.forward(&image(5).unsqueeze(0).unwrap(), &ids).unwrap();
        let grads = logits.sqr().unwrap().sum_all().unwrap().backward().unwrap();
        for (name, var) in net.vars.iter() {
            let g = grads.get(var.as_tensor());
            assert!(g.is_some(), "no gradient for {name}");
        }
    }

    #[test]
    fn bad_tokens_and_overlong_text_are_errors() {
        let net = VlmNet::new(tiny(), 3).unwrap();
        let mut s = net.encode_image(&image(1)).unwrap();
        let e = net.feed(&mut s, &[40]).unwrap_err().to_string();
        assert!(e.contains("outside the vocabulary"), "{e}");
        let e = net.feed(&mut s, &[1; 13]).unwrap_err().to_string();
        assert!(e.contains("exceed"), "{e}");
        assert!(net.feed(&mut s, &[1; 12]).is_ok());
        assert!(net.feed(&mut s, &[1]).is_err());
        let mut t = net.tensors();
        t.remove("norm");
        let e = VlmNet::from_tensors(tiny(), &t).err().unwrap().to_string();
        assert!(e.contains("`norm`"), "{e}");
    }

    #[test]
    fn the_shipped_shape_has_one_to_a_few_million_parameters() {
        let cfg = VlmConfig::small(2048);
        let n: usize = tensor_shapes(&cfg)
            .iter()
            .map(|(_, s)| s.iter().product::<usize>())
            .sum();
        assert!((1_000_000..6_000_000).contains(&n), "{n}");
        assert_eq!(cfg.visual_tokens(), 256);
    }
}
