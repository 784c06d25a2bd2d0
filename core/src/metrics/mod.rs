//! Metrics out: planning quality of predicted trajectories (UniAD style).

mod planning;

pub use planning::{Averaging, PlanningAccumulator, PlanningFrame, PlanningReport, REPORT_SECONDS};
