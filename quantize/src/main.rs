//! `drivelm-quantize`: quantize weights to GGUF or the device container, or inspect a file.

use anyhow::{anyhow, Context, Result};
use clap::{Parser, Subcommand};
use drivelm_core::container::ParamValue;
use drivelm_quantize::source::{params_from_json, tokenizer_from_json};
use drivelm_quantize::{inspect, quantize_all, read_source, report, sink, OutputFormat, Policy};
use std::path::PathBuf;
use std::process::ExitCode;

/// Quantize model weights (safetensors f32/f16/bf16 or GGUF) to Q4_0 / Q8_0 / F16 / F32 and
/// write GGUF (`.gguf`) or the DriveLM-RS device container (`.dlmc`).
#[derive(Debug, Parser)]
#[command(
    name = "drivelm-quantize",
    version,
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    quantize: QuantizeArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the header of a container or a GGUF file.
    Inspect {
        /// The file.
        file: PathBuf,
    },
}

#[derive(Debug, clap::Args)]
struct QuantizeArgs {
    /// Input weights (.safetensors or .gguf).
    input: Option<PathBuf>,
    /// Output file: `.gguf` or `.dlmc`.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Type of every matrix whose last dimension is a multiple of 32.
    #[arg(long, default_value = "q8_0")]
    dtype: String,
    /// Per-tensor rule PATTERN=DTYPE (glob over names; first match wins), e.g.
    /// `--rule '*embed*=f16'`. Repeatable.
    #[arg(long = "rule")]
    rules: Vec<String>,
    /// Trajectory tokenizer JSON (overrides the input's `drivelm.tokenizer`).
    #[arg(long)]
    tokenizer: Option<PathBuf>,
    /// Hyper-parameters JSON object (overrides the input's `drivelm.params`).
    #[arg(long)]
    params: Option<PathBuf>,
    /// No progress bar and no table.
    #[arg(long, short)]
    quiet: bool,
}

fn run_quantize(a: &QuantizeArgs) -> Result<()> {
    let input = a
        .input
        .as_ref()
        .ok_or_else(|| anyhow!("give an INPUT file (or `inspect FILE`)"))?;
    let output = a
        .output
        .as_ref()
        .ok_or_else(|| anyhow!("give an output file with -o OUTPUT.gguf|.dlmc"))?;
    let format = OutputFormat::of(output)?;
    let mut policy = Policy::from_name(&a.dtype).context("--dtype")?;
    for r in &a.rules {
        policy = policy.with_rule(r).context("--rule")?;
    }
    let source = read_source(input)?;
    let tokenizer = match &a.tokenizer {
        Some(p) => Some(tokenizer_from_json(
            p,
            &std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?,
        )?),
        None => source.tokenizer,
    };
    let params: Vec<(String, ParamValue)> = match &a.params {
        Some(p) => params_from_json(
            p,
            &std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?,
        )?,
        None => source.params.clone(),
    };
    let total_values: usize = source.tensors.iter().map(|t| t.values.len()).sum();
    let bar = if a.quiet || total_values < 1 << 20 {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(source.tensors.len() as u64)
    };
    let tensors = quantize_all(&source, &policy, |_| bar.inc(1))
        .with_context(|| input.display().to_string())?;
    bar.finish_and_clear();
    match format {
        OutputFormat::Container => {
            let tok = tokenizer.ok_or_else(|| {
                anyhow!(
                    "{}: a container stores the trajectory tokenizer: the input has no `drivelm.tokenizer`; pass --tokenizer FILE.json",
                    input.display()
                )
            })?;
            sink::write_container_file(output, &tensors, &params, &tok)?;
        }
        OutputFormat::Gguf => {
            sink::write_gguf_file(
                output,
                &tensors,
                &params,
                tokenizer.as_ref(),
                &source.gguf_metadata,
            )?;
        }
    }
    if !a.quiet {
        let input_bytes = std::fs::metadata(input)
            .map(|m| m.len() as usize)
            .unwrap_or(0);
        print!("{}", report::table(&tensors, input_bytes));
        println!("wrote {}", output.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Inspect { file }) => inspect::inspect(file).map(|s| print!("{s}")),
        None => run_quantize(&cli.quantize),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
