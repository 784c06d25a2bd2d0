//! Host speed of the motion stage, side by side in one run, on one core: trajectories per
//! second of the core runtime on the shipped Q4_0 and Q8_0 containers (guard included),
//! one row per available x86 kernel, and of the float candle model (one request at a
//! time, and batched). Run: `cargo bench -p drivelm --bench motion_speed`;
//! `DRIVELM_KERNEL=avx2-fma` (or any kernel name) measures that kernel only. The core rows
//! run in interleaved rounds and the packed layout is compared with the row-major one
//! (the host's previous path) within each round.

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

/// Rounds of the core rows. A round runs every row over all requests, the rows taking
/// turns every [`TURN`] requests, so that a drift of the machine's speed (a shared VM's
/// neighbours come and go within a second) hits every row of a round alike; ratios are
/// taken within rounds, then their median.
const ROUNDS: usize = 11;

/// Requests a row plans before the next row's turn (a few milliseconds).
const TURN: usize = 25;

/// One row of the core runtime: its planner (the matrices in the packed layout, as every
/// host path loads them where the kernel prefers it, or read from the container's ggml
/// rows in place, as the firmware does) and its arena.
struct CoreRow<'a> {
    kernel: Kernel,
    packed: bool,
    dtype: &'static str,
    planner: MotionPlanner<'a>,
    floats: Vec<f32>,
    bytes: Vec<u8>,
}

impl<'a> CoreRow<'a> {
    fn new(
        kernel: Kernel,
        packed: bool,
        dtype: &'static str,
        container: &'a [u8],
        pack: &'a mut Vec<u8>,
    ) -> CoreRow<'a> {
        let planner = if packed {
            runtime::planner(container, kernel, pack).expect("model")
        } else {
            let c = Container::parse(container).expect("container");
            let model = MotionModel::from_container(&c).expect("model");
            MotionPlanner::new(model.with_kernel(kernel))
        };
        let (fl, bl) = planner.model().arena_len();
        CoreRow {
            kernel,
            packed,
            dtype,
            planner,
            floats: vec![0.0; fl],
            bytes: vec![0; bl],
        }
    }

    fn name(&self) -> String {
        let layout = if self.packed { "packed" } else { "row-major" };
        format!(
            "core runtime, {} (+ guard), {} {layout}",
            self.dtype,
            self.kernel.name()
        )
    }

    /// Seconds to plan `reqs`.
    fn seconds(&mut self, reqs: &[MotionRequest]) -> f64 {
        let t = Instant::now();
        for r in reqs {
            let mut arena = Arena::new(&mut self.floats, &mut self.bytes);
            black_box(self.planner.plan(black_box(r), &mut arena).unwrap());
        }
        t.elapsed().as_secs_f64()
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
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
    // The packed rows only where the kernel has packed paths, the row-major ones always
    // (the previous host path, and the firmware's).
    let mut configs = Vec::new();
    for &k in &kernels {
        for packed in [true, false] {
            if !packed || k.prefers_packed() {
                configs.push((k, packed, "Q4_0", &q4[..]));
                configs.push((k, packed, "Q8_0", &q8[..]));
            }
        }
    }
    let mut packs: Vec<Vec<u8>> = configs.iter().map(|_| Vec::new()).collect();
    let mut rows: Vec<CoreRow<'_>> = configs
        .iter()
        .zip(packs.iter_mut())
        .map(|(&(k, packed, dtype, bytes), pack)| CoreRow::new(k, packed, dtype, bytes, pack))
        .collect();
    for row in &mut rows {
        row.seconds(&reqs[..100.min(reqs.len())]);
    }
    // rates[row][round]
    let mut rates: Vec<Vec<f64>> = vec![Vec::with_capacity(ROUNDS); rows.len()];
    for _ in 0..ROUNDS {
        let mut seconds = vec![0.0; rows.len()];
        for turn in reqs.chunks(TURN) {
            for (row, s) in rows.iter_mut().zip(&mut seconds) {
                *s += row.seconds(turn);
            }
        }
        for (r, s) in rates.iter_mut().zip(seconds) {
            r.push(reqs.len() as f64 / s);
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
    println!(
        "{:<60} {:>14}   (median of {ROUNDS} interleaved rounds)",
        "implementation", "trajectories/s"
    );
    for (row, r) in rows.iter().zip(&rates) {
        println!("{:<60} {:>14.0}", row.name(), median(r.clone()));
    }
    println!(
        "{:<60} {:>14.0}",
        "float model, candle, one request at a time", single
    );
    println!(
        "{:<60} {:>14.0}",
        "float model, candle, batches of 256", batched
    );
    // Packed against row-major (the host's path before the packed layout) for each kernel
    // and type, within each round.
    for (i, row) in rows.iter().enumerate() {
        if !row.packed {
            continue;
        }
        let Some(j) = rows
            .iter()
            .position(|o| !o.packed && o.kernel == row.kernel && o.dtype == row.dtype)
        else {
            continue;
        };
        let ratios: Vec<f64> = rates[i].iter().zip(&rates[j]).map(|(a, b)| a / b).collect();
        let (lo, hi) = ratios
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), &r| (lo.min(r), hi.max(r)));
        println!(
            "{} {}: packed vs row-major {:.2}x (rounds {lo:.2}x to {hi:.2}x)",
            row.dtype,
            row.kernel.name(),
            median(ratios)
        );
    }
    for (row, r) in rows.iter().zip(&rates) {
        if row.dtype == "Q4_0" {
            let layout = if row.packed { "packed" } else { "row-major" };
            println!(
                "Q4_0 core runtime ({} {layout}) vs candle one at a time: {:.1}x",
                row.kernel.name(),
                median(r.clone()) / single
            );
        }
    }
}
