//! The local model's training speed: the same steps (the same key frames, modes and
//! sequences, from the same initial weights) with the hand-written gradient pass (`cpu`,
//! the default) and with candle's autograd (`candle`), one after the other in one run, on
//! all cores. Data: a freshly generated train scene (seed 1, the shipped recipe's first
//! training seed) and a tokenizer trained on it. Prints seconds per step, text tokens and
//! padded positions per second, the ratio, and how far the two runs' step losses drift
//! apart (the passes agree to rounding, so the runs should track each other).
//!
//! `cargo bench -p drivelm --bench vlm_train_speed` (env `STEPS`, default 12).

use drivelm::agent::run::ImageResolver;
use drivelm::agent::select::{self, Selection};
use drivelm::gvqa_gen::generate::generate;
use drivelm::gvqa_gen::splits::Split;
use drivelm::vlm::config::VlmConfig;
use drivelm::vlm::net::VlmNet;
use drivelm::vlm::tokenizer::{corpus, DriveTokenizer, TokenizerConfig};
use drivelm::vlm::train::{examples, run_tokens, train, TrainConfig, TrainEngine};
use std::path::PathBuf;
use std::time::Instant;

/// Seed of the bench's train scene.
const SEED: u64 = 1;

fn main() {
    let steps: usize = std::env::var("STEPS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(12);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = root.join("target/bench-vlm-train");
    generate(Split::Train, 1, SEED, &dir, |_| {}).expect("generate");
    let data = drivelm::dataset::read_dataset(&dir.join("train.json")).expect("train.json");
    let frames = select::frames(&data, &Selection::All).expect("frames");
    let (texts, _) = corpus(&frames);
    let tokenizer = DriveTokenizer::train(&texts, TokenizerConfig::default()).expect("tokenizer");
    let cfg = VlmConfig::small(tokenizer.vocab_size());
    let images = ImageResolver {
        root: dir.clone(),
        prefixes: Vec::new(),
    };
    let set = examples(&frames, &tokenizer, &cfg, &images, false).expect("examples");
    let base = TrainConfig {
        steps,
        warmup: (steps / 10).max(1),
        ..TrainConfig::default()
    };
    let (tokens, padded) = run_tokens(&set, &base);
    println!(
        "{steps} steps of at most {} sequences / {} padded positions over {} frames ({} QAs) \
         of a generated train scene (seed {SEED}), {} threads; {tokens} text tokens, \
         {padded} padded positions",
        base.batch,
        base.tokens,
        frames.len(),
        set.examples.len(),
        rayon::current_num_threads()
    );
    println!(
        "{:<8} {:>10} {:>14} {:>16} {:>12}",
        "engine", "s / step", "tokens / s", "padded pos / s", "last loss"
    );
    let mut runs = Vec::new();
    for engine in [TrainEngine::Candle, TrainEngine::Cpu] {
        let net = VlmNet::new(cfg, base.seed).expect("net");
        let tc = TrainConfig { engine, ..base };
        let mut losses = Vec::with_capacity(steps);
        let started = Instant::now();
        train(&net, &set, None, &tc, |_, l, _| losses.push(l)).expect("train");
        let s = started.elapsed().as_secs_f64();
        println!(
            "{:<8} {:>10.3} {:>14.0} {:>16.0} {:>12.4}",
            format!("{engine:?}").to_lowercase(),
            s / steps as f64,
            tokens as f64 / s,
            padded as f64 / s,
            losses.last().copied().unwrap_or(f64::NAN)
        );
        runs.push((s, losses));
    }
    let drift = runs[0]
        .1
        .iter()
        .zip(&runs[1].1)
        .map(|(a, b)| (a - b).abs())
        .fold(0f64, f64::max);
    println!(
        "cpu is {:.2}x candle's speed; largest step-loss difference between the runs {drift:.2e}",
        runs[0].0 / runs[1].0
    );
}
