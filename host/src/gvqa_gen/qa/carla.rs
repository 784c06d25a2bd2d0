//! DriveLM-CARLA's answer templates as pure functions of the few facts each one reads, so
//! that a golden test can pin every sentence byte for byte. The facts come from
//! [`super::facts`] (one notion of moving, leading, braking per frame); where the official
//! generator picks a sentence by a rule that would contradict another answer of the same
//! frame, the caller passes our consistent fact instead and
//! `docs/drivelm-carla-templates.md` ("Deviations") says so.
//!
//! Line numbers cite `vqa_dataset/carla_vqa_generator.py` of OpenDriveLab/DriveLM, branch
//! `DriveLM-CARLA`, commit 856cf0ad (unchanged at the branch head 0737c33).

use crate::sim::network::LightState;
use std::borrow::Cow;

/// Below this ego speed (m/s) the green-light answer says "accelerate", from it on
/// "maintain its speed" (lines 1268-1271).
pub const GREEN_ACCELERATE_BELOW: f64 = 5.0;
/// The distance buckets (m) of the light and stop-sign answers: the first one the signal
/// is closer than selects the case, and a leading vehicle counts within that bucket
/// (`affects_ego_{dist}`, lines 1260, 1273-1338).
pub const SIGNAL_BUCKETS: [f64; 4] = [10.0, 15.0, 20.0, 40.0];
/// A stop sign affects the ego closer than this (m) (line 533).
pub const STOP_SIGN_RANGE: f64 = 40.0;
/// A traffic light affects the ego closer than this (m) (lines 608-615).
pub const LIGHT_RANGE: f64 = 45.0;
/// Lateral offset (m) beyond which a vehicle is on the left or right side of a junction
/// (lines 2300-2308 and 1040-1050).
pub const JUNCTION_SIDE: f64 = 8.0;
/// Lateral offset (m) beyond which a vehicle is to the front left or right (lines 2511-2519).
pub const ROUGH_SIDE: f64 = 2.0;

/// `number_to_word` of `graph_utils.py` (lines 184-203): "zero" to "ten"; larger numbers
/// (which the official helper rejects) stay digits.
pub fn number_word(n: usize) -> Cow<'static, str> {
    const WORDS: [&str; 11] = [
        "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    ];
    WORDS
        .get(n)
        .map_or_else(|| Cow::Owned(n.to_string()), |w| Cow::Borrowed(*w))
}

/// A side of the ego vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The left.
    Left,
    /// The right.
    Right,
}

impl Side {
    fn word(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

/// A travel direction relative to the ego's.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// The ego's direction.
    Same,
    /// Against it.
    Opposite,
}

/// The sentence of every road-layout answer asked inside a junction (lines 3198, 3252,
/// 3078, 2984).
pub const IN_JUNCTION: &str = "It is not possible to tell since the ego vehicle is in a junction.";

/// (3,2)'s question (lines 3243, 3258-3275).
pub fn lane_count_question(dir: Direction) -> &'static str {
    match dir {
        Direction::Same => "How many lanes are there in the same direction as the ego car?",
        Direction::Opposite => "How many lanes are there in the opposite direction to the ego car?",
    }
}

/// (3,2): the lanes in a direction, `None` inside a junction (lines 3246-3252).
pub fn lane_count(dir: Direction, lanes: Option<usize>) -> String {
    let name = match dir {
        Direction::Same => "same",
        Direction::Opposite => "opposite",
    };
    match lanes {
        None => IN_JUNCTION.to_string(),
        Some(0) => format!("There are no lanes in the {name} direction."),
        Some(n) => format!(
            "There {} {} lane{} in the {name} direction.",
            if n > 1 { "are" } else { "is" },
            number_word(n),
            if n > 1 { "s" } else { "" }
        ),
    }
}

/// (3,4): a lane marking as (colour, type), e.g. ("yellow", "double solid"); `None` for no
/// marking (lines 3118-3141).
pub fn lane_marking(side: Side, marking: Option<(&str, &str)>) -> String {
    let side = side.word();
    match marking {
        None => format!("There is no lane marking on the {side} side of the ego car."),
        Some((colour, kind)) => {
            format!("The lane marking on the {side} side of the ego car is a {colour} {kind} lane.")
        }
    }
}

/// Which lane changes the markings allow (CARLA's `LaneChange`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LaneChange {
    /// To the left.
    pub left: bool,
    /// To the right.
    pub right: bool,
}

/// The ego's lane as the lane-change answers read it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LaneSetting {
    /// Allowed changes.
    pub change: LaneChange,
    /// Driving lanes in the ego's direction.
    pub same: usize,
    /// A parking lane on the ego's right.
    pub parking_right: bool,
}

/// (3,5): where the ego may change lanes, `None` inside a junction (lines 3030-3078).
pub fn ego_lane_change(lane: Option<LaneSetting>) -> String {
    let Some(l) = lane else {
        return IN_JUNCTION.to_string();
    };
    let base = match (l.change.left, l.change.right) {
        (false, false) if l.same == 1 => {
            "The ego vehicle can not change lanes since it is on a one lane road."
        }
        (false, false) => "The ego vehicle is not allowed to change lanes to another driving lane.",
        (false, true) => "The ego vehicle is allowed to change lanes to the right.",
        (true, false) => "The ego vehicle is allowed to change lanes to the left.",
        (true, true) => "The ego vehicle is allowed to change lanes to the left and right.",
    };
    let suffix = match (l.parking_right && !l.change.right, l.change.left) {
        (false, _) => "",
        (true, false) => " But it could change to the parking lane on the right side of the road.",
        (true, true) => " It could also change to the parking lane on the right side of the road.",
    };
    format!("{base}{suffix}")
}

/// (3,6): from where others may change into the ego's lane, `None` inside a junction
/// (lines 2916-2984). The ego's own permission is used unmirrored, as officially.
pub fn others_lane_change(lane: Option<LaneSetting>) -> String {
    let Some(l) = lane else {
        return IN_JUNCTION.to_string();
    };
    let base = match (l.change.left, l.change.right) {
        (false, false) if l.same == 1 => {
            "There are no lane changes possible since the ego vehicle is on a one lane road."
        }
        (false, false) => {
            "There are no lane changes allowed from another driving lane into the ego lane."
        }
        (false, true) => "Vehicles are allowed to change lanes from the right side.",
        (true, false) => "Vehicles are allowed to change lanes from the left side.",
        (true, true) => "Vehicles are allowed to change lanes from both sides.",
    };
    let parked = "vehicles that are parked on the right side of the road are allowed to change lanes into the ego lane.";
    let suffix = match (l.parking_right && !l.change.right, l.change.left) {
        (false, _) => String::new(),
        (true, false) => format!(" But {parked}"),
        (true, true) => format!(" And {parked}"),
    };
    format!("{base}{suffix}")
}

/// The route command as the official generator names it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RouteCommand {
    /// 1: turn left at the next intersection.
    Left,
    /// 2: turn right.
    Right,
    /// 3: go straight.
    Straight,
    /// 4: follow the road.
    Follow,
    /// 5 / 6: a lane change to a side, the given distance (m) ahead.
    LaneChange(Side, f64),
}

/// (4,3)'s clause "turns left at the next intersection"; inside a junction it "continues"
/// at the "current intersection" (lines 1805-1825).
pub fn command_clause(cmd: RouteCommand, in_junction: bool) -> String {
    let s = match cmd {
        RouteCommand::Left => "turns left at the next intersection".to_string(),
        RouteCommand::Right => "turns right at the next intersection".to_string(),
        RouteCommand::Straight => "drives straight at the next intersection".to_string(),
        RouteCommand::Follow => "follows the road".to_string(),
        RouteCommand::LaneChange(side, d) => {
            // `int(command_distance)` truncates.
            format!(
                "does a lane change to the {} in {} m",
                side.word(),
                d as i64
            )
        }
    };
    if in_junction {
        s.replace("turns", "continues turning")
            .replace("drives", "continues driving")
            .replace("next intersection", "current intersection")
    } else {
        s
    }
}

/// (3,1)'s question clause "go left at the next intersection" (lines 3735-3742).
pub fn command_description(cmd: RouteCommand) -> &'static str {
    match cmd {
        RouteCommand::Left => "go left at the next intersection",
        RouteCommand::Right => "go right at the next intersection",
        RouteCommand::Straight => "go straight at the next intersection",
        RouteCommand::Follow => "follow the road",
        RouteCommand::LaneChange(Side::Left, _) => "do a lane change to the left",
        RouteCommand::LaneChange(Side::Right, _) => "do a lane change to the right",
    }
}

/// The road around the ego as (3,1) reads it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RoadSetting {
    /// Lanes in the ego's direction.
    pub same: usize,
    /// Lanes against it.
    pub opposite: usize,
    /// The ego's lane, 0 = leftmost.
    pub index: usize,
    /// A parking lane beside the ego's lanes.
    pub parking: bool,
}

/// (3,1): which lanes to watch, `None` road inside a junction (lines 3448-3570).
pub fn lanes_to_watch(cmd: RouteCommand, road: Option<RoadSetting>) -> &'static str {
    match cmd {
        RouteCommand::Left => "The ego vehicle should pay particular attention to traffic coming from the left side of the intersection and is going straight or turning left, traffic coming from the right and going straight or turning left and to oncoming traffic.",
        RouteCommand::Right => "The ego vehicle should pay particular attention to traffic coming straight ahead from the left side of the intersection and to oncoming traffic turning left.",
        RouteCommand::Straight => "The ego vehicle should pay particular attention to traffic coming from the left side of the intersection and is going straight or turning left, traffic coming from the right and going straight or turning right and to oncoming traffic turning left.",
        RouteCommand::LaneChange(Side::Left, _) => "The ego vehicle should pay particular attention to traffic in the left-hand lane and wait for a gap to change lanes.",
        RouteCommand::LaneChange(Side::Right, _) => "The ego vehicle should pay particular attention to traffic in the right-hand lane and wait for a gap to change lanes.",
        RouteCommand::Follow => match road {
            None => "The ego vehicle should pay attention to other vehicles in the junction.",
            Some(r) => match (r.same, r.opposite, r.parking) {
                (1, 0, true) => "There are no other driving lanes to watch out for since the ego vehicle is on a one lane road. But the ego vehicle should watch out for the parking lane.",
                (1, 0, false) => "There are no other driving lanes to watch out for since the ego vehicle is on a one lane road.",
                (1, _, true) => "The ego vehicle should watch out for traffic coming from the oncoming lane and for the parking lane.",
                (1, _, false) => "The ego vehicle should watch out for traffic coming from the oncoming lane.",
                (_, o, _) if o > 0 && r.index == 0 => "The ego vehicle should pay particular attention to traffic changing lanes from neighboring lanes and for traffic coming from the oncoming lane.",
                _ => "The ego vehicle should pay particular attention to traffic changing lanes from neighboring lanes.",
            },
        },
    }
}

/// (1,0): the stop sign, as (cleared) when one affects the ego (lines 551-560).
pub fn stop_sign_affects(sign: Option<bool>) -> &'static str {
    match sign {
        Some(false) => {
            "Yes, the ego vehicle is affected by a stop sign, which has not been cleared yet."
        }
        Some(true) => {
            "Yes, the ego vehicle was affected by a stop sign, which has already been cleared."
        }
        None => "No, the ego vehicle is not affected by a stop sign.",
    }
}

/// (2,0) (lines 619, 633).
pub fn light_affects(affects: bool) -> &'static str {
    if affects {
        "Yes, the ego vehicle is affected by a traffic light."
    } else {
        "No, the ego vehicle is not affected by a traffic light."
    }
}

/// (2,1) (lines 651, 653).
pub fn light_state(state: Option<LightState>) -> String {
    match state {
        Some(s) => format!("The traffic light is {}.", s.name()),
        None => NO_LIGHT.to_string(),
    }
}

/// (2,1) and (2,2) without an affecting light (lines 653, 1248).
pub const NO_LIGHT: &str = "There is no traffic light affecting the ego vehicle.";

/// What the light and stop-sign answers read about the signal and the ego.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signal {
    /// Distance to the signal, m.
    pub distance: f64,
    /// Distance to the leading vehicle in the ego's lane, m.
    pub leading: Option<f64>,
    /// The ego stands (the official rule is "ego speed <= 5 m/s"; see the module docs).
    pub ego_stands: bool,
    /// Ego speed, m/s.
    pub ego_speed: f64,
}

impl Signal {
    /// The distance bucket of the signal, `None` when it is too far away (>= 40 m).
    fn bucket(&self) -> Option<f64> {
        SIGNAL_BUCKETS.into_iter().find(|&b| self.distance < b)
    }

    /// A leading vehicle within the signal's bucket (`affects_ego_{dist}`).
    fn leading_in_bucket(&self) -> bool {
        let bucket = self
            .bucket()
            .unwrap_or(SIGNAL_BUCKETS[SIGNAL_BUCKETS.len() - 1]);
        self.leading.is_some_and(|l| l < bucket)
    }

    /// `red_str_speed` (lines 1263-1266).
    fn red_words(&self, actor: &str) -> String {
        if self.ego_stands {
            "remain stopped".to_string()
        } else {
            format!("slow down and stop at the {actor}")
        }
    }

    /// `green_str_speed` (lines 1268-1271).
    fn green_words(&self) -> &'static str {
        if self.ego_speed < GREEN_ACCELERATE_BELOW {
            "accelerate"
        } else {
            "maintain its speed"
        }
    }
}

/// (2,2): what to do at the light (lines 1248, 1286-1338). `act_far` keeps the distance
/// cases for a light the ego already brakes for beyond 40 m.
pub fn light_action(light: Option<(LightState, Signal)>, act_far: bool) -> String {
    let Some((state, s)) = light else {
        return NO_LIGHT.to_string();
    };
    if s.bucket().is_none() && !act_far {
        return LIGHT_TOO_FAR.to_string();
    }
    let leading = s.leading_in_bucket();
    match (state, leading) {
        (LightState::Green, true) => format!("Based on the green traffic light the ego vehicle can {} and continue driving but should pay attention to the vehicle in front and adjust its speed accordingly.", s.green_words()),
        (LightState::Green, false) => format!("The ego vehicle can {} and continue driving because the traffic light is green.", s.green_words()),
        (LightState::Yellow, _) => "The ego vehicle should slow down and prepare to stop at the traffic light.".to_string(),
        (LightState::Red, true) => format!("The ego vehicle should {} and stay behind other vehicles that are standing at the red light.", s.red_words("traffic light")),
        (LightState::Red, false) => format!("The ego vehicle should {}.", s.red_words("traffic light")),
    }
}

/// (2,2) for a light the ego crosses without braking (a yellow it is too close to stop
/// for); the official generator has no sentence for it.
pub const LIGHT_PASS: &str = "The ego vehicle should continue through the junction because it is too close to the stop line to stop safely.";

/// (2,2) for a light the ego does not act on yet (line 1338).
pub const LIGHT_TOO_FAR: &str = "The traffic light is too far away to affect the ego vehicle.";

/// (1,1): what to do at the stop sign, given (cleared, signal) of an affecting sign
/// (lines 1255-1257, 1305, 1335).
pub fn stop_sign_action(sign: Option<(bool, Signal)>) -> String {
    match sign {
        None => "There is no stop sign affecting the ego vehicle.".to_string(),
        Some((true, _)) => {
            "The ego vehicle was affected by a stop sign, which has already been cleared."
                .to_string()
        }
        Some((false, s)) if s.leading_in_bucket() => format!(
            "The ego vehicle should {} and stay behind other vehicles that are standing at the stop sign.",
            s.red_words("stop sign")
        ),
        Some((false, s)) => format!("The ego vehicle should {}.", s.red_words("stop sign")),
    }
}

/// (3,8) and (3,9)'s obstruction: an obstacle on the ego's road.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstruction {
    /// What it is, e.g. "construction warning" (the table of lines 1508-1519).
    pub name: &'static str,
    /// It stands in the ego's lane.
    pub in_ego_lane: bool,
    /// The ego is already changing lanes around it: `Some(has already changed)`.
    pub circumventing: Option<bool>,
    /// Where the ego may change lanes.
    pub change: LaneChange,
}

/// (3,8): whether to change lanes for an obstruction (lines 1490, 1583-1621).
pub fn obstruction_lane_change(o: Option<Obstruction>) -> String {
    let stay = "No, the ego vehicle can stay on its current lane.".to_string();
    let Some(o) = o.filter(|o| o.in_ego_lane) else {
        return stay;
    };
    if let Some(done) = o.circumventing {
        let verb = if done {
            "has already changed"
        } else {
            "is changing"
        };
        return format!(
            "The ego vehicle {verb} to another lane to circumvent the {}.",
            o.name
        );
    }
    let side = match (o.change.left, o.change.right) {
        (false, false) => return stay,
        (false, true) => "the right lane",
        (true, false) => "the left lane",
        (true, true) => "either side",
    };
    format!(
        "The ego vehicle must change to {side} to circumvent the {}.",
        o.name
    )
}

/// (3,9): the obstacle on the road (lines 1493, 1627).
pub fn obstacle_on_road(name: Option<&str>) -> String {
    match name {
        None => "No, there is no obstacle on the current route.".to_string(),
        Some(n) => {
            let article = if n.starts_with(['a', 'e', 'i', 'o', 'u']) {
                "an"
            } else {
                "a"
            };
            format!("Yes, there is {article} {n} on the current road.")
        }
    }
}

/// (5,0): pedestrians ahead, counted in digits (lines 503-505).
pub fn pedestrians(n: usize) -> String {
    match n {
        0 => "There are no pedestrians.".to_string(),
        1 => "There is 1 pedestrian.".to_string(),
        n => format!("There are {n} pedestrians."),
    }
}

/// A vehicle's orientation (CARLA degrees, ego-relative, positive = clockwise) as (4,0)
/// says it (lines 2160-2168).
pub fn orientation(deg: f64) -> &'static str {
    if deg > -135.0 && deg < -45.0 {
        "is pointing leftwards"
    } else if deg > 45.0 && deg < 135.0 {
        "is pointing rightwards"
    } else if !(-135.0..=135.0).contains(&deg) {
        "is pointing towards the ego vehicle"
    } else {
        "is pointing in the same direction as the ego vehicle"
    }
}

/// Where another vehicle is, for (4,0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Location {
    /// Inside the junction the ego is in or approaches (Case A).
    InJunction,
    /// On a road the ego's route enters after its current junction (Case C).
    NextRoad,
    /// On another road (Case B), at lateral offset `right` m (ego frame, + right).
    OtherRoad {
        /// Lateral offset, m.
        right: f64,
    },
    /// On the ego's road, `lanes` to the right (negative: left), in a direction (Case D).
    SameRoad {
        /// Lanes to the right.
        lanes: i64,
        /// Its direction.
        dir: Direction,
    },
}

/// (4,0): where on the road a vehicle `desc` ("red car") is, from its location,
/// orientation (CARLA degrees) and whether it stands (< 0.5 m/s) (lines 2160-2384).
pub fn vehicle_location(desc: &str, at: Location, deg: f64, standing: bool) -> String {
    match at {
        Location::InJunction => {
            format!(
                "The {desc} is inside the upcoming junction and {}.",
                orientation(deg)
            )
        }
        Location::NextRoad => format!(
            "The {desc} is after the junction on the road the ego vehicle will enter. It {}.",
            orientation(deg)
        ),
        Location::OtherRoad { right } => {
            let side = if right < -JUNCTION_SIDE {
                "on the left side of the junction"
            } else if right > JUNCTION_SIDE {
                "on the right side of the junction"
            } else {
                "on the opposite side of the junction"
            };
            format!("The {desc} is {side} and {}.", towards_junction(right, deg))
        }
        Location::SameRoad { lanes, dir } => {
            let verb = if standing { "standing" } else { "driving" };
            let offset = |lanes: i64| {
                let n = lanes.unsigned_abs() as usize;
                format!(
                    "{} lane{} to the {} of",
                    number_word(n),
                    if n > 1 { "s" } else { "" },
                    if lanes > 0 { "right" } else { "left" }
                )
            };
            match (dir, lanes) {
                (Direction::Same, 0) => format!("The {desc} is on the same road {verb} on the lane of the ego vehicle."),
                (Direction::Same, k) => format!("The {desc} is on the same road {verb} in the same direction. It is {} the ego vehicle.", offset(k)),
                // Officially "It is 0 the ego vehicle." for an offset of 0, which our lanes never give.
                (Direction::Opposite, k) => format!("The {desc} is on the same road {verb} in the opposite direction. It is {} the ego vehicle.", offset(k)),
            }
        }
    }
}

/// `to_or_away_junction` of a vehicle on another road (lines 2256-2299), with the
/// official operator precedence: `o < -135` needs no lateral condition.
fn towards_junction(right: f64, deg: f64) -> &'static str {
    let (y, o) = (right, deg);
    let side = JUNCTION_SIDE;
    if (y < -side && o > 45.0 && o < 135.0) || (y > side && o > -135.0 && o < -45.0) {
        "is pointing towards the junction"
    } else if (y < -side && o > -135.0 && o < -45.0) || (y > side && o > 45.0 && o < 135.0) {
        "is pointing away from the junction"
    } else if (y > -side && y < side && o > 135.0) || o < -135.0 {
        "is pointing towards the junction"
    } else if y > -side && y < side && o > -45.0 && o < 45.0 {
        "is pointing away from the junction"
    } else {
        "is pointing in an unknown direction"
    }
}

/// (4,1): where a vehicle goes, by its heading words ("turning left") (lines 2089-2097).
pub fn vehicle_heading(desc: &str, heading: &str) -> String {
    format!("The {desc} is {heading}.")
}

/// (4,2): a vehicle's moving status (lines 2036-2046); `None` speed class = standing.
pub fn vehicle_moving(desc: &str, standing: bool, slow: bool, two_wheeler: bool) -> String {
    let status = match (standing, slow, two_wheeler) {
        (true, _, _) => "not moving",
        (false, true, true) => "moving slowly",
        (false, true, false) => "driving slowly",
        (false, false, true) => "moving",
        (false, false, false) => "driving",
    };
    format!("The {desc} is {status}.")
}

/// Whether a vehicle crosses the ego's path, for (4,3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Crossing {
    /// The leading vehicle right in front of the ego.
    InFront,
    /// It crosses the ego's path.
    Crosses,
    /// It does not.
    No,
}

/// (4,3) (lines 1854, 1900, 1932).
pub fn vehicle_crossing(desc: &str, c: Crossing) -> String {
    match c {
        Crossing::InFront => format!("Yes, the {desc} is right to the front of the ego vehicle, so the ego vehicle should pay attention to not crash into it."),
        Crossing::Crosses => format!("Yes, the {desc} is crossing the path of the ego vehicle."),
        Crossing::No => format!("No, the {desc} is not crossing paths with the ego vehicle."),
    }
}

/// `get_rough_position` of the braking answer (lines 756-792): note "of it", not "of the
/// ego vehicle", for the front.
pub fn brake_rough_position(right: f64) -> &'static str {
    if right > ROUGH_SIDE {
        "to the front right"
    } else if right < -ROUGH_SIDE {
        "to the front left"
    } else {
        "to the front of it"
    }
}

/// Where a braking answer places a vehicle: by its rough position, or on a side of the
/// junction when the ego is at one and the vehicle is on another road (lines 1040-1054).
pub fn brake_vehicle_place(right: f64, at_junction_other_road: bool) -> &'static str {
    if !at_junction_other_road {
        brake_rough_position(right)
    } else if right < -JUNCTION_SIDE {
        "on the left side of the junction"
    } else if right > JUNCTION_SIDE {
        "on the right side of the junction"
    } else {
        "on the opposite side of the junction"
    }
}

/// What (6,0) says the ego brakes for.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BrakeReason<'a> {
    /// Nothing.
    None,
    /// It is too fast (line 843).
    TooFast,
    /// The stop sign (line 846).
    StopSign,
    /// The light in this state (line 849 says "red"; we name a yellow one "yellow").
    Light(LightState),
    /// Crossing pedestrians: (stop rather than slow down, more than one) (lines 858, 863).
    Pedestrian {
        /// Stop (closer than 10 m) rather than slow down.
        stop: bool,
        /// More than one walker.
        several: bool,
    },
    /// A vehicle `desc` ("red car") at `place`, stopped for or followed (lines 1012-1072).
    Vehicle {
        /// "red car".
        desc: &'a str,
        /// From [`brake_vehicle_place`].
        place: &'a str,
        /// The verb: "stop", "brake", or `None` for "adjust its speed to the speed of".
        verb: Option<&'a str>,
    },
}

/// (6,0) (lines 825-1072).
pub fn brake(reason: BrakeReason) -> String {
    match reason {
        BrakeReason::None => "There is no reason for the ego vehicle to brake.".to_string(),
        BrakeReason::TooFast => "The ego vehicle should brake because it is too fast.".to_string(),
        BrakeReason::StopSign => {
            "The ego vehicle should stop because of the stop sign.".to_string()
        }
        BrakeReason::Light(s) => format!(
            "The ego vehicle should stop because of the traffic light that is {}.",
            s.name()
        ),
        BrakeReason::Pedestrian { stop, several } => format!(
            "The ego vehicle should {} because of the {} crossing the road.",
            if stop { "stop" } else { "slow down" },
            if several {
                "pedestrians that are"
            } else {
                "pedestrian that is"
            }
        ),
        BrakeReason::Vehicle {
            desc,
            place,
            verb: Some(v),
        } => format!("The ego vehicle should {v} because of the {desc} that is {place}."),
        BrakeReason::Vehicle {
            desc,
            place,
            verb: None,
        } => format!(
            "The ego vehicle should adjust its speed to the speed of the {desc} that is {place}."
        ),
    }
}

#[cfg(test)]
mod tests {
    //! Golden tests: for fixed facts each template gives the official sentence byte for
    //! byte. Each expected string is the literal of the cited line of
    //! `carla_vqa_generator.py` at 856cf0ad with its placeholders filled.
    use super::*;

    const SIG: Signal = Signal {
        distance: 8.0,
        leading: None,
        ego_stands: false,
        ego_speed: 8.0,
    };

    #[test]
    fn number_words_follow_graph_utils() {
        // graph_utils.py lines 184-203.
        assert_eq!(number_word(0), "zero");
        assert_eq!(number_word(2), "two");
        assert_eq!(number_word(10), "ten");
        assert_eq!(number_word(11), "11");
    }

    #[test]
    fn lane_counts_3_2() {
        // Lines 3246, 3248, 3252.
        assert_eq!(
            lane_count(Direction::Same, Some(1)),
            "There is one lane in the same direction."
        );
        assert_eq!(
            lane_count(Direction::Opposite, Some(2)),
            "There are two lanes in the opposite direction."
        );
        assert_eq!(
            lane_count(Direction::Opposite, Some(0)),
            "There are no lanes in the opposite direction."
        );
        assert_eq!(lane_count(Direction::Same, None), IN_JUNCTION);
        assert_eq!(
            lane_count_question(Direction::Opposite),
            "How many lanes are there in the opposite direction to the ego car?"
        );
    }

    #[test]
    fn lane_markings_3_4() {
        // Lines 3118, 3141.
        assert_eq!(
            lane_marking(Side::Left, Some(("yellow", "double solid"))),
            "The lane marking on the left side of the ego car is a yellow double solid lane."
        );
        assert_eq!(
            lane_marking(Side::Right, None),
            "There is no lane marking on the right side of the ego car."
        );
    }

    fn setting(left: bool, right: bool, same: usize, parking_right: bool) -> Option<LaneSetting> {
        Some(LaneSetting {
            change: LaneChange { left, right },
            same,
            parking_right,
        })
    }

    #[test]
    fn lane_changes_3_5() {
        // Lines 3033, 3035, 3037, 3039, 3041, 3068, 3070, 3078.
        let cases = [
            (setting(false, false, 1, false), "The ego vehicle can not change lanes since it is on a one lane road."),
            (setting(false, false, 2, false), "The ego vehicle is not allowed to change lanes to another driving lane."),
            (setting(false, true, 2, false), "The ego vehicle is allowed to change lanes to the right."),
            (setting(true, false, 2, false), "The ego vehicle is allowed to change lanes to the left."),
            (setting(true, true, 3, false), "The ego vehicle is allowed to change lanes to the left and right."),
            (setting(false, false, 1, true), "The ego vehicle can not change lanes since it is on a one lane road. But it could change to the parking lane on the right side of the road."),
            (setting(true, false, 2, true), "The ego vehicle is allowed to change lanes to the left. It could also change to the parking lane on the right side of the road."),
            (None, IN_JUNCTION),
        ];
        for (facts, official) in cases {
            assert_eq!(ego_lane_change(facts), official);
        }
    }

    #[test]
    fn others_lane_changes_3_6() {
        // Lines 2922, 2924, 2926, 2928, 2930, 2969, 2974, 2984.
        let cases = [
            (setting(false, false, 1, false), "There are no lane changes possible since the ego vehicle is on a one lane road."),
            (setting(false, false, 2, false), "There are no lane changes allowed from another driving lane into the ego lane."),
            (setting(false, true, 2, false), "Vehicles are allowed to change lanes from the right side."),
            (setting(true, false, 2, false), "Vehicles are allowed to change lanes from the left side."),
            (setting(true, true, 3, false), "Vehicles are allowed to change lanes from both sides."),
            (setting(false, false, 1, true), "There are no lane changes possible since the ego vehicle is on a one lane road. But vehicles that are parked on the right side of the road are allowed to change lanes into the ego lane."),
            (setting(true, false, 2, true), "Vehicles are allowed to change lanes from the left side. And vehicles that are parked on the right side of the road are allowed to change lanes into the ego lane."),
            (None, IN_JUNCTION),
        ];
        for (facts, official) in cases {
            assert_eq!(others_lane_change(facts), official);
        }
    }

    #[test]
    fn commands_4_3_and_3_1() {
        // Lines 1805-1825 and 3735-3742.
        assert_eq!(
            command_clause(RouteCommand::Straight, false),
            "drives straight at the next intersection"
        );
        assert_eq!(
            command_clause(RouteCommand::Left, true),
            "continues turning left at the current intersection"
        );
        assert_eq!(
            command_clause(RouteCommand::Straight, true),
            "continues driving straight at the current intersection"
        );
        assert_eq!(
            command_clause(RouteCommand::LaneChange(Side::Right, 23.7), false),
            "does a lane change to the right in 23 m"
        );
        assert_eq!(
            command_clause(RouteCommand::Follow, true),
            "follows the road"
        );
        assert_eq!(
            command_description(RouteCommand::Right),
            "go right at the next intersection"
        );
    }

    #[test]
    fn lanes_to_watch_3_1() {
        // Lines 3448, 3454, 3487, 3495, 3501, 3506, 3515, 3520, 3525, 3535, 3541, 3558, 3570.
        let road = |same, opposite, index, parking| {
            Some(RoadSetting {
                same,
                opposite,
                index,
                parking,
            })
        };
        let f = RouteCommand::Follow;
        let cases = [
            (RouteCommand::Left, None, "The ego vehicle should pay particular attention to traffic coming from the left side of the intersection and is going straight or turning left, traffic coming from the right and going straight or turning left and to oncoming traffic."),
            (RouteCommand::Right, None, "The ego vehicle should pay particular attention to traffic coming straight ahead from the left side of the intersection and to oncoming traffic turning left."),
            (RouteCommand::Straight, None, "The ego vehicle should pay particular attention to traffic coming from the left side of the intersection and is going straight or turning left, traffic coming from the right and going straight or turning right and to oncoming traffic turning left."),
            (f, None, "The ego vehicle should pay attention to other vehicles in the junction."),
            (f, road(1, 0, 0, true), "There are no other driving lanes to watch out for since the ego vehicle is on a one lane road. But the ego vehicle should watch out for the parking lane."),
            (f, road(1, 0, 0, false), "There are no other driving lanes to watch out for since the ego vehicle is on a one lane road."),
            (f, road(1, 1, 0, true), "The ego vehicle should watch out for traffic coming from the oncoming lane and for the parking lane."),
            (f, road(1, 1, 0, false), "The ego vehicle should watch out for traffic coming from the oncoming lane."),
            (f, road(2, 0, 1, false), "The ego vehicle should pay particular attention to traffic changing lanes from neighboring lanes."),
            (f, road(2, 2, 0, false), "The ego vehicle should pay particular attention to traffic changing lanes from neighboring lanes and for traffic coming from the oncoming lane."),
            (f, road(2, 2, 1, false), "The ego vehicle should pay particular attention to traffic changing lanes from neighboring lanes."),
            (RouteCommand::LaneChange(Side::Left, 20.0), road(2, 2, 1, false), "The ego vehicle should pay particular attention to traffic in the left-hand lane and wait for a gap to change lanes."),
            (RouteCommand::LaneChange(Side::Right, 20.0), road(2, 2, 0, false), "The ego vehicle should pay particular attention to traffic in the right-hand lane and wait for a gap to change lanes."),
        ];
        for (cmd, road, official) in cases {
            assert_eq!(lanes_to_watch(cmd, road), official, "{cmd:?} {road:?}");
        }
    }

    #[test]
    fn stop_sign_and_light_1_0_2_0_2_1() {
        // Lines 551, 558, 560, 619, 633, 651, 653.
        assert_eq!(
            stop_sign_affects(Some(false)),
            "Yes, the ego vehicle is affected by a stop sign, which has not been cleared yet."
        );
        assert_eq!(
            stop_sign_affects(Some(true)),
            "Yes, the ego vehicle was affected by a stop sign, which has already been cleared."
        );
        assert_eq!(
            stop_sign_affects(None),
            "No, the ego vehicle is not affected by a stop sign."
        );
        assert_eq!(
            light_affects(true),
            "Yes, the ego vehicle is affected by a traffic light."
        );
        assert_eq!(
            light_affects(false),
            "No, the ego vehicle is not affected by a traffic light."
        );
        assert_eq!(
            light_state(Some(LightState::Red)),
            "The traffic light is red."
        );
        assert_eq!(
            light_state(None),
            "There is no traffic light affecting the ego vehicle."
        );
    }

    #[test]
    fn light_actions_2_2() {
        // Lines 1248, 1286, 1292, 1297, 1314, 1319, 1324, 1338.
        let lead = Signal {
            leading: Some(6.0),
            ..SIG
        };
        let slow = Signal {
            ego_speed: 3.0,
            ..SIG
        };
        let stands = Signal {
            ego_stands: true,
            ego_speed: 0.0,
            ..SIG
        };
        let far = Signal {
            distance: 42.0,
            ..SIG
        };
        let cases = [
            (None, "There is no traffic light affecting the ego vehicle."),
            (Some((LightState::Green, lead)), "Based on the green traffic light the ego vehicle can maintain its speed and continue driving but should pay attention to the vehicle in front and adjust its speed accordingly."),
            (Some((LightState::Green, slow)), "The ego vehicle can accelerate and continue driving because the traffic light is green."),
            (Some((LightState::Yellow, lead)), "The ego vehicle should slow down and prepare to stop at the traffic light."),
            (Some((LightState::Red, lead)), "The ego vehicle should slow down and stop at the traffic light and stay behind other vehicles that are standing at the red light."),
            (Some((LightState::Red, SIG)), "The ego vehicle should slow down and stop at the traffic light."),
            (Some((LightState::Red, stands)), "The ego vehicle should remain stopped."),
            (Some((LightState::Green, far)), "The traffic light is too far away to affect the ego vehicle."),
        ];
        for (facts, official) in cases {
            assert_eq!(light_action(facts, false), official, "{facts:?}");
        }
        // A leading vehicle beyond the signal's bucket does not count.
        let lead_far = Signal {
            distance: 8.0,
            leading: Some(12.0),
            ..SIG
        };
        assert_eq!(
            light_action(Some((LightState::Red, lead_far)), false),
            "The ego vehicle should slow down and stop at the traffic light."
        );
        assert_eq!(
            LIGHT_TOO_FAR,
            light_action(Some((LightState::Red, far)), false)
        );
    }

    #[test]
    fn stop_sign_actions_1_1() {
        // Lines 1255, 1257, 1305, 1335.
        let lead = Signal {
            leading: Some(5.0),
            ..SIG
        };
        let stands = Signal {
            ego_stands: true,
            ..SIG
        };
        assert_eq!(
            stop_sign_action(None),
            "There is no stop sign affecting the ego vehicle."
        );
        assert_eq!(
            stop_sign_action(Some((true, SIG))),
            "The ego vehicle was affected by a stop sign, which has already been cleared."
        );
        assert_eq!(stop_sign_action(Some((false, lead))), "The ego vehicle should slow down and stop at the stop sign and stay behind other vehicles that are standing at the stop sign.");
        assert_eq!(
            stop_sign_action(Some((false, SIG))),
            "The ego vehicle should slow down and stop at the stop sign."
        );
        assert_eq!(
            stop_sign_action(Some((false, stands))),
            "The ego vehicle should remain stopped."
        );
    }

    #[test]
    fn obstructions_3_8_3_9() {
        // Lines 1490, 1493, 1602, 1621, 1627.
        let o = Obstruction {
            name: "construction warning",
            in_ego_lane: true,
            circumventing: None,
            change: LaneChange {
                left: true,
                right: false,
            },
        };
        assert_eq!(
            obstruction_lane_change(None),
            "No, the ego vehicle can stay on its current lane."
        );
        assert_eq!(
            obstruction_lane_change(Some(o)),
            "The ego vehicle must change to the left lane to circumvent the construction warning."
        );
        let both = Obstruction {
            change: LaneChange {
                left: true,
                right: true,
            },
            ..o
        };
        assert_eq!(
            obstruction_lane_change(Some(both)),
            "The ego vehicle must change to either side to circumvent the construction warning."
        );
        let changing = Obstruction {
            circumventing: Some(false),
            ..o
        };
        assert_eq!(
            obstruction_lane_change(Some(changing)),
            "The ego vehicle is changing to another lane to circumvent the construction warning."
        );
        let done = Obstruction {
            circumventing: Some(true),
            ..o
        };
        assert_eq!(obstruction_lane_change(Some(done)), "The ego vehicle has already changed to another lane to circumvent the construction warning.");
        let beside = Obstruction {
            in_ego_lane: false,
            ..o
        };
        assert_eq!(
            obstruction_lane_change(Some(beside)),
            "No, the ego vehicle can stay on its current lane."
        );
        assert_eq!(
            obstacle_on_road(None),
            "No, there is no obstacle on the current route."
        );
        assert_eq!(
            obstacle_on_road(Some("construction warning")),
            "Yes, there is a construction warning on the current road."
        );
        assert_eq!(
            obstacle_on_road(Some("accident")),
            "Yes, there is an accident on the current road."
        );
    }

    #[test]
    fn pedestrians_5_0() {
        // Lines 503, 505: digits, not words.
        assert_eq!(pedestrians(0), "There are no pedestrians.");
        assert_eq!(pedestrians(1), "There is 1 pedestrian.");
        assert_eq!(pedestrians(3), "There are 3 pedestrians.");
    }

    #[test]
    fn vehicle_locations_4_0() {
        // Lines 2218, 2316, 2349, 2374, 2379, 2384.
        let d = "red car";
        let same = |lanes| Location::SameRoad {
            lanes,
            dir: Direction::Same,
        };
        assert_eq!(
            vehicle_location(d, Location::InJunction, 90.0, false),
            "The red car is inside the upcoming junction and is pointing rightwards."
        );
        assert_eq!(vehicle_location(d, Location::NextRoad, 180.0, false), "The red car is after the junction on the road the ego vehicle will enter. It is pointing towards the ego vehicle.");
        assert_eq!(
            vehicle_location(d, Location::OtherRoad { right: -15.0 }, 90.0, false),
            "The red car is on the left side of the junction and is pointing towards the junction."
        );
        assert_eq!(vehicle_location(d, Location::OtherRoad { right: 15.0 }, 90.0, false), "The red car is on the right side of the junction and is pointing away from the junction.");
        assert_eq!(vehicle_location(d, Location::OtherRoad { right: 1.0 }, 170.0, false), "The red car is on the opposite side of the junction and is pointing towards the junction.");
        assert_eq!(vehicle_location(d, Location::OtherRoad { right: 1.0 }, 0.0, false), "The red car is on the opposite side of the junction and is pointing away from the junction.");
        assert_eq!(vehicle_location(d, Location::OtherRoad { right: 15.0 }, 0.0, false), "The red car is on the right side of the junction and is pointing in an unknown direction.");
        assert_eq!(
            vehicle_location(d, same(0), 0.0, true),
            "The red car is on the same road standing on the lane of the ego vehicle."
        );
        assert_eq!(vehicle_location(d, same(-2), 0.0, false), "The red car is on the same road driving in the same direction. It is two lanes to the left of the ego vehicle.");
        assert_eq!(vehicle_location(d, same(1), 0.0, false), "The red car is on the same road driving in the same direction. It is one lane to the right of the ego vehicle.");
        let opp = Location::SameRoad {
            lanes: -1,
            dir: Direction::Opposite,
        };
        assert_eq!(vehicle_location(d, opp, 180.0, false), "The red car is on the same road driving in the opposite direction. It is one lane to the left of the ego vehicle.");
    }

    #[test]
    fn vehicle_heading_moving_crossing_4_1_4_2_4_3() {
        // Lines 2089, 2097, 2036, 2039, 2041, 2044, 2046, 1854, 1900, 1932.
        assert_eq!(
            vehicle_heading("red car", "turning slightly left"),
            "The red car is turning slightly left."
        );
        assert_eq!(
            vehicle_moving("red car", true, true, false),
            "The red car is not moving."
        );
        assert_eq!(
            vehicle_moving("blue bicycle", false, true, true),
            "The blue bicycle is moving slowly."
        );
        assert_eq!(
            vehicle_moving("red car", false, true, false),
            "The red car is driving slowly."
        );
        assert_eq!(
            vehicle_moving("blue bicycle", false, false, true),
            "The blue bicycle is moving."
        );
        assert_eq!(
            vehicle_moving("red car", false, false, false),
            "The red car is driving."
        );
        assert_eq!(vehicle_crossing("red car", Crossing::InFront), "Yes, the red car is right to the front of the ego vehicle, so the ego vehicle should pay attention to not crash into it.");
        assert_eq!(
            vehicle_crossing("red car", Crossing::Crosses),
            "Yes, the red car is crossing the path of the ego vehicle."
        );
        assert_eq!(
            vehicle_crossing("red car", Crossing::No),
            "No, the red car is not crossing paths with the ego vehicle."
        );
    }

    #[test]
    fn braking_6_0() {
        // Lines 825, 843, 846, 849, 858, 863, 1012, 1019, 1054.
        assert_eq!(
            brake(BrakeReason::None),
            "There is no reason for the ego vehicle to brake."
        );
        assert_eq!(
            brake(BrakeReason::TooFast),
            "The ego vehicle should brake because it is too fast."
        );
        assert_eq!(
            brake(BrakeReason::StopSign),
            "The ego vehicle should stop because of the stop sign."
        );
        assert_eq!(
            brake(BrakeReason::Light(LightState::Red)),
            "The ego vehicle should stop because of the traffic light that is red."
        );
        assert_eq!(brake(BrakeReason::Pedestrian { stop: false, several: true }), "The ego vehicle should slow down because of the pedestrians that are crossing the road.");
        assert_eq!(
            brake(BrakeReason::Pedestrian {
                stop: true,
                several: false
            }),
            "The ego vehicle should stop because of the pedestrian that is crossing the road."
        );
        let front = brake_vehicle_place(0.5, false);
        assert_eq!(
            brake(BrakeReason::Vehicle {
                desc: "red car",
                place: front,
                verb: Some("stop")
            }),
            "The ego vehicle should stop because of the red car that is to the front of it."
        );
        assert_eq!(brake(BrakeReason::Vehicle { desc: "red car", place: brake_vehicle_place(3.0, false), verb: None }), "The ego vehicle should adjust its speed to the speed of the red car that is to the front right.");
        assert_eq!(brake(BrakeReason::Vehicle { desc: "red car", place: brake_vehicle_place(-12.0, true), verb: Some("brake") }), "The ego vehicle should brake because of the red car that is on the left side of the junction.");
    }
}
