//! Building the challenge's files from DriveLM-nuScenes data, as the official
//! `challenge/extract_data.py` and `challenge/convert_data.py` (DriveLM HEAD) do:
//! [`extract`] selects each frame's QA subset and tags it (train / val JSON -> `test.json`),
//! [`convert`] turns the moving-status and behaviour QAs into 4-way multiple choice
//! (`test.json` -> `test_eval.json`) with the official option lists, seeded here (the
//! official script draws from an unseeded generator).

use crate::dataset::{DriveLmData, KeyFrame, Qa, QaSet, Scene, Stage};
use anyhow::{bail, Result};
use indexmap::IndexMap;
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg32;
use serde_json::Map;

/// Options of the moving-status question (`rule_based1` of `convert_data.py`, HEAD since
/// 2024-03-18), in their order.
pub const MOVING_STATUS_OPTIONS: [&str; 7] = [
    "Going ahead.",
    "Turn right.",
    "Turn left.",
    "Stopped.",
    "Back up.",
    "Reverse parking.",
    "Drive backward.",
];

/// The 6-option list of 2024-03-01..03-18, with which the released `test_eval.json` was
/// built ("Drive backward." never appears in it).
pub const MOVING_STATUS_OPTIONS_2024_03_05: [&str; 6] = [
    "Going ahead.",
    "Turn right.",
    "Turn left.",
    "Stopped.",
    "Back up.",
    "Reverse parking.",
];

/// Options of the behaviour question (`rule_based2` of `convert_data.py`), in their order.
pub const BEHAVIOR_OPTIONS: [&str; 21] = [
    "The ego vehicle is slightly steering to the left. The ego vehicle is driving very fast.",
    "The ego vehicle is steering to the left. The ego vehicle is driving with normal speed.",
    "The ego vehicle is steering to the left. The ego vehicle is driving fast.",
    "The ego vehicle is slightly steering to the right. The ego vehicle is driving fast.",
    "The ego vehicle is going straight. The ego vehicle is driving slowly.",
    "The ego vehicle is going straight. The ego vehicle is driving with normal speed.",
    "The ego vehicle is slightly steering to the left. The ego vehicle is driving with normal speed.",
    "The ego vehicle is slightly steering to the left. The ego vehicle is driving slowly.",
    "The ego vehicle is slightly steering to the right. The ego vehicle is driving slowly.",
    "The ego vehicle is slightly steering to the right. The ego vehicle is driving very fast.",
    "The ego vehicle is steering to the right. The ego vehicle is driving fast.",
    "The ego vehicle is steering to the right. The ego vehicle is driving very fast.",
    "The ego vehicle is slightly steering to the left. The ego vehicle is driving fast.",
    "The ego vehicle is steering to the left. The ego vehicle is driving very fast.",
    "The ego vehicle is going straight. The ego vehicle is not moving.",
    "The ego vehicle is slightly steering to the right. The ego vehicle is driving with normal speed.",
    "The ego vehicle is steering to the right. The ego vehicle is driving slowly.",
    "The ego vehicle is steering to the right. The ego vehicle is driving with normal speed.",
    "The ego vehicle is going straight. The ego vehicle is driving very fast.",
    "The ego vehicle is going straight. The ego vehicle is driving fast.",
    "The ego vehicle is steering to the left. The ego vehicle is driving slowly.",
];

/// The text that introduces the options.
pub const OPTIONS_INTRO: &str = " Please select the correct answer from the following options:";

/// The moving-status question, as `convert_data.py` recognises it (lower-cased).
pub const MOVING_STATUS_QUESTION: &str = "what is the moving status of object";

/// Planning questions kept with tag 1, each for its first match (lower-cased).
const PLANNING_KEYS: [&str; 3] = [
    "what actions could the ego vehicle take",
    "lead to a collision",
    "safe actions",
];

/// Picks the QAs of one stage in selection order; a QA picked twice appears twice, with
/// the tag given last (the official script appends and tags the same object).
struct Picks {
    order: Vec<usize>,
    tags: Vec<Option<u8>>,
}

impl Picks {
    fn new(n: usize) -> Self {
        Picks {
            order: Vec::new(),
            tags: vec![None; n],
        }
    }
    fn pick(&mut self, i: usize, tag: u8) {
        self.order.push(i);
        self.tags[i] = Some(tag);
    }
    fn into_qas(self, qas: &[Qa]) -> Vec<Qa> {
        self.order
            .iter()
            .map(|&i| {
                let mut qa = qas[i].clone();
                qa.tag = self.tags[i].map(|t| vec![t]);
                qa
            })
            .collect()
    }
}

fn select_frame(frame: &KeyFrame) -> QaSet {
    let infos = frame.key_object_infos.clone().unwrap_or_default();
    let classes: Vec<String> = infos
        .values()
        .map(|o| {
            o.visual_description
                .split('.')
                .next()
                .unwrap_or("")
                .to_lowercase()
        })
        .collect();
    let locations: Vec<String> = infos.keys().map(|k| k.to_lowercase()).collect();
    let qa = &frame.qa;

    let mut perception = Picks::new(qa.perception.len());
    if let Some(i) = qa.perception.iter().position(|q| {
        let a = q.a.to_lowercase();
        classes.iter().all(|c| a.contains(c.as_str()))
    }) {
        perception.pick(i, 2);
    }
    if let Some(i) = qa
        .perception
        .iter()
        .position(|q| q.q.to_lowercase().contains(MOVING_STATUS_QUESTION))
    {
        perception.pick(i, 0);
    }

    let mut prediction = Picks::new(qa.prediction.len());
    if let Some(i) = qa.prediction.iter().position(|q| {
        let a = q.a.to_lowercase();
        locations.iter().all(|l| a.contains(l.as_str()))
    }) {
        prediction.pick(i, 3);
    }
    // A plain substring test: "not", "notice", "know" contain "no".
    if let Some(i) = qa.prediction.iter().position(|q| {
        let a = q.a.to_lowercase();
        a.contains("yes") || a.contains("no")
    }) {
        prediction.pick(i, 0);
    }

    let mut planning = Picks::new(qa.planning.len());
    let mut done = [false; 3];
    for (i, q) in qa.planning.iter().enumerate() {
        let ql = q.q.to_lowercase();
        for (k, key) in PLANNING_KEYS.iter().enumerate() {
            if !done[k] && ql.contains(key) {
                planning.pick(i, 1);
                done[k] = true;
            }
        }
        if done.iter().all(|d| *d) {
            break;
        }
    }

    let mut behavior = Picks::new(qa.behavior.len());
    for i in 0..qa.behavior.len() {
        behavior.pick(i, 0);
    }

    QaSet {
        perception: perception.into_qas(&qa.perception),
        prediction: prediction.into_qas(&qa.prediction),
        planning: planning.into_qas(&qa.planning),
        behavior: behavior.into_qas(&qa.behavior),
        extra: Map::new(),
    }
}

/// `extract_data.py`: each frame keeps its selected, tagged QAs and its image paths
/// (scene descriptions and object infos are dropped).
pub fn extract(data: &DriveLmData) -> DriveLmData {
    data.iter()
        .map(|(scene_id, scene)| {
            let frames: IndexMap<String, KeyFrame> = scene
                .key_frames
                .iter()
                .map(|(frame_id, frame)| {
                    let kept = KeyFrame {
                        key_object_infos: None,
                        qa: select_frame(frame),
                        image_paths: frame.image_paths.clone(),
                        extra: Map::new(),
                    };
                    (frame_id.clone(), kept)
                })
                .collect();
            let s = Scene {
                scene_description: None,
                key_frames: frames,
                extra: Map::new(),
            };
            (scene_id.clone(), s)
        })
        .collect()
}

/// Chooses the four options of a question: the answer and three of `others` (the list
/// without the answer), in their final order.
pub trait OptionPicker {
    /// The options A..D.
    fn pick(&mut self, answer: &str, others: &[&str]) -> Result<[String; 4]>;
}

/// The official draw (`random.sample(others, 3)`, append the answer, `random.shuffle`),
/// from a seeded PCG-32 instead of Python's unseeded generator.
pub struct SeededPicker {
    rng: Pcg32,
}

impl SeededPicker {
    /// A picker seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        SeededPicker {
            rng: Pcg32::seed_from_u64(seed),
        }
    }

    /// Uniform in `0..n` (n > 0), without modulo bias.
    fn below(&mut self, n: usize) -> usize {
        let n = n as u64;
        let zone = u64::from(u32::MAX) + 1;
        let limit = zone - zone % n;
        loop {
            let x = u64::from(self.rng.next_u32());
            if x < limit {
                return (x % n) as usize;
            }
        }
    }
}

impl OptionPicker for SeededPicker {
    fn pick(&mut self, answer: &str, others: &[&str]) -> Result<[String; 4]> {
        if others.len() < 3 {
            bail!("fewer than 3 other options to draw from");
        }
        // Partial Fisher-Yates: three distinct others, in drawing order.
        let mut pool: Vec<&str> = others.to_vec();
        let mut chosen: Vec<&str> = Vec::with_capacity(4);
        for k in 0..3 {
            let j = k + self.below(pool.len() - k);
            pool.swap(k, j);
            chosen.push(pool[k]);
        }
        chosen.push(answer);
        for i in (1..chosen.len()).rev() {
            let j = self.below(i + 1);
            chosen.swap(i, j);
        }
        Ok([0, 1, 2, 3].map(|i| chosen[i].to_string()))
    }
}

/// The multiple-choice form of a question: the options appended to the question, the
/// answer replaced by its letter.
pub fn multiple_choice(qa: &mut Qa, list: &[&str], picker: &mut dyn OptionPicker) -> Result<()> {
    let Some(at) = list.iter().position(|o| *o == qa.a) else {
        bail!("answer {:?} is not one of the options {:?}", qa.a, list);
    };
    let others: Vec<&str> = list
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != at)
        .map(|(_, o)| *o)
        .collect();
    let options = picker.pick(&qa.a, &others)?;
    let Some(index) = options.iter().position(|o| *o == qa.a) else {
        bail!("the picked options {options:?} lack the answer {:?}", qa.a);
    };
    qa.q = format!(
        "{}{OPTIONS_INTRO} A. {} B. {} C. {} D. {}",
        qa.q, options[0], options[1], options[2], options[3]
    );
    qa.a = ["A", "B", "C", "D"][index].to_string();
    Ok(())
}

/// `convert_data.py`: moving-status (perception) and behaviour QAs become multiple choice;
/// everything else is kept as it is. `moving_status` is the option list of the first.
pub fn convert(
    data: &DriveLmData,
    moving_status: &[&str],
    picker: &mut dyn OptionPicker,
) -> Result<DriveLmData> {
    let mut out = data.clone();
    for (scene_id, scene) in out.iter_mut() {
        for (frame_id, frame) in scene.key_frames.iter_mut() {
            for stage in [Stage::Perception, Stage::Behavior] {
                for (i, qa) in frame.qa.stage_mut(stage).iter_mut().enumerate() {
                    let list: &[&str] = match stage {
                        Stage::Behavior => &BEHAVIOR_OPTIONS,
                        _ if qa.q.to_lowercase().contains(MOVING_STATUS_QUESTION) => moving_status,
                        _ => continue,
                    };
                    multiple_choice(qa, list, picker).map_err(|e| {
                        e.context(format!(
                            "{scene_id}.key_frames.{frame_id}.QA.{}[{i}]",
                            stage.key()
                        ))
                    })?;
                }
            }
            // The official script rebuilds the frame with only these two keys.
            frame.key_object_infos = None;
            frame.extra = Map::new();
        }
    }
    Ok(out)
}

/// The options of a multiple-choice question, when `q` has the official form.
pub fn parse_options(q: &str) -> Option<(&str, [&str; 4])> {
    let (base, rest) = q.split_once(OPTIONS_INTRO)?;
    let rest = rest.strip_prefix(" A. ")?;
    let (a, rest) = rest.split_once(" B. ")?;
    let (b, rest) = rest.split_once(" C. ")?;
    let (c, d) = rest.split_once(" D. ")?;
    Some((base, [a, b, c, d]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_draws_have_the_official_structure() {
        let mut p = SeededPicker::new(7);
        let mut seen_positions = [0usize; 4];
        for k in 0..400 {
            let mut qa = Qa::new(
                "Predict the behavior of the ego vehicle.",
                BEHAVIOR_OPTIONS[k % 21],
            );
            let truth = qa.a.clone();
            multiple_choice(&mut qa, &BEHAVIOR_OPTIONS, &mut p).unwrap();
            let (base, opts) = parse_options(&qa.q).unwrap();
            assert_eq!(base, "Predict the behavior of the ego vehicle.");
            let idx = usize::from(qa.a.as_bytes()[0] - b'A');
            assert_eq!(opts[idx], truth);
            let mut distinct = opts.to_vec();
            distinct.sort();
            distinct.dedup();
            assert_eq!(distinct.len(), 4);
            assert!(opts.iter().all(|o| BEHAVIOR_OPTIONS.contains(o)));
            seen_positions[idx] += 1;
        }
        // The answer lands on every letter.
        assert!(seen_positions.iter().all(|&n| n > 60), "{seen_positions:?}");
        // Same seed, same questions.
        let mut a = Qa::new("q", "Turn left.");
        let mut b = a.clone();
        multiple_choice(&mut a, &MOVING_STATUS_OPTIONS, &mut SeededPicker::new(3)).unwrap();
        multiple_choice(&mut b, &MOVING_STATUS_OPTIONS, &mut SeededPicker::new(3)).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn an_answer_outside_the_list_is_an_error() {
        let mut qa = Qa::new(
            "What is the moving status of object <c1,CAM_FRONT,1.0,2.0>?",
            "Flying.",
        );
        let e = multiple_choice(&mut qa, &MOVING_STATUS_OPTIONS, &mut SeededPicker::new(1));
        assert!(e
            .unwrap_err()
            .to_string()
            .contains("\"Flying.\" is not one of the options"));
    }
}
