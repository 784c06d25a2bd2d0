//! `drivelm check-data`: answers of one key frame that contradict each other. A model
//! trained on generated data cannot fit a contradiction, and the evaluation scores it at
//! random, so the generator's output is checked rule by rule ([`rules::RULES`]) on the
//! claims its answers make ([`claims`]).

pub mod claims;
pub mod rules;

use crate::dataset::DriveLmData;
use claims::FrameClaims;
use serde::Serialize;

/// One rule's figures over a file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RuleReport {
    /// The rule's name.
    pub name: &'static str,
    /// What it finds.
    pub description: &'static str,
    /// Items (frames or objects) it could check.
    pub checked: usize,
    /// Contradictions found.
    pub contradictions: usize,
    /// The first few, `frame id: detail`.
    pub examples: Vec<String>,
}

/// The figures of a file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// Key frames read.
    pub frames: usize,
    /// Per rule, in [`rules::RULES`] order.
    pub rules: Vec<RuleReport>,
}

impl CheckReport {
    /// Contradictions over all rules.
    pub fn contradictions(&self) -> usize {
        self.rules.iter().map(|r| r.contradictions).sum()
    }

    /// Checks over all rules.
    pub fn checked(&self) -> usize {
        self.rules.iter().map(|r| r.checked).sum()
    }

    /// The report as text: a line per rule, then its examples.
    pub fn render(&self) -> String {
        let mut out = format!("{} key frames\n", self.frames);
        out.push_str(&format!(
            "{:<26} {:>9} {:>9}  what\n",
            "rule", "found", "checked"
        ));
        for r in &self.rules {
            out.push_str(&format!(
                "{:<26} {:>9} {:>9}  {}\n",
                r.name, r.contradictions, r.checked, r.description
            ));
        }
        out.push_str(&format!(
            "{:<26} {:>9} {:>9}\n",
            "all",
            self.contradictions(),
            self.checked()
        ));
        for r in self.rules.iter().filter(|r| !r.examples.is_empty()) {
            out.push_str(&format!("\n{}:\n", r.name));
            for e in &r.examples {
                out.push_str(&format!("  {e}\n"));
            }
        }
        out
    }
}

/// Checks every key frame of `data`, keeping up to `examples` examples per rule.
pub fn check(data: &DriveLmData, examples: usize) -> CheckReport {
    let mut report = CheckReport {
        frames: 0,
        rules: rules::RULES
            .iter()
            .map(|r| RuleReport {
                name: r.name,
                description: r.description,
                checked: 0,
                contradictions: 0,
                examples: Vec::new(),
            })
            .collect(),
    };
    let mut outcomes = Vec::new();
    for (scene, s) in data {
        for (frame, kf) in &s.key_frames {
            report.frames += 1;
            let claims = FrameClaims::of(kf);
            for (rule, r) in rules::RULES.iter().zip(&mut report.rules) {
                outcomes.clear();
                (rule.check)(&claims, &mut outcomes);
                r.checked += outcomes.len();
                for detail in outcomes.iter().flatten() {
                    r.contradictions += 1;
                    if r.examples.len() < examples {
                        r.examples.push(format!("{scene}_{frame}: {detail}"));
                    }
                }
            }
        }
    }
    report
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::{KeyFrame, Qa, Scene, Stage};
    use serde_json::json;

    const CAR: &str = "<c1,CAM_FRONT,100.0,120.0>";
    const LIGHT: &str = "<c2,CAM_FRONT,150.0,40.0>";

    fn qa(node: (u8, u8), q: &str, a: &str, tags: &[&str]) -> Qa {
        let mut x = Qa::new(q, a);
        x.cluster = json!(node.0);
        x.layer = json!(node.1);
        x.extra.insert("object_tags".into(), json!(tags));
        x
    }

    /// A QA of a test frame: node, stage, answer, object tags.
    type Node = ((u8, u8), Stage, String, Vec<&'static str>);

    /// A key frame whose answers agree, about a car and a red light.
    fn consistent() -> Vec<Node> {
        use Stage::*;
        vec![
            ((2, 0), Perception, "Yes, the ego vehicle is affected by a traffic light.".into(), vec![LIGHT]),
            ((4, 0), Perception, "The red car is on the same road driving on the lane of the ego vehicle.".into(), vec![CAR]),
            ((4, 4), Perception, "Turn left.".into(), vec![CAR]),
            ((2, 1), Prediction, "The traffic light is red.".into(), vec![LIGHT]),
            ((0, 1), Prediction, format!("Firstly notice that {LIGHT}. The object is a red traffic light, so the ego vehicle should stop. Secondly notice that {CAR}. The object is a red car that is turning left, so the ego vehicle should stop."), vec![LIGHT, CAR]),
            ((4, 1), Prediction, "The red car is turning left.".into(), vec![CAR]),
            ((4, 2), Prediction, "The red car is driving slowly.".into(), vec![CAR]),
            ((2, 2), Planning, "The ego vehicle should slow down and stop at the traffic light.".into(), vec![LIGHT]),
            ((4, 3), Planning, "Yes, the red car is right to the front of the ego vehicle, so the ego vehicle should pay attention to not crash into it.".into(), vec![CAR]),
            ((4, 7), Planning, "The action is to stop. The reason is to avoid a collision with the car, which has a high probability.".into(), vec![CAR]),
            ((6, 0), Planning, "The ego vehicle should stop because of the traffic light that is red.".into(), vec![]),
            ((6, 1), Planning, "Slow down and stop, keep the lane.".into(), vec![]),
            ((7, 0), Behavior, "The ego vehicle is going straight. The ego vehicle is driving slowly.".into(), vec![]),
        ]
    }

    fn file(nodes: &[Node], light_object: bool) -> DriveLmData {
        let mut objects = json!({ CAR: { "Category": "Vehicle", "Status": null, "Visual_description": "Red car.", "2d_bbox": [0, 0, 1, 1] } });
        if light_object {
            objects[LIGHT] = json!({ "Category": "Traffic element", "Status": null, "Visual_description": "Red light.", "2d_bbox": [0, 0, 1, 1] });
        }
        let mut kf: KeyFrame =
            serde_json::from_value(json!({ "key_object_infos": objects, "QA": {} })).unwrap();
        for (node, stage, a, tags) in nodes {
            kf.qa
                .stage_mut(*stage)
                .push(qa(*node, "question?", a, tags));
        }
        let scene: Scene = serde_json::from_value(json!({ "key_frames": {} })).unwrap();
        let mut data = DriveLmData::new();
        data.insert("s".into(), scene);
        data["s"].key_frames.insert("f".into(), kf);
        data
    }

    fn with(changes: &[((u8, u8), &str)], tags_cleared: bool) -> Vec<Node> {
        let mut nodes = consistent();
        for (node, answer) in changes {
            let n = nodes.iter_mut().find(|n| n.0 == *node).unwrap();
            n.2 = answer.to_string();
        }
        if tags_cleared {
            nodes.iter_mut().find(|n| n.0 == (2, 0)).unwrap().3.clear();
        }
        nodes
    }

    #[test]
    fn a_consistent_frame_passes_every_rule_and_each_rule_is_checked() {
        let report = check(&file(&consistent(), true), 3);
        assert_eq!(report.contradictions(), 0, "{}", report.render());
        for r in &report.rules {
            assert!(r.checked > 0, "{} checked nothing", r.name);
        }
    }

    #[test]
    fn each_rule_fires_on_a_deliberately_broken_frame() {
        let no_brake = "There is no reason for the ego vehicle to brake.";
        let standing = "The ego vehicle is going straight. The ego vehicle is not moving.";
        let broken: Vec<(&str, DriveLmData)> = vec![
            ("position-vs-moving", file(&with(&[((4, 2), "The red car is not moving.")], false), true)),
            ("notice-vs-action", file(&with(&[((4, 7), "The action is to keep going at the same speed. The reason is there is no safety issue, which has a high probability.")], false), true)),
            ("status-vs-moving", file(&with(&[((4, 4), "Stopped.")], false), true)),
            ("status-turn-vs-heading", file(&with(&[((4, 1), "The red car is turning right.")], false), true)),
            ("front-vs-elsewhere", file(&with(&[((4, 0), "The red car is on the same road driving in the opposite direction.")], false), true)),
            ("no-brake-vs-safe-slow", file(&with(&[((6, 0), no_brake)], false), true)),
            ("brake-vs-safe-accelerate", file(&with(&[((6, 1), "Accelerate, keep the lane.")], false), true)),
            ("red-light-brake-cause", file(&with(&[((6, 0), "The ego vehicle should brake because it is too fast.")], false), true)),
            ("no-brake-while-standing", file(&with(&[((6, 0), no_brake), ((7, 0), standing)], false), true)),
            ("standing-vs-safe-go", file(&with(&[((7, 0), standing), ((6, 1), "Keep going at the same speed.")], false), true)),
            ("light-without-light", file(&with(&[], true), false)),
        ];
        let names: Vec<&str> = rules::RULES.iter().map(|r| r.name).collect();
        assert_eq!(
            broken.iter().map(|b| b.0).collect::<Vec<_>>(),
            names,
            "one broken frame per rule"
        );
        for (name, data) in &broken {
            let report = check(data, 1);
            let r = report.rules.iter().find(|r| r.name == *name).unwrap();
            assert_eq!(
                r.contradictions,
                1,
                "{name} did not fire:\n{}",
                report.render()
            );
            assert!(r.examples[0].starts_with("s_f: "), "{:?}", r.examples);
        }
    }
}
