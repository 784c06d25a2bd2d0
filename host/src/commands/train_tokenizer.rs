//! `drivelm train-tokenizer --data DIR [--split train] --out tokenizer.json [--vocab N]`
//! and `drivelm tokenize --tokenizer FILE --texts FILE.json`.

use super::backend::DataArgs;
use crate::agent::select::{self, Selection};
use crate::vlm::tokenizer::{corpus, DriveTokenizer, TokenizerConfig, DEFAULT_VOCAB};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// Trains the local model's BPE vocabulary on a train split's questions, answers and
/// teacher-forcing prompts, and writes a standard `tokenizer.json`.
#[derive(Debug, clap::Args)]
pub struct TrainTokenizerArgs {
    /// The training data (`--split` defaults to `train`).
    #[command(flatten)]
    pub data: DataArgs,
    /// Vocabulary size (special tokens and the 256 byte symbols included).
    #[arg(long, default_value_t = DEFAULT_VOCAB)]
    pub vocab: usize,
    /// Where to write `tokenizer.json` (atomically).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `drivelm train-tokenizer`.
pub fn run(a: &TrainTokenizerArgs) -> Result<()> {
    let file = a.data.file("train")?;
    let data = crate::dataset::read_dataset(&file)?;
    let frames = select::frames(&data, &Selection::All)
        .with_context(|| format!("{}: key frames", file.display()))?;
    let (texts, issues) = corpus(&frames);
    super::warn_all(&issues);
    let bytes: usize = texts.iter().map(String::len).sum();
    let config = TokenizerConfig {
        vocab_size: a.vocab,
        ..TokenizerConfig::default()
    };
    let t = DriveTokenizer::train(&texts, config)?;
    t.save(&a.out)?;
    let tokens: usize = texts
        .iter()
        .map(|s| t.encode(s).map(|ids| ids.len()))
        .sum::<Result<usize>>()?;
    println!(
        "{}: {} tokens, trained on {} texts ({bytes} bytes) of {} frames: {:.2} bytes per token",
        a.out.display(),
        t.vocab_size(),
        texts.len(),
        frames.len(),
        bytes as f64 / tokens.max(1) as f64
    );
    Ok(())
}

/// Prints the token ids of texts, as JSON (one list of ids per text).
#[derive(Debug, clap::Args)]
pub struct TokenizeArgs {
    /// A `tokenizer.json`.
    #[arg(long)]
    pub tokenizer: PathBuf,
    /// A JSON file holding a list of strings.
    #[arg(long)]
    pub texts: PathBuf,
}

/// Runs `drivelm tokenize`.
pub fn tokenize(a: &TokenizeArgs) -> Result<()> {
    let t = DriveTokenizer::load(&a.tokenizer)?;
    let raw = std::fs::read(&a.texts).with_context(|| format!("{}", a.texts.display()))?;
    let texts: Vec<String> = serde_json::from_slice(&raw)
        .with_context(|| format!("{}: expected a JSON list of strings", a.texts.display()))?;
    let ids = texts
        .iter()
        .enumerate()
        .map(|(i, s)| {
            t.encode(s)
                .with_context(|| format!("{}[{i}]", a.texts.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    println!("{}", serde_json::to_string(&ids)?);
    Ok(())
}
