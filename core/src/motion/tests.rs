extern crate std;

use super::config::{layer_tensor_name, LayerTensor, FINAL_NORM, POS_EMBEDDINGS, TOK_EMBEDDINGS};
use super::*;
use crate::container::{encoded_len, write_container, Container, ParamSpec, TensorSpec};
use crate::quant::{q4_0, q8_0, DType, Kernel};
use crate::tokenizer::{AxisBins, TrajectoryTokenizer};
use proptest::prelude::*;
use std::string::String;
use std::vec;
use std::vec::Vec;

fn tokenizer() -> TrajectoryTokenizer {
    TrajectoryTokenizer::new(
        AxisBins::new(-16.0, 16.0, 256).unwrap(),
        AxisBins::new(-4.0, 64.0, 256).unwrap(),
        vocab::TRAJECTORY_OFFSET,
    )
    .unwrap()
}

/// A container with seeded random weights in the given matrix type.
pub(crate) fn random_model(cfg: &MotionConfig, dtype: DType, seed: u64) -> Vec<u8> {
    random_model_with(cfg, cfg, dtype, seed)
}

/// Tensors shaped for `shapes`, parameters stating `params`.
fn random_model_with(
    params_cfg: &MotionConfig,
    cfg: &MotionConfig,
    dtype: DType,
    seed: u64,
) -> Vec<u8> {
    let mut s = seed | 1;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        ((s >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.4
    };
    let d = cfg.d_model;
    let enc = |dt: DType, v: &[f32]| -> Vec<u8> {
        let mut out = vec![0u8; dt.bytes_for(v.len()).unwrap()];
        match dt {
            DType::Q8_0 => q8_0::quantize_into(v, &mut out).unwrap(),
            DType::Q4_0 => q4_0::quantize_into(v, &mut out).unwrap(),
            _ => {
                for (o, x) in out.chunks_exact_mut(4).zip(v) {
                    o.copy_from_slice(&x.to_le_bytes());
                }
            }
        }
        out
    };
    let vocab = vocab::VOCAB_SIZE as usize;
    let mut owned: Vec<(String, DType, Vec<u32>, Vec<u8>)> = Vec::new();
    let mut mat = |name: String, rows: usize, cols: usize, dt: DType, owned: &mut Vec<_>| {
        let v: Vec<f32> = (0..rows * cols).map(|_| rnd()).collect();
        owned.push((name, dt, vec![rows as u32, cols as u32], enc(dt, &v)));
    };
    mat(TOK_EMBEDDINGS.into(), vocab, d, DType::Q8_0, &mut owned);
    mat(
        POS_EMBEDDINGS.into(),
        cfg.positions(),
        d,
        DType::F32,
        &mut owned,
    );
    for l in 0..cfg.n_layers {
        let n = |t| String::from(layer_tensor_name(l, t).as_str());
        let ones: Vec<u8> = (0..d).flat_map(|_| 1.0f32.to_le_bytes()).collect();
        owned.push((
            n(LayerTensor::AttnNorm),
            DType::F32,
            vec![d as u32],
            ones.clone(),
        ));
        mat(n(LayerTensor::Wqkv), 3 * d, d, dtype, &mut owned);
        mat(n(LayerTensor::Wo), d, d, dtype, &mut owned);
        owned.push((n(LayerTensor::MlpNorm), DType::F32, vec![d as u32], ones));
        mat(n(LayerTensor::W1), cfg.d_ff, d, dtype, &mut owned);
        mat(n(LayerTensor::W2), d, cfg.d_ff, dtype, &mut owned);
    }
    let ones: Vec<u8> = (0..d).flat_map(|_| 1.0f32.to_le_bytes()).collect();
    owned.push((FINAL_NORM.into(), DType::F32, vec![d as u32], ones));
    let specs: Vec<TensorSpec<'_>> = owned
        .iter()
        .map(|(n, dt, s, b)| TensorSpec {
            name: n,
            dtype: *dt,
            shape: s,
            data: b,
        })
        .collect();
    let params: Vec<ParamSpec<'_>> = params_cfg
        .params()
        .iter()
        .map(|(n, v)| ParamSpec { name: n, value: *v })
        .collect();
    let mut out = vec![0u8; encoded_len(&specs, &params).unwrap()];
    write_container(&mut out, &specs, &params, &tokenizer()).unwrap();
    out
}

fn agent(class: u8, x: f32, y: f32, vx: f32, vy: f32) -> RawAgent {
    RawAgent {
        class,
        x,
        y,
        yaw: core::f32::consts::FRAC_PI_2,
        vx,
        vy,
        accel: 0.0,
        length: 4.5,
        width: 1.9,
    }
}

fn plan_with(bytes: &[u8], kernel: Kernel, req: &MotionRequest) -> MotionPlan {
    plan_packed(bytes, kernel, req, false)
}

/// [`plan_with`], the model's matrices repacked first when `packed`.
fn plan_packed(bytes: &[u8], kernel: Kernel, req: &MotionRequest, packed: bool) -> MotionPlan {
    let c = Container::parse(bytes).unwrap();
    let model = MotionModel::from_container(&c).unwrap().with_kernel(kernel);
    let (fl, bl) = model.arena_len();
    let mut f = vec![0.0f32; fl];
    let mut b = vec![0u8; bl];
    let mut buf = vec![0u8; model.packed_bytes()];
    let model = if packed {
        model.pack_into(&mut buf).unwrap()
    } else {
        model
    };
    let plan = MotionPlanner::new(model)
        .plan(req, &mut Arena::new(&mut f, &mut b))
        .unwrap();
    plan
}

#[test]
fn plans_parse_and_are_kernel_independent() {
    let cfg = MotionConfig::DEFAULT;
    for dtype in [DType::Q8_0, DType::Q4_0] {
        let bytes = random_model(&cfg, dtype, 7);
        let req =
            MotionRequest::from_raw(Some((1, 2)), Some(8.0), 3, &[agent(0, 0.5, 30.0, 0.0, 5.0)])
                .unwrap();
        let a = plan_with(&bytes, Kernel::Reference, &req);
        for k in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
            assert_eq!(plan_with(&bytes, k, &req), a, "{k:?}");
            assert_eq!(plan_packed(&bytes, k, &req, true), a, "{k:?} packed");
        }
        let decoded = tokenizer().decode::<6>(&a.tokens).unwrap();
        assert_eq!(
            decoded, a.model_trajectory,
            "the tokens are a valid trajectory sequence"
        );
    }
}

#[test]
fn packing_needs_its_room_and_keeps_float_matrices() {
    let cfg = MotionConfig::DEFAULT;
    let bytes = random_model(&cfg, DType::Q4_0, 3);
    let c = Container::parse(&bytes).unwrap();
    let model = MotionModel::from_container(&c).unwrap();
    let need = model.packed_bytes();
    assert!(need > 0);
    let mut short = vec![0u8; need - 1];
    assert!(matches!(
        model.pack_into(&mut short),
        Err(ModelError::Quant(crate::quant::QuantError::Length { .. }))
    ));
    let floats = random_model(&cfg, DType::F32, 3);
    let c = Container::parse(&floats).unwrap();
    let model = MotionModel::from_container(&c).unwrap();
    // The head rows are the tied embeddings (Q8_0 in every container); the layers stay.
    let req = MotionRequest::from_raw(Some((2, 2)), Some(4.0), 1, &[]).unwrap();
    let mut buf = vec![0u8; model.packed_bytes()];
    let packed = model.clone().pack_into(&mut buf).unwrap();
    let (fl, bl) = model.arena_len();
    let (mut f, mut b) = (vec![0.0f32; fl], vec![0u8; bl]);
    let want = MotionPlanner::new(model)
        .plan(&req, &mut Arena::new(&mut f, &mut b))
        .unwrap();
    let got = MotionPlanner::new(packed)
        .plan(&req, &mut Arena::new(&mut f, &mut b))
        .unwrap();
    assert_eq!(got, want);
}

#[test]
fn arena_is_sized_by_the_model() {
    let cfg = MotionConfig::DEFAULT;
    let bytes = random_model(&cfg, DType::Q8_0, 1);
    let c = Container::parse(&bytes).unwrap();
    let model = MotionModel::from_container(&c).unwrap();
    let (fl, bl) = model.arena_len();
    assert_eq!((fl, bl), (arena::f32_len(&cfg, 256), arena::byte_len(&cfg)));
    let mut f = vec![0.0f32; fl - 1];
    let mut b = vec![0u8; bl];
    let req = MotionRequest::from_raw(None, None, 0, &[]).unwrap();
    assert!(matches!(
        MotionPlanner::new(model).plan(&req, &mut Arena::new(&mut f, &mut b)),
        Err(MotionError::Model(ModelError::ArenaTooSmall { .. }))
    ));
}

#[test]
fn model_loading_checks_shapes() {
    let cfg = MotionConfig::DEFAULT;
    let other = MotionConfig { d_ff: 96, ..cfg };
    assert!(MotionModel::from_container(
        &Container::parse(&random_model(&other, DType::Q8_0, 1)).unwrap()
    )
    .is_ok());
    // Parameters say d_ff = 96 while the matrices were made for 128: refused, naming w1.
    let bytes = random_model_with(&other, &cfg, DType::Q8_0, 1);
    let c = Container::parse(&bytes).unwrap();
    match MotionModel::from_container(&c).unwrap_err() {
        ModelError::Shape { tensor, .. } => assert_eq!(tensor.as_str(), "layers.0.w1"),
        other => panic!("{other:?}"),
    }
    // Parameters of a model with more layers than stored: the missing tensor is named.
    let deeper = MotionConfig { n_layers: 3, ..cfg };
    let bytes = random_model_with(&deeper, &cfg, DType::Q8_0, 1);
    let c = Container::parse(&bytes).unwrap();
    let err = MotionModel::from_container(&c).unwrap_err();
    match err {
        ModelError::Container(crate::container::ContainerError::MissingTensor(n)) => {
            assert_eq!(n.as_str(), "layers.2.attn_norm")
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn requests_are_validated() {
    use RequestError::*;
    let a = agent(0, 1.0, 10.0, 0.0, 0.0);
    assert!(matches!(
        MotionRequest::from_raw(Some((5, 0)), None, 0, &[]),
        Err(UnknownBehavior { speed: 5, .. })
    ));
    assert!(matches!(
        MotionRequest::from_raw(None, Some(f32::NAN), 0, &[]),
        Err(NonFinite {
            field: "ego_speed",
            ..
        })
    ));
    assert!(matches!(
        MotionRequest::from_raw(None, Some(-1.0), 0, &[]),
        Err(OutOfRange { .. })
    ));
    assert!(matches!(
        MotionRequest::from_raw(None, None, 9, &[]),
        Err(UnknownCommand(9))
    ));
    assert!(matches!(
        MotionRequest::from_raw(None, None, 0, &[a; 17]),
        Err(TooManyAgents { count: 17 })
    ));
    let bad = RawAgent {
        vy: f32::INFINITY,
        ..a
    };
    assert!(matches!(
        MotionRequest::from_raw(None, None, 0, &[a, bad]),
        Err(NonFinite {
            field: "vy",
            agent: Some(1)
        })
    ));
    let bad = RawAgent { accel: -25.0, ..a };
    assert!(matches!(
        MotionRequest::from_raw(None, None, 0, &[bad]),
        Err(OutOfRange {
            field: "accel",
            agent: Some(0)
        })
    ));
    let bad = RawAgent {
        accel: f32::NAN,
        ..a
    };
    assert!(matches!(
        MotionRequest::from_raw(None, None, 0, &[bad]),
        Err(NonFinite {
            field: "accel",
            agent: Some(0)
        })
    ));
    let bad = RawAgent { class: 7, ..a };
    assert!(matches!(
        MotionRequest::from_raw(None, None, 0, &[bad]),
        Err(UnknownClass { agent: 0, class: 7 })
    ));
    let bad = RawAgent { length: 0.0, ..a };
    assert!(matches!(
        MotionRequest::from_raw(None, None, 0, &[bad]),
        Err(BadBox { agent: 0, .. })
    ));
    assert!(MotionRequest::from_raw(Some((4, 4)), Some(0.0), 3, &[a; 16]).is_ok());
}

#[test]
fn prefix_layout() {
    let cfg = MotionConfig::DEFAULT;
    let far = agent(2, 20.0, 80.0, 0.0, 0.0); // a pedestrian off the grid, clamped to its corner
    let near = agent(0, -1.0, 9.0, 0.1, -6.0); // an oncoming vehicle
    let req = MotionRequest::from_raw(Some((1, 3)), Some(12.4), 1, &[far, near])
        .unwrap()
        .with_dynamics(Some(-2.2), Some(0.07))
        .unwrap();
    let p = prefix::prefix(&cfg, &req);
    assert_eq!(p.len(), cfg.prefix_len());
    assert_eq!(p[0], vocab::SPEED_BINS + 1);
    assert_eq!(p[1], vocab::STEER_BINS + 3);
    assert_eq!(p[2], vocab::COMMANDS + 1);
    assert_eq!(
        p[3],
        vocab::EGO_SPEED + 50,
        "12.4 m/s is nearest to bin 50 (12.5)"
    );
    assert_eq!(
        p[4],
        vocab::EGO_ACCEL + 12,
        "-2.2 m/s^2 is nearest to -2.0 = -8 + 12 x 0.5"
    );
    assert_eq!(
        p[5],
        vocab::EGO_YAW_RATE + 13,
        "0.07 rad/s is nearest to 0.05 = -0.6 + 13 x 0.05"
    );
    // The vehicle in the ego's corridor first (a vehicle against the ego's direction at
    // 6.0 m/s: motion 1 + 1 x 16 + 6 = 23), cells x 5 (-1 m in [-2, 0)), y 8 (9 m in
    // [8, 10)); then the pedestrian off the grid, clamped to the last cells (pedestrian
    // 2 x 49 + stopped 0).
    assert_eq!(
        &p[6..9],
        &[
            vocab::AGENT_KIND + 23,
            vocab::AGENT_X + 5,
            vocab::AGENT_Y + 8
        ]
    );
    assert_eq!(
        &p[9..12],
        &[
            vocab::AGENT_KIND + 98,
            vocab::AGENT_X + 11,
            vocab::AGENT_Y + 31
        ]
    );
    assert_eq!(p.len(), 12);
    let blind = MotionConfig {
        use_ego_state: false,
        ..cfg
    };
    let b = prefix::prefix(&blind, &req);
    assert_eq!(
        &b[3..6],
        &[
            vocab::EGO_SPEED_UNKNOWN,
            vocab::EGO_ACCEL_UNKNOWN,
            vocab::EGO_YAW_RATE_UNKNOWN
        ]
    );
    let plain = MotionRequest::from_raw(None, None, 0, &[]).unwrap();
    assert!(plain.clone().with_dynamics(Some(f32::NAN), None).is_err());
    assert!(plain.with_dynamics(None, Some(9.0)).is_err());
    assert!(p.iter().all(|t| *t < vocab::TRAJECTORY_OFFSET));
}

/// Straight ahead at 5 m per step (10 m/s).
fn cruise_5m_per_step() -> crate::trajectory::Trajectory<6> {
    crate::trajectory::Trajectory::new(core::array::from_fn(|i| {
        crate::geom::Vec2::new(0.0, 5.0 * (i as f32 + 1.0))
    }))
    .unwrap()
}

#[test]
fn guard_brakes_for_a_predicted_collision() {
    use crate::collision::{check_collisions, EgoFootprint};
    let fp = EgoFootprint::NUSCENES;
    let cruise = cruise_5m_per_step();
    let stopped_car = agent(0, 0.0, 22.0, 0.0, 0.0);
    let req = MotionRequest::from_raw(Some((1, 2)), Some(10.0), 3, &[stopped_car]).unwrap();
    let fc: Vec<_> = req.agents.iter().map(|a| a.forecast().unwrap()).collect();
    let out = guard::guard(&GuardConfig::default(), &fp, &req, &cruise);
    assert!(out.flags.has(GuardFlags::COLLISION_PREDICTED) && out.flags.intervened());
    assert!(!out.flags.has(GuardFlags::FALLBACK_COLLIDES));
    assert!(check_collisions(&out.trajectory, &fp, &fc)
        .unwrap()
        .first
        .is_none());
    // Braking along the path: never backwards, as far as the model planned while clear,
    // stopping behind the car (its rear at 22 - 2.25 m; the ego's front 2.45 m ahead of the
    // box centre, which is 0.5 m ahead of the waypoint).
    let ys: Vec<f32> = out.trajectory.points().iter().map(|p| p.y).collect();
    assert!(ys.windows(2).all(|w| w[1] >= w[0]), "{ys:?}");
    assert_eq!(
        &ys[..3],
        &[5.0, 10.0, 15.0],
        "unchanged where the model's plan is clear"
    );
    assert!(
        ys[5] <= 22.0 - 2.25 - 2.042 - 0.5 + 1e-2 && ys[5] > 16.0,
        "{ys:?}"
    );
    // The speed bin mismatch is flagged (fast_1 commanded, cruise at 5 m/step is fast_2).
    assert!(out.flags.has(GuardFlags::SPEED_MISMATCH));
    // A wall right in front: even hard braking collides, and says so.
    let wall = agent(3, 0.0, 4.0, 0.0, 0.0);
    let req = MotionRequest::from_raw(None, Some(10.0), 3, &[wall]).unwrap();
    let out = guard::guard(&GuardConfig::default(), &fp, &req, &cruise);
    assert!(out.flags.has(GuardFlags::FALLBACK_COLLIDES));
    // A follower closing in from behind never triggers a fallback (braking cannot help).
    let follower = agent(0, 0.2, -8.0, 0.0, 12.0);
    let req = MotionRequest::from_raw(None, Some(10.0), 3, &[follower]).unwrap();
    let out = guard::guard(&GuardConfig::default(), &fp, &req, &cruise);
    assert!(!out.flags.intervened() && out.trajectory == cruise);
    // The reported collision names the request's agent, whatever the guard skipped.
    let req = MotionRequest::from_raw(None, Some(10.0), 3, &[follower, stopped_car]).unwrap();
    let out = guard::guard(&GuardConfig::default(), &fp, &req, &cruise);
    assert_eq!(out.collision.map(|c| c.agent), Some(1));
    // A car ahead braking to a stop at 4 m/s^2 (seen by its acceleration): the plan that
    // clears it at constant velocity is slowed down; without the acceleration it is not.
    let braking = RawAgent {
        accel: -4.0,
        ..agent(0, 0.0, 14.0, 0.0, 8.0)
    };
    let req = MotionRequest::from_raw(None, Some(10.0), 3, &[braking]).unwrap();
    let cv_only = GuardConfig::default();
    assert_eq!(cv_only.lead_decel, 0.0);
    let out = guard::guard(&cv_only, &fp, &req, &cruise);
    assert!(out.flags.intervened(), "{:?}", out.flags);
    assert!(!out.flags.has(GuardFlags::FALLBACK_COLLIDES));
    let coasting = RawAgent {
        accel: 0.0,
        ..braking
    };
    let req = MotionRequest::from_raw(None, Some(10.0), 3, &[coasting]).unwrap();
    assert!(!guard::guard(&cv_only, &fp, &req, &cruise)
        .flags
        .intervened());
    // With the worst-case leader forecast switched on, a leader ahead that might brake: the
    // plan that only clears it at constant velocity is slowed down.
    let cautious = GuardConfig {
        lead_decel: 3.0,
        ..GuardConfig::default()
    };
    let leader = agent(0, 0.0, 14.0, 0.0, 8.0);
    let req = MotionRequest::from_raw(None, Some(10.0), 3, &[leader]).unwrap();
    assert!(!guard::guard(&cv_only, &fp, &req, &cruise)
        .flags
        .intervened());
    let out = guard::guard(&cautious, &fp, &req, &cruise);
    assert!(out.flags.intervened(), "{:?}", out.flags);
    assert!(out.trajectory.points()[5].y < cruise.points()[5].y);
}

/// The guard's verdict on the 10 m/s cruise with one agent about.
fn guarded_cruise(cfg: &GuardConfig, agent: RawAgent) -> guard::GuardOutcome {
    let fp = crate::collision::EgoFootprint::NUSCENES;
    let req = MotionRequest::from_raw(None, Some(10.0), 3, &[agent]).unwrap();
    guard::guard(cfg, &fp, &req, &cruise_5m_per_step())
}

#[test]
fn guard_keeps_a_metre_from_pedestrians_and_cyclists() {
    // A walker at the kerb 16 m ahead: its box (0.6 m wide) ends 0.58 m beside the ego's
    // (half width 0.925 m), clear without a margin, too close with one.
    let walker = RawAgent {
        length: 0.5,
        width: 0.6,
        ..agent(2, 1.8, 16.0, 0.0, 0.0)
    };
    let bare = GuardConfig {
        vru_margin: 0.0,
        ..GuardConfig::default()
    };
    assert!(!guarded_cruise(&bare, walker).flags.intervened());
    let out = guarded_cruise(&GuardConfig::default(), walker);
    assert!(
        out.flags.has(GuardFlags::COLLISION_PREDICTED),
        "{:?}",
        out.flags
    );
    assert!(!out.flags.has(GuardFlags::FALLBACK_COLLIDES));
    // The fallback stops with the ego's front (2.042 m + 0.5 m ahead of the waypoint) a
    // metre short of the walker's box (its near edge at 16 - 0.25 m).
    let last = out.trajectory.points()[5].y;
    assert!(last + 0.5 + 2.042 <= 16.0 - 0.25 - 1.0 + 1e-2, "{last}");
    // The same for a cyclist; a car there is no reason to brake.
    let cyclist = RawAgent { class: 1, ..walker };
    assert!(guarded_cruise(&GuardConfig::default(), cyclist)
        .flags
        .intervened());
    let car = RawAgent { class: 0, ..walker };
    assert!(!guarded_cruise(&GuardConfig::default(), car)
        .flags
        .intervened());
}

#[test]
fn guard_keeps_clear_of_a_car_crossing_between_two_checked_instants() {
    // A car crossing from the left 20 m ahead at 6 m/s (3 m per step). At the one checked
    // instant at which the ego is level with it (2 s) it has just passed, its near side a
    // fifth of a metre clear; a quarter of a second earlier the two overlap.
    let crossing = RawAgent {
        yaw: 0.0,
        ..agent(0, -8.6, 20.0, 6.0, 0.0)
    };
    let bare = GuardConfig {
        crossing_margin: 0.0,
        ..GuardConfig::default()
    };
    assert!(!guarded_cruise(&bare, crossing).flags.intervened());
    let flags = guarded_cruise(&GuardConfig::default(), crossing).flags;
    assert!(flags.has(GuardFlags::COLLISION_PREDICTED), "{flags:?}");
    assert!(flags.has(GuardFlags::FALLBACK));
    // Creeping over its line at walking pace it is not yet crossing (its front a fifth of
    // a metre short of the ego's side at 2 s: inside the margin, were it crossing).
    let creeping = RawAgent {
        x: -5.2,
        vx: 0.9,
        ..crossing
    };
    assert!(!guarded_cruise(&GuardConfig::default(), creeping)
        .flags
        .intervened());
    let walking_pace = GuardConfig {
        crossing_speed: 0.5,
        ..GuardConfig::default()
    };
    assert!(guarded_cruise(&walking_pace, creeping)
        .flags
        .has(GuardFlags::COLLISION_PREDICTED));
    // A car driving ahead in the ego's direction never is crossing.
    let leader = agent(0, 0.0, 30.0, 0.0, 9.0);
    assert_eq!(
        guarded_cruise(&GuardConfig::default(), leader).flags,
        guarded_cruise(&bare, leader).flags
    );
}

fn raw_agent() -> impl Strategy<Value = RawAgent> {
    let num = prop_oneof![8 => -60.0f32..60.0, 1 => any::<u32>().prop_map(f32::from_bits)];
    (
        0u8..6,
        num.clone(),
        num.clone(),
        num.clone(),
        num.clone(),
        num.clone(),
        num.clone(),
        num.clone(),
        num,
    )
        .prop_map(
            |(class, x, y, yaw, vx, vy, accel, length, width)| RawAgent {
                class,
                x,
                y,
                yaw,
                vx,
                vy,
                accel,
                length,
                width,
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    /// Random requests: a typed error, or a plan whose tokens parse; never a panic.
    #[test]
    fn random_requests_never_panic(
        behavior in proptest::option::of((0u8..7, 0u8..7)),
        speed in proptest::option::of(prop_oneof![-5.0f32..80.0, any::<u32>().prop_map(f32::from_bits)]),
        command in 0u8..6,
        agents in prop::collection::vec(raw_agent(), 0..20),
    ) {
        static MODEL: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
        let bytes = MODEL.get_or_init(|| random_model(&MotionConfig::DEFAULT, DType::Q4_0, 3));
        if let Ok(req) = MotionRequest::from_raw(behavior, speed, command, &agents) {
            let plan = plan_with(bytes, Kernel::best(), &req);
            prop_assert!(tokenizer().decode::<6>(&plan.tokens).is_ok());
        }
    }
}

/// Whether some last-waypoint bin of each axis gives the commanded bins, judged by
/// classifying whole trajectories (independently of the decoder's arithmetic).
fn reachable(
    tok: &TrajectoryTokenizer,
    bins: &[[u16; 2]; 6],
    want: crate::behavior::Behavior,
) -> (bool, bool) {
    let t = crate::behavior::BehaviorThresholds::DRIVELM;
    let mut ok = (false, false);
    for b in 0..256u16 {
        let mut x = *bins;
        x[5][0] = b;
        ok.0 |= t.classify(&tok.decode_bins(&x)).steer == want.steer;
        let mut y = *bins;
        y[5][1] = b;
        ok.1 |= t.classify(&tok.decode_bins(&y)).speed == want.speed;
    }
    ok
}

#[test]
fn the_lock_gives_the_commanded_behaviour_whenever_the_bins_allow_it() {
    let cfg = MotionConfig::DEFAULT;
    let mut locked_ok = 0;
    for (seed, dtype) in [(11, DType::Q8_0), (12, DType::Q4_0), (13, DType::Q4_0)] {
        let bytes = random_model(&cfg, dtype, seed);
        let c = Container::parse(&bytes).unwrap();
        let model = MotionModel::from_container(&c).unwrap();
        let tok = *model.tokenizer();
        let (fl, bl) = model.arena_len();
        let (mut f, mut b) = (vec![0.0f32; fl], vec![0u8; bl]);
        let free = MotionPlanner::new(model.clone());
        let locked = MotionPlanner::new(model).with_behavior_lock(true);
        for speed in 0..5u8 {
            for steer in 0..5u8 {
                let req = MotionRequest::from_raw(
                    Some((speed, steer)),
                    Some(f32::from(speed) * 3.0),
                    0,
                    &[],
                )
                .unwrap();
                let p = locked.plan(&req, &mut Arena::new(&mut f, &mut b)).unwrap();
                let q = free.plan(&req, &mut Arena::new(&mut f, &mut b)).unwrap();
                let want = req.behavior.unwrap();
                // Only the last waypoint may differ from the free plan.
                assert_eq!(p.tokens[..11], q.tokens[..11]);
                let bins = core::array::from_fn(|i| {
                    let w = p.model_trajectory.points()[i];
                    [tok.x_axis().encode(w.x).bin, tok.y_axis().encode(w.y).bin]
                });
                let (steer_ok, speed_ok) = reachable(&tok, &bins, want);
                assert!(
                    !steer_ok || p.behavior.steer == want.steer,
                    "{want:?} {:?}",
                    p.behavior
                );
                assert!(
                    !speed_ok || p.behavior.speed == want.speed,
                    "{want:?} {:?}",
                    p.behavior
                );
                locked_ok += u32::from(p.behavior == want);
            }
        }
    }
    // The random models' first waypoints leave most commands reachable.
    assert!(locked_ok >= 60, "{locked_ok} of 75");
}

/// The keys and values a batch leaves in the cache with `output`, every layer, positions
/// `0 .. 2` (two tokens fed as one batch).
fn cache_after(model: &MotionModel<'_>, output: model::Output) -> (Vec<u32>, Vec<u32>) {
    let (fl, bl) = model.arena_len();
    let (mut f, mut b) = (vec![0.0f32; fl], vec![0u8; bl]);
    let mut arena = Arena::new(&mut f, &mut b);
    let mut parts = arena::Parts::cut(&mut arena, model.config(), model.max_bins()).unwrap();
    model.step_batch(&[40, 77], 0, output, &mut parts).unwrap();
    let cfg = model.config();
    let (d, positions) = (cfg.d_model, cfg.positions());
    let mut keys = Vec::new();
    let mut values = Vec::new();
    for l in 0..cfg.n_layers {
        let at = l * positions * d;
        keys.extend(parts.k[at..at + 2 * d].iter().map(|v| v.to_bits()));
        values.extend(parts.v[at..at + 2 * d].iter().map(|v| v.to_bits()));
    }
    (keys, values)
}

#[test]
fn a_keys_and_values_step_caches_what_a_full_step_caches() {
    let cfg = MotionConfig::DEFAULT;
    for dtype in [DType::Q8_0, DType::Q4_0] {
        let bytes = random_model(&cfg, dtype, 11);
        let c = Container::parse(&bytes).unwrap();
        let plain = MotionModel::from_container(&c).unwrap();
        let mut buf = vec![0u8; plain.packed_bytes()];
        let packed = plain.pack_into(&mut buf).unwrap();
        let want = cache_after(&plain, model::Output::Residual);
        assert!(want.0.iter().any(|&k| k != 0), "the cache is written");
        for k in Kernel::ALL.into_iter().filter(|k| k.is_available()) {
            for m in [&plain, &packed] {
                let m = m.clone().with_kernel(k);
                assert_eq!(cache_after(&m, model::Output::KeysValues), want, "{k:?}");
                assert_eq!(cache_after(&m, model::Output::Residual), want, "{k:?}");
            }
        }
    }
}

#[test]
fn guard_holds_the_plan_short_of_a_stop_line_it_can_stop_for() {
    use crate::collision::EgoFootprint;
    let fp = EgoFootprint::NUSCENES;
    let cfg = GuardConfig::default();
    let cruise = cruise_5m_per_step();
    let at = |line: Option<f32>, speed: f32| {
        let req = MotionRequest::from_raw(None, Some(speed), 3, &[])
            .unwrap()
            .with_stop_line(line)
            .unwrap();
        guard::guard(&cfg, &fp, &req, &cruise)
    };
    // No line, or one beyond the plan: untouched.
    for line in [None, Some(31.0)] {
        let out = at(line, 10.0);
        assert_eq!((out.trajectory, out.flags.0), (cruise, 0), "{line:?}");
    }
    // 20 m ahead at 10 m/s (2.6 m/s^2 to stop): every waypoint short of 19.5 m, the ones
    // before it as planned; followed as a bound, not a fallback.
    let out = at(Some(20.0), 10.0);
    assert!(out.flags.has(GuardFlags::STOP_LINE) && out.flags.braking());
    assert!(!out.flags.has(GuardFlags::FALLBACK), "{:?}", out.flags);
    let ys: Vec<f32> = out.trajectory.points().iter().map(|p| p.y).collect();
    assert_eq!(&ys[..3], &[5.0, 10.0, 15.0]);
    assert!(ys[3..].iter().all(|&y| (y - 19.5).abs() < 1e-4), "{ys:?}");
    // 8 m ahead at 10 m/s needs 6.6 m/s^2: driven through, as the expert does.
    assert_eq!(at(Some(8.0), 10.0).flags.0, 0);
    // Standing at the line: held where it is.
    let out = at(Some(0.3), 0.0);
    assert!(out.trajectory.points().iter().all(|p| p.y.abs() < 1e-6));
    // A bad distance is refused.
    let req = MotionRequest::from_raw(None, Some(1.0), 3, &[]).unwrap();
    assert!(req.clone().with_stop_line(Some(-1.0)).is_err());
    assert!(req.with_stop_line(Some(f32::NAN)).is_err());
}
