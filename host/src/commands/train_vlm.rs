//! `drivelm train-vlm --data DIR --tokenizer tokenizer.json --out model.safetensors`:
//! teacher-forced training of the local vision-language model on a train split.

use super::backend::{data_folder, DataArgs};
use crate::agent::run::ImageResolver;
use crate::agent::select::{self, Selection};
use crate::vlm::config::VlmConfig;
use crate::vlm::net::VlmNet;
use crate::vlm::tokenizer::DriveTokenizer;
use crate::vlm::train::{examples, save, train, Examples, TrainConfig, TrainEngine, Validation};
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Trains the local model (its shape: `VlmConfig::small`) and writes a checkpoint holding
/// the weights, the configuration and the tokenizer.
#[derive(Debug, clap::Args)]
pub struct TrainVlmArgs {
    /// The training data (`--split` defaults to `train`).
    #[command(flatten)]
    pub data: DataArgs,
    /// The vocabulary (`drivelm train-tokenizer`).
    #[arg(long)]
    pub tokenizer: PathBuf,
    /// Optimizer steps.
    #[arg(long, default_value_t = TrainConfig::default().steps)]
    pub steps: usize,
    /// At most this many sequences per step (all about one key frame).
    #[arg(long, default_value_t = TrainConfig::default().batch)]
    pub batch: usize,
    /// At most this many text positions per step, padding included.
    #[arg(long, default_value_t = TrainConfig::default().tokens)]
    pub tokens: usize,
    /// Peak learning rate.
    #[arg(long, default_value_t = TrainConfig::default().lr)]
    pub lr: f64,
    /// Seed of the weights and of the example order.
    #[arg(long, default_value_t = TrainConfig::default().seed)]
    pub seed: u64,
    /// Text tokens a sequence may hold after the image (the model's context; longer
    /// sequences are left out of training and refused when answering). A behaviour
    /// question's `graph` context runs to about 2,900 tokens on generated data.
    #[arg(long, default_value_t = VlmConfig::small(0).max_text)]
    pub max_text: usize,
    /// Loss weight of the behaviour answer's tokens (every other answer's is 1).
    #[arg(long, default_value_t = TrainConfig::default().behavior_weight)]
    pub behavior_weight: f32,
    /// The gradient pass: `cpu` (hand-written, the texts of a step over the cores) or
    /// `candle` (autograd over the padded batch; the reference, several times slower).
    #[arg(long, value_enum, default_value_t = TrainEngine::default())]
    pub engine: TrainEngine,
    /// A held-out split of the same folder (`DIR/<NAME>.json`, e.g. `val`) whose loss is
    /// measured now and then (its first frames; never the evaluation's seeds).
    #[arg(long)]
    pub val_split: Option<String>,
    /// Give every prompt the ego's speed and acceleration as a first context pair (an extra
    /// input beyond the paper's image and questions: `drivelm agent --ego-state` must match).
    #[arg(long)]
    pub ego_state: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// The checkpoint to write (safetensors, atomically).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `drivelm train-vlm`.
pub fn run(a: &TrainVlmArgs) -> Result<()> {
    let file = a.data.file("train")?;
    let tokenizer = DriveTokenizer::load(&a.tokenizer)?;
    let cfg = VlmConfig {
        max_text: a.max_text,
        ..VlmConfig::small(tokenizer.vocab_size())
    };
    cfg.validate()?;
    let (frames, set) = split_examples(&file, None, &tokenizer, &cfg, a.ego_state)?;
    let held_out = match &a.val_split {
        Some(name) => {
            let dir = a
                .data
                .data
                .as_ref()
                .context("--val-split needs --data DIR (the split is DIR/<NAME>.json)")?;
            let vfile = dir.join(format!("{name}.json"));
            // Only the frames measured are tokenized.
            let limit = Some(crate::vlm::train::VAL_FRAMES);
            let (_, held) = split_examples(&vfile, limit, &tokenizer, &cfg, a.ego_state)?;
            super::warn_all(&held.prompt_issues);
            Some(held)
        }
        None => None,
    };
    let tc = TrainConfig {
        steps: a.steps,
        batch: a.batch,
        tokens: a.tokens,
        lr: a.lr,
        seed: a.seed,
        engine: a.engine,
        behavior_weight: a.behavior_weight,
        warmup: TrainConfig::default().warmup.min(a.steps / 10),
        ..TrainConfig::default()
    };
    anyhow::ensure!(
        a.behavior_weight.is_finite() && a.behavior_weight >= 0.0,
        "--behavior-weight {} is not a finite non-negative number",
        a.behavior_weight
    );
    let net = VlmNet::new(cfg, tc.seed)?;
    super::warn_all(&set.prompt_issues);
    println!(
        "{} parameters; {} QAs of {frames} frames ({} sequences longer than the context left out)",
        net.parameter_count(),
        set.examples.len(),
        set.too_long
    );
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(tc.steps as u64);
        b.set_style(indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} steps {elapsed_precise} (eta {eta}) {msg}",
        )?);
        b
    };
    let started = std::time::Instant::now();
    let mut validation = held_out
        .as_ref()
        .map(|v| Validation::new(v, &tc, cfg.image_size));
    let mut last_val = None;
    let curve = train(&net, &set, validation.as_mut(), &tc, |step, loss, val| {
        last_val = val.or(last_val);
        bar.set_position(step as u64);
        let held = last_val.map_or(String::new(), |v| format!(", held-out {v:.3}"));
        bar.set_message(format!("loss {loss:.3}{held}"));
        if bar.is_hidden() {
            if let Some(v) = val {
                println!("step {step}: held-out loss {v:.4}");
            }
        }
    })?;
    bar.finish_and_clear();
    let seconds = started.elapsed().as_secs_f64();
    let record = serde_json::json!({
        "data": file.display().to_string(),
        "config": tc,
        "ego_state": a.ego_state,
        "curve": curve,
        "seconds": seconds,
    });
    save(&a.out, &net, &tokenizer, &record)?;
    println!(
        "{} steps in {seconds:.0} s, final loss {:.4}; wrote {}",
        tc.steps,
        curve.last().map_or(f64::NAN, |p| p.loss),
        a.out.display()
    );
    Ok(())
}

/// Reads a split and tokenizes the QAs of its key frames (the first `limit` of them when
/// given): the frame count and the examples.
fn split_examples(
    file: &Path,
    limit: Option<usize>,
    tokenizer: &DriveTokenizer,
    cfg: &VlmConfig,
    ego_state: bool,
) -> Result<(usize, Examples)> {
    let data = crate::dataset::read_dataset(file)?;
    let frames = select::frames(&data, &Selection::All)
        .with_context(|| format!("{}: key frames", file.display()))?;
    let frames = &frames[..frames.len().min(limit.unwrap_or(usize::MAX))];
    let images = ImageResolver {
        root: data_folder(file),
        prefixes: Vec::new(),
    };
    Ok((
        frames.len(),
        examples(frames, tokenizer, cfg, &images, ego_state)?,
    ))
}
