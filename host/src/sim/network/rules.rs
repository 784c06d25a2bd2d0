//! The numbers the town generator draws from, each with where it comes from. None is
//! measured from a real town: they are chosen so that the towns look like the CARLA towns
//! the DriveLM-CARLA data was recorded in (a few blocks, 1-3 lanes, lights and stop signs,
//! parked cars and road works), and they are fixed, since every generated data set depends
//! on them through the seed.

use std::ops::Range;

/// The town generator's parameters.
#[derive(Clone, Debug)]
pub struct TownRules {
    /// Distance between neighbouring junctions, metres: city blocks of CARLA's Town03-05
    /// scale (uneven, so no two towns share a layout).
    pub block_length: Range<f64>,
    /// Lanes per direction are drawn as one of this many equally likely outcomes...
    pub lane_draws: i32,
    /// ...of which those below this give 1 lane (half: mostly single-lane streets, as in
    /// CARLA's towns)...
    pub lanes_one_below: i32,
    /// ...those below this 2 lanes, and the rest 3 (a few arterials).
    pub lanes_two_below: i32,
    /// Most lanes per direction of a stub road to the map edge (entries stay simple).
    pub stub_max_lanes: usize,
    /// Chance that a road between junctions bends sideways (one cosine bump).
    pub bend_chance: f64,
    /// Size of that bend, metres (either side).
    pub bend_size: Range<f64>,
    /// Raw centre-line sampling before resampling, metres.
    pub raw_step: f64,
    /// Space between the outermost lane and a junction's conflict square, metres.
    pub junction_margin: f64,
    /// Chance that a junction of at most two lanes per arm has stop signs instead of lights.
    pub stop_sign_chance: f64,
    /// Most lanes per arm of a junction that may have stop signs.
    pub stop_sign_max_lanes: usize,
    /// Green time per phase, seconds (a short urban cycle).
    pub green: Range<f64>,
    /// Yellow time, seconds: the usual urban amber (ITE's minimum of 3 s).
    pub yellow: f64,
    /// All-red clearance, seconds (the usual 1-2 s, at its upper end for wide junctions).
    pub all_red: f64,
    /// Speed limits, km/h, for roads of 1, 2 and 3+ lanes per direction (German / CARLA
    /// urban limits, higher on wider roads).
    pub speed_limits_kmh: [[f64; 3]; 3],
    /// Chance of a parking strip on each side of a road between junctions.
    pub parking_chance: f64,
    /// Where the first parked car may stand, metres from the road start.
    pub first_parked: Range<f64>,
    /// Gap between parking places, metres (a car plus manoeuvring room).
    pub parking_gap: Range<f64>,
    /// Chance that a parking place is taken.
    pub parking_taken: f64,
    /// No parking within this distance of the road end, metres (before the crosswalk).
    pub parking_end_clearance: f64,
    /// Chance that a multi-lane road has road works closing the start of its rightmost lane.
    pub closure_chance: f64,
    /// Length of the closed stretch, metres.
    pub closure_length: Range<f64>,
    /// Where the warning sign stands, metres into the lane.
    pub closure_start: f64,
    /// Spacing of the sign and the cones along the lane, metres.
    pub cone_spacing: f64,
    /// Cones' offset from the lane centre towards its left edge, metres.
    pub cone_lateral: f64,
    /// Warning sign footprint (length, width), metres.
    pub sign_size: (f64, f64),
    /// Cone footprint (length, width), metres.
    pub cone_size: (f64, f64),
    /// Connectors whose paths come closer than this conflict, metres: a car's width (2 m)
    /// plus a margin.
    pub conflict_distance: f64,
}

/// The rules every generated town follows.
pub const TOWN: TownRules = TownRules {
    block_length: 120.0..200.0,
    lane_draws: 10,
    lanes_one_below: 5,
    lanes_two_below: 8,
    stub_max_lanes: 2,
    bend_chance: 0.55,
    bend_size: 3.0..18.0,
    raw_step: 1.0,
    junction_margin: 3.0,
    stop_sign_chance: 0.4,
    stop_sign_max_lanes: 2,
    green: 7.0..11.0,
    yellow: 3.0,
    all_red: 2.0,
    speed_limits_kmh: [[30.0, 40.0, 50.0], [40.0, 50.0, 60.0], [50.0, 60.0, 70.0]],
    parking_chance: 0.35,
    first_parked: 12.0..25.0,
    parking_gap: 6.5..9.0,
    parking_taken: 0.6,
    parking_end_clearance: 15.0,
    closure_chance: 0.3,
    closure_length: 25.0..45.0,
    closure_start: 3.0,
    cone_spacing: 4.0,
    cone_lateral: 1.3,
    sign_size: (0.6, 1.8),
    cone_size: (0.4, 0.4),
    conflict_distance: 2.6,
};
