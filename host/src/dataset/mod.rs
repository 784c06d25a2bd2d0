//! DriveLM data files: the DriveLM-nuScenes v1.1 train / val JSON (scenes of key frames
//! with graph QA), the challenge's derived files (`test.json`, `test_eval.json`, whose QAs
//! carry a `tag`), and prediction files (`output.json`).
//!
//! Every struct keeps the fields it does not know in `extra` and writes them back, and the
//! order of scenes, frames and objects is preserved, so reading and rewriting a file loses
//! nothing. [`motion`] is the generator's per-key-frame extension for the motion stage.

mod eval_view;
mod frame;
pub mod motion;
mod predictions;

pub use eval_view::{EvalData, EvalFrame, EvalQa, EvalQaSet, EvalScene, PredictedAnswer};
pub use frame::{ChallengeTag, DriveLmData, KeyFrame, ObjectInfo, Qa, QaSet, Scene, Stage};
pub use predictions::{read_predictions, Prediction};

use crate::json::JsonError;
use std::path::Path;

/// Reads a DriveLM v1.1 (or challenge test / eval) file.
pub fn read_dataset(path: &Path) -> Result<DriveLmData, JsonError> {
    crate::json::read(path)
}

/// Writes a DriveLM file atomically, formatted as the release files are.
pub fn write_dataset(path: &Path, data: &DriveLmData) -> anyhow::Result<()> {
    crate::atomic::write_json_atomic(path, data)
}
