//! The DriveLM challenge evaluation, reproduced exactly, and the DriveLM paper's metrics.
//!
//! Data in: [`official`] walks the ground truth as `challenge/evaluation.py` does (ids,
//! the graph rule). Metrics: [`coords`] (match F1), [`language`] (the COCO caption
//! evaluator: [`ptb`] tokenisation, [`bleu`], [`rouge`], [`cider`], with numpy's mean in
//! [`npmean`]), [`judge`] (the LLM judge), [`challenge`] (the parts), [`score`] (final
//! score), [`paper`] (behaviour accuracy, completeness), [`meteor`] (through its jar). Out: [`report`].
//! [`convert`] builds the challenge's files from DriveLM-nuScenes data.

pub mod bleu;
pub mod challenge;
pub mod cider;
pub mod convert;
pub mod coords;
pub mod judge;
pub mod language;
pub mod meteor;
pub mod missing;
pub mod ngrams;
pub mod npmean;
pub mod official;
pub mod paper;
pub mod ptb;
pub mod report;
pub mod rouge;
pub mod score;
