//! A DriveLM v1.1 data file (the interchange format) from arbitrary bytes, and everything
//! the agent builds from it: parsing and the lossless write-back (what was written reads
//! back equal), the frames under the `all` and `challenge` selections, each frame's graph
//! and context in every mode, the teacher-forcing prompts, and a whole run with the
//! `oracle` backend planning with the shipped Q4_0 container. Each step either succeeds or
//! returns an error, never panics; a frame's graph never orders a QA before its parents,
//! and a run gives one record per frame.
#![no_main]

use drivelm::agent::backend::oracle::Oracle;
use drivelm::agent::export::teacher_prompts;
use drivelm::agent::frame::AgentFrame;
use drivelm::agent::graph::QaGraph;
use drivelm::agent::motion::MotionStage;
use drivelm::agent::prompt::ContextMode;
use drivelm::agent::run::{ImageResolver, RunOptions, Runner};
use drivelm::agent::select::{self, Selection};
use drivelm::dataset::DriveLmData;
use libfuzzer_sys::fuzz_target;
use std::path::{Path, PathBuf};

/// The shipped 4-bit motion container: the run plans from each frame's motion record.
static CONTAINER: &[u8] = include_bytes!("../../models/motion-q4_0.dlmc");

/// The graph's order puts every QA after its parents, when it orders the frame at all.
fn check_graph(frame: &AgentFrame) {
    let graph = QaGraph::build(frame);
    if graph.is_acyclic() {
        let mut seen = vec![false; frame.qas.len()];
        for &q in &graph.order {
            assert!(
                graph.parents[q].iter().all(|&p| seen[p]),
                "parent after child"
            );
            seen[q] = true;
        }
    }
    for mode in ContextMode::ALL {
        let context = graph.context(frame, mode);
        assert_eq!(context.len(), frame.qas.len());
        let _ = graph.waves(&context, mode);
        let _ = teacher_prompts(frame, mode, true);
    }
}

/// One run over `frames` in `mode`, with the oracle and the motion stage.
fn check_run(frames: &[AgentFrame], mode: ContextMode, stage: &MotionStage<'_>) {
    let images = ImageResolver {
        root: PathBuf::from("fuzz-images"),
        prefixes: Vec::new(),
    };
    let runner = Runner::new(&Oracle, Some(stage), RunOptions::new(mode, images));
    let refs: Vec<&AgentFrame> = frames.iter().collect();
    let (records, _) = runner.run_chunk(&refs);
    assert_eq!(records.len(), frames.len());
}

fuzz_target!(|bytes: &[u8]| {
    let file = Path::new("fuzz.json");
    let Ok(data) = drivelm::json::from_slice::<DriveLmData>(file, bytes) else {
        return;
    };
    let written = serde_json::to_vec(&data).expect("a parsed file writes");
    let reread = drivelm::json::from_slice::<DriveLmData>(file, &written);
    assert_eq!(
        reread.ok().as_ref(),
        Some(&data),
        "the write-back reads back equal"
    );
    // Loaded per input (a millisecond): a stage kept across inputs would hold a leaked
    // buffer, which the leak sanitizer reports.
    let mut pack = Vec::new();
    let stage = MotionStage::new(CONTAINER, &mut pack).expect("the shipped container loads");
    for selection in [Selection::All, Selection::Challenge { seed: 0 }] {
        let Ok(frames) = select::frames(&data, &selection) else {
            continue;
        };
        frames.iter().for_each(check_graph);
        for mode in ContextMode::ALL {
            check_run(&frames, mode, &stage);
        }
    }
});
