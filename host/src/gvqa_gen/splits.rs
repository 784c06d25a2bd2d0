//! The three splits and their disjoint seed spaces.

use crate::sim::seeds::SeedSpace;

/// A generated split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training data: no pedestrians.
    Train,
    /// Validation data: no pedestrians, scenes disjoint from train.
    Val,
    /// Generalisation split (DriveLM-CARLA-ped analogue): only frames where a pedestrian
    /// crosses the ego's path and the expert stops.
    Ped,
}

impl Split {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Ped => "ped",
        }
    }
    /// Its seed space.
    pub fn space(self) -> SeedSpace {
        match self {
            Split::Train => SeedSpace::Train,
            Split::Val => SeedSpace::Val,
            Split::Ped => SeedSpace::Ped,
        }
    }
    /// Whether its scenes have crossing pedestrians.
    pub fn pedestrians(self) -> bool {
        self == Split::Ped
    }
}
