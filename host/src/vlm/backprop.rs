//! The local model's training pass written by hand: the forward pass of
//! [`VlmNet::forward_shared`](super::net::VlmNet::forward_shared) (one image, several
//! texts about it) and its gradients, on plain buffers with `gemm` products.
//!
//! Why not candle's autograd: a step of this 1.2 M-parameter model is a few thousand
//! tokens through ~60 small ops per layer, and candle's CPU backend ran most of them on one
//! thread, allocated every intermediate and padded every text to the step's longest. Here
//! each text runs at its own length, the texts of a step are spread over the cores, and the
//! image's visual prefix runs once, its keys' and values' gradients gathered from every
//! text before it is differentiated. The candle net stays the definition: a unit test
//! holds these gradients to candle's.
//!
//! Layout as in [`super::cpu`]: activations row-major `(tokens, width)`, weights `(out, in)`.

use super::config::{VlmConfig, RMS_EPS};
use super::kernels::{
    exp, gelu, gemm_into, matmul_t, patches, row_major as rm, softmax_prefix, transposed as tr,
    GELU_CUBIC, SQRT_TWO_OVER_PI,
};
use super::net::VlmNet;
use super::params::{Layout, Params};
use anyhow::{bail, Result};
use rayon::prelude::*;

/// A borrowed training sequence: its tokens (prompt, answer, `<|end|>`), where the answer
/// starts, and the weight of its answer tokens in the loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequenceRef<'d> {
    /// Prompt tokens, then answer tokens and `<|end|>`.
    pub tokens: &'d [u32],
    /// Index of the answer's first token.
    pub answer: usize,
    /// Weight of each of its answer positions in the loss (1 for most questions).
    pub weight: f32,
}

impl<'d> SequenceRef<'d> {
    /// A sequence of weight 1.
    pub fn new(tokens: &'d [u32], answer: usize) -> SequenceRef<'d> {
        SequenceRef {
            tokens,
            answer,
            weight: 1.0,
        }
    }

    /// Input positions (every token but the last, which is only a target).
    pub fn inputs(&self) -> usize {
        self.tokens.len().saturating_sub(1)
    }

    /// Positions whose target is an answer token or `<|end|>`.
    pub fn answer_positions(&self) -> usize {
        self.inputs() - self.answer.saturating_sub(1).min(self.inputs())
    }
}

/// Keys and values `(keys, d)` of one layer.
type Kv = (Vec<f32>, Vec<f32>);

/// A token's share of a layer's work in attention keys' worth: its dense products (about
/// `2 (4 d^2 + 2 d d_ff)` multiply-adds, `6 d` keys at this model's `d_ff = 4 d`) beside
/// one key's `4 d`. Only used to balance the texts of a step over the cores.
const DENSE_KEYS_PER_D: usize = 6;

/// `dx (rows, n_in) [+]= dy (rows, n_out) . w` for a weight `w` `(n_out, n_in)`: the input's
/// gradient of `y = x . w^T`.
fn back_input(dy: &[f32], rows: usize, w: &[f32], n_out: usize, n_in: usize, dx: &mut [f32]) {
    gemm_into(
        (rows, n_in, n_out),
        dx,
        n_in,
        false,
        rm(dy, n_out),
        rm(w, n_in),
        1.0,
    );
}

/// `gw (n_out, n_in) += dy^T . x`: the weight's gradient of `y = x . w^T` over `rows` tokens.
fn back_weight(dy: &[f32], x: &[f32], rows: usize, n_out: usize, n_in: usize, gw: &mut [f32]) {
    gemm_into(
        (n_out, n_in, rows),
        gw,
        n_in,
        true,
        tr(dy, n_out),
        rm(x, n_in),
        1.0,
    );
}

/// RMS norm of each row of `x` into `out`, scaled by `w`, keeping each row's norm.
fn rms_forward(x: &[f32], w: &[f32], out: &mut [f32], norms: &mut Vec<f32>) {
    let d = w.len();
    norms.clear();
    for (row, o) in x.chunks_exact(d).zip(out.chunks_exact_mut(d)) {
        let ms = row.iter().map(|v| v * v).sum::<f32>() / d as f32;
        let norm = (ms + RMS_EPS).sqrt();
        for ((o, v), w) in o.iter_mut().zip(row).zip(w) {
            *o = v / norm * w;
        }
        norms.push(norm);
    }
}

/// The RMS norm's backward pass: adds the input's gradient to `dx` and the scale's to `gw`.
/// With `y = x w / r`, `r = sqrt(mean(x^2) + eps)`: `dx = (dy w) / r - x (sum(dy w x) / d) / r^3`.
fn rms_backward(x: &[f32], norms: &[f32], w: &[f32], dy: &[f32], dx: &mut [f32], gw: &mut [f32]) {
    let d = w.len();
    for (((row, &r), g), o) in x
        .chunks_exact(d)
        .zip(norms)
        .zip(dy.chunks_exact(d))
        .zip(dx.chunks_exact_mut(d))
    {
        let inv = 1.0 / r;
        let mut dot = 0.0;
        for j in 0..d {
            gw[j] += g[j] * row[j] * inv;
            dot += g[j] * w[j] * row[j];
        }
        let c = dot * inv * inv * inv / d as f32;
        for j in 0..d {
            o[j] += g[j] * w[j] * inv - row[j] * c;
        }
    }
}

/// `du = dg * gelu'(u)` in place of `dg`, for GELU's tanh form.
fn gelu_backward(u: &[f32], dg: &mut [f32]) {
    for (g, &x) in dg.iter_mut().zip(u) {
        let y = SQRT_TWO_OVER_PI * x * (1.0 + GELU_CUBIC * x * x);
        let t = 1.0 - 2.0 / (exp(2.0 * y) + 1.0);
        let dy = SQRT_TWO_OVER_PI * (1.0 + 3.0 * GELU_CUBIC * x * x);
        *g *= 0.5 * (1.0 + t) + 0.5 * x * (1.0 - t * t) * dy;
    }
}

/// What one decoder layer's forward pass keeps for its backward pass.
struct LayerTape {
    /// The layer's input `(n, d)` and its attention norm's row norms and output.
    x: Vec<f32>,
    norms1: Vec<f32>,
    r1: Vec<f32>,
    /// Queries, keys and values `(n, d)`.
    q: Vec<f32>,
    k: Vec<f32>,
    v: Vec<f32>,
    /// Attention weights per head `(heads, n, prefix + n)`, zero where a query may not look.
    probs: Vec<f32>,
    /// The heads' output before `wo` `(n, d)`.
    att: Vec<f32>,
    /// After the attention's residual `(n, d)`, its norm's row norms and output.
    x1: Vec<f32>,
    norms2: Vec<f32>,
    r2: Vec<f32>,
    /// The feed-forward block's input to GELU and its output `(n, d_ff)`.
    u: Vec<f32>,
    g: Vec<f32>,
}

/// The image's part of a step: its patches, the patch embedding before GELU and the
/// features before the projector, and the decoder layers over the visual tokens (whose
/// keys and values every text reads).
struct VisualTape {
    patches: Vec<f32>,
    pre_gelu: Vec<f32>,
    features: Vec<f32>,
    layers: Vec<LayerTape>,
}

/// The gradients a text leaves on the visual prefix's keys and values, per layer.
type PrefixGrads = Vec<Kv>;

/// A text layer's view of the visual prefix: that layer's keys and values `(visual, d)`
/// and the buffers the text's gradients on them add to.
struct PrefixLink<'a> {
    keys: &'a [f32],
    values: &'a [f32],
    grad_keys: &'a mut [f32],
    grad_values: &'a mut [f32],
}

/// The model's weights as buffers, and its training pass.
pub struct TrainPass {
    cfg: VlmConfig,
    layout: Layout,
    /// The weights (updated in place by the optimizer).
    pub params: Params,
}

impl TrainPass {
    /// The weights of a candle net, copied.
    pub fn new(net: &VlmNet) -> Result<TrainPass> {
        let cfg = *net.config();
        let layout = Layout::new(&cfg)?;
        let params = Params::of_net(net, &layout)?;
        Ok(TrainPass {
            cfg,
            layout,
            params,
        })
    }

    /// Where each tensor sits in [`TrainPass::params`].
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    fn w(&self, i: usize) -> &[f32] {
        &self.params.bufs[i]
    }

    fn lw(&self, l: usize, t: usize) -> &[f32] {
        &self.params.bufs[self.layout.layers[l][t]]
    }

    /// The mean answer-token cross-entropy of `seqs` about `image` and its gradient (the
    /// same layout as the weights). The texts are spread over `threads` parts of similar
    /// work, each part's gradients summed in a fixed order, so a result depends on the
    /// inputs and `threads` only.
    pub fn gradients(
        &self,
        image: &[f32],
        seqs: &[SequenceRef<'_>],
        threads: usize,
    ) -> Result<(f64, Params)> {
        self.check(seqs)?;
        let vis = self.visual_forward(image)?;
        let total = loss_denominator(seqs);
        let parts: Vec<Result<(f64, Params, PrefixGrads)>> = self
            .balance(seqs, threads)
            .into_par_iter()
            .map(|part| {
                let mut grads = Params::zeros(&self.layout);
                let mut prefix = self.prefix_zeros();
                let mut loss = 0.0;
                for &s in &part {
                    loss += self.text(&vis, seqs[s], total, Some((&mut grads, &mut prefix)))?;
                }
                Ok((loss, grads, prefix))
            })
            .collect();
        let mut grads = Params::zeros(&self.layout);
        let mut prefix = self.prefix_zeros();
        let mut loss = 0.0;
        for part in parts {
            let (l, g, p) = part?;
            loss += l;
            grads.add(&g);
            for ((k, v), (pk, pv)) in prefix.iter_mut().zip(&p) {
                k.iter_mut().zip(pk).for_each(|(a, b)| *a += b);
                v.iter_mut().zip(pv).for_each(|(a, b)| *a += b);
            }
        }
        self.visual_backward(&vis, &prefix, &mut grads);
        Ok((loss, grads))
    }

    /// The mean answer-token cross-entropy of `seqs` about `image` (no gradients).
    pub fn loss(&self, image: &[f32], seqs: &[SequenceRef<'_>]) -> Result<f64> {
        self.check(seqs)?;
        let vis = self.visual_forward(image)?;
        let total = loss_denominator(seqs);
        let sums: Vec<Result<f64>> = seqs
            .par_iter()
            .map(|&s| self.text(&vis, s, total, None))
            .collect();
        sums.into_iter().sum::<Result<f64>>()
    }

    /// Sequences the pass cannot take are errors, before anything is computed.
    fn check(&self, seqs: &[SequenceRef<'_>]) -> Result<()> {
        if seqs.is_empty() {
            bail!("a step without sequences");
        }
        for (i, seq) in seqs.iter().enumerate() {
            let (s, from) = (seq.tokens, seq.answer);
            if !(seq.weight.is_finite() && seq.weight >= 0.0) {
                bail!(
                    "sequence {i}: weight {} is not a finite non-negative number",
                    seq.weight
                );
            }
            if s.len() < 2 || from >= s.len() {
                bail!(
                    "sequence {i}: {} tokens with the answer at {from}: no answer token to predict",
                    s.len()
                );
            }
            if s.len() - 1 > self.cfg.max_text {
                bail!(
                    "sequence {i}: {} text tokens exceed the model's context of {}",
                    s.len() - 1,
                    self.cfg.max_text
                );
            }
            if let Some(bad) = s.iter().find(|&&t| t as usize >= self.cfg.vocab) {
                bail!(
                    "sequence {i}: token id {bad} is outside the vocabulary ({} tokens)",
                    self.cfg.vocab
                );
            }
        }
        Ok(())
    }

    /// The sequences' indices in `threads` parts of similar work: longest first, each to
    /// the least loaded part (ties to the lowest part, so the split is deterministic).
    fn balance(&self, seqs: &[SequenceRef<'_>], threads: usize) -> Vec<Vec<usize>> {
        let p = self.cfg.visual_tokens();
        let dense = DENSE_KEYS_PER_D * self.cfg.d_model;
        let cost = |i: usize| {
            let n = seqs[i].inputs();
            n * (p + n + dense)
        };
        let mut order: Vec<usize> = (0..seqs.len()).collect();
        order.sort_by_key(|&i| (std::cmp::Reverse(cost(i)), i));
        let parts = threads.clamp(1, seqs.len());
        let mut bins = vec![(0usize, Vec::new()); parts];
        for i in order {
            let b = (0..parts).min_by_key(|&b| (bins[b].0, b)).unwrap_or(0);
            bins[b].0 += cost(i);
            bins[b].1.push(i);
        }
        bins.into_iter().map(|(_, v)| v).collect()
    }

    fn prefix_zeros(&self) -> PrefixGrads {
        let n = self.cfg.visual_tokens() * self.cfg.d_model;
        (0..self.cfg.n_layers)
            .map(|_| (vec![0.0; n], vec![0.0; n]))
            .collect()
    }

    /// The visual tokens of an image and the decoder layers over them.
    fn visual_forward(&self, image: &[f32]) -> Result<VisualTape> {
        let cfg = &self.cfg;
        let (n, d, pv) = (cfg.visual_tokens(), cfg.d_model, cfg.patch_values());
        let lay = &self.layout;
        let patches = patches(cfg, image)?;
        let mut pre = vec![0f32; n * d];
        for row in pre.chunks_exact_mut(d) {
            row.copy_from_slice(self.w(lay.patch_b));
        }
        matmul_t(&patches, n, self.w(lay.patch_w), d, pv, &mut pre, true);
        let mut features = pre.clone();
        gelu(&mut features);
        features
            .iter_mut()
            .zip(self.w(lay.visual_pos))
            .for_each(|(v, p)| *v += p);
        let mut x = vec![0f32; n * d];
        matmul_t(&features, n, self.w(lay.projector), d, d, &mut x, false);
        let mut layers = Vec::with_capacity(cfg.n_layers);
        for l in 0..cfg.n_layers {
            let (y, tape) = self.layer_forward(l, x, None);
            layers.push(tape);
            x = y;
        }
        Ok(VisualTape {
            patches,
            pre_gelu: pre,
            features,
            layers,
        })
    }

    /// Back through the visual layers and the patch encoder, with the gradients every text
    /// left on each layer's keys and values (the visual stream's last output is read by
    /// nothing, so its own gradient starts at zero).
    fn visual_backward(&self, vis: &VisualTape, prefix: &PrefixGrads, grads: &mut Params) {
        let cfg = &self.cfg;
        let (n, d, pv) = (cfg.visual_tokens(), cfg.d_model, cfg.patch_values());
        let lay = &self.layout;
        let mut dx = vec![0f32; n * d];
        for l in (0..cfg.n_layers).rev() {
            let (dk, dv) = &prefix[l];
            dx = self.layer_backward(l, &vis.layers[l], dx, None, Some((dk, dv)), grads);
        }
        back_weight(&dx, &vis.features, n, d, d, &mut grads.bufs[lay.projector]);
        let mut dfeat = vec![0f32; n * d];
        back_input(&dx, n, self.w(lay.projector), d, d, &mut dfeat);
        grads.bufs[lay.visual_pos]
            .iter_mut()
            .zip(&dfeat)
            .for_each(|(g, v)| *g += v);
        gelu_backward(&vis.pre_gelu, &mut dfeat);
        for row in dfeat.chunks_exact(d) {
            grads.bufs[lay.patch_b]
                .iter_mut()
                .zip(row)
                .for_each(|(g, v)| *g += v);
        }
        back_weight(&dfeat, &vis.patches, n, d, pv, &mut grads.bufs[lay.patch_w]);
    }

    /// One text after the image: its summed answer-token cross-entropy times its weight,
    /// divided by `total`;
    /// with `grads`, its gradients are added to the weights' and to the visual prefix's.
    fn text(
        &self,
        vis: &VisualTape,
        seq: SequenceRef<'_>,
        total: f64,
        grads: Option<(&mut Params, &mut PrefixGrads)>,
    ) -> Result<f64> {
        let cfg = &self.cfg;
        let (d, lay) = (cfg.d_model, &self.layout);
        let (from, weight, seq) = (seq.answer, seq.weight, seq.tokens);
        let n = seq.len() - 1;
        let inputs = &seq[..n];
        let mut x = vec![0f32; n * d];
        for (i, (row, &id)) in x.chunks_exact_mut(d).zip(inputs).enumerate() {
            let tok = &self.w(lay.tok_embeddings)[id as usize * d..][..d];
            let pos = &self.w(lay.text_pos)[i * d..][..d];
            for ((o, a), b) in row.iter_mut().zip(tok).zip(pos) {
                *o = a + b;
            }
        }
        let mut tapes = Vec::with_capacity(cfg.n_layers);
        for l in 0..cfg.n_layers {
            let kv = (&vis.layers[l].k[..], &vis.layers[l].v[..]);
            let (y, tape) = self.layer_forward(l, x, Some(kv));
            tapes.push(tape);
            x = y;
        }
        // The loss reads the positions that predict an answer token or `<|end|>`.
        let first = from.saturating_sub(1);
        let rows = n - first;
        let targets = &seq[first + 1..];
        let scale = f64::from(weight) / total;
        let (loss, dlogits, head_in, norms) = self.head(&x[first * d..], rows, targets, scale);
        let Some((grads, prefix)) = grads else {
            return Ok(loss);
        };
        let vocab = cfg.vocab;
        back_weight(
            &dlogits,
            &head_in,
            rows,
            vocab,
            d,
            &mut grads.bufs[lay.tok_embeddings],
        );
        let mut dhn = vec![0f32; rows * d];
        back_input(
            &dlogits,
            rows,
            self.w(lay.tok_embeddings),
            vocab,
            d,
            &mut dhn,
        );
        let mut dx = vec![0f32; n * d];
        let (gnorm, final_w) = (lay.norm, self.w(lay.norm));
        let mut gw = vec![0f32; d];
        rms_backward(
            &x[first * d..],
            &norms,
            final_w,
            &dhn,
            &mut dx[first * d..],
            &mut gw,
        );
        grads.bufs[gnorm]
            .iter_mut()
            .zip(&gw)
            .for_each(|(g, v)| *g += v);
        for l in (0..cfg.n_layers).rev() {
            let (dk, dv) = &mut prefix[l];
            let link = PrefixLink {
                keys: &vis.layers[l].k,
                values: &vis.layers[l].v,
                grad_keys: dk,
                grad_values: dv,
            };
            dx = self.layer_backward(l, &tapes[l], dx, Some(link), None, grads);
        }
        for (i, (row, &id)) in dx.chunks_exact(d).zip(inputs).enumerate() {
            let tok = &mut grads.bufs[lay.tok_embeddings][id as usize * d..][..d];
            tok.iter_mut().zip(row).for_each(|(g, v)| *g += v);
            let pos = &mut grads.bufs[lay.text_pos][i * d..][..d];
            pos.iter_mut().zip(row).for_each(|(g, v)| *g += v);
        }
        Ok(loss)
    }

    /// The tied output head over `rows` final states `x`: the summed cross-entropy of
    /// `targets` times `scale`, the logits' gradient `(rows, vocab)`, and the final norm's
    /// output and row norms.
    fn head(
        &self,
        x: &[f32],
        rows: usize,
        targets: &[u32],
        scale: f64,
    ) -> (f64, Vec<f32>, Vec<f32>, Vec<f32>) {
        let (d, vocab, lay) = (self.cfg.d_model, self.cfg.vocab, &self.layout);
        let mut hn = vec![0f32; rows * d];
        let mut norms = Vec::with_capacity(rows);
        rms_forward(&x[..rows * d], self.w(lay.norm), &mut hn, &mut norms);
        let mut logits = vec![0f32; rows * vocab];
        matmul_t(
            &hn,
            rows,
            self.w(lay.tok_embeddings),
            vocab,
            d,
            &mut logits,
            false,
        );
        let mut loss = 0.0;
        let per_position = scale as f32;
        for (row, &t) in logits.chunks_exact_mut(vocab).zip(targets) {
            let top = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            let target = row[t as usize] - top;
            for v in row.iter_mut() {
                *v = exp(*v - top);
            }
            let sum: f32 = row.iter().sum();
            loss += f64::from(sum.ln() - target);
            // d loss / d logit = (softmax - one-hot) * scale.
            let norm = per_position / sum;
            row.iter_mut().for_each(|v| *v *= norm);
            row[t as usize] -= per_position;
        }
        (loss * scale, logits, hn, norms)
    }

    /// Decoder layer `l` over `x` `(n, d)`: its output and what its backward pass needs.
    /// Text reads the visual `prefix`'s keys and values and its own causally; the visual
    /// tokens (no prefix) read each other in both directions.
    fn layer_forward(
        &self,
        l: usize,
        x: Vec<f32>,
        prefix: Option<(&[f32], &[f32])>,
    ) -> (Vec<f32>, LayerTape) {
        let cfg = &self.cfg;
        let (d, ff) = (cfg.d_model, cfg.d_ff);
        let n = x.len() / d;
        let mut norms1 = Vec::with_capacity(n);
        let mut r1 = vec![0f32; n * d];
        rms_forward(&x, self.lw(l, 0), &mut r1, &mut norms1);
        let mut qkv = vec![0f32; n * 3 * d];
        matmul_t(&r1, n, self.lw(l, 1), 3 * d, d, &mut qkv, false);
        let (mut q, mut k, mut v) = (vec![0f32; n * d], vec![0f32; n * d], vec![0f32; n * d]);
        for (r, row) in qkv.chunks_exact(3 * d).enumerate() {
            q[r * d..][..d].copy_from_slice(&row[..d]);
            k[r * d..][..d].copy_from_slice(&row[d..2 * d]);
            v[r * d..][..d].copy_from_slice(&row[2 * d..]);
        }
        let (probs, att) = self.attention_forward(&q, &k, &v, prefix);
        let mut x1 = x.clone();
        matmul_t(&att, n, self.lw(l, 2), d, d, &mut x1, true);
        let mut norms2 = Vec::with_capacity(n);
        let mut r2 = vec![0f32; n * d];
        rms_forward(&x1, self.lw(l, 3), &mut r2, &mut norms2);
        let mut u = vec![0f32; n * ff];
        matmul_t(&r2, n, self.lw(l, 4), ff, d, &mut u, false);
        let mut g = u.clone();
        gelu(&mut g);
        let mut out = x1.clone();
        matmul_t(&g, n, self.lw(l, 5), d, ff, &mut out, true);
        let tape = LayerTape {
            x,
            norms1,
            r1,
            q,
            k,
            v,
            probs,
            att,
            x1,
            norms2,
            r2,
            u,
            g,
        };
        (out, tape)
    }

    /// Attention weights `(heads, n, p + n)` and the heads' output `(n, d)` of queries `q`
    /// over `[prefix, own]` keys and values.
    fn attention_forward(
        &self,
        q: &[f32],
        k: &[f32],
        v: &[f32],
        prefix: Option<(&[f32], &[f32])>,
    ) -> (Vec<f32>, Vec<f32>) {
        let (d, dh) = (self.cfg.d_model, self.cfg.head_dim());
        let n = q.len() / d;
        let (pk, pv) = prefix.unwrap_or((&[], &[]));
        let p = pk.len() / d;
        let keys = p + n;
        let scale = 1.0 / (dh as f32).sqrt();
        let mut probs = vec![0f32; self.cfg.n_heads * n * keys];
        let mut att = vec![0f32; n * d];
        for (h, ph) in probs.chunks_exact_mut(n * keys).enumerate() {
            let o = h * dh;
            if p > 0 {
                gemm_into(
                    (n, p, dh),
                    ph,
                    keys,
                    false,
                    rm(&q[o..], d),
                    tr(&pk[o..], d),
                    scale,
                );
            }
            gemm_into(
                (n, n, dh),
                &mut ph[p..],
                keys,
                false,
                rm(&q[o..], d),
                tr(&k[o..], d),
                scale,
            );
            for (i, row) in ph.chunks_exact_mut(keys).enumerate() {
                let seen = if prefix.is_some() { p + i + 1 } else { keys };
                softmax_prefix(row, seen);
            }
            if p > 0 {
                gemm_into(
                    (n, dh, p),
                    &mut att[o..],
                    d,
                    false,
                    rm(ph, keys),
                    rm(&pv[o..], d),
                    1.0,
                );
            }
            gemm_into(
                (n, dh, n),
                &mut att[o..],
                d,
                p > 0,
                rm(&ph[p..], keys),
                rm(&v[o..], d),
                1.0,
            );
        }
        (probs, att)
    }

    /// Back through decoder layer `l`: `dy` is its output's gradient, the result its
    /// input's. The weights' gradients are added to `grads`; a text adds its gradient on the
    /// visual prefix's keys and values to `prefix`'s; the visual layer takes the texts'
    /// gradient on its own keys and values as `extra`.
    fn layer_backward(
        &self,
        l: usize,
        t: &LayerTape,
        dy: Vec<f32>,
        prefix: Option<PrefixLink<'_>>,
        extra: Option<(&[f32], &[f32])>,
        grads: &mut Params,
    ) -> Vec<f32> {
        let cfg = &self.cfg;
        let (d, ff) = (cfg.d_model, cfg.d_ff);
        let n = t.x.len() / d;
        let idx = self.layout.layers[l];
        // Feed-forward block: out = x1 + gelu(r2 . w1^T) . w2^T.
        back_weight(&dy, &t.g, n, d, ff, &mut grads.bufs[idx[5]]);
        let mut du = vec![0f32; n * ff];
        back_input(&dy, n, self.lw(l, 5), d, ff, &mut du);
        gelu_backward(&t.u, &mut du);
        back_weight(&du, &t.r2, n, ff, d, &mut grads.bufs[idx[4]]);
        let mut dr2 = vec![0f32; n * d];
        back_input(&du, n, self.lw(l, 4), ff, d, &mut dr2);
        let mut dx1 = dy;
        rms_backward(
            &t.x1,
            &t.norms2,
            self.lw(l, 3),
            &dr2,
            &mut dx1,
            &mut grads.bufs[idx[3]],
        );
        // Attention block: x1 = x + att . wo^T.
        back_weight(&dx1, &t.att, n, d, d, &mut grads.bufs[idx[2]]);
        let mut datt = vec![0f32; n * d];
        back_input(&dx1, n, self.lw(l, 2), d, d, &mut datt);
        let (mut dq, mut dk, mut dv) = (vec![0f32; n * d], vec![0f32; n * d], vec![0f32; n * d]);
        self.attention_backward(t, &datt, prefix, (&mut dq, &mut dk, &mut dv));
        if let Some((ek, ev)) = extra {
            dk.iter_mut().zip(ek).for_each(|(a, b)| *a += b);
            dv.iter_mut().zip(ev).for_each(|(a, b)| *a += b);
        }
        let mut dqkv = vec![0f32; n * 3 * d];
        for (r, row) in dqkv.chunks_exact_mut(3 * d).enumerate() {
            row[..d].copy_from_slice(&dq[r * d..][..d]);
            row[d..2 * d].copy_from_slice(&dk[r * d..][..d]);
            row[2 * d..].copy_from_slice(&dv[r * d..][..d]);
        }
        back_weight(&dqkv, &t.r1, n, 3 * d, d, &mut grads.bufs[idx[1]]);
        let mut dr1 = vec![0f32; n * d];
        back_input(&dqkv, n, self.lw(l, 1), 3 * d, d, &mut dr1);
        let mut dx = dx1;
        rms_backward(
            &t.x,
            &t.norms1,
            self.lw(l, 0),
            &dr1,
            &mut dx,
            &mut grads.bufs[idx[0]],
        );
        dx
    }

    /// The attention's backward pass, head by head: with `P` the weights and `dP = dO V^T`,
    /// the scores' gradient is `P (dP - rowsum(dP P))`; queries get `scale dS K`, keys
    /// `scale dS^T Q`, values `P^T dO`. The prefix's part of the keys and values goes to
    /// `prefix`'s buffers.
    fn attention_backward(
        &self,
        t: &LayerTape,
        datt: &[f32],
        prefix: Option<PrefixLink<'_>>,
        (dq, dk, dv): (&mut [f32], &mut [f32], &mut [f32]),
    ) {
        let (d, dh) = (self.cfg.d_model, self.cfg.head_dim());
        let n = t.x.len() / d;
        let (mut empty_k, mut empty_v) = ([0f32; 0], [0f32; 0]);
        let (pk, pv, gpk, gpv) = match prefix {
            Some(p) => (p.keys, p.values, p.grad_keys, p.grad_values),
            None => (&[][..], &[][..], &mut empty_k[..], &mut empty_v[..]),
        };
        let p = pk.len() / d;
        let keys = p + n;
        let scale = 1.0 / (dh as f32).sqrt();
        let mut ds = vec![0f32; n * keys];
        for (h, ph) in t.probs.chunks_exact(n * keys).enumerate() {
            let o = h * dh;
            let dout = rm(&datt[o..], d);
            // dP = dO . V^T, into `ds`.
            if p > 0 {
                gemm_into((n, p, dh), &mut ds, keys, false, dout, tr(&pv[o..], d), 1.0);
            }
            gemm_into(
                (n, n, dh),
                &mut ds[p..],
                keys,
                false,
                dout,
                tr(&t.v[o..], d),
                1.0,
            );
            // dV = P^T . dO.
            if p > 0 {
                gemm_into((p, dh, n), &mut gpv[o..], d, true, tr(ph, keys), dout, 1.0);
            }
            gemm_into(
                (n, dh, n),
                &mut dv[o..],
                d,
                true,
                tr(&ph[p..], keys),
                dout,
                1.0,
            );
            for (g, pr) in ds.chunks_exact_mut(keys).zip(ph.chunks_exact(keys)) {
                let dot: f32 = g.iter().zip(pr).map(|(a, b)| a * b).sum();
                g.iter_mut().zip(pr).for_each(|(a, b)| *a = b * (*a - dot));
            }
            let qh = rm(&t.q[o..], d);
            if p > 0 {
                gemm_into(
                    (n, dh, p),
                    &mut dq[o..],
                    d,
                    false,
                    rm(&ds, keys),
                    rm(&pk[o..], d),
                    scale,
                );
                gemm_into((p, dh, n), &mut gpk[o..], d, true, tr(&ds, keys), qh, scale);
            }
            gemm_into(
                (n, dh, n),
                &mut dq[o..],
                d,
                p > 0,
                rm(&ds[p..], keys),
                rm(&t.k[o..], d),
                scale,
            );
            gemm_into(
                (n, dh, n),
                &mut dk[o..],
                d,
                true,
                tr(&ds[p..], keys),
                qh,
                scale,
            );
        }
    }
}

/// Answer positions (answer tokens and `<|end|>`) of a batch, each counted at its
/// sequence's weight: what its loss averages over.
pub fn answer_positions(seqs: &[SequenceRef<'_>]) -> f64 {
    seqs.iter()
        .map(|s| f64::from(s.weight) * s.answer_positions() as f64)
        .sum()
}

/// The loss's denominator: the weighted answer positions, or 1 where there are none.
pub fn loss_denominator(seqs: &[SequenceRef<'_>]) -> f64 {
    let t = answer_positions(seqs);
    if t > 0.0 {
        t
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vlm::fixtures;
    use crate::vlm::train::batch_loss;
    use candle_core::{Device, Tensor};

    use crate::vlm::fixtures::pixels as image;

    #[test]
    fn gradients_equal_candles_autograd() {
        let mut cfg = fixtures::config(37, 16, 2, 24);
        cfg.d_ff = 48;
        let net = VlmNet::new(cfg, 5).unwrap();
        let pass = TrainPass::new(&net).unwrap();
        let pixels = image(cfg.image_size, 9);
        let img = Tensor::from_vec(pixels.clone(), (3, 16, 16), &Device::Cpu).unwrap();
        let (a, b, c): (Vec<u32>, Vec<u32>, Vec<u32>) = (
            (0..13).map(|i| (i * 7 + 3) % 37).collect(),
            vec![4, 9, 30, 2],
            (0..24).map(|i| (i * 5 + 1) % 37).collect(),
        );
        let mut seqs: Vec<SequenceRef<'_>> = vec![
            SequenceRef::new(&a, 5),
            SequenceRef::new(&b, 1),
            SequenceRef::new(&c, 20),
            SequenceRef::new(&a, 0),
        ];
        // A weighted one (a behaviour answer's weight).
        seqs[1].weight = 2.5;
        let want = batch_loss(&net, &img, &seqs).unwrap();
        let want_loss = f64::from(want.to_scalar::<f32>().unwrap());
        let store = want.backward().unwrap();
        let layout = pass.layout().clone();
        for threads in [1, 3] {
            let (loss, grads) = pass.gradients(&pixels, &seqs, threads).unwrap();
            assert!((loss - want_loss).abs() < 1e-5, "{loss} vs {want_loss}");
            let forward = pass.loss(&pixels, &seqs).unwrap();
            assert!((forward - want_loss).abs() < 1e-5);
            for ((name, _), got) in layout.shapes.iter().zip(&grads.bufs) {
                let var = net.named_vars().find(|(n, _)| *n == name).unwrap().1;
                let reference: Vec<f32> = store
                    .get(var.as_tensor())
                    .unwrap()
                    .flatten_all()
                    .unwrap()
                    .to_vec1()
                    .unwrap();
                let spread = reference.iter().fold(0f32, |m, v| m.max(v.abs()));
                let diff = reference
                    .iter()
                    .zip(got)
                    .fold(0f32, |m, (x, y)| m.max((x - y).abs()));
                assert!(spread > 0.0, "{name} has no gradient");
                assert!(diff <= 1e-4 * spread + 1e-7, "{name}: {diff} of {spread}");
            }
        }
    }

    #[test]
    fn a_step_splits_over_threads_to_the_same_result() {
        let cfg = fixtures::config(30, 16, 1, 16);
        let pass = TrainPass::new(&VlmNet::new(cfg, 3).unwrap()).unwrap();
        let pixels = image(16, 1);
        let (a, b) = ([1u32, 2, 3, 4, 5], [6u32, 7, 8]);
        let seqs: Vec<SequenceRef<'_>> = vec![
            SequenceRef::new(&a, 2),
            SequenceRef::new(&b, 1),
            SequenceRef::new(&a, 4),
        ];
        let (l1, g1) = pass.gradients(&pixels, &seqs, 1).unwrap();
        let (l2, g2) = pass.gradients(&pixels, &seqs, 2).unwrap();
        assert!((l1 - l2).abs() < 1e-6);
        let mut diff = g1.clone();
        for (x, y) in diff.bufs.iter_mut().zip(&g2.bufs) {
            x.iter_mut().zip(y).for_each(|(a, b)| *a -= b);
        }
        assert!(diff.max_abs() < 1e-5 * g1.max_abs());
        // The same threads give the same bits.
        assert_eq!(pass.gradients(&pixels, &seqs, 2).unwrap().1, g2);
    }

    #[test]
    fn sequences_it_cannot_take_are_errors() {
        let cfg = fixtures::config(30, 16, 1, 4);
        let pass = TrainPass::new(&VlmNet::new(cfg, 3).unwrap()).unwrap();
        let pixels = image(16, 1);
        let err =
            |seqs: &[SequenceRef<'_>]| pass.gradients(&pixels, seqs, 1).unwrap_err().to_string();
        assert!(err(&[]).contains("without sequences"));
        assert!(err(&[SequenceRef::new(&[1], 0)]).contains("no answer token"));
        assert!(err(&[SequenceRef::new(&[1, 2, 3, 4, 5, 6], 1)]).contains("context of 4"));
        assert!(err(&[SequenceRef::new(&[1, 30], 1)]).contains("outside the vocabulary"));
        let mut negative = SequenceRef::new(&[1, 2], 1);
        negative.weight = -1.0;
        assert!(err(&[negative]).contains("weight"));
        assert!(pass
            .gradients(&pixels[1..], &[SequenceRef::new(&[1, 2], 1)], 1)
            .is_err());
    }
}
