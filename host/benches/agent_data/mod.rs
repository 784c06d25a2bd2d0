//! The generated train and val splits the agent benchmarks share, in
//! `target/bench-agent`: about 800 val key frames, 45,000 QAs. They are generated afresh
//! on every run (about 10 s), so that the figures are always of the current generator's
//! questions; a cache would silently measure an older generator's data.

use drivelm::gvqa_gen::generate::generate;
use drivelm::gvqa_gen::splits::Split;
use std::path::{Path, PathBuf};

/// The `drivelm` command's allocator, so that the benches measure what the command runs.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Scenes of each split.
const TRAIN_SCENES: u64 = 4;
const VAL_SCENES: u64 = 4;
/// Seed of the generated data.
pub const SEED: u64 = 99;

/// The folder holding `train.json` and `val.json`, generated now.
pub fn data_dir(root: &Path) -> PathBuf {
    let dir = root.join("target/bench-agent");
    for (split, scenes) in [(Split::Train, TRAIN_SCENES), (Split::Val, VAL_SCENES)] {
        generate(split, scenes, SEED, &dir, |_| {}).expect("generate");
    }
    dir
}
