//! The ego vehicle's body: a kinematic bicycle model about the rear axle.

use super::actor::{ActorClass, ActorState, Controls, MAX_WHEEL_ANGLE};
use super::geometry::{Pose, P2};

/// Maximum acceleration at full throttle, m/s^2.
pub const EGO_MAX_ACCEL: f64 = 3.5;
/// Deceleration at full brake, m/s^2.
pub const EGO_MAX_BRAKE: f64 = 8.0;
/// Rolling resistance and drag when coasting, m/s^2.
pub const COAST_DECEL: f64 = 0.15;

/// Ego dimensions: a mid-size car.
pub const EGO_LENGTH: f64 = 4.9;
/// Ego width, metres.
pub const EGO_WIDTH: f64 = 2.0;
/// Ego wheelbase, metres.
pub const EGO_WHEELBASE: f64 = 2.9;
/// Distance from the rear axle forward to the box centre, metres (rear overhang 1.0 m).
pub const EGO_REAR_TO_CENTER: f64 = 0.5 * EGO_LENGTH - 1.0;

/// The ego's physical state. The reference point is the centre of the rear axle: the
/// kinematic bicycle model moves it along the heading, so the path it traces has exactly
/// the vehicle's heading as its tangent.
#[derive(Clone, Copy, Debug)]
pub struct Ego {
    /// Rear-axle centre and heading.
    pub rear: Pose,
    /// Speed, m/s.
    pub speed: f64,
    /// Last controls.
    pub controls: Controls,
    /// Yaw rate of the last step, rad/s (counter-clockwise positive).
    pub yaw_rate: f64,
    /// Acceleration the last step realised, m/s^2: the pedals' command until the speed
    /// reaches zero (a car held on the brake at a stop does not decelerate).
    pub acceleration: f64,
}

impl Ego {
    /// The ego standing at `rear`.
    pub fn new(rear: Pose) -> Ego {
        Ego {
            rear,
            speed: 0.0,
            controls: Controls::default(),
            yaw_rate: 0.0,
            acceleration: 0.0,
        }
    }

    /// Box centre.
    pub fn center(&self) -> P2 {
        self.rear.pos + self.rear.dir() * EGO_REAR_TO_CENTER
    }

    /// Front bumper centre.
    pub fn front(&self) -> P2 {
        self.rear.pos + self.rear.dir() * (EGO_REAR_TO_CENTER + 0.5 * EGO_LENGTH)
    }

    /// The state other actors see (id 0).
    pub fn state(&self) -> ActorState {
        ActorState {
            id: 0,
            class: ActorClass::Car,
            paint: 0,
            pose: Pose {
                pos: self.center(),
                yaw: self.rear.yaw,
            },
            length: EGO_LENGTH,
            width: EGO_WIDTH,
            wheelbase: EGO_WHEELBASE,
            speed: self.speed,
            controls: self.controls,
            parked: false,
        }
    }

    /// Longitudinal acceleration that pedals produce at speed `v`.
    pub fn pedal_accel(throttle: f64, brake: f64, v: f64) -> f64 {
        if brake > 0.0 {
            -EGO_MAX_BRAKE * brake - COAST_DECEL
        } else if throttle > 0.0 {
            // Power falls off with speed (a 30 m/s top speed).
            EGO_MAX_ACCEL * throttle * (1.0 - v / 30.0).max(0.0) - COAST_DECEL
        } else {
            -COAST_DECEL
        }
    }

    /// Advances the bicycle model by `dt` under `steer` (positive right), `throttle`, `brake`.
    pub fn step(&mut self, steer: f64, throttle: f64, brake: f64, dt: f64) {
        let steer = steer.clamp(-1.0, 1.0);
        let a = Ego::pedal_accel(throttle, brake, self.speed);
        let (pose, v, yaw_rate) = bicycle_step(self.rear, self.speed, steer, a, EGO_WHEELBASE, dt);
        self.rear = pose;
        self.acceleration = if dt > 0.0 { (v - self.speed) / dt } else { 0.0 };
        self.speed = v;
        self.yaw_rate = yaw_rate;
        self.controls = Controls {
            steer,
            throttle,
            brake,
            accel: a,
        };
    }
}

/// One step of the kinematic bicycle model about the rear axle: steering (positive right)
/// turns clockwise; speed never goes negative. Returns the new pose, speed and yaw rate.
pub fn bicycle_step(
    pose: Pose,
    v: f64,
    steer: f64,
    accel: f64,
    wheelbase: f64,
    dt: f64,
) -> (Pose, f64, f64) {
    let delta = -steer * MAX_WHEEL_ANGLE;
    let v_new = (v + accel * dt).max(0.0);
    let v_mid = 0.5 * (v + v_new);
    let yaw_rate = if wheelbase > 0.0 {
        v_mid / wheelbase * delta.tan()
    } else {
        0.0
    };
    let yaw_mid = pose.yaw + 0.5 * yaw_rate * dt;
    let pos = pose.pos + P2::from_angle(yaw_mid) * (v_mid * dt);
    (
        Pose {
            pos,
            yaw: super::geometry::wrap_angle(pose.yaw + yaw_rate * dt),
        },
        v_new,
        yaw_rate,
    )
}
