//! The host's ways of running the shipped Q4_0 container (each available kernel, the ggml
//! rows in place and the matrices repacked as every host path loads them) plan the 200
//! seeded requests with exactly the digest line the Cortex-M4 firmware prints
//! (`firmware-sim/snapshots/motion.txt`).

use drivelm::motion::runtime;
use drivelm_core::container::Container;
use drivelm_core::motion::{Arena, MotionModel, MotionPlanner};
use drivelm_core::quant::Kernel;
use drivelm_core::workload::motion::{run_planner_workload, MOTION_REQUESTS, MOTION_SEED};
use drivelm_core::workload::NoClock;
use drivelm_firmware::report::write_motion;
use drivelm_firmware::snapshot;
use drivelm_tests::workspace_root;

#[test]
fn every_host_kernel_and_layout_gives_the_device_digest() {
    let model =
        std::fs::read(workspace_root().join("models/motion-q4_0.dlmc")).expect("shipped model");
    for kernel in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
        for packed in [false, true] {
            if packed && !kernel.prefers_packed() {
                continue;
            }
            let mut pack = Vec::new();
            let planner = if packed {
                runtime::planner(&model, kernel, &mut pack).expect("planner")
            } else {
                let c = Container::parse(&model).expect("container");
                let m = MotionModel::from_container(&c).expect("model");
                MotionPlanner::new(m.with_kernel(kernel))
            };
            let (fl, bl) = planner.model().arena_len();
            let (mut f, mut b) = (vec![0.0f32; fl], vec![0u8; bl]);
            let summary = run_planner_workload(
                &planner,
                MOTION_SEED,
                MOTION_REQUESTS,
                &mut Arena::new(&mut f, &mut b),
                &mut NoClock,
            );
            let mut line = String::new();
            write_motion(&mut line, &summary).unwrap();
            let label = format!("x86-64 {} packed={packed}", kernel.name());
            snapshot::check("motion", &label, &line).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}
