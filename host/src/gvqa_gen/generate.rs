//! `drivelm generate`: scenes in parallel, written in order through a streaming writer.
//!
//! Layout of `DIR`: `<split>.json` (DriveLM-nuScenes v1.1, one scene per route, plus the
//! motion extension per key frame) and `<split>/<scene>/<frame>.png` (the images the
//! frames' `CAM_FRONT` paths name, relative to `DIR`). Memory is bounded: scenes are made
//! a chunk at a time, serialised, written and dropped. The images go to a hidden staging
//! folder that replaces `<split>/` only when everything is written; the JSON is written
//! atomically last, so a reader never sees a JSON without its images.

use super::scene::{generate_scene, SceneOutput};
use super::sensor::Sensor;
use super::splits::Split;
use crate::sim::seeds::scene_seed;
use drivelm_core::behavior::{Behavior, SpeedBin, SteerBin};
use rayon::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Scenes made at once (per chunk).
const CHUNK: usize = 8;

/// Counts of a generated split.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SplitStats {
    /// The split.
    pub split: String,
    /// User seed.
    pub seed: u64,
    /// The bird's-eye camera setup ([`Sensor::name`]).
    pub sensor: String,
    /// Scenes.
    pub scenes: usize,
    /// Key frames.
    pub key_frames: usize,
    /// QAs over all stages.
    pub qas: usize,
    /// QAs per stage: perception, prediction, planning, behavior.
    pub qas_per_stage: [usize; 4],
    /// Images written.
    pub images: usize,
    /// Bytes of images.
    pub image_bytes: u64,
    /// Key frames per behaviour `[speed][steer]` (speed fast_2..slow_2, steer left_2..right_2).
    pub behaviour: [[usize; 5]; 5],
    /// Key frames per command (left, right, straight, follow).
    pub commands: [usize; 4],
    /// Frames dropped because their behaviour is not among the official 21 options.
    pub dropped_behaviours: usize,
    /// Collisions of the expert while driving these scenes (referee).
    pub collisions: u32,
    /// Red-light and stop-sign violations (referee).
    pub violations: u32,
    /// Mean route completion.
    pub mean_completion: f64,
}

impl SplitStats {
    fn add(&mut self, s: &SceneOutput) {
        self.scenes += 1;
        self.dropped_behaviours += s.dropped_behaviours;
        self.collisions += s.outcome.collisions;
        self.violations += s.outcome.red_light_violations + s.outcome.stop_sign_violations;
        self.mean_completion += s.outcome.completion;
        for f in s.scene.key_frames.values() {
            self.key_frames += 1;
            for (k, st) in crate::dataset::Stage::ALL.iter().enumerate() {
                let n = f.qa.stage(*st).len();
                self.qas_per_stage[k] += n;
                self.qas += n;
            }
            if let Ok(Some(m)) = crate::dataset::motion::motion_of(f) {
                self.behaviour[m.ego.behavior.speed.index()][m.ego.behavior.steer.index()] += 1;
                let c = crate::sim::route::Command::ALL
                    .iter()
                    .position(|c| c.name() == m.ego.command)
                    .unwrap_or(3);
                self.commands[c] += 1;
            }
        }
        self.images += s.images.len();
        self.image_bytes += s.images.iter().map(|i| i.1.len() as u64).sum::<u64>();
    }

    /// Key frames per speed bin and per steering bin.
    pub fn marginals(&self) -> ([usize; 5], [usize; 5]) {
        let mut sp = [0; 5];
        let mut st = [0; 5];
        for (i, row) in self.behaviour.iter().enumerate() {
            for (j, n) in row.iter().enumerate() {
                sp[i] += n;
                st[j] += n;
            }
        }
        (sp, st)
    }

    /// A printable report: counts and the class distribution.
    pub fn render(&self) -> String {
        let mut s = format!(
            "{}: {} scenes, {} key frames, {} QAs (perception {}, prediction {}, planning {}, behavior {}), {} images ({:.1} MB)\n",
            self.split, self.scenes, self.key_frames, self.qas, self.qas_per_stage[0], self.qas_per_stage[1], self.qas_per_stage[2], self.qas_per_stage[3], self.images, self.image_bytes as f64 / 1e6
        );
        let (sp, st) = self.marginals();
        s += "speed bins:    ";
        for (b, n) in SpeedBin::ALL.iter().zip(sp) {
            s += &format!("{} {}  ", b.name(), n);
        }
        s += "\nsteering bins: ";
        for (b, n) in SteerBin::ALL.iter().zip(st) {
            s += &format!("{} {}  ", b.name(), n);
        }
        s += "\nbehaviours (speed x steering):\n";
        for (i, b) in SpeedBin::ALL.iter().enumerate() {
            s += &format!("  {:<9}", b.name());
            for n in self.behaviour[i] {
                s += &format!("{n:>7}");
            }
            s += "\n";
        }
        s += &format!(
            "commands: left {} right {} straight {} follow {}\n",
            self.commands[0], self.commands[1], self.commands[2], self.commands[3]
        );
        s += &format!(
            "dropped (behaviour not among the official options): {}; expert: {} collisions, {} violations, {:.2} % mean route completion\n",
            self.dropped_behaviours,
            self.collisions,
            self.violations,
            100.0 * self.mean_completion
        );
        let _ = Behavior::COUNT;
        s
    }
}

/// Generates `scenes` scenes of `split` from `seed` into `out` in the default camera setup;
/// `progress` is called per scene. The output is byte-identical for the same arguments.
pub fn generate(
    split: Split,
    scenes: u64,
    seed: u64,
    out: &Path,
    progress: impl Fn(u64) + Sync,
) -> anyhow::Result<SplitStats> {
    generate_with(split, Sensor::DEFAULT, scenes, seed, out, progress)
}

/// [`generate`] pictured by `sensor`: the same drives, questions and answers, the images
/// and the c-tags' pixel coordinates (and which objects are in view) in that setup.
pub fn generate_with(
    split: Split,
    sensor: Sensor,
    scenes: u64,
    seed: u64,
    out: &Path,
    progress: impl Fn(u64) + Sync,
) -> anyhow::Result<SplitStats> {
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("{}: cannot create folder: {e}", out.display()))?;
    let staging = tempfile::Builder::new()
        .prefix(&format!(".drivelm-{}-", split.name()))
        .tempdir_in(out)
        .map_err(|e| anyhow::anyhow!("{}: cannot create a staging folder: {e}", out.display()))?;
    let mut stats = SplitStats {
        split: split.name().to_string(),
        seed,
        sensor: sensor.name.to_string(),
        ..SplitStats::default()
    };
    let json_path = out.join(format!("{}.json", split.name()));
    let staged_json = staging.path().join("data.json");
    crate::atomic::write_atomic(&staged_json, |w| {
        w.write_all(b"{")?;
        let mut first = true;
        let mut index = 0u64;
        while index < scenes {
            let end = (index + CHUNK as u64).min(scenes);
            let made: Vec<anyhow::Result<SceneOutput>> = (index..end)
                .into_par_iter()
                .map(|i| {
                    let s = generate_scene(split, scene_seed(split.space(), seed, i), sensor)?;
                    for (path, bytes) in &s.images {
                        let p: PathBuf = staging.path().join("images").join(path);
                        if let Some(dir) = p.parent() {
                            std::fs::create_dir_all(dir)?;
                        }
                        std::fs::write(&p, bytes)
                            .map_err(|e| anyhow::anyhow!("{}: {e}", p.display()))?;
                    }
                    progress(1);
                    Ok(s)
                })
                .collect();
            for s in made {
                let mut s = s?;
                stats.add(&s);
                s.images.clear();
                // One scene per line: compact (the motion extension is mostly numbers),
                // still a single JSON object for `json.load`.
                w.write_all(if first { b"\n" } else { b",\n" })?;
                first = false;
                serde_json::to_writer(&mut *w, &s.token)?;
                w.write_all(b": ")?;
                serde_json::to_writer(&mut *w, &s.scene)?;
            }
            index = end;
        }
        w.write_all(if first { b"}\n" } else { b"\n}\n" })?;
        Ok(())
    })?;
    if stats.scenes > 0 {
        stats.mean_completion /= stats.scenes as f64;
    }
    // Swap the image folder in, then move the JSON into place.
    let images_dir = out.join(split.name());
    let new_images = staging.path().join("images").join(split.name());
    std::fs::create_dir_all(&new_images)?;
    let old = staging.path().join("old");
    if images_dir.exists() {
        std::fs::rename(&images_dir, &old)
            .map_err(|e| anyhow::anyhow!("{}: cannot move aside: {e}", images_dir.display()))?;
    }
    std::fs::rename(&new_images, &images_dir)
        .map_err(|e| anyhow::anyhow!("{}: cannot move into place: {e}", images_dir.display()))?;
    std::fs::rename(&staged_json, &json_path)
        .map_err(|e| anyhow::anyhow!("{}: cannot replace: {e}", json_path.display()))?;
    let stats_path = out.join(format!("{}.stats.json", split.name()));
    crate::atomic::write_json_atomic(&stats_path, &stats)?;
    // Temporary files are private (0600); a data set is for everyone to read.
    #[cfg(unix)]
    for p in [&json_path, &stats_path] {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(0o644))?;
    }
    Ok(stats)
}
