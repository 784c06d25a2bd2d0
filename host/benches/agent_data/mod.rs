//! The generated train and val splits the agent benchmarks share (cached in
//! `target/bench-agent`, made on the first run): about 800 val key frames, 45,000 QAs.

use drivelm::gvqa_gen::generate::generate;
use drivelm::gvqa_gen::splits::Split;
use std::path::{Path, PathBuf};

/// Scenes of each split.
const TRAIN_SCENES: u64 = 4;
const VAL_SCENES: u64 = 4;
/// Seed of the generated data.
pub const SEED: u64 = 99;

/// The folder holding `train.json` and `val.json`, generated where missing.
pub fn data_dir(root: &Path) -> PathBuf {
    let dir = root.join("target/bench-agent");
    for (split, scenes) in [(Split::Train, TRAIN_SCENES), (Split::Val, VAL_SCENES)] {
        if !dir.join(format!("{}.json", split.name())).exists() {
            generate(split, scenes, SEED, &dir, |_| {}).expect("generate");
        }
    }
    dir
}
