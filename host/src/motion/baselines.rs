//! The paper's reference planners: Command Mean (the mean training trajectory of each route
//! command) and constant velocity (straight ahead at the current speed).

use super::sample::MotionSample;
use drivelm_core::motion::RouteCommand;
use drivelm_core::{Trajectory, Vec2, HORIZON, STEP_SECONDS};
use serde::{Deserialize, Serialize};

/// The mean ground-truth future of each route command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommandMeans {
    /// `[left, right, straight, follow]`, 6 waypoints `[x, y]` each.
    pub means: [[[f64; 2]; HORIZON]; 4],
    /// Training frames per command.
    pub counts: [usize; 4],
}

impl CommandMeans {
    /// Averages the futures of `samples` per command (f64 sums, then one division).
    pub fn fit(samples: &[MotionSample]) -> CommandMeans {
        let mut sums = [[[0.0f64; 2]; HORIZON]; 4];
        let mut counts = [0usize; 4];
        for s in samples {
            let c = s.command as usize;
            counts[c] += 1;
            for (acc, p) in sums[c].iter_mut().zip(s.future.points()) {
                acc[0] += f64::from(p.x);
                acc[1] += f64::from(p.y);
            }
        }
        for (c, n) in counts.iter().enumerate() {
            for acc in sums[c].iter_mut() {
                for v in acc.iter_mut() {
                    *v /= (*n).max(1) as f64;
                }
            }
        }
        CommandMeans {
            means: sums,
            counts,
        }
    }

    /// The mean trajectory of a command.
    pub fn plan(&self, command: RouteCommand) -> Trajectory<HORIZON> {
        let m = &self.means[command as usize];
        let pts = std::array::from_fn(|i| Vec2::new(m[i][0] as f32, m[i][1] as f32));
        Trajectory::new(pts)
            .unwrap_or_else(|_| Trajectory::new([Vec2::ZERO; HORIZON]).expect("zero is valid"))
    }
}

/// Straight ahead at the current speed.
pub fn constant_velocity(speed: f32) -> Trajectory<HORIZON> {
    let pts = std::array::from_fn(|i| Vec2::new(0.0, speed * STEP_SECONDS * (i as f32 + 1.0)));
    Trajectory::new(pts)
        .unwrap_or_else(|_| Trajectory::new([Vec2::ZERO; HORIZON]).expect("zero is valid"))
}
