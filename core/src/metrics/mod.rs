//! Metrics out: planning quality of predicted trajectories (UniAD style).

mod planning;

pub use planning::{PlanningAccumulator, PlanningFrame, PlanningReport, REPORT_SECONDS};
