//! Scale benchmark of the DriveLM-Data generator: generates a training split at
//! DriveLM-CARLA key-frame scale (at least 5,000 key frames and 100,000 QAs, images
//! included) and prints the wall time and the peak resident memory (VmHWM).
//!
//! `cargo bench -p drivelm --bench generate_scale [-- SCENES]` (default 30 scenes).

use drivelm::gvqa_gen::generate::generate;
use drivelm::gvqa_gen::splits::Split;
use std::time::Instant;

fn peak_memory_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() -> anyhow::Result<()> {
    let scenes: u64 = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .and_then(|a| a.parse().ok())
        .unwrap_or(30);
    let dir = tempfile::tempdir()?;
    let t0 = Instant::now();
    let stats = generate(Split::Train, scenes, 2024, dir.path(), |_| {})?;
    let wall = t0.elapsed().as_secs_f64();
    let json = std::fs::metadata(dir.path().join("train.json"))?.len();
    print!("{}", stats.render());
    println!(
        "generate_scale: {} scenes, {} key frames, {} QAs, {} images ({:.1} MB), JSON {:.1} MB, threads {}",
        stats.scenes,
        stats.key_frames,
        stats.qas,
        stats.images,
        stats.image_bytes as f64 / 1e6,
        json as f64 / 1e6,
        rayon::current_num_threads()
    );
    println!(
        "generate_scale: wall {:.2} s ({:.0} key frames/s, {:.0} QAs/s), peak memory {} MiB (VmHWM)",
        wall,
        stats.key_frames as f64 / wall,
        stats.qas as f64 / wall,
        peak_memory_kib().map(|k| (k / 1024).to_string()).unwrap_or_else(|| "unknown".into())
    );
    let scale = stats.key_frames >= 5000 && stats.qas >= 100_000;
    println!(
        "generate_scale: DriveLM-CARLA scale (>= 5,000 key frames, >= 100,000 QAs): {}",
        if scale { "yes" } else { "no" }
    );
    println!(
        "generate_scale: target <= 60 s: {}",
        if wall <= 60.0 { "met" } else { "missed" }
    );
    if !scale {
        anyhow::bail!("too few key frames or QAs for the scale benchmark: pass more scenes");
    }
    Ok(())
}
