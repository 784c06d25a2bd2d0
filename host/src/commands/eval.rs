//! `drivelm eval --pred output.json --gt test_eval.json`: the DriveLM challenge
//! evaluation and the paper's metrics.

use crate::eval::challenge;
use crate::eval::judge::{ChatClient, Judge, JudgeCache, JudgeConfig};
use crate::eval::official;
use crate::eval::paper;
use crate::eval::report::{self, EvalReport, PaperMetrics};
use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use std::time::Duration;

/// Which judge scores the ChatGPT parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum JudgeKind {
    /// No live judge: scores come from `--judge-cache` only; parts without them are
    /// reported as not computed.
    None,
    /// An OpenAI-compatible chat-completions server.
    Openai,
}

/// Scores predictions against a challenge evaluation file.
#[derive(Debug, clap::Args)]
pub struct EvalArgs {
    /// Predictions: a JSON list of {id, question, gt_answer, answer}.
    #[arg(long)]
    pub pred: PathBuf,
    /// Ground truth: the challenge's evaluation file (test_eval.json, QAs with `tag`).
    #[arg(long)]
    pub gt: PathBuf,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Also write the JSON report to this file (atomically).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Add breakdowns by stage and question type, and every QA's figures.
    #[arg(long)]
    pub per_question: bool,
    /// The judge of the ChatGPT score.
    #[arg(long, value_enum, default_value_t = JudgeKind::None)]
    pub judge: JudgeKind,
    /// Judge cache folder (replies keyed by model and prompt; a rerun costs nothing).
    #[arg(long)]
    pub judge_cache: Option<PathBuf>,
    /// Base URL of the OpenAI-compatible API.
    #[arg(long, default_value = "https://api.openai.com/v1")]
    pub judge_url: String,
    /// Judge model (the official script uses gpt-3.5-turbo).
    #[arg(long, default_value = "gpt-3.5-turbo")]
    pub judge_model: String,
    /// Environment variable holding the API key (may be unset for local servers).
    #[arg(long, default_value = "OPENAI_API_KEY")]
    pub judge_key_env: String,
    /// Sampling temperature of the judge.
    #[arg(long, default_value_t = 0.6)]
    pub judge_temperature: f64,
    /// Requests in flight at once.
    #[arg(long, default_value_t = 8)]
    pub judge_concurrency: usize,
    /// Timeout of one request, seconds.
    #[arg(long, default_value_t = 60.0)]
    pub judge_timeout: f64,
    /// Retries of a failed request (with exponential backoff).
    #[arg(long, default_value_t = 4)]
    pub judge_retries: u32,
    /// Completeness: a QA passes when its score (0..100) reaches this.
    #[arg(long, default_value_t = 50.0)]
    pub completeness_threshold: f64,
    /// METEOR 1.5 jar (the one in the pycocoevalcap wheel, with its `data` folder beside
    /// it) to compute METEOR over the scored language answers; needs `java`.
    #[arg(long)]
    pub meteor_jar: Option<PathBuf>,
    /// Motion predictions in the trajectory-file format of `drivelm analyze`, for ADE, FDE
    /// and collision rates.
    #[arg(long)]
    pub motion: Option<PathBuf>,
}

impl EvalArgs {
    /// The arguments of `drivelm eval --pred PRED --gt GT` with every other option at its
    /// command-line default (no judge).
    pub fn files(pred: PathBuf, gt: PathBuf) -> EvalArgs {
        // Parsed through clap, so the defaults are the command's own and stay in one place.
        #[derive(clap::Parser)]
        struct Wrapper {
            #[command(flatten)]
            args: EvalArgs,
        }
        let argv = [
            "eval".into(),
            "--pred".into(),
            pred.into_os_string(),
            "--gt".into(),
            gt.into_os_string(),
        ];
        match <Wrapper as clap::Parser>::try_parse_from(argv) {
            Ok(w) => w.args,
            // Two paths always parse; reaching this is a bug in the argument definitions.
            Err(e) => unreachable!("eval arguments: {e}"),
        }
    }
}

fn build_judge(args: &EvalArgs) -> Result<Judge> {
    let cache = args.judge_cache.as_ref().map(JudgeCache::new);
    let client = match args.judge {
        JudgeKind::None => None,
        JudgeKind::Openai => {
            if !(args.judge_timeout > 0.0 && args.judge_timeout.is_finite()) {
                bail!("--judge-timeout must be a positive number of seconds");
            }
            let mut cfg = JudgeConfig::official(&args.judge_url, &args.judge_model);
            cfg.api_key = std::env::var(&args.judge_key_env)
                .ok()
                .filter(|k| !k.is_empty());
            cfg.temperature = args.judge_temperature;
            cfg.concurrency = args.judge_concurrency.max(1);
            cfg.timeout = Duration::from_secs_f64(args.judge_timeout);
            cfg.retries = args.judge_retries;
            Some(ChatClient::new(cfg))
        }
    };
    Ok(Judge {
        model: args.judge_model.clone(),
        cache,
        client,
    })
}

/// Computes the report.
pub fn evaluate(args: &EvalArgs) -> Result<EvalReport> {
    rayon::scope(|_| evaluate_in_pool(args))
}

fn evaluate_in_pool(args: &EvalArgs) -> Result<EvalReport> {
    let judge = build_judge(args)?;
    // Ready (validate) the tokenizer tables while the files are read and parsed.
    rayon::spawn(crate::eval::ptb::prepare);
    let (gt_bytes, pred_bytes) = rayon::join(
        || crate::json::map_file(&args.gt),
        || crate::json::map_file(&args.pred),
    );
    let (gt_bytes, pred_bytes) = (gt_bytes?, pred_bytes?);
    // The ground truth takes longer to parse: the predictions' side indexes them by id
    // meanwhile. Errors are reported in the same order either way (ground truth first).
    let (gt, preds_and_index) = rayon::join(
        || crate::json::from_slice_borrowed::<crate::dataset::EvalData<'_>>(&args.gt, &gt_bytes),
        || {
            crate::json::from_slice_borrowed::<Vec<crate::dataset::PredictedAnswer<'_>>>(
                &args.pred,
                &pred_bytes,
            )
            .map(|p| {
                let index = official::index_by_id(&args.pred, &p);
                (p, index)
            })
        },
    );
    let gt = gt?;
    let (preds, index) = preds_and_index?;
    let index = index?;
    let items = official::select(&args.pred, &preds, &index, &args.gt, &gt)?;
    // The paper's behaviour accuracy needs only the items: computed beside the challenge.
    let (challenge, behavior) = rayon::join(
        || challenge::compute(&items, &judge),
        || paper::behavior(&items),
    );
    let challenge = challenge?;
    let mut not_computed = Vec::new();
    let meteor = match (&args.meteor_jar, &challenge.language_captions) {
        (None, _) => {
            not_computed.push("METEOR: no --meteor-jar given".to_string());
            None
        }
        (Some(_), None) => {
            not_computed.push("METEOR: no scored language answers".to_string());
            None
        }
        (Some(jar), Some(caps)) => {
            let hyps: Vec<&str> = caps.iter().map(|c| c.tokens.as_str()).collect();
            let refs: Vec<&str> = caps.iter().map(|c| c.reference_tokens.as_str()).collect();
            Some(crate::eval::meteor::meteor(jar, &hyps, &refs)?.0)
        }
    };
    not_computed
        .push("SPICE: not computed by this version (it needs Stanford CoreNLP 3.6.0)".to_string());
    let motion = match &args.motion {
        None => {
            not_computed
                .push("ADE / FDE / collision: no --motion trajectory file given".to_string());
            None
        }
        Some(path) => {
            let input: crate::trajectory_file::TrajectoryFile = crate::json::read(path)?;
            let r = crate::analyze::analyze(&input, drivelm_core::metrics::Averaging::Uniad)
                .with_context(|| path.display().to_string())?;
            Some(r.summary)
        }
    };
    let paper = PaperMetrics {
        behavior,
        completeness: paper::completeness(&items, &challenge.per_item, args.completeness_threshold),
        meteor,
        motion,
        not_computed,
    };
    let per_question = args
        .per_question
        .then(|| report::per_question(&items, &challenge.per_item));
    Ok(EvalReport {
        predictions: args.pred.display().to_string(),
        ground_truth: args.gt.display().to_string(),
        judge: match args.judge {
            JudgeKind::None => match &args.judge_cache {
                Some(c) => format!(
                    "none (cache {} for model {})",
                    c.display(),
                    args.judge_model
                ),
                None => "none".to_string(),
            },
            JudgeKind::Openai => format!("{} at {}", args.judge_model, args.judge_url),
        },
        challenge,
        paper,
        per_question,
    })
}

/// Runs `drivelm eval`.
pub fn run(args: &EvalArgs) -> Result<()> {
    let report = evaluate(args)?;
    if let Some(out) = &args.out {
        crate::atomic::write_json_atomic(out, &report)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report::render_text(&report));
    }
    Ok(())
}
