//! `drivelm fit-prior --data DIR [--split train] --out FILE`: fits the `prior` backend.

use super::backend::DataArgs;
use crate::agent::backend::prior;
use anyhow::Result;
use std::path::PathBuf;

/// Fits the prior baseline (the most frequent answer of each question template) on a
/// train split.
#[derive(Debug, clap::Args)]
pub struct FitPriorArgs {
    /// The training data (`--split` defaults to `train`).
    #[command(flatten)]
    pub data: DataArgs,
    /// Where to write the prior (JSON, atomically).
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `drivelm fit-prior`.
pub fn run(a: &FitPriorArgs) -> Result<()> {
    let file = a.data.file("train")?;
    let data = crate::dataset::read_dataset(&file)?;
    let fitted = prior::fit(&data, &file.display().to_string())?;
    crate::atomic::write_json_atomic(&a.out, &fitted)?;
    super::warn_all(&fitted.fitted_on.unordered);
    println!(
        "{}: {} question templates, {} object descriptions, from {} QAs of {} frames",
        a.out.display(),
        fitted.templates.len(),
        fitted.descriptions.len(),
        fitted.fitted_on.qas,
        fitted.fitted_on.frames
    );
    Ok(())
}
