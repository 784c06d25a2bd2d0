//! `drivelm agent --data DIR --split val --backend prior --prior FILE --context graph --out
//! RUN_DIR`: answers the GVQA graph of every key frame, plans the motion from the answered
//! behaviour, and scores the run.

use super::backend::{data_folder, BackendArgs, DataArgs};
use crate::agent::frame::AgentFrame;
use crate::agent::job::{Job, Outcome};
use crate::agent::prompt::ContextMode;
use crate::agent::run::{ImageResolver, RunOptions};
use crate::agent::select::{self, Selection};
use crate::agent::summary;
use anyhow::{bail, Context, Result};
use std::path::PathBuf;

/// Frames answered per chunk by default: large enough that a wave of a chunk is a large
/// batch, small enough that an interrupted run loses little.
pub const DEFAULT_CHUNK: usize = 64;

/// The shipped motion container the agent plans with by default.
pub const DEFAULT_CONTAINER: &str = "models/motion-q4_0.dlmc";

/// Options of a run that are not the backend's.
#[derive(Debug, Clone, clap::Args)]
pub struct RunArgs {
    /// Which QAs to answer: `all`, `challenge` (the subset and multiple-choice form of
    /// `drivelm extract` + `drivelm convert --seed S`), or a pattern file (JSON).
    #[arg(long, default_value = "all")]
    pub questions: String,
    /// Seed of the multiple-choice draw for `--questions challenge` (as `convert --seed`).
    #[arg(long, default_value_t = 0)]
    pub convert_seed: u64,
    /// The motion container M plans with.
    #[arg(long, default_value = DEFAULT_CONTAINER)]
    pub container: PathBuf,
    /// Skip the motion stage.
    #[arg(long)]
    pub no_motion: bool,
    /// Folder relative image paths start from (default: the data file's folder).
    #[arg(long)]
    pub image_root: Option<PathBuf>,
    /// Rewrite an image path prefix, `FROM=TO` (repeatable; the first match applies), e.g.
    /// `../nuscenes/samples/=/data/nuscenes/samples/`.
    #[arg(long = "image-prefix", value_parser = parse_prefix)]
    pub image_prefixes: Vec<(String, String)>,
    /// System message for chat backends.
    #[arg(long)]
    pub system: Option<String>,
    /// Frames per chunk.
    #[arg(long, default_value_t = DEFAULT_CHUNK)]
    pub chunk: usize,
    /// Answer only the first N frames.
    #[arg(long)]
    pub limit: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Give every question the ego's speed and acceleration as a first context pair (an
    /// extra input beyond the paper's setting, for a model trained with
    /// `drivelm train-vlm --ego-state`).
    #[arg(long)]
    pub ego_state: bool,
    /// The latest stage the behaviour question's context may hold (the question-wise
    /// ablation: `p1`, `p2` = P1 + P2, `p3` = P1 + P2 + P3); every context parent without it.
    #[arg(long, value_enum)]
    pub behavior_context: Option<crate::agent::prompt::QuestionWise>,
}

fn parse_prefix(s: &str) -> Result<(String, String), String> {
    s.split_once('=')
        .map(|(a, b)| (a.to_string(), b.to_string()))
        .ok_or_else(|| format!("expected FROM=TO, got {s:?}"))
}

/// Answers the GVQA graph of each key frame in stage order with context, plans the motion
/// from the answered behaviour, and scores the run.
#[derive(Debug, clap::Args)]
pub struct AgentArgs {
    /// The data (`--split` defaults to `val`).
    #[command(flatten)]
    pub data: DataArgs,
    /// The backend.
    #[command(flatten)]
    pub backend: BackendArgs,
    /// Which answers each question sees as context.
    #[arg(long, value_enum, default_value_t = ContextMode::Graph)]
    pub context: ContextMode,
    /// Run options.
    #[command(flatten)]
    pub run: RunArgs,
    /// The run folder (an existing run with the same settings is resumed).
    #[arg(long)]
    pub out: PathBuf,
}

/// A data file's frames under a selection.
pub struct Loaded {
    /// The data file.
    pub file: PathBuf,
    /// Its frames with the selected QAs.
    pub frames: Vec<AgentFrame>,
    /// The selection's description.
    pub questions: String,
}

/// The frames of a data file under a selection.
pub fn load_frames(file: &std::path::Path, run: &RunArgs) -> Result<Loaded> {
    let data = crate::dataset::read_dataset(file)?;
    let selection = Selection::parse(&run.questions, run.convert_seed)?;
    let mut frames =
        select::frames(&data, &selection).with_context(|| file.display().to_string())?;
    if let Some(n) = run.limit {
        frames.truncate(n);
    }
    if frames.is_empty() {
        bail!("{}: no key frames", file.display());
    }
    Ok(Loaded {
        file: file.to_path_buf(),
        frames,
        questions: selection.describe(),
    })
}

/// Runs one agent job over loaded frames.
pub fn run_job(
    data: &Loaded,
    backend: &dyn crate::agent::backend::Backend,
    context: ContextMode,
    run: &RunArgs,
    out: PathBuf,
    container: Option<&[u8]>,
) -> Result<Outcome> {
    if run.behavior_context.is_some() && !matches!(context, ContextMode::Graph | ContextMode::Gt) {
        bail!(
            "--behavior-context limits the graph parents of the behaviour question: use it with \
             --context graph or gt (it is {})",
            context.name()
        );
    }
    Job {
        data: data.file.clone(),
        frames: &data.frames,
        questions: data.questions.clone(),
        backend,
        container: container.map(|b| (run.container.clone(), b)),
        options: RunOptions {
            context,
            system: run.system.clone(),
            images: ImageResolver {
                root: run
                    .image_root
                    .clone()
                    .unwrap_or_else(|| data_folder(&data.file)),
                prefixes: run.image_prefixes.clone(),
            },
            ego_state: run.ego_state,
            behavior_context: run.behavior_context,
            pipeline: crate::agent::run::Pipeline::Auto,
        },
        out,
        chunk: run.chunk,
        progress: !run.quiet,
    }
    .run()
}

/// Reads the motion container unless M is skipped.
pub fn read_container(run: &RunArgs) -> Result<Option<Vec<u8>>> {
    if run.no_motion {
        return Ok(None);
    }
    std::fs::read(&run.container).map(Some).with_context(|| {
        format!(
            "{}: cannot read the motion container (run from the repository root, pass \
                 --container, or --no-motion)",
            run.container.display()
        )
    })
}

/// Prints a run's tables and timing.
pub fn print_outcome(o: &Outcome, out: &std::path::Path) {
    print!("{}", summary::render(&o.scores.summary));
    if let Some(c) = &o.scores.challenge {
        print!("{}", crate::eval::report::render_text(c));
    }
    let t = &o.timing;
    if o.answered_now > 0 && t.total > 0.0 {
        // Frame by frame, the work of the threads adds up to more than the wall time.
        println!(
            "answered {} frames in {:.2} s ({:.2} s of work: backend {:.2} s, motion {:.2} s, runner {:.3} s, {:.1} % of the work: graphs {:.3}, prompts {:.3}, reading behaviours {:.3}, records {:.3})",
            o.answered_now,
            t.wall,
            t.total,
            t.backend,
            t.motion,
            t.overhead(),
            100.0 * t.overhead() / t.total,
            t.prepare,
            t.prompts,
            t.reading,
            t.records
        );
    }
    println!("run folder: {}", out.display());
}

/// Runs `drivelm agent`.
pub fn run(a: &AgentArgs) -> Result<()> {
    let file = a.data.file("val")?;
    let loaded = load_frames(&file, &a.run)?;
    let backend = a
        .backend
        .build_for_run(super::backend::EgoPrompts::Flag(a.run.ego_state))?;
    let container = read_container(&a.run)?;
    let outcome = run_job(
        &loaded,
        backend.as_ref(),
        a.context,
        &a.run,
        a.out.clone(),
        container.as_deref(),
    )?;
    print_outcome(&outcome, &a.out);
    Ok(())
}
