//! The messages of the link. The host opens with [`Message::Hello`], the module answers
//! [`Message::Version`] (a module also sends it unasked when it starts, so a host sees a
//! reset); then each [`Message::Request`] gets a [`Message::Response`] or a
//! [`Message::Error`] with the same sequence number (0 when the request's frame could not
//! be read), and a [`Message::StatusQuery`] gets the module's [`Message::Status`].

use crate::motion::{GuardFlags, MotionPlan, MotionRequest, RawAgent, RequestError, MAX_AGENTS};
use crate::trajectory::HORIZON;
use serde::{Deserialize, Serialize};

/// Everything that travels over the link.
// No heap on the device: a message is one fixed-size value on the stack, the request's
// agent list included, rather than a boxed variant.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// Host to module: the protocol version the host speaks.
    Hello {
        /// The host's [`crate::link::PROTOCOL_VERSION`].
        version: u16,
    },
    /// Module to host: what is running.
    Version(ModuleInfo),
    /// Host to module: plan a trajectory.
    Request(LinkRequest),
    /// Module to host: the plan.
    Response(LinkResponse),
    /// Module to host: a request that could not be planned.
    Error(ErrorReply),
    /// Host to module: report your counters and memory use.
    StatusQuery,
    /// Module to host: the answer to a status query or a configuration.
    Status(ModuleStatus),
    /// Host to module: how to plan from now on (answered with `Status`).
    Configure(ModuleConfig),
}

/// How a module plans, as the host sets it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModuleConfig {
    /// Decode with the behaviour lock (`MotionPlanner::with_behavior_lock`).
    pub behavior_lock: bool,
}

/// What a module has done since it started, and the memory it uses: the size report.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModuleStatus {
    /// Requests received (well-formed frames carrying a request).
    pub requests: u32,
    /// Requests answered with a plan.
    pub planned: u32,
    /// Requests answered with an error (out of range, over budget, model fault).
    pub errors: u32,
    /// Frames that did not decode (CRC, COBS, length, version, tag).
    pub bad_frames: u32,
    /// Plans that took longer than the module's budget (answered with `OverBudget`).
    pub over_budget: u32,
    /// The most a plan has cost, in the unit of [`LinkResponse::cost`].
    pub max_cost: u32,
    /// The module's budget per request, same unit.
    pub budget: u32,
    /// Flash (or image) bytes, 0 where the target cannot tell.
    pub flash: u32,
    /// Static RAM bytes (data + bss), 0 where the target cannot tell.
    pub ram_static: u32,
    /// Deepest stack use so far, bytes, 0 where the target cannot tell.
    pub stack_peak: u32,
    /// Whether plans are decoded with the behaviour lock.
    pub behavior_lock: bool,
}

/// What the module runs, as its answer to a hello.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModuleInfo {
    /// The module's protocol version.
    pub version: u16,
    /// The model: the CRC-32 trailer of its container (the container's last four bytes).
    pub model_id: u32,
    /// The arena's `f32` slots and bytes (what the model needs at most).
    pub arena_f32: u32,
    /// See `arena_f32`.
    pub arena_bytes: u32,
}

/// A traffic light or stop line ahead, when the sender knows it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LightAhead {
    /// [`LIGHT_GREEN`], [`LIGHT_YELLOW`], [`LIGHT_RED`] or [`LIGHT_STOP_SIGN`].
    pub state: u8,
    /// Distance from the ego's front to the stop line, metres.
    pub distance: f32,
}

/// Most states of [`LightAhead::state`].
pub const LIGHT_STATES: u8 = 4;

/// [`LightAhead::state`] of a green light.
pub const LIGHT_GREEN: u8 = 0;

/// [`LightAhead::state`] of a yellow light.
pub const LIGHT_YELLOW: u8 = 1;

/// [`LightAhead::state`] of a red light.
pub const LIGHT_RED: u8 = 2;

/// [`LightAhead::state`] of a stop sign.
pub const LIGHT_STOP_SIGN: u8 = 3;

impl LightAhead {
    /// The distance to stand before, for a stop sign (a sender drops one once the ego has
    /// stood at it). Only stop signs: DriveLM's speed bins average 3 s, so the expert's
    /// future at a stop sign, standing for an instant, reads "driving slowly" and the
    /// commanded behaviour cannot carry the stop; a red light's wait is long enough for
    /// the bins to say "not moving", and lights are left to the behaviour.
    pub fn stop_line(self) -> Option<f32> {
        (self.state == LIGHT_STOP_SIGN).then_some(self.distance)
    }
}

/// A planning request, in the raw form of [`MotionRequest::from_raw`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkRequest {
    /// Sequence number, echoed by the answer.
    pub seq: u32,
    /// Behaviour bin indices (speed, steering), or none.
    pub behavior: Option<(u8, u8)>,
    /// Ego speed, m/s.
    pub speed: Option<f32>,
    /// Ego acceleration, m/s^2.
    pub acceleration: Option<f32>,
    /// Ego yaw rate, rad/s.
    pub yaw_rate: Option<f32>,
    /// Route command index.
    pub command: u8,
    /// The agents around (the planner keeps the nearest).
    pub agents: heapless::Vec<RawAgent, MAX_AGENTS>,
    /// The light or stop line ahead: a stop sign is a line the guard keeps the plan short
    /// of ([`MotionRequest::stop_line`]); lights are checked and carried.
    pub light: Option<LightAhead>,
}

impl LinkRequest {
    /// The request validated for the planner (every range and enum checked).
    pub fn motion_request(&self) -> Result<MotionRequest, RequestError> {
        if let Some(l) = self.light {
            if l.state >= LIGHT_STATES || !l.distance.is_finite() || l.distance < 0.0 {
                return Err(RequestError::OutOfRange {
                    field: "light",
                    agent: None,
                });
            }
        }
        MotionRequest::from_raw(self.behavior, self.speed, self.command, &self.agents)?
            .with_dynamics(self.acceleration, self.yaw_rate)?
            .with_stop_line(self.light.and_then(LightAhead::stop_line))
    }
}

/// A planned trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinkResponse {
    /// The request's sequence number.
    pub seq: u32,
    /// The trajectory to drive (ego frame, metres, one waypoint per 0.5 s).
    pub waypoints: [[f32; 2]; HORIZON],
    /// What the guard found and did ([`GuardFlags`] bits).
    pub flags: u8,
    /// Behaviour bins (speed, steering) of the model's trajectory.
    pub behavior: (u8, u8),
    /// What planning cost on the module: instructions or cycles (device), nanoseconds
    /// (host-simulated target).
    pub cost: u32,
}

impl LinkResponse {
    /// The response to request `seq` that carries `plan`.
    pub fn from_plan(seq: u32, plan: &MotionPlan, cost: u32) -> LinkResponse {
        let mut waypoints = [[0.0; 2]; HORIZON];
        for (w, p) in waypoints.iter_mut().zip(plan.trajectory.points()) {
            *w = [p.x, p.y];
        }
        LinkResponse {
            seq,
            waypoints,
            flags: plan.flags.0,
            behavior: (
                plan.behavior.speed.index() as u8,
                plan.behavior.steer.index() as u8,
            ),
            cost,
        }
    }

    /// The guard's flags.
    pub fn guard_flags(&self) -> GuardFlags {
        GuardFlags(self.flags)
    }

    /// Whether every value is in range (finite waypoints, known bins).
    pub(crate) fn is_valid(&self) -> bool {
        let bins = crate::behavior::SpeedBin::ALL.len() as u8;
        self.waypoints.iter().flatten().all(|v| v.is_finite())
            && self.behavior.0 < bins
            && self.behavior.1 < bins
    }
}

/// Why a request was not planned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ErrorCode {
    /// The request's frame was malformed (its sequence number is then 0).
    BadFrame,
    /// The host speaks another protocol version.
    UnsupportedVersion,
    /// A value of the request is out of range.
    BadRequest,
    /// Planning did not finish within the module's budget.
    OverBudget,
    /// The model failed (a corrupt container or an arena too small).
    ModelFault,
}

/// A request that could not be planned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ErrorReply {
    /// The request's sequence number.
    pub seq: u32,
    /// Why.
    pub code: ErrorCode,
}
