//! The motion stage's baseline, served to `motion_speed` so that an earlier commit's path can
//! be measured in the same run as today's, turn by turn (`scripts/bench-motion-baseline.sh`
//! builds this file inside a worktree of that commit).
//!
//! It plans the bench's seeded requests with the Q4_0 container's rows read in place and the
//! best kernel, through the API every commit since the motion runtime has (container parse,
//! `MotionModel::from_container`, `MotionPlanner::plan`), so the same text builds in old
//! trees and in this one. Protocol on stdin / stdout, one line each way: `START COUNT` plans
//! requests START.. START+COUNT and answers the nanoseconds it took; an empty line or end of
//! input ends it. Its first line is `ready REQUESTS TOKEN_DIGEST`.

use drivelm_core::container::Container;
use drivelm_core::motion::{Arena, MotionModel, MotionPlanner, MotionRequest};
use drivelm_core::workload::generator;
use drivelm_core::workload::motion::generate_request;
use std::hint::black_box;
use std::io::{BufRead, Write};
use std::path::Path;
use std::time::Instant;

/// The bench's request count and seed (`host/benches/motion_speed.rs`).
const REQUESTS: usize = 2000;
const SEED: u64 = 99;

fn main() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/motion-q4_0.dlmc");
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let container = Container::parse(&bytes).expect("container");
    let planner = MotionPlanner::new(MotionModel::from_container(&container).expect("model"));
    let mut rng = generator(SEED);
    let reqs: Vec<MotionRequest> = (0..REQUESTS)
        .filter_map(|_| generate_request(&mut rng).validate().ok())
        .collect();
    let (fl, bl) = planner.model().arena_len();
    let (mut floats, mut bytes) = (vec![0.0f32; fl], vec![0u8; bl]);
    // FNV-1a over the plans' tokens: the model's output, which no guard change moves.
    let mut digest: u64 = 0xcbf2_9ce4_8422_2325;
    for r in &reqs {
        let plan = planner
            .plan(r, &mut Arena::new(&mut floats, &mut bytes))
            .expect("plan");
        for t in plan.tokens.iter() {
            for b in t.to_le_bytes() {
                digest = (digest ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
            }
        }
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    writeln!(out, "ready {} {digest:016x}", reqs.len()).expect("stdout");
    out.flush().expect("stdout");
    for line in std::io::stdin().lock().lines() {
        let line = line.expect("stdin");
        let mut words = line.split_whitespace();
        let (Some(start), Some(count)) = (words.next(), words.next()) else {
            break;
        };
        let start: usize = start.parse().expect("START");
        let count: usize = count.parse().expect("COUNT");
        let turn = &reqs[start.min(reqs.len())..(start + count).min(reqs.len())];
        let t = Instant::now();
        for r in turn {
            let mut arena = Arena::new(&mut floats, &mut bytes);
            black_box(planner.plan(black_box(r), &mut arena).expect("plan"));
        }
        writeln!(out, "{}", t.elapsed().as_nanos()).expect("stdout");
        out.flush().expect("stdout");
    }
}
