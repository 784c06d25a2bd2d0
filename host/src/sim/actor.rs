//! The kinds of road users, their sizes and colours, and the state every actor shares.

use super::geometry::{Pose, WorldBox, P2};

/// Class of a road user.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum ActorClass {
    /// Passenger car.
    Car,
    /// Van.
    Van,
    /// Truck.
    Truck,
    /// Bicycle with its rider.
    Bicycle,
    /// Motorcycle with its rider.
    Motorcycle,
    /// Pedestrian.
    Pedestrian,
    /// Traffic cone.
    TrafficCone,
    /// Construction warning sign.
    ConstructionWarning,
}

impl ActorClass {
    /// The noun used in answers ("car", "bicycle", ...).
    pub fn noun(self) -> &'static str {
        match self {
            ActorClass::Car => "car",
            ActorClass::Van => "van",
            ActorClass::Truck => "truck",
            ActorClass::Bicycle => "bicycle",
            ActorClass::Motorcycle => "motorcycle",
            ActorClass::Pedestrian => "pedestrian",
            ActorClass::TrafficCone => "traffic cone",
            ActorClass::ConstructionWarning => "construction warning",
        }
    }
    /// Vehicles (everything that drives on lanes).
    pub fn is_vehicle(self) -> bool {
        matches!(
            self,
            ActorClass::Car
                | ActorClass::Van
                | ActorClass::Truck
                | ActorClass::Bicycle
                | ActorClass::Motorcycle
        )
    }
    /// Two-wheelers, handled like bicycles by the expert's box check.
    pub fn is_two_wheeler(self) -> bool {
        matches!(self, ActorClass::Bicycle | ActorClass::Motorcycle)
    }
    /// Static objects.
    pub fn is_static(self) -> bool {
        matches!(
            self,
            ActorClass::TrafficCone | ActorClass::ConstructionWarning
        )
    }
    /// Typical `(length, width, wheelbase)` in metres.
    pub fn dimensions(self) -> (f64, f64, f64) {
        match self {
            ActorClass::Car => (4.6, 1.9, 2.8),
            ActorClass::Van => (5.4, 2.1, 3.3),
            ActorClass::Truck => (8.5, 2.5, 5.2),
            ActorClass::Bicycle => (1.8, 0.7, 1.1),
            ActorClass::Motorcycle => (2.2, 0.9, 1.4),
            ActorClass::Pedestrian => (0.5, 0.6, 0.0),
            ActorClass::TrafficCone => (0.4, 0.4, 0.0),
            ActorClass::ConstructionWarning => (0.6, 1.8, 0.0),
        }
    }
}

/// A paint colour with its name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Paint {
    /// Name used in descriptions.
    pub name: &'static str,
    /// sRGB colour used in the bird's-eye view.
    pub rgb: [u8; 3],
}

/// Paints vehicles are drawn from.
pub const PAINTS: [Paint; 10] = [
    Paint {
        name: "white",
        rgb: [235, 235, 235],
    },
    Paint {
        name: "black",
        rgb: [25, 25, 25],
    },
    Paint {
        name: "silver",
        rgb: [170, 172, 178],
    },
    Paint {
        name: "red",
        rgb: [200, 30, 30],
    },
    Paint {
        name: "blue",
        rgb: [30, 70, 200],
    },
    Paint {
        name: "dark green",
        rgb: [20, 90, 40],
    },
    Paint {
        name: "yellow",
        rgb: [230, 200, 40],
    },
    Paint {
        name: "orange",
        rgb: [235, 120, 20],
    },
    Paint {
        name: "brown",
        rgb: [120, 75, 40],
    },
    Paint {
        name: "grey",
        rgb: [110, 110, 115],
    },
];

/// The controls an actor applied in its last step, held constant by the expert's forecast.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Controls {
    /// Steering, -1..1, positive to the right (CARLA's sign).
    pub steer: f64,
    /// Throttle 0..1.
    pub throttle: f64,
    /// Brake 0..1.
    pub brake: f64,
    /// The longitudinal acceleration those pedals produced, m/s^2.
    pub accel: f64,
}

/// What every actor exposes to the others, the expert and the data export.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActorState {
    /// Unique id within the world.
    pub id: u32,
    /// Class.
    pub class: ActorClass,
    /// Paint colour index into [`PAINTS`] (unused for pedestrians and static objects).
    pub paint: u8,
    /// Box centre and heading.
    pub pose: Pose,
    /// Length, metres.
    pub length: f64,
    /// Width, metres.
    pub width: f64,
    /// Wheelbase, metres (0 for non-vehicles).
    pub wheelbase: f64,
    /// Speed along the heading, m/s.
    pub speed: f64,
    /// Last controls.
    pub controls: Controls,
    /// Parked (never moves).
    pub parked: bool,
}

impl ActorState {
    /// Footprint.
    pub fn footprint(&self) -> WorldBox {
        WorldBox {
            center: self.pose.pos,
            yaw: self.pose.yaw,
            length: self.length,
            width: self.width,
        }
    }
    /// Velocity vector.
    pub fn velocity(&self) -> P2 {
        self.pose.dir() * self.speed
    }
}

/// Maximum front-wheel angle of every vehicle, radians (steer = 1).
pub const MAX_WHEEL_ANGLE: f64 = 0.6;
