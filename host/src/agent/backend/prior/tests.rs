use super::*;
use crate::agent::prompt::{build, ContextPair};
use crate::dataset::{DriveLmData, KeyFrame, ObjectInfo, Qa, QaSet, Scene};
use indexmap::IndexMap;

fn object(desc: &str) -> ObjectInfo {
    ObjectInfo {
        category: "Vehicle".into(),
        status: None,
        visual_description: desc.into(),
        bbox_2d: vec![0.0, 0.0, 1.0, 1.0],
        extra: Default::default(),
    }
}

fn frame(tag: &str, desc: &str, going: &str, behaviour: &str) -> KeyFrame {
    let mut infos = IndexMap::new();
    infos.insert(tag.to_string(), object(desc));
    let d = desc.trim_end_matches('.').to_lowercase();
    let qa = QaSet {
        perception: vec![
            Qa::new(format!("What is the moving status of object {tag}?"), going),
            Qa::new(
                format!("What is the visual description of {tag}?"),
                desc.to_string(),
            ),
        ],
        prediction: vec![Qa::new(
            format!("Where is the {d} that is to the front of the ego vehicle going?"),
            format!("The {d} is going straight."),
        )],
        planning: vec![Qa::new(
            "What is the priority of the objects?",
            format!("{tag}."),
        )],
        behavior: vec![Qa::new(
            "Predict the behavior of the ego vehicle.",
            behaviour,
        )],
        extra: Default::default(),
    };
    KeyFrame {
        key_object_infos: Some(infos),
        qa,
        image_paths: None,
        extra: Default::default(),
    }
}

fn data() -> DriveLmData {
    let straight = "The ego vehicle is going straight. The ego vehicle is driving slowly.";
    let left = "The ego vehicle is steering to the left. The ego vehicle is driving slowly.";
    let frames = [
        frame(
            "<c1,CAM_FRONT,1.0,2.0>",
            "Blue car.",
            "Going ahead.",
            straight,
        ),
        frame(
            "<c1,CAM_FRONT,5.0,6.0>",
            "Red van.",
            "Going ahead.",
            straight,
        ),
        frame("<c2,CAM_FRONT,3.0,4.0>", "Grey car.", "Stopped.", left),
    ];
    let mut key_frames = IndexMap::new();
    for (i, f) in frames.into_iter().enumerate() {
        key_frames.insert(format!("f{i}"), f);
    }
    let mut d = DriveLmData::new();
    d.insert(
        "s".into(),
        Scene {
            scene_description: None,
            key_frames,
            extra: Default::default(),
        },
    );
    d
}

fn prior() -> Prior {
    Prior::new(fit(&data(), "train.json").unwrap()).unwrap()
}

#[test]
fn answers_with_the_most_frequent_template_answer_for_the_named_object() {
    let p = prior();
    assert_eq!(
        p.answer_prompt("What is the moving status of object <c7,CAM_FRONT,9.0,9.0>?"),
        "Going ahead."
    );
    assert_eq!(
        p.answer_prompt("Where is the red van that is to the front of the ego vehicle going?"),
        "The red van is going straight."
    );
    assert_eq!(
        p.answer_prompt("Predict the behavior of the ego vehicle."),
        "The ego vehicle is going straight. The ego vehicle is driving slowly."
    );
    assert_eq!(p.file().fitted_on.qas, 15);
    assert_eq!(
        p.file().descriptions,
        vec!["blue car", "grey car", "red van"]
    );
}

#[test]
fn multiple_choice_picks_the_letter_of_the_most_frequent_offered_option() {
    let p = prior();
    let q = "What is the moving status of object <c3,CAM_FRONT,1.0,1.0>? Please select the correct answer from the following options: A. Turn left. B. Stopped. C. Going ahead. D. Back up.";
    assert_eq!(p.answer_prompt(q), "C");
    let q = "What is the moving status of object <c3,CAM_FRONT,1.0,1.0>? Please select the correct answer from the following options: A. Turn left. B. Stopped. C. Turn right. D. Back up.";
    assert_eq!(p.answer_prompt(q), "B");
}

#[test]
fn free_c_tags_come_from_the_context() {
    let p = prior();
    let q = "What is the priority of the objects?";
    // Without context the c-tag answer cannot be rendered: the global fallback answers.
    assert_eq!(p.answer_prompt(q), p.file().fallback);
    let ctx = [ContextPair {
        question: "What is the moving status of object <c4,CAM_FRONT,7.0,8.0>?",
        answer: "Going ahead.",
    }];
    assert_eq!(p.answer_prompt(&build(&ctx, q)), "<c4,CAM_FRONT,7.0,8.0>.");
}

#[test]
fn unseen_templates_borrow_from_the_nearest_known_one() {
    let p = prior();
    assert_eq!(
        p.answer_prompt("Please predict the behavior of the ego vehicle now."),
        "The ego vehicle is going straight. The ego vehicle is driving slowly."
    );
}

#[test]
fn a_prior_file_round_trips() {
    let f = fit(&data(), "train.json").unwrap();
    let text = serde_json::to_string(&f).unwrap();
    let back: PriorFile = serde_json::from_str(&text).unwrap();
    assert_eq!(back, f);
    let mut wrong = f.clone();
    wrong.version = 99;
    assert!(Prior::new(wrong).is_err());
}

#[test]
fn a_frame_whose_links_form_a_cycle_is_named_and_gives_no_context_tables() {
    let clean = fit(&data(), "train.json").unwrap();
    assert!(clean.fitted_on.unordered.is_empty());
    assert!(!serde_json::to_string(&clean).unwrap().contains("unordered"));
    let mut d = data();
    let mut f = frame("<c3,CAM_FRONT,7.0,8.0>", "White bus.", "Stopped.", "x");
    // The two perception QAs name each other as their parent.
    for (i, qa) in f.qa.perception.iter_mut().enumerate() {
        qa.cluster = 0.into();
        qa.layer = i.into();
        qa.con_down = serde_json::json!([[0, 1 - i]]);
    }
    d["s"].key_frames.insert("loop".into(), f);
    let fitted = fit(&d, "train.json").unwrap();
    assert_eq!(
        fitted.fitted_on.unordered,
        ["s_loop: the QA links form a cycle; its QAs give no context tables"]
    );
    // Its QAs still count for the templates.
    assert_eq!(fitted.fitted_on.qas, clean.fitted_on.qas + 5);
    let text = serde_json::to_string(&fitted).unwrap();
    assert_eq!(serde_json::from_str::<PriorFile>(&text).unwrap(), fitted);
}

proptest::proptest! {
    /// The runner hands the prior parts, a server hands it their bytes: same answer, also
    /// for texts with line breaks, ` A: ` inside a question, or a bare question that is
    /// itself a context prompt.
    #[test]
    fn parts_and_their_bytes_get_the_same_answer(
        pairs in proptest::collection::vec((0usize..6, 0usize..6), 0..4),
        question in 0usize..6,
    ) {
        const TEXTS: [&str; 6] = [
            "What is the moving status of object <c4,CAM_FRONT,7.0,8.0>?",
            "Going\r\nahead.",
            "Is it <c2,CAM_BACK,1.0,2.0> A: or not?",
            "What is the priority of the objects?",
            "Context: Q: What is the visual description of <c1,CAM_FRONT,1.0,2.0>? A: Red van.\nQuestion: Where is the red van that is to the front of the ego vehicle going?",
            "",
        ];
        let p = prior();
        let context: Vec<ContextPair<'_>> = pairs
            .iter()
            .map(|&(q, a)| ContextPair { question: TEXTS[q], answer: TEXTS[a] })
            .collect();
        let parts = crate::agent::prompt::Prompt { context: &context, question: TEXTS[question] };
        proptest::prop_assert_eq!(p.answer_parts(&parts), p.answer_prompt(&parts.render()));
    }
}
