//! A prior file (`drivelm fit-prior`'s JSON) from arbitrary bytes: parsing, the checks of
//! `Prior::new`, then answers to the generator's kinds of question, with and without
//! context and c-tags. Each either succeeds or returns an error, never panics.
#![no_main]

use drivelm::agent::backend::prior::{Prior, PriorFile};
use drivelm::agent::backend::{Backend, Query};
use drivelm::agent::prompt::{ContextPair, Prompt};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

/// Questions of each stage, as the generator words them.
const QUESTIONS: [&str; 4] = [
    "What are the important objects in the current scene? Those objects will be considered for the future reasoning and driving decision.",
    "What is the moving status of <c1,CAM_FRONT,812.5,401.0>?",
    "Would <c2,CAM_BACK,100.0,120.5> be in the moving direction of the ego vehicle?",
    "Predict the behavior of the ego vehicle.",
];

fuzz_target!(|bytes: &[u8]| {
    let Ok(file) = drivelm::json::from_slice::<PriorFile>(Path::new("prior.json"), bytes) else {
        return;
    };
    let Ok(prior) = Prior::new(file) else {
        return;
    };
    let context = [ContextPair {
        question: QUESTIONS[1],
        answer: "<c1,CAM_FRONT,812.5,401.0> is stationary.",
    }];
    let queries: Vec<Query<'_>> = QUESTIONS
        .iter()
        .enumerate()
        .map(|(i, q)| Query {
            id: "fuzz",
            system: None,
            prompt: Prompt {
                context: if i % 2 == 0 { &[] } else { &context },
                question: q,
            },
            images: &[],
            truth: None,
        })
        .collect();
    assert_eq!(prior.answer(&queries).len(), queries.len());
});
