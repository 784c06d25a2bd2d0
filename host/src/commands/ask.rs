//! `drivelm ask --backend prior --prior FILE "PROMPT" [--image FILE]`: one question to any
//! backend, the answer on stdout (what a server or a run would get for the same bytes).

use super::backend::BackendArgs;
use crate::agent::backend::{Image, Query};
use crate::agent::prompt;
use anyhow::{Context, Result};
use std::path::PathBuf;
use std::sync::Arc;

/// Asks one question (a prompt, context included if any) and prints the answer.
#[derive(Debug, clap::Args)]
pub struct AskArgs {
    /// The backend.
    #[command(flatten)]
    pub backend: BackendArgs,
    /// The prompt (see `drivelm::agent::prompt` for the context format).
    pub prompt: String,
    /// Images sent with it, as `CAMERA=FILE` or `FILE` (repeatable).
    #[arg(long = "image")]
    pub images: Vec<String>,
    /// The ground-truth answer (only the oracle reads it).
    #[arg(long)]
    pub truth: Option<String>,
    /// System message for chat backends.
    #[arg(long)]
    pub system: Option<String>,
}

/// Runs `drivelm ask`.
pub fn run(a: &AskArgs) -> Result<()> {
    let backend = a.backend.build()?;
    let mut images = Vec::new();
    for (i, spec) in a.images.iter().enumerate() {
        let (camera, file) = match spec.split_once('=') {
            Some((c, f)) => (c.to_string(), PathBuf::from(f)),
            None => (format!("image{}", i + 1), PathBuf::from(spec)),
        };
        let bytes =
            std::fs::read(&file).with_context(|| format!("{}: cannot read", file.display()))?;
        images.push(
            Image::sniff(camera, Arc::from(bytes))
                .map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?,
        );
    }
    // The prompt is read as prompt bytes, as `drivelm serve` reads a request's.
    let (context, question) = prompt::parse(&a.prompt);
    let query = Query {
        id: "ask",
        system: a.system.as_deref(),
        prompt: prompt::Prompt {
            context: &context,
            question,
        },
        images: &images,
        truth: a.truth.as_deref(),
    };
    let reply = backend
        .answer(&[query])
        .pop()
        .context("the backend returned no reply")??;
    println!("{}", reply.text);
    Ok(())
}
