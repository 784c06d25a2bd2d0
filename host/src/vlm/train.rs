//! Teacher-forced training of the local model: each example is one QA's prompt (bare, or
//! with the ground-truth answers of its `chain` or `graph` parents as context, the mode
//! drawn per example) followed by its answer and `<|end|>`; the loss is the cross-entropy
//! of the answer tokens only. AdamW, linear warm-up then cosine decay, seeded.

use super::adamw::AdamW;
use super::backprop::{answer_positions, loss_denominator, SequenceRef, TrainPass};
use super::config::VlmConfig;
use super::image::bev_tensor;
use super::net::VlmNet;
use super::tokenizer::{DriveTokenizer, Special};
use crate::agent::export::teacher_prompts;
use crate::agent::frame::AgentFrame;
use crate::agent::prompt::ContextMode;
use crate::agent::run::ImageResolver;
use crate::dataset::Stage;
use crate::motion::net::trainer_rng;
use anyhow::{Context, Result};
use candle_core::backprop::GradStore;
use candle_core::{Device, Tensor, D};
use candle_nn::Optimizer;
use rand_core::Rng;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The context modes the model learns to answer in.
pub const TRAINED_MODES: [ContextMode; 3] =
    [ContextMode::None, ContextMode::Chain, ContextMode::Graph];

/// A tokenized sequence (prompt, answer, `<|end|>`) and where its answer starts.
pub type Sequence = (Vec<u32>, usize);

/// One QA, tokenized in every trained mode.
#[derive(Debug, Clone)]
pub struct Example {
    /// Index of the frame's image in [`Examples::images`].
    pub image: usize,
    /// The QA's stage.
    pub stage: Stage,
    /// Per mode of [`TRAINED_MODES`]: prompt tokens then answer tokens and `<|end|>`, and
    /// where the answer starts; `None` where the sequence exceeds the model's context.
    pub sequences: Vec<Option<Sequence>>,
}

/// The examples of a split and the image files they refer to.
#[derive(Debug, Clone, Default)]
pub struct Examples {
    /// One per QA.
    pub examples: Vec<Example>,
    /// The frames' images (the first camera of each frame).
    pub images: Vec<PathBuf>,
    /// Sequences left out because they are longer than the model's context.
    pub too_long: usize,
    /// What the frames' prompts lack
    /// ([`FramePrompts::issues`](crate::agent::export::FramePrompts::issues)).
    pub prompt_issues: Vec<String>,
}

/// Tokenizes the QAs of `frames` (frames in parallel), with the ego-state pair first in
/// every prompt when `ego_state` is set; a frame without an image is an error naming it.
pub fn examples(
    frames: &[AgentFrame],
    tokenizer: &DriveTokenizer,
    cfg: &VlmConfig,
    images: &ImageResolver,
    ego_state: bool,
) -> Result<Examples> {
    use rayon::prelude::*;
    let end = tokenizer.special(Special::End);
    type FrameSequences = (
        PathBuf,
        Vec<(Stage, Vec<Option<Sequence>>)>,
        usize,
        Vec<String>,
    );
    let per_frame: Vec<FrameSequences> = frames
        .par_iter()
        .map(|f| {
            let (_, path) = f
                .images
                .first()
                .with_context(|| format!("{}: the frame has no image (image_paths)", f.id()))?;
            let mut per_qa: Vec<(Stage, Vec<Option<Sequence>>)> =
                f.qas.iter().map(|q| (q.stage, Vec::new())).collect();
            let mut too_long = 0;
            let mut issues = Vec::new();
            for mode in TRAINED_MODES {
                let prompts = teacher_prompts(f, mode, ego_state);
                // Every mode lacks the same: one set of messages per frame.
                if issues.is_empty() {
                    issues = prompts.issues;
                }
                for (qa, prompt) in prompts.prompts {
                    let mut ids = tokenizer.encode(&prompt)?;
                    let from = ids.len();
                    ids.extend(tokenizer.encode(&f.qas[qa].truth)?);
                    ids.push(end);
                    // The last token is never an input: it only needs to fit as a target.
                    let fits = ids.len() - 1 <= cfg.max_text;
                    too_long += usize::from(!fits);
                    per_qa[qa].1.push(fits.then_some((ids, from)));
                }
            }
            Ok((images.resolve(path), per_qa, too_long, issues))
        })
        .collect::<Result<_>>()?;
    let mut out = Examples::default();
    for (path, per_qa, too_long, issues) in per_frame {
        let image = out.images.len();
        out.images.push(path);
        out.too_long += too_long;
        out.prompt_issues.extend(issues);
        out.examples
            .extend(per_qa.into_iter().map(|(stage, sequences)| Example {
                image,
                stage,
                sequences,
            }));
    }
    Ok(out)
}

/// The pass that computes a training step's gradients.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum TrainEngine {
    /// The hand-written pass ([`super::backprop`]): each text at its own length, the texts
    /// of a step spread over the cores.
    #[default]
    Cpu,
    /// candle's autograd over the padded batch, cut in one part per core (the reference).
    Candle,
}

/// How training runs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainConfig {
    /// Optimizer steps.
    pub steps: usize,
    /// At most this many sequences per step (all about one key frame).
    pub batch: usize,
    /// At most this many text positions per step, padding included (sequences x the
    /// longest): what bounds a step's time and memory.
    pub tokens: usize,
    /// Peak learning rate.
    pub lr: f64,
    /// Warm-up steps.
    pub warmup: usize,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// Seed of the initial weights and of the example order.
    pub seed: u64,
    /// The pass that computes the gradients (records before it had candle's).
    #[serde(default = "candle_engine")]
    pub engine: TrainEngine,
    /// Loss weight of the behaviour answer's tokens (one QA in about 60 of a frame, and the
    /// one the motion stage reads); every other answer's weight is 1.
    #[serde(default = "unit_weight")]
    pub behavior_weight: f32,
}

fn unit_weight() -> f32 {
    1.0
}

fn candle_engine() -> TrainEngine {
    TrainEngine::Candle
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            steps: 2000,
            batch: 64,
            tokens: 4096,
            lr: 1e-3,
            warmup: 100,
            weight_decay: 0.01,
            seed: 29,
            engine: TrainEngine::Cpu,
            behavior_weight: 1.0,
        }
    }
}

/// Learning rate at `step` (1-based): linear warm-up, then cosine decay to 5 % of the peak.
fn learning_rate(tc: &TrainConfig, step: usize) -> f64 {
    if step <= tc.warmup {
        return tc.lr * step as f64 / tc.warmup.max(1) as f64;
    }
    let p = (step - tc.warmup) as f64 / (tc.steps - tc.warmup).max(1) as f64;
    tc.lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * p.min(1.0)).cos()))
}

/// Images by index, decoded once each.
struct ImageCache<'a> {
    files: &'a [PathBuf],
    size: usize,
    loaded: HashMap<usize, Tensor>,
}

impl ImageCache<'_> {
    fn get(&mut self, i: usize) -> Result<Tensor> {
        if let Some(t) = self.loaded.get(&i) {
            return Ok(t.clone());
        }
        let file = &self.files[i];
        let bytes =
            std::fs::read(file).with_context(|| format!("{}: cannot read", file.display()))?;
        let t = bev_tensor(&bytes, self.size).with_context(|| file.display().to_string())?;
        self.loaded.insert(i, t.clone());
        Ok(t)
    }
}

/// The summed answer-token cross-entropy of a batch of sequences about one image, each
/// position at its sequence's weight, and the weighted count of answer positions it sums.
fn batch_loss_sum(net: &VlmNet, image: &Tensor, seqs: &[SequenceRef<'_>]) -> Result<(Tensor, f64)> {
    let len = seqs.iter().map(SequenceRef::inputs).max().unwrap_or(0);
    let b = seqs.len();
    // Inputs padded at the end (causal attention: padding never reaches earlier tokens),
    // targets weighted on answer positions only (the sequence's weight).
    let mut inputs = vec![0u32; b * len];
    let mut targets = vec![0u32; b * len];
    let mut weights = vec![0f32; b * len];
    for (k, seq) in seqs.iter().enumerate() {
        let (s, from) = (seq.tokens, seq.answer);
        let n = s.len() - 1;
        inputs[k * len..k * len + n].copy_from_slice(&s[..n]);
        targets[k * len..k * len + n].copy_from_slice(&s[1..]);
        // The token at `from` (the answer's first) is predicted at position `from - 1`.
        for w in &mut weights[k * len + from.saturating_sub(1)..k * len + n] {
            *w = seq.weight;
        }
    }
    let positions = answer_positions(seqs);
    let dev = Device::Cpu;
    let inputs = Tensor::from_vec(inputs, (b, len), &dev)?;
    let targets = Tensor::from_vec(targets, (b, len, 1), &dev)?;
    let weights = Tensor::from_vec(weights, (b, len), &dev)?;
    let logits = net.forward_shared(image, &inputs)?;
    // log-softmax from differentiable ops, then the target's entry.
    let max = logits.max_keepdim(D::Minus1)?.detach();
    let shifted = logits.broadcast_sub(&max)?;
    let lse = shifted.exp()?.sum_keepdim(D::Minus1)?.log()?;
    let logp = shifted.broadcast_sub(&lse)?;
    let nll = logp
        .gather(&targets, D::Minus1)?
        .squeeze(D::Minus1)?
        .neg()?;
    Ok(((nll * &weights)?.sum_all()?, positions))
}

/// The mean answer-token cross-entropy of a batch about one image.
pub(crate) fn batch_loss(net: &VlmNet, image: &Tensor, seqs: &[SequenceRef<'_>]) -> Result<Tensor> {
    let (sum, _) = batch_loss_sum(net, image, seqs)?;
    Ok((sum / loss_denominator(seqs))?)
}

/// One step's mean loss and its gradients, the batch cut into `shards` parts of similar
/// length computed on the rayon pool: most of candle's CPU ops run on one thread, so two
/// parts keep both cores busy, and each part pads only to its own longest sequence. The
/// parts' losses are divided by the whole batch's answer positions, so their gradients add
/// up to the whole batch's (unit test).
fn step_gradients(
    net: &VlmNet,
    image: &Tensor,
    seqs: &[SequenceRef<'_>],
    shards: usize,
) -> Result<(f64, GradStore)> {
    use rayon::prelude::*;
    let total = loss_denominator(seqs);
    let mut sorted = seqs.to_vec();
    sorted.sort_by_key(|s| s.tokens.len());
    let size = sorted.len().div_ceil(shards.max(1)).max(1);
    let parts: Vec<Result<(f64, GradStore)>> = sorted
        .par_chunks(size)
        .map(|part| {
            let (sum, _) = batch_loss_sum(net, image, part)?;
            let loss = (sum / total)?;
            Ok((f64::from(loss.to_scalar::<f32>()?), loss.backward()?))
        })
        .collect();
    let mut parts = parts.into_iter();
    let (mut loss, mut grads) = parts.next().context("a step without sequences")??;
    for part in parts {
        let (l, g) = part?;
        loss += l;
        for var in net.vars() {
            let v = var.as_tensor();
            if let Some(b) = g.get(v) {
                let sum = match grads.get(v) {
                    Some(a) => (a + b)?,
                    None => b.clone(),
                };
                grads.insert(v, sum);
            }
        }
    }
    Ok((loss, grads))
}

/// A point of the training curve.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct CurvePoint {
    /// Step.
    pub step: usize,
    /// Mean training loss since the previous point.
    pub loss: f64,
    /// The held-out loss at this step, where it was measured.
    pub val_loss: Option<f64>,
}

/// Points of the training curve.
const CURVE_POINTS: usize = 20;
/// Held-out measurements over a run (and one at the end): each costs a forward pass over
/// [`VAL_FRAMES`] frames in every mode, about a third of a training step each.
const VALIDATIONS: usize = 5;
/// Frames of the held-out split measured.
pub const VAL_FRAMES: usize = 4;

/// Fixed held-out batches: the first [`VAL_FRAMES`] frames of a split, one batch per
/// trained mode, drawn as training steps are with a fixed seed, so every measurement of a
/// run (and of runs with the same data) reads the same sequences.
pub struct Validation<'d> {
    /// Per batch: the image and the `(sequence, answer start)` pairs.
    batches: Vec<(usize, Vec<SequenceRef<'d>>)>,
    cache: ImageCache<'d>,
}

impl<'d> Validation<'d> {
    /// The batches of `data` (a held-out split) under the step budgets of `tc`.
    pub fn new(data: &'d Examples, tc: &TrainConfig, image_size: usize) -> Validation<'d> {
        let mut rng = trainer_rng(0x5A11D);
        // Every answer at weight 1, so runs of different weights measure the same loss.
        let unweighted = TrainConfig {
            behavior_weight: 1.0,
            ..*tc
        };
        let mut batches = Vec::new();
        for frame in frame_examples(data).iter().take(VAL_FRAMES) {
            for mode in 0..TRAINED_MODES.len() {
                let seqs = step_batch(data, frame, mode, &unweighted, &mut rng);
                if !seqs.is_empty() {
                    batches.push((data.examples[frame[0]].image, seqs));
                }
            }
        }
        Validation {
            batches,
            cache: ImageCache {
                files: &data.images,
                size: image_size,
                loaded: HashMap::new(),
            },
        }
    }

    /// The mean answer-token loss of `net` over the batches (candle's pass).
    pub fn loss(&mut self, net: &VlmNet) -> Result<f64> {
        self.loss_by(|img, seqs| Ok(f64::from(batch_loss(net, img, seqs)?.to_scalar::<f32>()?)))
    }

    /// The mean over the batches of `batch_loss(image, sequences)`.
    fn loss_by(
        &mut self,
        mut batch_loss: impl FnMut(&Tensor, &[SequenceRef<'_>]) -> Result<f64>,
    ) -> Result<f64> {
        anyhow::ensure!(
            !self.batches.is_empty(),
            "the held-out split has no sequence that fits the model's context"
        );
        let mut sum = 0.0;
        for (image, seqs) in &self.batches {
            let img = self.cache.get(*image)?;
            sum += batch_loss(&img, seqs)?;
        }
        Ok(sum / self.batches.len() as f64)
    }
}

/// The examples of each image (key frame), in order; images without a usable sequence
/// left out.
fn frame_examples(data: &Examples) -> Vec<Vec<usize>> {
    let mut by_image = vec![Vec::new(); data.images.len()];
    for (e, ex) in data.examples.iter().enumerate() {
        if ex.sequences.iter().any(Option::is_some) {
            by_image[ex.image].push(e);
        }
    }
    by_image.retain(|v| !v.is_empty());
    by_image
}

/// One step's sequences: the frame's QAs in context mode `mode` (an index of
/// [`TRAINED_MODES`]), its behaviour QA first (one QA in 60 per frame, and the one the
/// motion stage reads), then the others in a seeded random order while the step's
/// sequence and padded-token budgets allow.
fn step_batch<'d>(
    data: &'d Examples,
    frame: &[usize],
    mode: usize,
    tc: &TrainConfig,
    rng: &mut impl Rng,
) -> Vec<SequenceRef<'d>> {
    let mut order: Vec<usize> = frame.to_vec();
    // Fisher-Yates with the trainer's generator, so the order is the seed's.
    for i in (1..order.len()).rev() {
        order.swap(i, (rng.next_u32() as usize) % (i + 1));
    }
    order.sort_by_key(|&e| data.examples[e].stage != Stage::Behavior);
    let mut seqs: Vec<SequenceRef<'d>> = Vec::new();
    let mut longest = 0;
    for e in order {
        let Some(Some((ids, from))) = data.examples[e].sequences.get(mode) else {
            continue;
        };
        let len = longest.max(ids.len() - 1);
        if seqs.len() >= tc.batch || (seqs.len() + 1) * len > tc.tokens {
            continue;
        }
        longest = len;
        let behavior = data.examples[e].stage == Stage::Behavior;
        seqs.push(SequenceRef {
            tokens: ids,
            answer: *from,
            weight: if behavior { tc.behavior_weight } else { 1.0 },
        });
    }
    seqs
}

/// A step's key frame (its examples) and sequences: the frame and the context mode drawn
/// at random, then [`step_batch`].
fn draw_step<'d, 'f>(
    data: &'d Examples,
    frames: &'f [Vec<usize>],
    tc: &TrainConfig,
    rng: &mut impl Rng,
) -> (&'f [usize], Vec<SequenceRef<'d>>) {
    let frame = &frames[(rng.next_u32() as usize) % frames.len()];
    let mode = (rng.next_u32() as usize) % TRAINED_MODES.len();
    (frame, step_batch(data, frame, mode, tc, rng))
}

/// The text a run of `tc` on `data` reads, summed over its steps: tokens (each sequence's
/// inputs) and padded positions (sequences times the step's longest, what candle's pass
/// computes). The same draws as [`train`]'s, so a benchmark can state its throughput.
pub fn run_tokens(data: &Examples, tc: &TrainConfig) -> (usize, usize) {
    let frames = frame_examples(data);
    if frames.is_empty() {
        return (0, 0);
    }
    let mut rng = trainer_rng(tc.seed ^ TRAIN_STREAM);
    let (mut tokens, mut padded) = (0, 0);
    for _ in 0..tc.steps {
        let (_, seqs) = draw_step(data, &frames, tc, &mut rng);
        let longest = seqs.iter().map(SequenceRef::inputs).max().unwrap_or(0);
        tokens += seqs.iter().map(SequenceRef::inputs).sum::<usize>();
        padded += longest * seqs.len();
    }
    (tokens, padded)
}

/// Mixed into the seed for the stream of training draws (apart from the weights' stream).
const TRAIN_STREAM: u64 = 0xDA7A;

/// Trains `net` on `data` (its weights are updated in place), measuring the held-out loss
/// on `val` now and then; `on_step` sees each step's loss and each held-out measurement.
/// Returns the loss curve ([`CURVE_POINTS`] points).
pub fn train(
    net: &VlmNet,
    data: &Examples,
    mut val: Option<&mut Validation<'_>>,
    tc: &TrainConfig,
    mut on_step: impl FnMut(usize, f64, Option<f64>),
) -> Result<Vec<CurvePoint>> {
    let frames = frame_examples(data);
    anyhow::ensure!(
        !frames.is_empty(),
        "no training sequence fits the model's context"
    );
    let mut rng = trainer_rng(tc.seed ^ TRAIN_STREAM);
    let mut stepper = Stepper::new(net, tc)?;
    let mut cache = ImageCache {
        files: &data.images,
        size: net.config().image_size,
        loaded: HashMap::new(),
    };
    let mut curve = Vec::new();
    let (mut sum, mut n) = (0.0, 0usize);
    let every = (tc.steps / CURVE_POINTS).max(1);
    let validate_every = (tc.steps / VALIDATIONS).max(1);
    for step in 1..=tc.steps {
        let lr = learning_rate(tc, step);
        let (frame, seqs) = draw_step(data, &frames, tc, &mut rng);
        let mut l = None;
        if !seqs.is_empty() {
            let image = cache.get(data.examples[frame[0]].image)?;
            l = Some(stepper.step(net, &image, &seqs, lr)?);
        }
        let last = step == tc.steps;
        let val_loss = match val.as_deref_mut() {
            Some(v) if step % validate_every == 0 || last => Some(stepper.held_out(net, v)?),
            _ => None,
        };
        if let Some(l) = l {
            sum += l;
            n += 1;
        }
        on_step(step, l.unwrap_or(f64::NAN), val_loss);
        if (step % every == 0 || last) && n > 0 {
            curve.push(CurvePoint {
                step,
                loss: sum / n as f64,
                val_loss,
            });
            (sum, n) = (0.0, 0);
        }
    }
    stepper.finish(net)?;
    Ok(curve)
}

/// A run's gradient pass and optimizer.
enum Stepper {
    /// candle's autograd and candle_nn's AdamW on the net's variables.
    Candle(candle_nn::AdamW),
    /// The hand-written pass on its own copy of the weights (written back to the net at
    /// the end) and the same AdamW update.
    Cpu { pass: TrainPass, opt: AdamW },
}

impl Stepper {
    fn new(net: &VlmNet, tc: &TrainConfig) -> Result<Stepper> {
        Ok(match tc.engine {
            TrainEngine::Candle => Stepper::Candle(candle_nn::AdamW::new(
                net.vars(),
                candle_nn::ParamsAdamW {
                    lr: tc.lr,
                    weight_decay: tc.weight_decay,
                    ..Default::default()
                },
            )?),
            TrainEngine::Cpu => {
                let pass = TrainPass::new(net)?;
                let opt = AdamW::new(pass.layout(), tc.weight_decay);
                Stepper::Cpu { pass, opt }
            }
        })
    }

    /// One optimizer step on `seqs` about `image` at learning rate `lr`: the step's loss.
    fn step(
        &mut self,
        net: &VlmNet,
        image: &Tensor,
        seqs: &[SequenceRef<'_>],
        lr: f64,
    ) -> Result<f64> {
        let threads = rayon::current_num_threads();
        match self {
            Stepper::Candle(opt) => {
                opt.set_learning_rate(lr);
                let (loss, grads) = step_gradients(net, image, seqs, threads)?;
                opt.step(&grads)?;
                Ok(loss)
            }
            Stepper::Cpu { pass, opt } => {
                let pixels: Vec<f32> = image.flatten_all()?.to_vec1()?;
                let (loss, grads) = pass.gradients(&pixels, seqs, threads)?;
                opt.step(&mut pass.params, &grads, lr);
                Ok(loss)
            }
        }
    }

    /// The held-out loss of the current weights.
    fn held_out(&self, net: &VlmNet, val: &mut Validation<'_>) -> Result<f64> {
        match self {
            Stepper::Candle(_) => val.loss(net),
            Stepper::Cpu { pass, .. } => val.loss_by(|img, seqs| {
                let pixels: Vec<f32> = img.flatten_all()?.to_vec1()?;
                pass.loss(&pixels, seqs)
            }),
        }
    }

    /// Leaves the trained weights in `net`.
    fn finish(self, net: &VlmNet) -> Result<()> {
        match self {
            Stepper::Candle(_) => Ok(()),
            Stepper::Cpu { pass, .. } => pass.params.write_to(net, pass.layout()),
        }
    }
}

/// Metadata key of the model configuration in a checkpoint (JSON).
pub const CONFIG_KEY: &str = "drivelm.vlm_config";
/// Metadata key of the tokenizer (the `tokenizer.json` text).
pub const TOKENIZER_KEY: &str = "drivelm.tokenizer";
/// Metadata key of the training record (JSON).
pub const TRAINING_KEY: &str = "drivelm.training";

/// Writes a checkpoint: the weights, the configuration and the tokenizer in one file.
pub fn save(
    path: &Path,
    net: &VlmNet,
    tokenizer: &DriveTokenizer,
    training: &serde_json::Value,
) -> Result<()> {
    crate::tensor_file::save(path, &net.tensors(), metadata(net, tokenizer, training)?)
}

/// A checkpoint's bytes, as [`save`] writes them.
pub fn to_bytes(
    net: &VlmNet,
    tokenizer: &DriveTokenizer,
    training: &serde_json::Value,
) -> Result<Vec<u8>> {
    crate::tensor_file::to_bytes(&net.tensors(), metadata(net, tokenizer, training)?)
}

/// The metadata of a checkpoint: configuration, tokenizer and training record.
pub fn metadata(
    net: &VlmNet,
    tokenizer: &DriveTokenizer,
    training: &serde_json::Value,
) -> Result<HashMap<String, String>> {
    let mut meta = HashMap::new();
    meta.insert(CONFIG_KEY.into(), serde_json::to_string(net.config())?);
    meta.insert(TOKENIZER_KEY.into(), tokenizer.to_json()?);
    meta.insert(TRAINING_KEY.into(), training.to_string());
    Ok(meta)
}

/// A checkpoint as [`load`] reads it.
pub struct Checkpoint {
    /// The network.
    pub net: VlmNet,
    /// Its tokenizer.
    pub tokenizer: DriveTokenizer,
    /// Whether it was trained with the ego-state pair in its prompts (`train-vlm
    /// --ego-state`), when its training record says.
    pub ego_state: Option<bool>,
}

/// Reads a checkpoint written by [`save`]; errors name the file and the field or tensor.
pub fn load(path: &Path) -> Result<Checkpoint> {
    let file = path.display().to_string();
    let bytes = std::fs::read(path).with_context(|| format!("{file}: cannot read"))?;
    parse(&file, &bytes)
}

/// [`load`] of bytes already read from `file` (named in the errors).
pub fn parse(file: &str, bytes: &[u8]) -> Result<Checkpoint> {
    let (tensors, meta) = crate::tensor_file::parse(file, bytes)?;
    let get = |k: &str| {
        meta.get(k)
            .with_context(|| format!("{file}: metadata `{k}` is missing (not a model checkpoint)"))
    };
    let cfg: VlmConfig = serde_json::from_str(get(CONFIG_KEY)?)
        .with_context(|| format!("{file}: `{CONFIG_KEY}`"))?;
    let tokenizer = DriveTokenizer::from_json(get(TOKENIZER_KEY)?)
        .with_context(|| format!("{file}: `{TOKENIZER_KEY}`"))?;
    if tokenizer.vocab_size() != cfg.vocab {
        anyhow::bail!(
            "{file}: the tokenizer has {} tokens, the model {}",
            tokenizer.vocab_size(),
            cfg.vocab
        );
    }
    let net = VlmNet::from_tensors(cfg, &tensors).with_context(|| file.to_string())?;
    // The record is informative: a checkpoint without one (or without the field) loads.
    let ego_state = meta
        .get(TRAINING_KEY)
        .and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok())
        .and_then(|t| t.get("ego_state").and_then(serde_json::Value::as_bool));
    Ok(Checkpoint {
        net,
        tokenizer,
        ego_state,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vlm::fixtures;

    fn png(path: &Path, rgb: [u8; 3]) {
        std::fs::write(path, fixtures::png(16, |_| rgb)).unwrap();
    }

    #[test]
    fn sharded_gradients_add_up_to_the_whole_batch() {
        let cfg = fixtures::config(30, 16, 1, 16);
        let net = VlmNet::new(cfg, 3).unwrap();
        let img = Tensor::ones((3, 16, 16), candle_core::DType::F32, &Device::Cpu).unwrap();
        let (a, b, c) = (
            [1u32, 2, 3, 4, 5],
            [6u32, 7, 8],
            [9u32, 10, 11, 12, 13, 14, 15],
        );
        let mut seqs: Vec<SequenceRef<'_>> = vec![
            SequenceRef::new(&a, 2),
            SequenceRef::new(&b, 1),
            SequenceRef::new(&c, 4),
        ];
        seqs[2].weight = 3.0;
        let (l1, g1) = step_gradients(&net, &img, &seqs, 1).unwrap();
        let (l3, g3) = step_gradients(&net, &img, &seqs, 3).unwrap();
        let whole = batch_loss(&net, &img, &seqs)
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        assert!((l1 - f64::from(whole)).abs() < 1e-5 && (l3 - l1).abs() < 1e-5);
        for var in net.vars() {
            let (x, y) = (
                g1.get(var.as_tensor()).unwrap(),
                g3.get(var.as_tensor()).unwrap(),
            );
            let d = fixtures::max_abs_diff(x, y);
            assert!(d < 1e-5, "{d}");
        }
    }

    #[test]
    fn the_loss_falls_when_the_answer_depends_on_the_image_and_checkpoints_round_trip() {
        let tok = fixtures::tokenizer();
        let cfg = fixtures::config(tok.vocab_size(), 32, 2, 32);
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
        png(&a, [250, 10, 10]);
        png(&b, [10, 10, 250]);
        let end = tok.special(Special::End);
        let seq = |answer: &str| {
            let mut ids = tok.encode("Is the road clear?").unwrap();
            let from = ids.len();
            ids.extend(tok.encode(answer).unwrap());
            ids.push(end);
            Some((ids, from))
        };
        let data = Examples {
            examples: vec![
                Example {
                    image: 0,
                    stage: Stage::Perception,
                    sequences: vec![seq(" Yes."), seq(" Yes."), seq(" Yes.")],
                },
                Example {
                    image: 1,
                    stage: Stage::Perception,
                    sequences: vec![seq(" No."), seq(" No."), seq(" No.")],
                },
            ],
            images: vec![a, b],
            too_long: 0,
            prompt_issues: Vec::new(),
        };
        let mut trained = None;
        for engine in [TrainEngine::Candle, TrainEngine::Cpu] {
            let net = VlmNet::new(cfg, 1).unwrap();
            let tc = TrainConfig {
                steps: 200,
                batch: 4,
                tokens: 64,
                lr: 1e-2,
                warmup: 10,
                weight_decay: 0.0,
                seed: 2,
                engine,
                behavior_weight: 1.0,
            };
            let mut val = Validation::new(&data, &tc, 16);
            let before = val.loss(&net).unwrap();
            let curve = train(&net, &data, Some(&mut val), &tc, |_, _, _| {}).unwrap();
            let after = curve.last().unwrap().val_loss.unwrap();
            assert!(after < before / 5.0, "{engine:?}: {before} -> {after}");
            let (first, last) = (curve[0].loss, curve.last().unwrap().loss);
            // Without the image the two answers are equally likely: ln 2 over the three
            // answer tokens (0.23) is the best a model blind to it can do.
            assert!(last < 0.05 && last < first / 5.0, "{engine:?}: {curve:?}");
            // The run leaves its weights in the net: candle's pass measures the same loss.
            let again = val.loss(&net).unwrap();
            assert!(
                (again - after).abs() < 1e-5,
                "{engine:?}: {again} vs {after}"
            );
            trained = Some(net);
        }
        let net = trained.unwrap();
        let file = dir.path().join("m.safetensors");
        save(&file, &net, &tok, &serde_json::json!({"steps": 80})).unwrap();
        let Checkpoint {
            net: back,
            tokenizer: tok2,
            ego_state,
        } = load(&file).unwrap();
        assert_eq!(ego_state, None);
        save(&file, &net, &tok, &serde_json::json!({"ego_state": true})).unwrap();
        assert_eq!(load(&file).unwrap().ego_state, Some(true));
        // The bytes in memory read as the file does (not byte for byte: the metadata
        // map's order is the hash map's).
        let bytes = to_bytes(&net, &tok, &serde_json::json!({"ego_state": true})).unwrap();
        let (in_memory, on_disk) = (parse("m", &bytes).unwrap(), load(&file).unwrap());
        assert_eq!(in_memory.ego_state, Some(true));
        assert_eq!(in_memory.net.tensors().len(), on_disk.net.tensors().len());
        assert_eq!(in_memory.net.config(), on_disk.net.config());
        assert_eq!(tok2.encode("No.").unwrap(), tok.encode("No.").unwrap());
        let img = ImageCache {
            files: &data.images,
            size: 16,
            loaded: HashMap::new(),
        }
        .get(1)
        .unwrap();
        let ids = Tensor::from_slice(&[1u32, 2], (1, 2), &Device::Cpu).unwrap();
        let x = net.forward(&img.unsqueeze(0).unwrap(), &ids).unwrap();
        let y = back.forward(&img.unsqueeze(0).unwrap(), &ids).unwrap();
        assert_eq!(
            x.flatten_all().unwrap().to_vec1::<f32>().unwrap(),
            y.flatten_all().unwrap().to_vec1::<f32>().unwrap()
        );
        std::fs::write(&file, b"garbage").unwrap();
        assert!(load(&file)
            .err()
            .unwrap()
            .to_string()
            .contains("m.safetensors"));
    }
}
