//! Training the motion model on the host: teacher forcing, cross-entropy over the 12
//! trajectory bins, AdamW with warm-up and cosine decay, seeded initialisation and data
//! order, behaviour dropout (so one model also plans without a behaviour), periodic
//! validation ADE by constrained greedy decoding, checkpoints in safetensors.

use super::baselines::CommandMeans;
use super::checkpoint;
use super::net::{FakeQuant, MotionNet};
use super::sample::{fit_tokenizer, sequence, BehaviorContext, MotionSample, Sequence};
use candle_core::{Device, Tensor};
use candle_nn::Optimizer;
use drivelm_core::motion::prefix::prefix;
use drivelm_core::motion::MotionConfig;
use drivelm_core::HORIZON;
use rand_core::Rng;
use std::path::Path;

/// Training hyper-parameters.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TrainConfig {
    /// Optimiser steps.
    pub steps: usize,
    /// Sequences per step.
    pub batch: usize,
    /// Peak learning rate.
    pub lr: f64,
    /// Linear warm-up steps.
    pub warmup: usize,
    /// AdamW weight decay.
    pub weight_decay: f64,
    /// Share of sequences trained without behaviour.
    pub behavior_dropout: f32,
    /// Seed of initialisation and data order.
    pub seed: u64,
    /// Validation every this many steps.
    pub eval_every: usize,
    /// Validation samples decoded each time.
    pub eval_samples: usize,
    /// The last this many steps train through the Q4_0 fake quantizer
    /// ([`FakeQuant::Q4_0`]), so that the 4-bit container keeps the float model's quality.
    #[serde(default)]
    pub qat_steps: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            steps: 3000,
            batch: 128,
            lr: 3e-3,
            warmup: 150,
            weight_decay: 0.01,
            behavior_dropout: 0.25,
            seed: 17,
            eval_every: 500,
            eval_samples: 512,
            // The low-learning-rate tail of the cosine schedule: long enough for the
            // weights to settle on the 4-bit grid, short enough to cost about a minute.
            qat_steps: 500,
        }
    }
}

/// One validation measurement.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ValPoint {
    /// Step.
    pub step: usize,
    /// Mean training loss since the previous point.
    pub train_loss: f64,
    /// ADE (mean L2 over the 6 waypoints) of greedy decoding with ground-truth behaviour, m.
    pub val_ade: f64,
}

/// What training produced.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainReport {
    /// The validation curve.
    pub curve: Vec<ValPoint>,
    /// Parameters.
    pub parameters: usize,
    /// Training sequences.
    pub train_samples: usize,
    /// Wall time, seconds.
    pub seconds: f64,
}

/// Mean ADE of greedy decoding on `samples` (ground-truth behaviour).
pub fn val_ade(net: &MotionNet, samples: &[MotionSample]) -> anyhow::Result<f64> {
    let cfg = net.config();
    let prefixes: Vec<Vec<u32>> = samples
        .iter()
        .map(|s| {
            Ok(prefix(cfg, &s.request(BehaviorContext::GroundTruth)?)
                .iter()
                .copied()
                .collect())
        })
        .collect::<anyhow::Result<_>>()?;
    let mut total = 0.0;
    for (chunk_p, chunk_s) in prefixes.chunks(256).zip(samples.chunks(256)) {
        for (bins, s) in net.decode(chunk_p)?.iter().zip(chunk_s) {
            let t = net.tokenizer().decode_bins(bins);
            total += t
                .points()
                .iter()
                .zip(s.future.points())
                .map(|(a, b)| a.distance_f64(*b))
                .sum::<f64>()
                / HORIZON as f64;
        }
    }
    Ok(total / samples.len().max(1) as f64)
}

fn batch_tensors(seqs: &[&Sequence]) -> candle_core::Result<(Tensor, Tensor)> {
    let t = seqs[0].inputs.len();
    let ids: Vec<u32> = seqs.iter().flat_map(|s| s.inputs.iter().copied()).collect();
    let tg: Vec<u32> = seqs
        .iter()
        .flat_map(|s| s.targets.iter().map(|v| u32::from(*v)))
        .collect();
    Ok((
        Tensor::from_vec(ids, (seqs.len(), t), &Device::Cpu)?,
        Tensor::from_vec(tg, (seqs.len(), 2 * HORIZON), &Device::Cpu)?,
    ))
}

/// Trains a model on `train`, validating on `val`; writes the checkpoint to `out`.
pub fn train(
    cfg: MotionConfig,
    tc: &TrainConfig,
    train: &[MotionSample],
    val: &[MotionSample],
    out: &Path,
    progress: &indicatif::ProgressBar,
) -> anyhow::Result<TrainReport> {
    anyhow::ensure!(!train.is_empty(), "no training samples");
    let started = std::time::Instant::now();
    let tokenizer = fit_tokenizer(train)?;
    let mut rng = super::net::trainer_rng(tc.seed ^ 0x5EED);
    // Every sample twice: with its behaviour, and (for the dropout share) without.
    let mut with: Vec<Sequence> = Vec::with_capacity(train.len());
    let mut without: Vec<Sequence> = Vec::with_capacity(train.len());
    for s in train {
        with.push(sequence(
            &cfg,
            &tokenizer,
            &s.request(BehaviorContext::GroundTruth)?,
            &s.future,
        ));
        without.push(sequence(
            &cfg,
            &tokenizer,
            &s.request(BehaviorContext::None)?,
            &s.future,
        ));
    }
    let mut net = MotionNet::new(cfg, tokenizer, tc.seed)?;
    let command_means = CommandMeans::fit(train);
    let mut opt = candle_nn::AdamW::new(
        net.vars(),
        candle_nn::ParamsAdamW {
            lr: tc.lr,
            weight_decay: tc.weight_decay,
            ..Default::default()
        },
    )?;
    let eval_set = &val[..val.len().min(tc.eval_samples)];
    let mut order: Vec<usize> = (0..train.len()).collect();
    let mut cursor = order.len();
    let mut curve = Vec::new();
    let (mut loss_sum, mut loss_n) = (0.0f64, 0usize);
    progress.set_length(tc.steps as u64);
    for step in 1..=tc.steps {
        let lr = if step <= tc.warmup {
            tc.lr * step as f64 / tc.warmup as f64
        } else {
            let p = (step - tc.warmup) as f64 / (tc.steps - tc.warmup).max(1) as f64;
            tc.lr * (0.05 + 0.95 * 0.5 * (1.0 + (std::f64::consts::PI * p).cos()))
        };
        opt.set_learning_rate(lr);
        if step + tc.qat_steps == tc.steps + 1 {
            net.set_fake_quant(FakeQuant::Q4_0);
        }
        let mut batch: Vec<&Sequence> = Vec::with_capacity(tc.batch);
        while batch.len() < tc.batch {
            if cursor == order.len() {
                // A fresh seeded permutation each epoch (Fisher-Yates).
                for i in (1..order.len()).rev() {
                    let j = ((u64::from(rng.next_u32()) * (i as u64 + 1)) >> 32) as usize;
                    order.swap(i, j);
                }
                cursor = 0;
            }
            let i = order[cursor];
            cursor += 1;
            let drop = (rng.next_u32() >> 8) as f32 / 16_777_216.0 < tc.behavior_dropout;
            batch.push(if drop { &without[i] } else { &with[i] });
        }
        let (ids, targets) = batch_tensors(&batch)?;
        let loss = net.loss(&ids, &targets)?;
        opt.backward_step(&loss)?;
        loss_sum += f64::from(loss.to_scalar::<f32>()?);
        loss_n += 1;
        progress.set_position(step as u64);
        progress.set_message(format!("loss {:.4}", loss_sum / loss_n as f64));
        if step % tc.eval_every == 0 || step == tc.steps {
            let ade = if eval_set.is_empty() {
                f64::NAN
            } else {
                val_ade(&net, eval_set)?
            };
            curve.push(ValPoint {
                step,
                train_loss: loss_sum / loss_n as f64,
                val_ade: ade,
            });
            let qat = if step + tc.qat_steps > tc.steps {
                " (through the Q4_0 fake quantizer)"
            } else {
                ""
            };
            let line = format!(
                "step {step}: loss {:.4}, val ADE {ade:.3} m{qat}",
                loss_sum / loss_n as f64
            );
            progress.suspend(|| println!("{line}"));
            (loss_sum, loss_n) = (0.0, 0);
            let record = serde_json::json!({
                "config": tc,
                "step": step,
                "curve": curve,
                "train_samples": train.len(),
                "command_means": command_means,
            });
            checkpoint::save(out, &net, &record)?;
        }
    }
    Ok(TrainReport {
        curve,
        parameters: net.parameter_count(),
        train_samples: train.len(),
        seconds: started.elapsed().as_secs_f64(),
    })
}
