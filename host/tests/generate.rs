//! The DriveLM-Data generator end to end: determinism, the reader, behaviour labels, the QA
//! graph, c-tags, images, the motion extension, the `ped` split, the expert's driving, and
//! answers that never contradict each other.

use drivelm::dataset::motion::motion_of;
use drivelm::dataset::{read_dataset, DriveLmData, Stage};
use drivelm::gvqa_gen::generate::{generate, SplitStats};
use drivelm::gvqa_gen::splits::Split;
use drivelm_core::behavior::{Behavior, BehaviorThresholds};
use drivelm_core::collision::OrientedBox;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

struct Fixture {
    _dir: tempfile::TempDir,
    out: PathBuf,
    stats: SplitStats,
    data: DriveLmData,
}

/// Six training scenes, generated once for every test of this file.
fn train() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_path_buf();
        let stats = generate(Split::Train, 6, 3, &out, |_| {}).unwrap();
        let data = read_dataset(&out.join("train.json")).unwrap_or_else(|e| panic!("{e}"));
        Fixture {
            _dir: dir,
            out,
            stats,
            data,
        }
    })
}

fn files(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn same_seed_gives_byte_identical_output() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    generate(Split::Val, 2, 11, a.path(), |_| {}).unwrap();
    generate(Split::Val, 2, 11, b.path(), |_| {}).unwrap();
    let fa = files(a.path());
    let fb = files(b.path());
    assert!(fa.len() > 10, "json, stats and images");
    assert_eq!(fa.len(), fb.len());
    for ((pa, ba), (pb, bb)) in fa.iter().zip(&fb) {
        assert_eq!(pa, pb);
        assert!(ba == bb, "{} differs", pa.display());
    }
    // Regenerating into the same folder replaces the split whole.
    generate(Split::Val, 2, 11, a.path(), |_| {}).unwrap();
    assert_eq!(files(a.path()), fa);
    // Another seed gives other scenes.
    let c = tempfile::tempdir().unwrap();
    generate(Split::Val, 2, 12, c.path(), |_| {}).unwrap();
    assert_ne!(
        std::fs::read(c.path().join("val.json")).unwrap(),
        std::fs::read(a.path().join("val.json")).unwrap()
    );
}

#[test]
fn reads_back_with_the_dataset_reader_in_the_v1_1_shape() {
    let f = train();
    assert_eq!(f.data.len(), 6);
    let mut frames = 0;
    let mut qas = 0;
    for (token, scene) in &f.data {
        assert_eq!(token.len(), 32);
        assert!(scene
            .scene_description
            .as_ref()
            .is_some_and(|d| !d.is_empty()));
        for (ft, kf) in &scene.key_frames {
            frames += 1;
            assert_eq!(ft.len(), 32);
            assert!(
                !kf.qa.perception.is_empty()
                    && !kf.qa.prediction.is_empty()
                    && !kf.qa.planning.is_empty()
            );
            assert_eq!(kf.qa.behavior.len(), 1);
            qas += kf.qa.len();
            let cams: Vec<&str> = kf
                .image_paths
                .as_ref()
                .unwrap()
                .keys()
                .map(|k| k.as_str())
                .collect();
            assert_eq!(cams, drivelm::gvqa_gen::scene::CAMERAS);
            for (_, st, qa) in kf.qa.in_order() {
                assert!(
                    !qa.q.contains('\n')
                        && !qa.a.contains('\n')
                        && qa.q.trim() == qa.q
                        && qa.a.trim() == qa.a
                );
                assert!(qa.c.is_null());
                let _ = st;
            }
        }
    }
    assert_eq!(frames, f.stats.key_frames);
    assert_eq!(qas, f.stats.qas);
    assert!(frames > 300, "{frames} key frames");
}

#[test]
fn behaviour_answers_equal_the_bins_of_the_stored_trajectory() {
    let f = train();
    let mut seen = [[0usize; 5]; 5];
    for scene in f.data.values() {
        for kf in scene.key_frames.values() {
            let m = motion_of(kf)
                .unwrap()
                .expect("every key frame has the motion extension");
            let b = BehaviorThresholds::DRIVELM.classify(&m.ego.future);
            assert_eq!(b, m.ego.behavior);
            let answer = &kf.qa.behavior[0];
            assert_eq!(answer.q, "Predict the behavior of the ego vehicle.");
            assert_eq!(Behavior::parse_sentence(&answer.a).unwrap(), b);
            assert_eq!(answer.a, b.sentence().as_str());
            seen[b.speed.index()][b.steer.index()] += 1;
        }
    }
    assert_eq!(seen, f.stats.behaviour);
    let (speed, steer) = f.stats.marginals();
    assert!(
        speed.iter().all(|n| *n > 0),
        "all five speed bins occur: {speed:?}"
    );
    assert!(
        steer.iter().all(|n| *n > 0),
        "all five steering bins occur: {steer:?}"
    );
}

#[test]
fn motion_extension_is_consistent_with_the_ego_frame() {
    let f = train();
    for scene in f.data.values() {
        for kf in scene.key_frames.values() {
            let m = motion_of(kf).unwrap().unwrap();
            assert_eq!(m.ego.reference_point, "rear_axle_center");
            let fp = m.ego.footprint();
            assert!(fp.length > 4.0 && fp.center_offset > 1.0);
            assert!(["left", "right", "straight", "follow"].contains(&m.ego.command.as_str()));
            assert!(m.ego.speed >= 0.0);
            // The first waypoint is where the ego gets in 0.5 s at about its speed.
            let p0 = m.ego.future.points()[0];
            assert!(
                (p0.length() as f64 - 0.5 * m.ego.speed).abs() < 0.5 * 2.0 + 0.05,
                "{p0:?} at {}",
                m.ego.speed
            );
            let mut last = 0.0;
            for a in &m.agents {
                let d = (a.current[0].powi(2) + a.current[1].powi(2)).sqrt();
                assert!(d < 52.0 + 3.0);
                assert_eq!(a.future.len(), 6);
                assert!(OrientedBox::from_yaw(
                    drivelm_core::Vec2::new(a.current[0] as f32, a.current[1] as f32),
                    a.current[2] as f32,
                    a.length as f32,
                    a.width as f32
                )
                .is_ok());
                // Parked and static agents do not move.
                if a.parked {
                    for b in a.future.iter().flatten() {
                        assert!(
                            (b[0] - a.current[0]).abs() < 1e-6
                                && (b[1] - a.current[1]).abs() < 1e-6
                        );
                    }
                }
                let _ = last;
                last = d;
            }
            // The ego's future boxes never overlap an agent's ground-truth boxes (no collisions).
            // The footprint is placed along the path's central-difference headings, which
            // lag the true heading in turns: shrink it by that error.
            let shrunk = drivelm_core::collision::EgoFootprint {
                length: fp.length - 0.6,
                width: fp.width - 0.4,
                ..fp
            };
            let ego = shrunk.boxes(&m.ego.future).unwrap();
            for a in &m.agents {
                for (k, b) in a.future.iter().enumerate() {
                    let Some(b) = b else { continue };
                    let ob = OrientedBox::from_yaw(
                        drivelm_core::Vec2::new(b[0] as f32, b[1] as f32),
                        b[2] as f32,
                        a.length as f32,
                        a.width as f32,
                    )
                    .unwrap();
                    assert!(
                        !ego[k].intersects(&ob),
                        "ego future hits agent {} ({}) at step {k}",
                        a.id,
                        a.class
                    );
                }
            }
        }
    }
}

#[test]
fn qa_graph_links_resolve_and_c_tags_name_key_objects() {
    let f = train();
    for scene in f.data.values() {
        for kf in scene.key_frames.values() {
            let infos = kf.key_object_infos.as_ref().unwrap();
            let nodes: Vec<(i64, i64, Vec<String>, Stage)> = kf
                .qa
                .in_order()
                .map(|(_, st, qa)| {
                    let tags: Vec<String> =
                        serde_json::from_value(qa.extra["object_tags"].clone()).unwrap();
                    (
                        qa.cluster.as_i64().unwrap(),
                        qa.layer.as_i64().unwrap(),
                        tags,
                        st,
                    )
                })
                .collect();
            for (_, _, qa) in kf.qa.in_order() {
                // Every c-tag mentioned is a key object of the frame.
                for part in qa.q.split('<').chain(qa.a.split('<')).skip(1) {
                    if part.starts_with('c') {
                        let tag = format!("<{}>", part.split('>').next().unwrap());
                        assert!(infos.contains_key(&tag), "{tag} in {:?}", qa.a);
                    }
                }
                for (key, want_down) in [(&qa.con_up, false), (&qa.con_down, true)] {
                    if key == &serde_json::json!(-1) {
                        continue;
                    }
                    for pair in key.as_array().unwrap() {
                        let (c, l) = (pair[0].as_i64().unwrap(), pair[1].as_i64().unwrap());
                        assert!(
                            nodes.iter().any(|n| n.0 == c && n.1 == l),
                            "link to missing node ({c},{l})"
                        );
                        let _ = want_down;
                    }
                }
            }
            // The graph sinks into the behaviour node, which is last.
            let b = &kf.qa.behavior[0];
            assert_eq!((b.cluster.as_i64(), b.layer.as_i64()), (Some(7), Some(0)));
            assert_eq!(b.con_up, serde_json::json!(-1));
            for (tag, info) in infos {
                assert!(tag.starts_with("<c") && tag.contains(",CAM_FRONT,"));
                assert!(info.visual_description.ends_with('.'));
                assert_eq!(info.bbox_2d.len(), 4);
                assert!(info.bbox_2d[0] <= info.bbox_2d[2] && info.bbox_2d[1] <= info.bbox_2d[3]);
            }
            // Stage order of nodes: perception nodes come first.
            assert_eq!(nodes.first().map(|n| n.3), Some(Stage::Perception));
        }
    }
}

/// DriveLM-CARLA's QA graph: each node with its question (a prefix where the question
/// names an object or a command), whether it is asked in every frame, and its `con_up` /
/// `con_down`, from the table of `carla_vqa_generator.py` (branch DriveLM-CARLA, commit
/// 856cf0ad; the lines of each are in `docs/drivelm-carla-templates.md`).
#[allow(clippy::type_complexity)]
const OFFICIAL_NODES: &[((i64, i64), &str, bool, &[(i64, i64)], &[(i64, i64)])] = &[
    ((1, 0), "Is the ego vehicle affected by a stop sign?", true, &[(1, 1)], &[(3, 0)]),
    ((1, 1), "What should the ego vehicle do based on the stop sign?", true, &[(6, 0)], &[(1, 0)]),
    ((2, 0), "Is the ego vehicle affected by a traffic light?", true, &[(2, 1)], &[(3, 0)]),
    ((2, 1), "What is the state of the traffic light?", true, &[(2, 2)], &[(2, 0)]),
    ((2, 2), "What should the ego vehicle do based on the traffic light?", true, &[(6, 0)], &[(2, 1)]),
    ((3, 0), "Is the ego vehicle at a junction?", true, &[(1, 0), (2, 0), (3, 1), (3, 2), (3, 3), (4, 0)], &[]),
    ((3, 1), "The ego vehicle wants to ", true, &[(4, 3)], &[(3, 0), (3, 2), (3, 3)]),
    ((3, 2), "How many lanes are there in the ", true, &[(3, 1), (3, 3), (3, 4), (3, 5), (3, 6), (3, 7), (4, 0)], &[(3, 0)]),
    ((3, 3), "On which lane is the ego vehicle (left most lane of the lanes going in the same direction is indicated with 0)?", true, &[(3, 1), (3, 4), (3, 5), (3, 6), (4, 0)], &[(3, 0)]),
    ((3, 4), "What lane marking is on the ", true, &[(3, 5), (3, 6)], &[(3, 2), (3, 3)]),
    ((3, 5), "In which direction is the ego car allowed to change lanes?", true, &[(6, 0)], &[(3, 2), (3, 3), (3, 4)]),
    ((3, 6), "From which side are other vehicles allowed to change lanes into the ego lane?", true, &[(6, 0)], &[(3, 2), (3, 3), (3, 4), (3, 5)]),
    ((3, 7), "What is the current speed limit?", true, &[(6, 0)], &[(3, 2)]),
    ((3, 8), "Does the ego vehicle need to change lanes or deviate from the lane center due to an upcoming obstruction?", true, &[(6, 0)], &[(3, 9)]),
    ((3, 9), "Is there an obstacle on the current road?", true, &[(3, 8)], &[]),
    ((4, 0), "Where on the road is the ", false, &[(4, 1), (4, 2), (4, 3)], &[(3, 0), (3, 2), (3, 3)]),
    ((4, 1), "Where is the ", false, &[(4, 3)], &[(4, 0)]),
    ((4, 2), "What is the moving status of the ", false, &[(4, 3)], &[(4, 0)]),
    ((4, 3), "The ego vehicle ", false, &[(6, 0)], &[(4, 0), (4, 1), (4, 2), (3, 1)]),
    ((5, 0), "How many pedestrians are there?", true, &[(6, 0)], &[]),
    ((6, 0), "Does the ego vehicle need to brake? Why?", true, &[], &[(1, 1), (2, 2), (3, 5), (3, 6), (3, 7), (3, 8), (4, 3), (5, 0)]),
];

fn node_ids(v: &serde_json::Value) -> Vec<(i64, i64)> {
    v.as_array().map_or_else(Vec::new, |a| {
        a.iter()
            .map(|p| (p[0].as_i64().unwrap(), p[1].as_i64().unwrap()))
            .collect()
    })
}

#[test]
fn every_official_drivelm_carla_node_and_link_is_present() {
    let f = train();
    let mut per_vehicle_seen = 0;
    for scene in f.data.values() {
        for kf in scene.key_frames.values() {
            let qas: Vec<_> = kf.qa.in_order().map(|(_, _, qa)| qa).collect();
            for &(id, question, always, up, down) in OFFICIAL_NODES {
                let asked: Vec<_> = qas
                    .iter()
                    .filter(|qa| {
                        (qa.cluster.as_i64(), qa.layer.as_i64()) == (Some(id.0), Some(id.1))
                    })
                    .filter(|qa| qa.q.starts_with(question))
                    .collect();
                // (3,2) and (3,4) are asked twice: same / opposite direction, left / right.
                let want = if matches!(id, (3, 2) | (3, 4)) { 2 } else { 1 };
                if always {
                    assert_eq!(asked.len(), want, "{id:?} in a frame");
                } else {
                    per_vehicle_seen += asked.len();
                }
                for qa in asked {
                    let (ups, downs) = (node_ids(&qa.con_up), node_ids(&qa.con_down));
                    // The official links of a node are there whenever the other end is
                    // in the frame (a per-vehicle node only for that vehicle).
                    let present = |n: &(i64, i64)| {
                        qas.iter().any(|q| {
                            (q.cluster.as_i64(), q.layer.as_i64()) == (Some(n.0), Some(n.1))
                        })
                    };
                    for n in up.iter().filter(|n| present(n)) {
                        assert!(ups.contains(n), "{id:?} con_up lacks {n:?}: {ups:?}");
                    }
                    for n in down.iter().filter(|n| present(n)) {
                        assert!(downs.contains(n), "{id:?} con_down lacks {n:?}: {downs:?}");
                    }
                }
            }
        }
    }
    assert!(
        per_vehicle_seen > 100,
        "{per_vehicle_seen} per-vehicle nodes"
    );
}

#[test]
fn images_exist_and_are_256_pixel_pngs() {
    let f = train();
    let mut n = 0;
    for scene in f.data.values() {
        for kf in scene.key_frames.values().take(3) {
            let rel = kf.image_paths.as_ref().unwrap()["CAM_FRONT"]
                .clone()
                .unwrap();
            let bytes = std::fs::read(f.out.join(&rel)).unwrap();
            let dec = png::Decoder::new(std::io::Cursor::new(bytes));
            let reader = dec.read_info().unwrap();
            assert_eq!((reader.info().width, reader.info().height), (256, 256));
            n += 1;
        }
    }
    assert_eq!(n, 18);
    assert_eq!(f.stats.images, f.stats.key_frames);
}

/// `drivelm check-data`'s rules find no two answers of a frame that disagree.
fn assert_consistent(data: &DriveLmData, what: &str) {
    let report = drivelm::datacheck::check(data, 3);
    assert!(report.checked() > 0, "{what}: nothing checked");
    assert_eq!(report.contradictions(), 0, "{what}:\n{}", report.render());
}

#[test]
fn answers_of_train_and_val_frames_never_contradict_each_other() {
    assert_consistent(&train().data, "train");
    let dir = tempfile::tempdir().unwrap();
    generate(Split::Val, 2, 11, dir.path(), |_| {}).unwrap();
    let val = read_dataset(&dir.path().join("val.json")).unwrap();
    assert_consistent(&val, "val");
}

#[test]
fn ped_split_frames_all_have_a_crossing_pedestrian_and_the_expert_stops() {
    let dir = tempfile::tempdir().unwrap();
    let stats = generate(Split::Ped, 3, 3, dir.path(), |_| {}).unwrap();
    let data = read_dataset(&dir.path().join("ped.json")).unwrap();
    assert_consistent(&data, "ped");
    assert!(stats.key_frames >= 10, "{}", stats.key_frames);
    assert_eq!(stats.collisions, 0);
    for scene in data.values() {
        for kf in scene.key_frames.values() {
            let m = motion_of(kf).unwrap().unwrap();
            // A pedestrian ahead whose ground-truth path crosses the ego's lane (|x| < 3 m).
            let crossing = m
                .agents
                .iter()
                .filter(|a| a.class == "pedestrian")
                .any(|a| {
                    std::iter::once(Some(a.current))
                        .chain(a.future.iter().copied())
                        .flatten()
                        .any(|b| b[1] > 0.0 && b[1] < 45.0 && b[0].abs() < 3.5)
                });
            assert!(crossing, "no crossing pedestrian");
            // The expert stops: it stands at 3 s (speed < 0.1 m/s). With at most 8 m/s^2 of
            // braking its last 0.5 s step is then at most 1 m, and it is not driving fast.
            let p = m.ego.future.points();
            assert!((p[5] - p[4]).length() < 1.05, "{p:?}");
            assert!(!matches!(
                m.ego.behavior.speed,
                drivelm_core::SpeedBin::Fast1 | drivelm_core::SpeedBin::Fast2
            ));
            // And the perception stage counts the pedestrian.
            assert!(kf
                .qa
                .perception
                .iter()
                .any(|q| q.q == "How many pedestrians are there?"
                    && q.a != "There are no pedestrians."));
        }
    }
    // Train and val have none.
    let f = train();
    for scene in f.data.values() {
        for kf in scene.key_frames.values() {
            let m = motion_of(kf).unwrap().unwrap();
            assert!(m.agents.iter().all(|a| a.class != "pedestrian"));
        }
    }
}

#[test]
fn expert_drives_a_few_routes_without_infractions() {
    let (sum, _) = drivelm::sim::evaluation::evaluate(7, 4, false, || {});
    assert_eq!(sum.routes, 4);
    assert_eq!(sum.collisions, 0);
    assert_eq!(sum.red_light_violations + sum.stop_sign_violations, 0);
    assert!(sum.mean_completion >= 0.95, "{}", sum.mean_completion);
    assert!(sum.lights_passed + sum.stop_signs_passed > 0);
}

/// The RGB pixel at `(column, row)` of a generated image.
fn pixel(out: &Path, rel: &str, (c, r): (usize, usize)) -> [u8; 3] {
    let bytes = std::fs::read(out.join(rel)).unwrap();
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    reader.next_frame(&mut buf).unwrap();
    let i = (r * 256 + c) * 3;
    [buf[i], buf[i + 1], buf[i + 2]]
}

#[test]
fn the_zero_shot_sensor_pictures_the_same_drives_in_its_own_geometry_and_palette() {
    use drivelm::gvqa_gen::generate::generate_with;
    use drivelm::gvqa_gen::sensor::Sensor;
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut sets = Vec::new();
    for (dir, sensor) in [(&a, Sensor::DEFAULT), (&b, Sensor::ZERO_SHOT)] {
        let stats = generate_with(Split::Val, sensor, 1, 11, dir.path(), |_| {}).unwrap();
        assert_eq!(stats.sensor, sensor.name);
        let data = read_dataset(&dir.path().join("val.json")).unwrap();
        sets.push((dir.path().to_path_buf(), sensor, data));
    }
    let frames = |d: &DriveLmData| -> Vec<String> {
        d.values()
            .flat_map(|s| s.key_frames.keys().cloned())
            .collect()
    };
    assert_eq!(frames(&sets[0].2), frames(&sets[1].2), "the same drives");
    let mut checked = 0;
    for (out, sensor, data) in &sets {
        for kf in data.values().flat_map(|s| s.key_frames.values()) {
            let rel = kf.image_paths.as_ref().unwrap()["CAM_FRONT"]
                .clone()
                .unwrap();
            // A pixel 1 m ahead of the rear axle lies inside the ego's box: its fill.
            let (c, r) = sensor.to_pixel([0.0, 1.0]);
            let at = (c as usize, r as usize);
            assert_eq!(pixel(out, &rel, at), sensor.palette.ego, "{rel} at {at:?}");
            checked += 1;
        }
    }
    assert!(checked >= 20, "{checked}");
    // The behaviour (from the trajectory) does not depend on the picture.
    let behaviours = |d: &DriveLmData| -> Vec<String> {
        d.values()
            .flat_map(|s| s.key_frames.values())
            .flat_map(|kf| kf.qa.behavior.iter().map(|q| q.a.clone()))
            .collect()
    };
    assert_eq!(behaviours(&sets[0].2), behaviours(&sets[1].2));
}
