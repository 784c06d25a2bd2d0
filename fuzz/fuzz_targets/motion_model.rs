//! The motion runtime on damaged models: the input is a list of byte patches (3 bytes of
//! offset, 1 byte of value) applied to the shipped Q4_0 container, whose CRC is then
//! recomputed so the patches reach the model's own checks (parameters, shapes, dtypes,
//! tokenizer). A model that loads must plan a request without panicking, whatever its weights.
#![no_main]

use drivelm_core::container::Container;
use drivelm_core::container::CRC32;
use drivelm_core::motion::{Arena, MotionModel, MotionPlanner, MotionRequest, RawAgent};
use libfuzzer_sys::fuzz_target;

static SHIPPED: &[u8] = include_bytes!("../../models/motion-q4_0.dlmc");

fuzz_target!(|data: &[u8]| {
    let mut bytes = SHIPPED.to_vec();
    let n = bytes.len();
    for p in data.chunks_exact(4) {
        let at = usize::from(p[0]) | usize::from(p[1]) << 8 | usize::from(p[2]) << 16;
        bytes[at % (n - 4)] = p[3];
    }
    let crc = CRC32.checksum(&bytes[..n - 4]);
    bytes[n - 4..].copy_from_slice(&crc.to_le_bytes());
    let Ok(c) = Container::parse(&bytes) else {
        return;
    };
    let Ok(model) = MotionModel::from_container(&c) else {
        return;
    };
    let planner = MotionPlanner::new(model);
    let (fl, bl) = planner.model().arena_len();
    let mut f = vec![0.0f32; fl];
    let mut b = vec![0u8; bl];
    let agent = RawAgent {
        class: 0,
        x: 0.5,
        y: 12.0,
        yaw: 1.5,
        vx: 0.0,
        vy: 4.0,
        accel: -1.0,
        length: 4.5,
        width: 1.9,
    };
    let req = MotionRequest::from_raw(Some((2, 0)), Some(8.0), 2, &[agent]).expect("valid request");
    // The arena has the size the model asked for, so planning must succeed.
    planner
        .plan(&req, &mut Arena::new(&mut f, &mut b))
        .expect("a loaded model plans");
});
