//! The `drivelm` command.

use clap::{Parser, Subcommand};
use drivelm::commands;
use std::process::ExitCode;

/// mimalloc: the runner and the backends allocate many small blocks on rayon threads
/// (the `agent_speed` bench runs with the same allocator).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// DriveLM-RS: graph visual question answering for driving, with an onboard motion stage.
#[derive(Debug, Parser)]
#[command(name = "drivelm", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Behaviour sentence, trajectory tokens and collisions of each plan in a trajectory
    /// file, and planning metrics against ground truth where it is given.
    Analyze(commands::analyze::AnalyzeArgs),
    /// The DriveLM challenge evaluation (accuracy, ChatGPT score, BLEU / ROUGE_L / CIDEr,
    /// match, final score) and the paper's metrics.
    Eval(Box<commands::eval::EvalArgs>),
    /// Select and tag the challenge's questions of a DriveLM-nuScenes file (extract_data.py).
    Extract(commands::extract::ExtractArgs),
    /// Turn a challenge file's questions into multiple choice (convert_data.py), seeded.
    Convert(commands::convert::ConvertArgs),
    /// Generate a DriveLM data split (graph QA, bird's-eye images, trajectories) with the
    /// built-in simulator and expert.
    Generate(commands::generate::GenerateArgs),
    /// Drive the expert over seeded routes and report its driving quality.
    SimEval(commands::sim_eval::SimEvalArgs),
    /// Drive seeded routes with the stack (behaviour, motion module, controller) in the
    /// simulator's loop, beside the expert.
    Drive(Box<commands::drive::DriveArgs>),
    /// Train the motion model (trajectory tokens) on a generated data set.
    TrainMotion(commands::train_motion::TrainMotionArgs),
    /// Evaluate the motion stage (float and quantized) against the paper's baselines.
    EvalMotion(commands::eval_motion::EvalMotionArgs),
    /// Answer the GVQA graph of each key frame (P1 -> P2 -> P3 -> B with context), plan the
    /// motion (M) from the answered behaviour, and score the run.
    Agent(Box<commands::agent::AgentArgs>),
    /// The context ablation (none / chain / graph / gt) on val and ped: behaviour accuracy
    /// and motion metrics beside Command Mean and the ground-truth behaviour.
    Ablate(Box<commands::ablate::AblateArgs>),
    /// Answers of one key frame that contradict each other (rule by rule, with examples);
    /// exits non-zero on any.
    CheckData(commands::check_data::CheckDataArgs),
    /// Fit the `prior` backend (the most frequent answer of each question template).
    FitPrior(commands::fit_prior::FitPriorArgs),
    /// Train the local model's BPE vocabulary (a standard `tokenizer.json`) on a train split.
    TrainTokenizer(commands::train_tokenizer::TrainTokenizerArgs),
    /// Train the local vision-language model (teacher forcing on the graph's QAs).
    TrainVlm(Box<commands::train_vlm::TrainVlmArgs>),
    /// Print the token ids of a JSON list of texts under a `tokenizer.json`.
    Tokenize(commands::train_tokenizer::TokenizeArgs),
    /// Write teacher-forcing pairs (prompt with ground-truth context, answer, images) as
    /// JSON lines.
    ExportPairs(Box<commands::export_pairs::ExportPairsArgs>),
    /// Ask one question to a backend and print the answer.
    Ask(Box<commands::ask::AskArgs>),
    /// Serve a backend over an OpenAI-compatible chat-completions API.
    Serve(Box<commands::serve::ServeArgs>),
    /// Write one self-contained HTML page of a run folder: its figures, then per key frame
    /// the images with objects and trajectories, behaviour, motion, the QA graph and table.
    Report(commands::report::ReportArgs),
    /// The main job: generate small splits, answer the GVQA graph with the prior, plan the
    /// motion with the shipped container, score, ablate the context and write a report.
    Demo(commands::demo::DemoArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Agent(args) => commands::agent::run(args),
        Command::Ablate(args) => commands::ablate::run(args),
        Command::FitPrior(args) => commands::fit_prior::run(args),
        Command::CheckData(args) => commands::check_data::run(args),
        Command::Report(args) => commands::report::run(args),
        Command::Analyze(args) => commands::analyze::run(args),
        Command::Eval(args) => commands::eval::run(args),
        Command::Extract(args) => commands::extract::run(args),
        Command::Convert(args) => commands::convert::run(args),
        Command::Generate(args) => commands::generate::run(args),
        Command::SimEval(args) => commands::sim_eval::run(args),
        Command::Drive(args) => commands::drive::run(args),
        Command::TrainMotion(args) => commands::train_motion::run(args),
        Command::EvalMotion(args) => commands::eval_motion::run(args),
        Command::Serve(args) => commands::serve::run(args),
        Command::Ask(args) => commands::ask::run(args),
        Command::TrainTokenizer(args) => commands::train_tokenizer::run(args),
        Command::TrainVlm(args) => commands::train_vlm::run(args),
        Command::Tokenize(args) => commands::train_tokenizer::tokenize(args),
        Command::ExportPairs(args) => commands::export_pairs::run(args),
        Command::Demo(args) => commands::demo::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // `{:#}` prints the whole cause chain on one line; no backtrace for input errors.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
