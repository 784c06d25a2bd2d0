//! `drivelm generate --split train|val|ped --scenes N --seed S --out DIR`.

use crate::gvqa_gen::generate::generate_with;
use crate::gvqa_gen::sensor::Sensor;
use crate::gvqa_gen::splits::Split;
use anyhow::Result;
use std::path::PathBuf;

/// Generates a DriveLM data split from routes driven by the expert in the built-in
/// simulator: `DIR/<split>.json` (DriveLM-nuScenes v1.1 with a motion extension per key
/// frame), `DIR/<split>/...png` (bird's-eye images) and `DIR/<split>.stats.json`.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Which split (their scene seeds never overlap).
    #[arg(long, value_enum)]
    pub split: Split,
    /// Number of scenes (one route each).
    #[arg(long)]
    pub scenes: u64,
    /// Seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The bird's-eye camera setup: `default` (every training split) or `zero-shot` (a
    /// coarser ground resolution, the ego further up the picture, another map palette: the
    /// unseen setup of the zero-shot test). The same seed gives the same drives in both.
    #[arg(long, default_value = "default", value_parser = sensor)]
    pub sensor: Sensor,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `drivelm generate`.
pub fn run(args: &GenerateArgs) -> Result<()> {
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(args.scenes)
    };
    bar.set_style(indicatif::ProgressStyle::with_template(
        "{bar:40} {pos}/{len} scenes {elapsed_precise} (eta {eta})",
    )?);
    let stats = generate_with(
        args.split,
        args.sensor,
        args.scenes,
        args.seed,
        &args.out,
        |n| bar.inc(n),
    )?;
    bar.finish_and_clear();
    print!("{}", stats.render());
    println!(
        "wrote {}",
        args.out
            .join(format!("{}.json", args.split.name()))
            .display()
    );
    Ok(())
}

/// A `--sensor` name.
fn sensor(name: &str) -> Result<Sensor, String> {
    Sensor::by_name(name).ok_or_else(|| {
        let names: Vec<&str> = Sensor::ALL.iter().map(|s| s.name).collect();
        format!("unknown sensor `{name}` (one of: {})", names.join(", "))
    })
}
