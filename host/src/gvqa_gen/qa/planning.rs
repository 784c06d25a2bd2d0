//! Planning (P3): what the ego should do and why. One function per group of questions:
//! the signals (1,1) and (2,2), the obstruction (3,8), the per-object questions, the
//! braking question (6,0), the safe and dangerous actions (6,1) and (6,2).

use super::carla::{self, BrakeReason, Crossing, LaneChange, Signal, SIGNAL_BUCKETS};
use super::facts::{
    affecting_light, affecting_stop_sign, Intent, ObjectAction, CONSTRUCTION_NAME, STANDING_SPEED,
};
use super::{lane_setting, node, route_command, ObjectFacts, Relation};
use crate::dataset::Stage;
use crate::gvqa_gen::graph::Node;
use crate::gvqa_gen::objects::{Object, ObjectKind};
use crate::gvqa_gen::view::{FrameView, JunctionPlace};
use crate::sim::actor::ActorClass;
use crate::sim::expert::Cause;
use crate::sim::network::LightState;
use drivelm_core::behavior::{SpeedBin, SteerBin};

const P: Stage = Stage::Planning;

/// Closer than this (m) to its junction the braking answer places a vehicle on another
/// road by the side of the junction (`carla_vqa_generator.py` line 1030).
const BRAKE_AT_JUNCTION: f64 = 10.0;
/// Closer than this (m) a crossing pedestrian makes the ego stop rather than slow down
/// (`carla_vqa_generator.py` lines 850-856).
const PEDESTRIAN_STOP_DISTANCE: f64 = 10.0;
/// Lateral half-width (m) of the ego's own lane for the collision-action question (4,8),
/// and how far out (m) the neighbouring lanes reach.
const OWN_LANE_HALF: f64 = 2.5;
const NEXT_LANE_OUTER: f64 = 6.0;
/// How far ahead or behind (m) a vehicle in a neighbouring lane is beside the ego.
const BESIDE_RANGE: f64 = 15.0;

/// What every planning question of a frame reads.
struct Planning<'a> {
    v: &'a FrameView<'a>,
    objects: &'a [Object],
    facts: &'a [ObjectFacts],
    intent: Intent,
    /// The light that affects the ego.
    light: Option<LightState>,
    /// The leading vehicle in the ego's lane.
    lead: Option<&'a Object>,
}

pub(super) fn add(v: &FrameView, objects: &[Object], facts: &[ObjectFacts], out: &mut Vec<Node>) {
    let lead = objects
        .iter()
        .zip(facts)
        .find(|(_, f)| f.is_leading && matches!(f.relation, Relation::SameDirection(0)))
        .map(|(o, _)| o);
    let p = Planning {
        v,
        objects,
        facts,
        intent: Intent::of(v),
        light: affecting_light(v, objects),
        lead,
    };
    p.signals(out);
    p.obstruction(out);
    p.per_object(out);
    p.braking(out);
    p.safe_and_dangerous(out);
}

impl Planning<'_> {
    /// What the signal answers read about a signal `distance` m away.
    fn signal(&self, distance: f64) -> Signal {
        Signal {
            distance,
            leading: self.lead.map(|o| o.pos[1]),
            ego_stands: self.intent == Intent::Standing,
            ego_speed: self.v.frame.ego.speed,
        }
    }

    /// The c-tags of the stop sign (`sign`) or of the light.
    fn signal_tags(&self, sign: bool) -> Vec<String> {
        self.objects
            .iter()
            .filter(|o| match o.kind {
                ObjectKind::StopSign(_) => sign,
                ObjectKind::Light(_) => !sign,
                _ => false,
            })
            .map(|o| o.tag.clone())
            .collect()
    }

    /// (1,1) and (2,2), always asked.
    fn signals(&self, out: &mut Vec<Node>) {
        let sign = affecting_stop_sign(self.v).map(|(dist, cleared)| (cleared, self.signal(dist)));
        out.push(node(
            P,
            1,
            1,
            "What should the ego vehicle do based on the stop sign?",
            carla::stop_sign_action(sign),
            if sign.is_some() {
                self.signal_tags(true)
            } else {
                vec![]
            },
        ));
        let brakes = self.intent.brakes();
        // What the ego does at the light is what it does in its future (`intent`): a red or
        // yellow light it does not brake for yet is too far away to act on, or (yellow) too
        // close to stop for.
        let a = match (self.light, self.v.light) {
            (Some(LightState::Red), _) if !brakes => carla::LIGHT_TOO_FAR.to_string(),
            (Some(LightState::Yellow), Some((_, dist, _))) if !brakes => {
                if dist < SIGNAL_BUCKETS[SIGNAL_BUCKETS.len() - 1] {
                    carla::LIGHT_PASS.to_string()
                } else {
                    carla::LIGHT_TOO_FAR.to_string()
                }
            }
            (Some(state), Some((_, dist, _))) => {
                let acts = state != LightState::Green && brakes;
                carla::light_action(Some((state, self.signal(dist))), acts)
            }
            _ => carla::light_action(None, false),
        };
        out.push(node(
            P,
            2,
            2,
            "What should the ego vehicle do based on the traffic light?",
            a,
            if self.light.is_some() {
                self.signal_tags(false)
            } else {
                vec![]
            },
        ));
    }

    /// (3,8). Our routes never enter a closed lane (they change lanes before or after it),
    /// so the obstruction stands beside the ego's lane and it stays on its own.
    fn obstruction(&self, out: &mut Vec<Node>) {
        let v = self.v;
        let net = &v.ep.world.net;
        let obstruction = v.lane.filter(|_| !v.obstacles.is_empty()).map(|l| {
            let in_ego_lane = v.obstacles.iter().any(|o| {
                net.statics.iter().any(|s| {
                    s.id == o.id && net.road_of(s.lane) == Some((l.road, l.forward, l.index))
                })
            });
            let none = LaneChange {
                left: false,
                right: false,
            };
            carla::Obstruction {
                name: CONSTRUCTION_NAME,
                in_ego_lane,
                circumventing: l.changing_to.map(|_| false),
                change: lane_setting(v).map_or(none, |s| s.change),
            }
        });
        out.push(node(
            P,
            3,
            8,
            "Does the ego vehicle need to change lanes or deviate from the lane center due to an upcoming obstruction?",
            carla::obstruction_lane_change(obstruction),
            vec![],
        ));
    }

    /// (4,3), (4,8) and (4,7) per object, then the priority list (0,2).
    fn per_object(&self, out: &mut Vec<Node>) {
        let in_junction = self.v.junction == JunctionPlace::Inside;
        let clause = carla::command_clause(route_command(self.v), in_junction);
        for (o, f) in self.objects.iter().zip(self.facts) {
            let tag = vec![o.tag.clone()];
            if matches!(o.kind, ObjectKind::Actor(_)) {
                let dsc = o.description.trim_end_matches('.').to_lowercase();
                out.push(node(
                    P,
                    4,
                    3,
                    format!(
                        "The ego vehicle {clause}. Is {} potentially crossing the path of the ego vehicle?",
                        o.phrase
                    ),
                    carla::vehicle_crossing(&dsc, crossing(f)),
                    tag.clone(),
                ));
                out.push(node(
                    P,
                    4,
                    8,
                    format!(
                        "What actions taken by the ego vehicle can lead to a collision with {}?",
                        o.tag
                    ),
                    collision_action(o.pos, f.in_path),
                    tag.clone(),
                ));
            }
            out.push(node(
                P,
                4,
                7,
                format!("What actions could the ego vehicle take based on {}? Why take this action and what's the probability?", o.tag),
                object_action(o, f),
                tag,
            ));
        }
        if !self.objects.is_empty() {
            let tags: Vec<String> = self.objects.iter().map(|o| o.tag.clone()).collect();
            out.push(node(
                P,
                0,
                2,
                "What is the priority of the objects that the ego vehicle should consider?(in descending order)",
                format!("{}.", tags.join(", ")),
                tags,
            ));
        }
    }

    /// The cause the braking answer names. The expert's active constraint names it; where
    /// it names the road ahead (or nothing) while a light that is not green or an
    /// uncleared stop sign affects the ego, that is what holds the ego.
    fn brake_cause(&self) -> Option<Cause> {
        let cause = self.v.frame.decision.reduced_by.map(|r| r.0);
        if !matches!(cause, Some(Cause::RoadAhead) | None) {
            cause
        } else if matches!(self.light, Some(LightState::Red | LightState::Yellow)) {
            Some(Cause::TrafficLight)
        } else if self.v.stop_sign.is_some_and(|(_, cleared, _)| !cleared) {
            Some(Cause::StopSign)
        } else {
            cause
        }
    }

    /// The braking answer about vehicle `o`: a leading vehicle is placed by its rough
    /// position, another one on another road by its side of the junction the ego is at
    /// (lines 1007-1054).
    fn brake_for_vehicle(&self, o: &Object, verb: Option<&str>, leading: bool) -> String {
        let at_junction = match self.v.junction {
            JunctionPlace::Inside => true,
            JunctionPlace::Before(dist) => dist < BRAKE_AT_JUNCTION,
            JunctionPlace::Away => false,
        };
        let other_road = self
            .objects
            .iter()
            .position(|x| std::ptr::eq(x, o))
            .is_some_and(|i| {
                !matches!(
                    self.facts[i].relation,
                    Relation::SameDirection(_) | Relation::Opposite(_)
                )
            });
        let desc = o.description.trim_end_matches('.').to_lowercase();
        let place = carla::brake_vehicle_place(o.pos[0], at_junction && other_road && !leading);
        carla::brake(BrakeReason::Vehicle {
            desc: &desc,
            place,
            verb,
        })
    }

    /// The braking answer for `cause`, the object behind it being `cause_obj`.
    fn brake_answer(&self, cause: Option<Cause>, cause_obj: Option<&Object>) -> String {
        let stops = self.intent.stops();
        if !self.intent.brakes() {
            return carla::brake(BrakeReason::None);
        }
        match cause {
            Some(Cause::TrafficLight) => carla::brake(BrakeReason::Light(
                self.light
                    .or(self.v.light.map(|l| l.0))
                    .unwrap_or(LightState::Red),
            )),
            Some(Cause::StopSign) => carla::brake(BrakeReason::StopSign),
            Some(Cause::Pedestrian) => {
                // Officially "stop" within 10 m (lines 850-863); also when the ego stops.
                let near = self
                    .v
                    .frame
                    .decision
                    .reduced_by
                    .is_some_and(|r| r.2 < PEDESTRIAN_STOP_DISTANCE);
                let several = self
                    .objects
                    .iter()
                    .filter(|o| o.actor().is_some_and(|a| a.class == ActorClass::Pedestrian))
                    .count()
                    > 1;
                carla::brake(BrakeReason::Pedestrian {
                    stop: near || stops,
                    several,
                })
            }
            Some(Cause::LeadingVehicle) => match cause_obj {
                Some(o) if stops || o.actor().is_some_and(|a| a.speed < STANDING_SPEED) => {
                    self.brake_for_vehicle(o, Some("stop"), true)
                }
                Some(o) => self.brake_for_vehicle(o, None, true),
                None => {
                    "The ego vehicle should adjust its speed to the vehicle in front.".to_string()
                }
            },
            Some(Cause::CrossingVehicle) | Some(Cause::RightOfWay) => match cause_obj {
                Some(o) => {
                    self.brake_for_vehicle(o, Some(if stops { "stop" } else { "brake" }), false)
                }
                None => {
                    "The ego vehicle should yield because of a vehicle that could cross its path."
                        .to_string()
                }
            },
            Some(Cause::StaticObject) => {
                "The ego vehicle should slow down because of an obstacle on its path.".to_string()
            }
            // The official generator leaves a standing ego without a reason to brake,
            // which contradicts its standing behaviour.
            Some(Cause::RoadAhead) | None if self.intent == Intent::Standing => {
                "The ego vehicle should remain stopped.".to_string()
            }
            Some(Cause::RoadAhead) | None => carla::brake(BrakeReason::TooFast),
        }
    }

    /// (6,0), after DriveLM-CARLA's, tagged with what it names.
    fn braking(&self, out: &mut Vec<Node>) {
        let cause_obj = self.v.frame.decision.reduced_by.and_then(|(_, id, _)| {
            self.objects
                .iter()
                .find(|o| o.actor().is_some_and(|a| a.id == id && id != 0))
        });
        let cause = self.brake_cause();
        let brakes = self.intent.brakes();
        let tags = match (cause_obj, cause) {
            (Some(o), _) => vec![o.tag.clone()],
            (None, Some(Cause::TrafficLight)) if brakes => self.signal_tags(false),
            (None, Some(Cause::StopSign)) if brakes => self.signal_tags(true),
            _ => vec![],
        };
        out.push(node(
            P,
            6,
            0,
            "Does the ego vehicle need to brake? Why?",
            self.brake_answer(cause, cause_obj),
            tags,
        ));
    }

    /// (6,1) and (6,2) from the expert's actual future: the safe speed action is what the
    /// ego does (`intent`), like the braking answer.
    fn safe_and_dangerous(&self, out: &mut Vec<Node>) {
        let b = self.v.behavior;
        let turning = match b.steer {
            SteerBin::Left2 | SteerBin::Left1 => Some("turn left"),
            SteerBin::Right2 | SteerBin::Right1 => Some("turn right"),
            SteerBin::Straight => None,
        };
        let mut safe: Vec<String> = vec![match self.intent {
            Intent::Standing => "remain stopped",
            Intent::Stopping => "slow down and stop",
            Intent::Slowing => "decelerate gradually",
            Intent::Accelerating => "accelerate",
            Intent::Keeping => "keep going at the same speed",
        }
        .into()];
        if let Some(t) = turning {
            safe.push(format!("{t} along the route"));
        } else if b.speed != SpeedBin::Slow2 {
            safe.push("keep the lane".into());
        }
        let mut danger: Vec<String> = Vec::new();
        if self.intent.stops() || self.facts.iter().any(|f| f.is_cause) {
            danger.push("accelerate".into());
            danger.push("go ahead without stopping".into());
        } else {
            danger.push("brake suddenly".into());
        }
        danger.push(
            match turning {
                Some("turn left") => "turn right",
                Some(_) => "turn left",
                None => "back up",
            }
            .into(),
        );
        out.push(node(
            P,
            6,
            1,
            "In this scenario, what are safe actions to take for the ego vehicle?",
            sentence_list(&safe),
            vec![],
        ));
        out.push(node(
            P,
            6,
            2,
            "In this scenario, what are dangerous actions to take for the ego vehicle?",
            sentence_list(&danger),
            vec![],
        ));
    }
}

/// (4,3)'s answer class: "right to the front" only for the ego's own lane; anything else
/// in the path crosses it.
fn crossing(f: &ObjectFacts) -> Crossing {
    if !f.in_path {
        Crossing::No
    } else if f.crossing || f.relation != Relation::SameDirection(0) {
        Crossing::Crosses
    } else {
        Crossing::InFront
    }
}

/// (4,8): the ego's action that would hit a road user at ego-frame `p` (+x right, +y ahead).
fn collision_action(p: [f64; 2], in_path: bool) -> &'static str {
    let beside = p[1].abs() < BESIDE_RANGE;
    if p[1] > 0.0 && p[0].abs() < OWN_LANE_HALF {
        "Accelerating and driving straight ahead."
    } else if p[1] < 0.0 && p[0].abs() < OWN_LANE_HALF {
        "Braking suddenly."
    } else if p[0] <= -OWN_LANE_HALF && p[0] > -NEXT_LANE_OUTER && beside {
        "Changing to the left lane."
    } else if p[0] >= OWN_LANE_HALF && p[0] < NEXT_LANE_OUTER && beside {
        "Changing to the right lane."
    } else if in_path {
        "Accelerating and driving on without yielding."
    } else {
        "No such action will lead to a collision."
    }
}

/// (4,7): what the ego should do because of object `o`, and why (DriveLM-nuScenes' form).
fn object_action(o: &Object, f: &ObjectFacts) -> String {
    let rules = "The reason is to follow the traffic rules, which has a high probability.";
    let noun = o.noun();
    let traffic_sign = matches!(o.kind, ObjectKind::Light(_) | ObjectKind::StopSign(_));
    match f.action {
        ObjectAction::Stop | ObjectAction::SlowDownAndStop if traffic_sign => {
            format!("The action is to {}. {rules}", f.action.verb())
        }
        ObjectAction::Stop | ObjectAction::SlowDownAndStop => format!("The action is to stop. The reason is to avoid a collision with the {noun}, which has a high probability."),
        ObjectAction::SlowDown => format!("The action is to slow down. The reason is to keep a safe distance from the {noun}, which has a high probability."),
        ObjectAction::KeepWatching => format!("The action is to keep going while watching the {noun}. The reason is that it does not force the ego vehicle to brake yet, which has a high probability."),
        ObjectAction::Keep => "The action is to keep going at the same speed. The reason is there is no safety issue, which has a high probability.".to_string(),
    }
}

/// "Slow down and stop, keep the lane.": the items joined, capitalised, with a full stop.
fn sentence_list(items: &[String]) -> String {
    let s = items.join(", ");
    let mut c = s.chars();
    match c.next() {
        Some(f) => format!("{}{}.", f.to_uppercase(), c.as_str()),
        None => String::new(),
    }
}
