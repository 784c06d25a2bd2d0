//! Host speed of the motion stage, side by side in one run, on one core: trajectories per
//! second of the core runtime on the shipped Q4_0 and Q8_0 containers (guard included),
//! one row per available x86 kernel, and of the float candle model (one request at a
//! time, and batched). Run: `cargo bench -p drivelm --bench motion_speed`;
//! `DRIVELM_KERNEL=avx2-fma` (or any kernel name) measures that kernel only.

use drivelm::motion::{checkpoint, runtime};
use drivelm_core::container::Container;
use drivelm_core::motion::prefix::prefix;
use drivelm_core::motion::{Arena, MotionModel, MotionPlanner, MotionRequest};
use drivelm_core::quant::Kernel;
use drivelm_core::workload::generator;
use drivelm_core::workload::motion::generate_request;
use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

const REQUESTS: usize = 2000;

fn requests() -> Vec<MotionRequest> {
    let mut rng = generator(99);
    (0..REQUESTS)
        .filter_map(|_| generate_request(&mut rng).validate().ok())
        .collect()
}

/// Trajectories per second of the core runtime with `kernel`, its matrices in the packed
/// layout (as every host path loads them where the kernel prefers it) or read from the
/// container's ggml rows in place (as the firmware does).
fn core_rate(kernel: Kernel, packed: bool, bytes: &[u8], reqs: &[MotionRequest]) -> f64 {
    let mut pack = Vec::new();
    let planner = if packed {
        runtime::planner(bytes, kernel, &mut pack).expect("model")
    } else {
        let c = Container::parse(bytes).expect("container");
        let model = MotionModel::from_container(&c).expect("model");
        MotionPlanner::new(model.with_kernel(kernel))
    };
    let (fl, bl) = planner.model().arena_len();
    let mut f = vec![0.0f32; fl];
    let mut b = vec![0u8; bl];
    for r in reqs.iter().take(100) {
        black_box(planner.plan(r, &mut Arena::new(&mut f, &mut b)).unwrap());
    }
    let mut best = 0.0f64;
    for _ in 0..5 {
        let t = Instant::now();
        for r in reqs {
            black_box(
                planner
                    .plan(black_box(r), &mut Arena::new(&mut f, &mut b))
                    .unwrap(),
            );
        }
        best = best.max(reqs.len() as f64 / t.elapsed().as_secs_f64());
    }
    best
}

fn main() {
    // One thread for candle.
    std::env::set_var("RAYON_NUM_THREADS", "1");
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let q4 = std::fs::read(models.join("motion-q4_0.dlmc")).expect("models/motion-q4_0.dlmc");
    let q8 = std::fs::read(models.join("motion-q8_0.dlmc")).expect("models/motion-q8_0.dlmc");
    let ck =
        checkpoint::load(&models.join("motion.safetensors")).expect("models/motion.safetensors");
    let reqs = requests();
    let pin = std::env::var("DRIVELM_KERNEL").ok();
    let kernels =
        Kernel::selection(pin.as_deref()).unwrap_or_else(|e| panic!("DRIVELM_KERNEL: {e}"));
    println!("motion stage on one core, {} requests", reqs.len());
    // (kernel, packed, Q4_0 rate, Q8_0 rate); the packed rows only where the kernel has
    // packed paths, the row-major ones always (the previous host path, and the firmware's).
    let mut rates: Vec<(Kernel, bool, f64, f64)> = Vec::new();
    for &k in &kernels {
        for packed in [true, false] {
            if packed && !k.prefers_packed() {
                continue;
            }
            let r4 = core_rate(k, packed, &q4, &reqs);
            let r8 = core_rate(k, packed, &q8, &reqs);
            rates.push((k, packed, r4, r8));
        }
    }
    let cfg = *ck.net.config();
    let prefixes: Vec<Vec<u32>> = reqs
        .iter()
        .map(|r| prefix(&cfg, r).iter().copied().collect())
        .collect();
    let n1 = 200.min(prefixes.len());
    let t = Instant::now();
    for p in prefixes.iter().take(n1) {
        black_box(ck.net.decode(std::slice::from_ref(p)).unwrap());
    }
    let single = n1 as f64 / t.elapsed().as_secs_f64();
    let t = Instant::now();
    for chunk in prefixes.chunks(256) {
        black_box(ck.net.decode(chunk).unwrap());
    }
    let batched = prefixes.len() as f64 / t.elapsed().as_secs_f64();
    println!("{:<60} {:>14}", "implementation", "trajectories/s");
    for (k, packed, r4, r8) in &rates {
        let layout = if *packed { "packed" } else { "row-major" };
        for (dtype, r) in [("Q4_0", r4), ("Q8_0", r8)] {
            let name = format!("core runtime, {dtype} (+ guard), {} {layout}", k.name());
            println!("{name:<60} {r:>14.0}");
        }
    }
    println!(
        "{:<60} {:>14.0}",
        "float model, candle, one request at a time", single
    );
    println!(
        "{:<60} {:>14.0}",
        "float model, candle, batches of 256", batched
    );
    for (k, packed, r4, _) in &rates {
        let layout = if *packed { "packed" } else { "row-major" };
        println!(
            "Q4_0 core runtime ({} {layout}) vs candle one at a time: {:.1}x",
            k.name(),
            r4 / single
        );
    }
}
