//! What the answers of one key frame claim, read back into a few classes (moving or
//! standing, an action, a braking cause), per object and for the ego vehicle. The rules
//! compare these classes; they are read from the answer sentences, so the checker judges
//! a file by its text alone, as a model trained on it would see it.
//!
//! Node ids are DriveLM-CARLA's `(chain, layer)` (`cluster`, `layer` of the QA); a file
//! without them (DriveLM-nuScenes) yields no claims and so no checks.

use crate::agent::ctag;
use crate::dataset::{KeyFrame, Qa};

/// DriveLM-CARLA's per-object chain (one node per important object and question).
const OBJECT_CHAIN: u8 = 4;

/// Whether an answer says something moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// Driving, moving, walking, going ahead or turning.
    Moving,
    /// Standing, stopped, parked, not moving.
    Standing,
}

/// Which way an answer says something goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Heading {
    /// Straight on.
    Straight,
    /// To the left.
    Left,
    /// To the right.
    Right,
}

/// What an answer tells the ego vehicle to do, coarsely.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Stop or stay stopped.
    Stop,
    /// Slow down, brake, yield, keep a distance.
    Slow,
    /// Keep going or speed up.
    Go,
}

/// The claims about one important object (a c-tag).
#[derive(Debug, Clone, Default)]
pub struct ObjectClaims<'a> {
    /// The c-tag.
    pub tag: &'a str,
    /// (4,0): where it is on the road.
    pub position: Option<&'a str>,
    /// (4,1): where it is going.
    pub heading: Option<&'a str>,
    /// (4,2): its moving status.
    pub moving: Option<&'a str>,
    /// (4,3): whether it crosses the ego's path.
    pub crossing: Option<&'a str>,
    /// (4,4): its nuScenes-style moving status.
    pub status: Option<&'a str>,
    /// (4,7): the ego's action because of it.
    pub action: Option<&'a str>,
    /// (0,1): the ego's action in the notice list, the clause after "should".
    pub notice: Option<&'a str>,
}

/// The claims of one key frame.
#[derive(Debug, Clone, Default)]
pub struct FrameClaims<'a> {
    /// Per important object, in order of first mention.
    pub objects: Vec<ObjectClaims<'a>>,
    /// (2,0): is the ego affected by a traffic light, with the objects it names.
    pub light_affects: Option<(&'a str, Vec<&'a str>)>,
    /// (2,1): the state of the light.
    pub light_state: Option<&'a str>,
    /// (2,2): what to do because of the light.
    pub light_action: Option<&'a str>,
    /// (6,0): does the ego need to brake, and why.
    pub brake: Option<&'a str>,
    /// (6,1): safe actions.
    pub safe: Option<&'a str>,
    /// The behaviour answer.
    pub behavior: Option<&'a str>,
    /// Whether the frame's important objects hold a traffic light.
    pub has_light_object: bool,
}

fn node(qa: &Qa) -> Option<(u8, u8)> {
    let small = |v: &serde_json::Value| v.as_u64().and_then(|n| u8::try_from(n).ok());
    Some((small(&qa.cluster)?, small(&qa.layer)?))
}

fn object_tags(qa: &Qa) -> Vec<&str> {
    qa.extra
        .get("object_tags")
        .and_then(|v| v.as_array())
        .map(|a| a.iter().filter_map(|t| t.as_str()).collect())
        .unwrap_or_default()
}

/// The object a per-object QA is about: its one `object_tags` entry, else the one c-tag of
/// its question.
fn subject(qa: &Qa) -> Option<&str> {
    match object_tags(qa).as_slice() {
        [one] => Some(one),
        [] => match ctag::distinct(&qa.q).ok()?.as_slice() {
            [one] => Some(one),
            _ => None,
        },
        _ => None,
    }
}

impl<'a> FrameClaims<'a> {
    /// Reads the claims of a key frame's answers.
    pub fn of(frame: &'a KeyFrame) -> FrameClaims<'a> {
        let mut out = FrameClaims {
            has_light_object: frame.key_object_infos.iter().flatten().any(|(_, o)| {
                let d = o.visual_description.to_ascii_lowercase();
                d.contains("light") && o.category != "Vehicle"
            }),
            ..FrameClaims::default()
        };
        for (_, _, qa) in frame.qa.in_order() {
            let Some(id) = node(qa) else { continue };
            let a = qa.a.as_str();
            match id {
                (2, 0) => out.light_affects = Some((a, object_tags(qa))),
                (2, 1) => out.light_state = Some(a),
                (2, 2) => out.light_action = Some(a),
                (6, 0) => out.brake = Some(a),
                (6, 1) => out.safe = Some(a),
                (7, 0) => out.behavior = Some(a),
                (0, 1) => out.read_notice(a),
                (OBJECT_CHAIN, layer) => {
                    if let Some(tag) = subject(qa) {
                        let o = out.object(tag);
                        let slot = match layer {
                            0 => &mut o.position,
                            1 => &mut o.heading,
                            2 => &mut o.moving,
                            3 => &mut o.crossing,
                            4 => &mut o.status,
                            7 => &mut o.action,
                            _ => continue,
                        };
                        slot.get_or_insert(a);
                    }
                }
                _ => {}
            }
        }
        out
    }

    fn object(&mut self, tag: &'a str) -> &mut ObjectClaims<'a> {
        match self.objects.iter().position(|o| o.tag == tag) {
            Some(i) => &mut self.objects[i],
            None => {
                self.objects.push(ObjectClaims {
                    tag,
                    ..ObjectClaims::default()
                });
                self.objects.last_mut().expect("just pushed")
            }
        }
    }

    /// "Firstly notice that <c1,...>. The object is ..., so the ego vehicle should X.
    /// Secondly notice that <c2,...>. ...": each tag's segment, the clause after "should".
    fn read_notice(&mut self, answer: &'a str) {
        let Ok(tags) = ctag::find(answer) else { return };
        for (k, t) in tags.iter().enumerate() {
            let end = tags.get(k + 1).map_or(answer.len(), |n| n.offset);
            let segment = &answer[t.offset + t.text.len()..end];
            if let Some(at) = segment.find("should ") {
                let clause = &segment[at + "should ".len()..];
                let clause = clause.split('.').next().unwrap_or(clause);
                self.object(t.text).notice.get_or_insert(clause);
            }
        }
    }
}

pub(super) fn has_any(text: &str, words: &[&str]) -> bool {
    words.iter().any(|w| text.contains(w))
}

/// Moving or standing, as a position, moving-status or nuScenes-status answer says.
pub fn motion(answer: &str) -> Option<Motion> {
    let a = answer.to_ascii_lowercase();
    if has_any(&a, &["not moving", "standing", "stopped", "parked"]) {
        Some(Motion::Standing)
    } else if has_any(
        &a,
        &[
            "driving",
            "moving",
            "walking",
            "going ahead",
            "turn left",
            "turn right",
            "turning",
        ],
    ) {
        Some(Motion::Moving)
    } else {
        None
    }
}

/// The heading an answer gives ("turning (slightly) left", "Turn left.", "going straight").
pub fn heading(answer: &str) -> Option<Heading> {
    let a = answer.to_ascii_lowercase();
    if has_any(&a, &["turning left", "turning slightly left", "turn left"]) {
        Some(Heading::Left)
    } else if has_any(
        &a,
        &["turning right", "turning slightly right", "turn right"],
    ) {
        Some(Heading::Right)
    } else if has_any(&a, &["going straight", "going ahead"]) {
        Some(Heading::Straight)
    } else {
        None
    }
}

/// The action an action clause or answer names; stopping wins over slowing ("slow down
/// and stop" stops), either over going.
pub fn action(text: &str) -> Option<Action> {
    let a = text.to_ascii_lowercase();
    let a = a
        .strip_prefix("the action is to ")
        .map(|rest| rest.split('.').next().unwrap_or(rest))
        .unwrap_or(&a);
    if has_any(a, &["stop", "stay behind", "wait"]) && !a.contains("without stopping") {
        Some(Action::Stop)
    } else if has_any(
        a,
        &[
            "slow down",
            "decelerat",
            "brake",
            "yield",
            "safe distance",
            "adjust its speed",
        ],
    ) {
        Some(Action::Slow)
    } else if has_any(
        a,
        &[
            "keep going",
            "accelerat",
            "continue",
            "maintain",
            "drive on",
        ],
    ) {
        Some(Action::Go)
    } else {
        None
    }
}

/// The actions of a comma-separated list answer ("Slow down and stop, keep the lane.").
pub fn actions(list: &str) -> Vec<Action> {
    list.trim_end_matches('.')
        .split(", ")
        .filter_map(action)
        .collect()
}

/// Whether a braking answer says there is nothing to brake for.
pub fn no_brake(answer: &str) -> bool {
    answer.to_ascii_lowercase().contains("no reason")
}

/// Whether a behaviour answer says the ego will not move.
pub fn ego_standing(behavior: &str) -> bool {
    behavior.to_ascii_lowercase().contains("not moving")
}

/// Whether an answer is a yes.
pub fn yes(answer: &str) -> bool {
    answer.trim_start().to_ascii_lowercase().starts_with("yes")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_of_the_generators_sentences() {
        assert_eq!(
            motion("The dark green van is not moving."),
            Some(Motion::Standing)
        );
        assert_eq!(motion("Going ahead."), Some(Motion::Moving));
        assert_eq!(motion("Stopped."), Some(Motion::Standing));
        assert_eq!(
            heading("The orange truck is turning slightly right."),
            Some(Heading::Right)
        );
        assert_eq!(action("The action is to stop. The reason is to follow the traffic rules, which has a high probability."), Some(Action::Stop));
        assert_eq!(action("keep a safe distance"), Some(Action::Slow));
        assert_eq!(action("The action is to keep going at the same speed. The reason is there is no safety issue."), Some(Action::Go));
        assert_eq!(
            actions("Slow down and stop, keep the lane."),
            vec![Action::Stop]
        );
        assert_eq!(
            actions("Accelerate, go ahead without stopping, back up."),
            vec![Action::Go]
        );
        assert!(no_brake("There is no reason for the ego vehicle to brake."));
        // DriveLM-CARLA's junction positions claim no motion.
        assert_eq!(
            motion("The red car is inside the upcoming junction and is pointing leftwards."),
            None
        );
        assert_eq!(
            action("The ego vehicle should remain stopped and stay behind other vehicles that are standing at the red light."),
            Some(Action::Stop)
        );
    }
}
