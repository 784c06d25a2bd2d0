//! The agent runner's own overhead beside its backend, in one run: generated train and val
//! splits (generated afresh into `target/bench-agent`), the prior fitted on train, then the runner over
//! every val key frame in each context mode, several rounds. Prints, per mode, the median
//! round's wall time split into backend calls, the motion stage (the onboard planner:
//! Q4_0 container, guard on) and the runner's own work (graphs, prompts, reading the
//! behaviours and building the planner's requests, records), and the share of the runner's
//! own work in the whole.
//!
//! Each mode runs under both schedules of the runner, side by side ([`Pipeline`]): `frames`
//! (each frame through every phase, the one the prior gets) and `chunk` (phase by phase
//! across a chunk). Frame by frame, the times are each frame's summed over the frames, which
//! the threads answer side by side; `wall` is the round's wall time.
//!
//! `cargo bench -p drivelm --bench agent_speed` (env `ROUNDS`, default 7; `THREADS` to size
//! the rayon pool, default all cores; `MODES` a comma-separated list of context modes,
//! default all; `PIPELINES` a list of `frames` and `chunk`, default both).

mod agent_data;

use agent_data::data_dir;
use drivelm::agent::backend::prior::{fit, Prior};
use drivelm::agent::frame::AgentFrame;
use drivelm::agent::motion::MotionStage;
use drivelm::agent::prompt::ContextMode;
use drivelm::agent::run::{ChunkTiming, ImageResolver, Pipeline, RunOptions, Runner};
use drivelm::agent::select::{self, Selection};
use std::path::PathBuf;

/// Frames per chunk, as `drivelm agent` answers them.
const CHUNK: usize = drivelm::commands::agent::DEFAULT_CHUNK;

fn round(runner: &Runner<'_>, frames: &[AgentFrame]) -> ChunkTiming {
    let refs: Vec<&AgentFrame> = frames.iter().collect();
    let mut t = ChunkTiming::default();
    for chunk in refs.chunks(CHUNK) {
        let (records, ct) = runner.run_chunk(chunk);
        std::hint::black_box(records);
        t.add(&ct);
    }
    t
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let rounds: usize = std::env::var("ROUNDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    if let Some(n) = std::env::var("THREADS").ok().and_then(|s| s.parse().ok()) {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .expect("rayon pool");
    }
    let dir = data_dir(&root);
    let train = drivelm::dataset::read_dataset(&dir.join("train.json")).expect("train");
    let prior = Prior::new(fit(&train, "train.json").expect("fit")).expect("prior");
    let val = drivelm::dataset::read_dataset(&dir.join("val.json")).expect("val");
    let frames = select::frames(&val, &Selection::All).expect("frames");
    let qas: usize = frames.iter().map(|f| f.qas.len()).sum();
    let container = std::fs::read(root.join("models/motion-q4_0.dlmc")).expect("container");
    let mut pack = Vec::new();
    let stage = MotionStage::new(&container, &mut pack).expect("model");
    println!(
        "{} val key frames, {qas} QAs, chunks of {CHUNK}, {} threads, median of {rounds} rounds",
        frames.len(),
        rayon::current_num_threads()
    );
    println!(
        "{:<13} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>11}",
        "mode",
        "wall ms",
        "total ms",
        "backend",
        "motion",
        "runner",
        "graphs",
        "prompts",
        "reading",
        "records",
        "runner %",
        "runner/QA"
    );
    let modes = std::env::var("MODES").unwrap_or_default();
    let chosen = |m: ContextMode| modes.is_empty() || modes.split(',').any(|n| n == m.name());
    let pipelines = std::env::var("PIPELINES").unwrap_or_default();
    let schedules = [("frames", Pipeline::Frames), ("chunk", Pipeline::Chunk)];
    let scheduled = |name: &str| pipelines.is_empty() || pipelines.split(',').any(|n| n == name);
    for mode in ContextMode::ALL.into_iter().filter(|&m| chosen(m)) {
        for (name, pipeline) in schedules.into_iter().filter(|(n, _)| scheduled(n)) {
            let mut options = RunOptions::new(
                mode,
                ImageResolver {
                    root: dir.clone(),
                    prefixes: Vec::new(),
                },
            );
            options.pipeline = pipeline;
            let runner = Runner::new(&prior, Some(&stage), options);
            round(&runner, &frames);
            let mut all: Vec<ChunkTiming> = (0..rounds).map(|_| round(&runner, &frames)).collect();
            all.sort_by(|a, b| a.total.total_cmp(&b.total));
            print_row(&format!("{}/{name}", mode.name()), &all[all.len() / 2], qas);
        }
    }
}

/// One row of the table: a median round's times, and the runner's share of the work.
fn print_row(label: &str, t: &ChunkTiming, qas: usize) {
    let ms = |s: f64| 1e3 * s;
    println!(
        "{:<13} {:>8.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>7.2}% {:>8.0} ns",
        label,
        ms(t.wall),
        ms(t.total),
        ms(t.backend),
        ms(t.motion),
        ms(t.overhead()),
        ms(t.prepare),
        ms(t.prompts),
        ms(t.reading),
        ms(t.records),
        100.0 * t.overhead() / t.total,
        1e9 * t.overhead() / qas as f64
    );
}
