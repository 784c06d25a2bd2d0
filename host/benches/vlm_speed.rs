//! The local model's answering speed on one core: a freshly generated val split (one
//! scene, seed 77), the model of `VLM=FILE` (a `drivelm train-vlm` checkpoint; the bench
//! fails without one, as an untrained model's answers run to the length limit and say
//! nothing about a trained one's), answering per key frame in `graph` mode (a) the
//! challenge question subset and (b) the frame's whole graph, with the candle-free pass that
//! answers and, side by side on the same frames, the candle net it replaced. Prints seconds
//! per frame (median and worst), tokens per second, prompt and generated, and the ratio.
//!
//! `VLM=model.safetensors cargo bench -p drivelm --bench vlm_speed` (env `FRAMES`, default 8).

use drivelm::agent::backend::local::LocalBackend;
use drivelm::agent::frame::AgentFrame;
use drivelm::agent::prompt::ContextMode;
use drivelm::agent::run::{ImageResolver, RunOptions, Runner};
use drivelm::agent::select::{self, Selection};
use drivelm::gvqa_gen::generate::generate;
use drivelm::gvqa_gen::splits::Split;
use drivelm::vlm::infer::Engine;
use std::path::PathBuf;
use std::time::Instant;

/// Seed of the bench's val scene (never a training seed of the shipped model's recipe).
const SEED: u64 = 77;

struct Figures {
    seconds: Vec<f64>,
    prompt_tokens: u64,
    completion_tokens: u64,
    errors: usize,
    answers: Vec<Option<String>>,
}

fn measure(runner: &Runner<'_>, frames: &[AgentFrame]) -> Figures {
    let mut f = Figures {
        seconds: Vec::new(),
        prompt_tokens: 0,
        completion_tokens: 0,
        errors: 0,
        answers: Vec::new(),
    };
    for frame in frames {
        let started = Instant::now();
        let (records, _) = runner.run_chunk(&[frame]);
        f.seconds.push(started.elapsed().as_secs_f64());
        for qa in records.iter().flat_map(|r| &r.qas) {
            f.prompt_tokens += qa.prompt_tokens;
            f.completion_tokens += qa.completion_tokens;
            f.errors += usize::from(qa.error.is_some());
            f.answers.push(qa.answer.clone());
        }
    }
    f.seconds.sort_by(f64::total_cmp);
    f
}

fn main() {
    let model = std::env::var("VLM").map(PathBuf::from).unwrap_or_else(|_| {
        panic!("set VLM=FILE to a `drivelm train-vlm` checkpoint (see docs/vlm.md)")
    });
    let frames_wanted: usize = std::env::var("FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(8);
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .expect("rayon pool");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let dir = root.join("target/bench-vlm");
    generate(Split::Val, 1, SEED, &dir, |_| {}).expect("generate");
    let data = drivelm::dataset::read_dataset(&dir.join("val.json")).expect("val");
    println!(
        "{}: one core, graph mode, {frames_wanted} key frames of a generated val scene (seed {SEED})",
        model.display()
    );
    println!(
        "{:<10} {:<7} {:>6} {:>10} {:>10} {:>12} {:>12} {:>7} {:>9} {:>18}",
        "questions",
        "engine",
        "QAs",
        "median s",
        "worst s",
        "prompt tok/s",
        "answer tok/s",
        "errors",
        "speed-up",
        "answers != candle"
    );
    for (name, selection) in [
        ("challenge", Selection::Challenge { seed: 0 }),
        ("all", Selection::All),
    ] {
        let mut frames = select::frames(&data, &selection).expect("frames");
        frames.truncate(frames_wanted);
        let qas: usize = frames.iter().map(|f| f.qas.len()).sum();
        let mut candle: Option<(f64, Vec<Option<String>>)> = None;
        // The reference first, so the ratio can be printed on the answering pass's row.
        for engine in Engine::ALL {
            let backend = LocalBackend::read(&model)
                .expect("model")
                .with_engine(engine)
                .expect("engine");
            let runner = Runner::new(
                &backend,
                None,
                RunOptions::new(
                    ContextMode::Graph,
                    ImageResolver {
                        root: dir.clone(),
                        prefixes: Vec::new(),
                    },
                ),
            );
            let f = measure(&runner, &frames);
            let total: f64 = f.seconds.iter().sum();
            // Greedy answers may differ where two tokens' logits tie within rounding.
            let (ratio, differ) = match &candle {
                Some((c, answers)) => (
                    format!("{:.1}x", c / total),
                    answers
                        .iter()
                        .zip(&f.answers)
                        .filter(|(a, b)| a != b)
                        .count()
                        .to_string(),
                ),
                None => ("-".to_string(), "-".to_string()),
            };
            candle.get_or_insert((total, f.answers.clone()));
            println!(
                "{:<10} {:<7} {:>6} {:>10.3} {:>10.3} {:>12.0} {:>12.0} {:>7} {:>9} {:>18}",
                name,
                engine.name(),
                qas / frames.len().max(1),
                f.seconds[f.seconds.len() / 2],
                f.seconds.last().copied().unwrap_or(0.0),
                f.prompt_tokens as f64 / total,
                f.completion_tokens as f64 / total,
                f.errors,
                ratio,
                differ
            );
        }
    }
}
