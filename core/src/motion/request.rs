//! What the planner is asked: the commanded behaviour (or none), the ego speed, the route
//! command, and the agents around (their boxes and velocities). Every field is validated
//! when a request is built, so a [`MotionRequest`] is always safe to plan from.

use crate::behavior::{Behavior, SpeedBin, SteerBin};
use crate::collision::{AgentForecast, BoxError, OrientedBox};
use crate::geom::Vec2;
use crate::trajectory::{HORIZON, STEP_SECONDS};

/// Most agents a request may carry (all are checked by the guard; the nearest few are also
/// shown to the model).
pub const MAX_AGENTS: usize = 16;
/// Largest ego speed accepted, m/s (250 km/h).
pub const MAX_SPEED: f32 = 70.0;
/// Largest agent speed accepted, m/s.
pub const MAX_AGENT_SPEED: f32 = 100.0;
/// Largest ego acceleration magnitude accepted, m/s^2.
pub const MAX_ACCELERATION: f32 = 20.0;
/// Largest ego yaw-rate magnitude accepted, rad/s.
pub const MAX_YAW_RATE: f32 = 3.0;

/// The route command of the navigation system.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum RouteCommand {
    /// Turn left at the next junction.
    Left = 0,
    /// Turn right at the next junction.
    Right = 1,
    /// Go straight across the next junction.
    Straight = 2,
    /// Follow the lane (no junction ahead).
    Follow = 3,
}

impl RouteCommand {
    /// All commands, by index.
    pub const ALL: [RouteCommand; 4] = [
        RouteCommand::Left,
        RouteCommand::Right,
        RouteCommand::Straight,
        RouteCommand::Follow,
    ];

    /// The command with index `i`.
    pub fn from_index(i: u8) -> Option<RouteCommand> {
        RouteCommand::ALL.get(usize::from(i)).copied()
    }

    /// The command's name (`left`, `right`, `straight`, `follow`).
    pub const fn name(self) -> &'static str {
        match self {
            RouteCommand::Left => "left",
            RouteCommand::Right => "right",
            RouteCommand::Straight => "straight",
            RouteCommand::Follow => "follow",
        }
    }

    /// The command named `name`.
    pub fn from_name(name: &str) -> Option<RouteCommand> {
        RouteCommand::ALL.into_iter().find(|c| c.name() == name)
    }
}

/// What kind of agent a box is, as coarse as the model needs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum AgentClass {
    /// Car, van, truck.
    Vehicle = 0,
    /// Bicycle, motorcycle.
    Cyclist = 1,
    /// Pedestrian.
    Pedestrian = 2,
    /// Static obstacle (cone, construction warning).
    Static = 3,
}

impl AgentClass {
    /// All classes, by index.
    pub const ALL: [AgentClass; 4] = [
        AgentClass::Vehicle,
        AgentClass::Cyclist,
        AgentClass::Pedestrian,
        AgentClass::Static,
    ];

    /// The class with index `i`.
    pub fn from_index(i: u8) -> Option<AgentClass> {
        AgentClass::ALL.get(usize::from(i)).copied()
    }
}

/// An agent as a request carries it, unvalidated (the device link's wire form).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RawAgent {
    /// [`AgentClass`] index.
    pub class: u8,
    /// Box centre, ego frame, metres.
    pub x: f32,
    /// Box centre, ego frame, metres.
    pub y: f32,
    /// Heading, radians counter-clockwise from +x.
    pub yaw: f32,
    /// Velocity, m/s, ego frame.
    pub vx: f32,
    /// Velocity, m/s, ego frame.
    pub vy: f32,
    /// Longitudinal acceleration along the velocity (the heading when standing), m/s^2;
    /// 0 when the tracker does not estimate it (the forecast is then constant velocity).
    pub accel: f32,
    /// Length, metres.
    pub length: f32,
    /// Width, metres.
    pub width: f32,
}

/// A validated agent.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AgentState {
    /// Kind.
    pub class: AgentClass,
    /// Its box now.
    pub current: OrientedBox,
    /// Velocity, m/s, ego frame.
    pub velocity: Vec2,
    /// Longitudinal acceleration, m/s^2 (0 when unknown).
    pub accel: f32,
}

impl AgentState {
    /// The agent's boxes at the 6 future steps, extrapolated with constant acceleration
    /// along its velocity (its heading when standing), heading held, a braking agent
    /// stopping where it reaches standstill: what the guard checks against. Constant
    /// velocity when the acceleration is unknown (0).
    pub fn forecast(&self) -> Result<AgentForecast<HORIZON>, BoxError> {
        let speed = self.velocity.length();
        let direction = self
            .velocity
            .normalized(MIN_MOVING_SPEED)
            .unwrap_or(self.current.heading());
        AgentForecast::constant_acceleration(
            &self.current,
            direction,
            speed,
            self.accel,
            STEP_SECONDS,
        )
    }
}

/// Below this speed (m/s) an agent's velocity has no reliable direction: its acceleration
/// acts along its heading.
const MIN_MOVING_SPEED: f32 = 0.1;

/// Why a request was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum RequestError {
    /// A number is NaN or infinite.
    NonFinite {
        /// The field.
        field: &'static str,
        /// The agent index, for agent fields.
        agent: Option<u8>,
    },
    /// A number is outside its range.
    OutOfRange {
        /// The field.
        field: &'static str,
        /// The agent index, for agent fields.
        agent: Option<u8>,
    },
    /// More agents than [`MAX_AGENTS`].
    TooManyAgents {
        /// Agents given.
        count: usize,
    },
    /// Behaviour bin indices outside 0..5.
    UnknownBehavior {
        /// Speed bin index given.
        speed: u8,
        /// Steering bin index given.
        steer: u8,
    },
    /// A route command index outside 0..4.
    UnknownCommand(u8),
    /// An agent class index outside 0..4.
    UnknownClass {
        /// Agent index.
        agent: u8,
        /// Class index given.
        class: u8,
    },
    /// An agent's box is invalid (size, heading).
    BadBox {
        /// Agent index.
        agent: u8,
        /// What is wrong.
        error: BoxError,
    },
}

impl core::error::Error for RequestError {}

impl core::fmt::Display for RequestError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            RequestError::NonFinite {
                field,
                agent: Some(a),
            } => write!(f, "agent {a}: {field} is not finite"),
            RequestError::NonFinite { field, agent: None } => write!(f, "{field} is not finite"),
            RequestError::OutOfRange {
                field,
                agent: Some(a),
            } => write!(f, "agent {a}: {field} out of range"),
            RequestError::OutOfRange { field, agent: None } => write!(f, "{field} out of range"),
            RequestError::TooManyAgents { count } => {
                write!(f, "{count} agents, at most {MAX_AGENTS} accepted")
            }
            RequestError::UnknownBehavior { speed, steer } => {
                write!(f, "unknown behaviour bins (speed {speed}, steer {steer})")
            }
            RequestError::UnknownCommand(c) => write!(f, "unknown route command {c}"),
            RequestError::UnknownClass { agent, class } => {
                write!(f, "agent {agent}: unknown class {class}")
            }
            RequestError::BadBox { agent, error } => write!(f, "agent {agent}: {error}"),
        }
    }
}

/// A validated planning request.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct MotionRequest {
    /// The commanded behaviour; `None` plans without one.
    pub behavior: Option<Behavior>,
    /// The ego speed, m/s (`None` when unknown).
    pub ego_speed: Option<f32>,
    /// The ego's longitudinal acceleration, m/s^2 (`None` when unknown).
    pub ego_acceleration: Option<f32>,
    /// The ego's yaw rate, rad/s, counter-clockwise (left) positive (`None` when unknown).
    pub ego_yaw_rate: Option<f32>,
    /// The route command.
    pub command: RouteCommand,
    /// Agents around, at most [`MAX_AGENTS`].
    pub agents: heapless::Vec<AgentState, MAX_AGENTS>,
    /// Distance from the ego's front to a stop sign's line it has not yet stood at,
    /// metres; `None` when there is none or the sender does not know.
    pub stop_line: Option<f32>,
}

fn finite(v: f32, field: &'static str, agent: Option<u8>) -> Result<f32, RequestError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(RequestError::NonFinite { field, agent })
    }
}

impl MotionRequest {
    /// Validates a request from its raw parts: behaviour bin indices (speed, steer), the ego
    /// speed, the route command index and the agents (acceleration and yaw rate unknown; add
    /// them with [`MotionRequest::with_dynamics`]).
    pub fn from_raw(
        behavior: Option<(u8, u8)>,
        ego_speed: Option<f32>,
        command: u8,
        agents: &[RawAgent],
    ) -> Result<MotionRequest, RequestError> {
        let behavior = match behavior {
            None => None,
            Some((sp, st)) => Some(Behavior::new(
                SpeedBin::from_index(usize::from(sp)).ok_or(RequestError::UnknownBehavior {
                    speed: sp,
                    steer: st,
                })?,
                SteerBin::from_index(usize::from(st)).ok_or(RequestError::UnknownBehavior {
                    speed: sp,
                    steer: st,
                })?,
            )),
        };
        let ego_speed = match ego_speed {
            None => None,
            Some(v) => {
                let v = finite(v, "ego_speed", None)?;
                if !(0.0..=MAX_SPEED).contains(&v) {
                    return Err(RequestError::OutOfRange {
                        field: "ego_speed",
                        agent: None,
                    });
                }
                Some(v)
            }
        };
        let command =
            RouteCommand::from_index(command).ok_or(RequestError::UnknownCommand(command))?;
        if agents.len() > MAX_AGENTS {
            return Err(RequestError::TooManyAgents {
                count: agents.len(),
            });
        }
        let mut out = heapless::Vec::new();
        for (i, a) in agents.iter().enumerate() {
            let idx = Some(i as u8);
            let class = AgentClass::from_index(a.class).ok_or(RequestError::UnknownClass {
                agent: i as u8,
                class: a.class,
            })?;
            for (v, field) in [
                (a.x, "x"),
                (a.y, "y"),
                (a.yaw, "yaw"),
                (a.vx, "vx"),
                (a.vy, "vy"),
                (a.accel, "accel"),
                (a.length, "length"),
                (a.width, "width"),
            ] {
                finite(v, field, idx)?;
            }
            let velocity = Vec2::new(a.vx, a.vy);
            if velocity.length() > MAX_AGENT_SPEED {
                return Err(RequestError::OutOfRange {
                    field: "velocity",
                    agent: idx,
                });
            }
            if a.accel.abs() > MAX_ACCELERATION {
                return Err(RequestError::OutOfRange {
                    field: "accel",
                    agent: idx,
                });
            }
            let current = OrientedBox::from_yaw(Vec2::new(a.x, a.y), a.yaw, a.length, a.width)
                .map_err(|error| RequestError::BadBox {
                    agent: i as u8,
                    error,
                })?;
            let state = AgentState {
                class,
                current,
                velocity,
                accel: a.accel,
            };
            // Extrapolated boxes must stay valid too (checked once here, not in the guard).
            state.forecast().map_err(|error| RequestError::BadBox {
                agent: i as u8,
                error,
            })?;
            if out.push(state).is_err() {
                return Err(RequestError::TooManyAgents {
                    count: agents.len(),
                });
            }
        }
        Ok(MotionRequest {
            behavior,
            ego_speed,
            ego_acceleration: None,
            ego_yaw_rate: None,
            command,
            agents: out,
            stop_line: None,
        })
    }

    /// Adds a stop line `distance` metres ahead of the ego's front, validated (finite, not
    /// negative).
    pub fn with_stop_line(mut self, distance: Option<f32>) -> Result<MotionRequest, RequestError> {
        if let Some(d) = distance {
            if !d.is_finite() {
                return Err(RequestError::NonFinite {
                    field: "stop_line",
                    agent: None,
                });
            }
            if d < 0.0 {
                return Err(RequestError::OutOfRange {
                    field: "stop_line",
                    agent: None,
                });
            }
        }
        self.stop_line = distance;
        Ok(self)
    }

    /// Adds the ego's acceleration (m/s^2) and yaw rate (rad/s, left positive), validated.
    pub fn with_dynamics(
        mut self,
        acceleration: Option<f32>,
        yaw_rate: Option<f32>,
    ) -> Result<MotionRequest, RequestError> {
        let check =
            |v: Option<f32>, field: &'static str, max: f32| -> Result<Option<f32>, RequestError> {
                match v {
                    None => Ok(None),
                    Some(x) => {
                        let x = finite(x, field, None)?;
                        if x.abs() > max {
                            return Err(RequestError::OutOfRange { field, agent: None });
                        }
                        Ok(Some(x))
                    }
                }
            };
        self.ego_acceleration = check(acceleration, "ego_acceleration", MAX_ACCELERATION)?;
        self.ego_yaw_rate = check(yaw_rate, "ego_yaw_rate", MAX_YAW_RATE)?;
        Ok(self)
    }
}
