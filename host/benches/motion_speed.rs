//! Host speed of the motion stage, side by side in one run, on one core: trajectories per
//! second of the core runtime on the shipped Q4_0 and Q8_0 containers (guard included),
//! one row per available x86 kernel, and of the float candle model (one request at a
//! time, and batched). Run: `cargo bench -p drivelm --bench motion_speed`;
//! `DRIVELM_KERNEL=avx2-fma` (or any kernel name) measures that kernel only. The core rows
//! run in interleaved rounds and the packed layout is compared with the row-major one
//! within each round. `BASELINE_PROBE=BINARY` adds an earlier commit's path as a row of its
//! own, a `motion_probe` built in that commit's tree and served over a pipe, taking its
//! turns like the others (`scripts/bench-motion-baseline.sh REV` builds it and runs this).

use drivelm::motion::{checkpoint, runtime};
use drivelm_core::container::Container;
use drivelm_core::motion::prefix::prefix;
use drivelm_core::motion::{Arena, MotionModel, MotionPlanner, MotionRequest};
use drivelm_core::quant::Kernel;
use drivelm_core::workload::generator;
use drivelm_core::workload::motion::generate_request;
use std::hint::black_box;
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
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

    /// FNV-1a over the tokens of the plans of `reqs` (as `motion_probe` prints it): equal
    /// digests say a baseline's model gives the same outputs.
    fn token_digest(&mut self, reqs: &[MotionRequest]) -> u64 {
        let mut digest: u64 = 0xcbf2_9ce4_8422_2325;
        for r in reqs {
            let mut arena = Arena::new(&mut self.floats, &mut self.bytes);
            for t in self.planner.plan(r, &mut arena).unwrap().tokens {
                for b in t.to_le_bytes() {
                    digest = (digest ^ u64::from(b)).wrapping_mul(0x100_0000_01b3);
                }
            }
        }
        digest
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

/// An earlier commit's Q4_0 path (`host/examples/motion_probe.rs` built in its tree): a
/// child process that plans the same seeded requests when told, and times them itself.
struct ProbeRow {
    label: String,
    child: Child,
    input: ChildStdin,
    output: BufReader<ChildStdout>,
}

impl ProbeRow {
    fn spawn(binary: &str, label: String, requests: usize) -> ProbeRow {
        let mut child = Command::new(binary)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("BASELINE_PROBE {binary}: {e}"));
        let input = child.stdin.take().expect("probe stdin");
        let mut output = BufReader::new(child.stdout.take().expect("probe stdout"));
        let mut ready = String::new();
        output.read_line(&mut ready).expect("probe's ready line");
        let words: Vec<&str> = ready.split_whitespace().collect();
        assert!(
            words.first() == Some(&"ready") && words.get(1) == Some(&&*requests.to_string()),
            "BASELINE_PROBE {binary} answered {ready:?}, expected `ready {requests} ...`"
        );
        println!(
            "baseline {label}: {requests} requests, plans' token digest {}",
            words.get(2).unwrap_or(&"?")
        );
        ProbeRow {
            label,
            child,
            input,
            output,
        }
    }

    /// Seconds the probe took to plan requests `start..start + count`.
    fn seconds(&mut self, start: usize, count: usize) -> f64 {
        writeln!(self.input, "{start} {count}").expect("probe stdin");
        self.input.flush().expect("probe stdin");
        let mut line = String::new();
        self.output.read_line(&mut line).expect("probe stdout");
        let ns: u64 = line.trim().parse().expect("probe's nanoseconds");
        ns as f64 * 1e-9
    }
}

impl Drop for ProbeRow {
    fn drop(&mut self) {
        let _ = writeln!(self.input);
        let _ = self.child.wait();
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The ratios of two rows' rates round by round: their median, lowest and highest.
fn round_ratios(a: &[f64], b: &[f64]) -> (f64, f64, f64) {
    let ratios: Vec<f64> = a.iter().zip(b).map(|(x, y)| x / y).collect();
    let (lo, hi) = ratios
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &r| (lo.min(r), hi.max(r)));
    (median(ratios), lo, hi)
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
    let mut probe = std::env::var("BASELINE_PROBE").ok().map(|bin| {
        let label = std::env::var("BASELINE_LABEL").unwrap_or_else(|_| bin.clone());
        ProbeRow::spawn(&bin, label, reqs.len())
    });
    if probe.is_some() {
        for row in rows.iter_mut().filter(|r| r.dtype == "Q4_0") {
            println!(
                "{}: plans' token digest {:016x}",
                row.name(),
                row.token_digest(&reqs)
            );
        }
    }
    for row in &mut rows {
        row.seconds(&reqs[..100.min(reqs.len())]);
    }
    // rates[row][round], and the probe's rates per round.
    let mut rates: Vec<Vec<f64>> = vec![Vec::with_capacity(ROUNDS); rows.len()];
    let mut probe_rates = Vec::with_capacity(ROUNDS);
    for _ in 0..ROUNDS {
        let mut seconds = vec![0.0; rows.len()];
        let mut probe_seconds = 0.0;
        for (i, turn) in reqs.chunks(TURN).enumerate() {
            for (row, s) in rows.iter_mut().zip(&mut seconds) {
                *s += row.seconds(turn);
            }
            if let Some(p) = &mut probe {
                probe_seconds += p.seconds(i * TURN, turn.len());
            }
        }
        for (r, s) in rates.iter_mut().zip(seconds) {
            r.push(reqs.len() as f64 / s);
        }
        probe_rates.push(reqs.len() as f64 / probe_seconds);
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
    if let Some(p) = &probe {
        let name = format!("baseline {}, Q4_0 (+ guard), row-major", p.label);
        println!("{name:<60} {:>14.0}", median(probe_rates.clone()));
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
        let (mid, lo, hi) = round_ratios(&rates[i], &rates[j]);
        println!(
            "{} {}: packed vs row-major {mid:.2}x (rounds {lo:.2}x to {hi:.2}x)",
            row.dtype,
            row.kernel.name(),
        );
    }
    if let Some(p) = &probe {
        for (row, r) in rows.iter().zip(&rates) {
            if row.dtype != "Q4_0" {
                continue;
            }
            let (mid, lo, hi) = round_ratios(r, &probe_rates);
            let layout = if row.packed { "packed" } else { "row-major" };
            println!(
                "Q4_0 {} {layout} vs baseline {}: {mid:.2}x (rounds {lo:.2}x to {hi:.2}x)",
                row.kernel.name(),
                p.label,
            );
        }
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
