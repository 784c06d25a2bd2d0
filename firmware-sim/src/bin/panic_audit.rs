//! Panic audit of the core. On the device this image links `panic-never`, whose panic
//! handler refers to a symbol that does not exist: the image links only if the optimiser
//! proved that no panic is reachable from the entry points called below, with inputs it
//! cannot see (they are read through `black_box`). The audit is the link itself; running
//! the image just exits. On the host it is an ordinary program that feeds stdin through the
//! same entry points.

#![cfg_attr(target_os = "none", no_std, no_main)]

use core::hint::black_box;
use drivelm_core::behavior::{parse_behavior_answer, BehaviorChoices};
use drivelm_core::collision::uniad::{
    rasterize_forecasts, uniad_collisions, BevOccupancy, UniadEgoBox,
};
use drivelm_core::collision::{check_collisions, AgentForecast, EgoFootprint, OrientedBox};
use drivelm_core::container::Container;
use drivelm_core::metrics::{PlanningAccumulator, PlanningFrame};
use drivelm_core::quant::{q4_0, q8_0, Kernel};
use drivelm_core::tokenizer::{AxisBins, TrajectoryTokenizer};
use drivelm_core::workload::{run_workload, NoClock, Scratch};
use drivelm_core::{Behavior, BehaviorThresholds, Trajectory, Vec2, HORIZON};

/// The model-file path: parse a container from untrusted bytes, walk its tensors and
/// parameters, and run every matrix through every kernel with an input derived from the
/// bytes.
fn audit_container(bytes: &[u8]) -> u64 {
    let mut acc = 0u64;
    let Ok(c) = Container::parse(bytes) else {
        return 1;
    };
    acc += u64::from(c.crc());
    for p in c.params() {
        acc += p.name.len() as u64;
    }
    let _ = c.param_u32("d_model");
    let _ = c.param_f32("eps");
    let mut x = [0.0f32; 256];
    for (i, v) in x.iter_mut().enumerate() {
        *v = f32::from(bytes.get(i).copied().unwrap_or(0)) - 128.0;
    }
    let mut scratch = [0u8; 8 * q8_0::BLOCK_BYTES];
    let mut out = [0.0f32; 64];
    for t in c.tensors() {
        if let Ok(m) = t.as_matrix() {
            for k in Kernel::ALL {
                if let (Some(xs), Some(o)) = (x.get(..m.cols()), out.get_mut(..m.rows())) {
                    if m.matvec_with(k, xs, &mut scratch, o).is_ok() {
                        acc += o.first().map(|v| v.to_bits()).unwrap_or(0) as u64;
                    }
                }
            }
        }
        if let Ok(v) = t.as_vector() {
            acc += v.get(0).map(f32::to_bits).unwrap_or(0) as u64;
        }
    }
    let mut q = [0u8; q4_0::BLOCK_BYTES * 8];
    let _ = q4_0::quantize_into(&x, &mut q);
    acc
}

/// The motion stage: a model from untrusted container bytes, a request from untrusted
/// numbers, planning and the guard, in a caller-provided arena.
fn audit_motion(bytes: &[u8], arena_f: &mut [f32], arena_b: &mut [u8]) -> u64 {
    use drivelm_core::motion::{Arena, MotionModel, MotionPlanner, MotionRequest, RawAgent};
    let word = |i: usize| -> u32 {
        let mut w = [0u8; 4];
        for (k, slot) in w.iter_mut().enumerate() {
            *slot = bytes.get(i * 4 + k).copied().unwrap_or(0);
        }
        u32::from_le_bytes(w)
    };
    let float = |i: usize| f32::from_bits(word(i));
    let agents: [RawAgent; 3] = core::array::from_fn(|k| RawAgent {
        class: word(40 + k) as u8,
        x: float(50 + 8 * k),
        y: float(51 + 8 * k),
        yaw: float(52 + 8 * k),
        vx: float(53 + 8 * k),
        vy: float(54 + 8 * k),
        accel: float(57 + 8 * k),
        length: float(55 + 8 * k),
        width: float(56 + 8 * k),
    });
    let n = (word(39) as usize) % 4;
    let behavior = (word(30) & 1 == 1).then_some((word(31) as u8, word(32) as u8));
    let speed = (word(33) & 1 == 1).then_some(float(34));
    let Ok(req) = MotionRequest::from_raw(
        behavior,
        speed,
        word(35) as u8,
        agents.get(..n).unwrap_or(&[]),
    )
    .and_then(|r| r.with_dynamics(Some(float(36)), Some(float(37)))) else {
        return 3;
    };
    let Ok(c) = Container::parse(bytes) else {
        return 5;
    };
    let Ok(model) = MotionModel::from_container(&c) else {
        return 7;
    };
    match MotionPlanner::new(model).plan(&req, &mut Arena::new(arena_f, arena_b)) {
        // Wrapping: `Iterator::sum` keeps an overflow check (a panic path) even in release.
        Ok(p) => p
            .tokens
            .iter()
            .fold(u64::from(p.flags.0), |a, t| a.wrapping_add(u64::from(*t))),
        Err(_) => 11,
    }
}

/// Every entry point of the core that takes outside data, on `bytes` and numbers derived
/// from them. Returns a value that depends on every result, so nothing is optimised away.
fn audit(bytes: &[u8], grids: &mut [BevOccupancy; HORIZON], scratch: &mut Scratch) -> u64 {
    let mut acc = audit_container(bytes);
    let mut arena_f = [0.0f32; 2048];
    let mut arena_b = [0u8; 512];
    acc += audit_motion(bytes, &mut arena_f, &mut arena_b);
    let text = core::str::from_utf8(bytes).unwrap_or("");
    if let Ok(b) = Behavior::parse_sentence(text) {
        acc += b.index() as u64;
    }
    if let Ok(b) = Behavior::spot_in_text(text) {
        acc += b.index() as u64;
    }
    if let Ok(c) = BehaviorChoices::parse(text) {
        acc += c.options.len() as u64;
    }
    if let Ok(b) = parse_behavior_answer(text, text) {
        acc += b.index() as u64;
    }

    let word = |i: usize| -> u32 {
        let mut w = [0u8; 4];
        for (k, slot) in w.iter_mut().enumerate() {
            *slot = bytes.get(i * 4 + k).copied().unwrap_or(0);
        }
        u32::from_le_bytes(w)
    };
    let float = |i: usize| f32::from_bits(word(i));

    let thresholds = BehaviorThresholds::new(
        [float(0), float(1), float(2), float(3)],
        [float(4), float(5), float(6), float(7)],
    )
    .unwrap_or_default();
    let points: [Vec2; HORIZON] =
        core::array::from_fn(|i| Vec2::new(float(2 * i), float(2 * i + 1)));
    let Ok(plan) = Trajectory::new(points) else {
        return acc;
    };
    acc += thresholds.classify(&plan).index() as u64;

    let tokenizer = AxisBins::new(float(8), float(9), word(10) as u16)
        .and_then(|x| AxisBins::new(float(11), float(12), word(13) as u16).map(|y| (x, y)))
        .ok()
        .and_then(|(x, y)| TrajectoryTokenizer::new(x, y, word(14)).ok())
        .unwrap_or_default();
    let enc = tokenizer.encode(&plan);
    let mut tokens = [0u32; 14];
    let _ = enc.write_tokens(&mut tokens);
    let ids: [u32; 14] = core::array::from_fn(word);
    let n = (word(15) as usize) % 15;
    let decoded = tokenizer
        .decode::<HORIZON>(ids.get(..n).unwrap_or(&[]))
        .unwrap_or(plan);

    let footprint = EgoFootprint {
        length: float(16),
        width: float(17),
        center_offset: float(18),
    };
    let mut agents: [Option<AgentForecast<HORIZON>>; 2] = [None, None];
    for (k, slot) in agents.iter_mut().enumerate() {
        *slot = OrientedBox::from_yaw(
            Vec2::new(float(19 + k), float(20 + k)),
            float(21 + k),
            float(22 + k),
            float(23 + k),
        )
        .ok()
        .and_then(|b| AgentForecast::constant_velocity(&b, Vec2::new(float(24), float(25))).ok());
    }
    let agents: heapless::Vec<AgentForecast<HORIZON>, 2> = agents.into_iter().flatten().collect();
    if let Ok(r) = check_collisions(&decoded, &footprint, agents.as_slice()) {
        acc += r.first.map(|c| (c.step + c.agent) as u64).unwrap_or(7);
    }
    rasterize_forecasts(agents.as_slice(), grids);
    let ego = UniadEgoBox::from_footprint(&footprint);
    let u = uniad_collisions(&decoded, &plan, grids, &ego);
    let mut planning = PlanningAccumulator::new();
    planning.record(&PlanningFrame {
        plan: &decoded,
        truth: &plan,
        box_collision: u.boxed,
        uniad: Some(u),
    });
    if let Some(r) = planning.report() {
        acc += r.avg_l2.to_bits();
    }
    let s = run_workload(u64::from(word(26)), word(27) % 4, &mut NoClock, scratch);
    acc + u64::from(s.digest)
}

#[cfg(target_os = "none")]
mod device_main {
    use super::*;
    use cortex_m_rt::entry;
    use cortex_m_semihosting::debug;
    use panic_never as _;

    static INPUT: [u8; 4096] = [0; 4096];
    static mut SCRATCH: Scratch = Scratch::new();
    static mut GRIDS: [BevOccupancy; HORIZON] = [const { BevOccupancy::new() }; HORIZON];

    #[entry]
    fn main() -> ! {
        let input = black_box(&INPUT[..]);
        // SAFETY: the only references to these statics, taken once in main.
        let (grids, scratch) = unsafe {
            (
                &mut *core::ptr::addr_of_mut!(GRIDS),
                &mut *core::ptr::addr_of_mut!(SCRATCH),
            )
        };
        black_box(audit(input, grids, scratch));
        debug::exit(debug::EXIT_SUCCESS);
        loop {
            cortex_m::asm::wfi();
        }
    }
}

#[cfg(not(target_os = "none"))]
fn main() -> std::io::Result<()> {
    use std::io::Read;
    let mut input = Vec::new();
    std::io::stdin().read_to_end(&mut input)?;
    let mut grids: Box<[BevOccupancy; HORIZON]> =
        Box::new(core::array::from_fn(|_| BevOccupancy::new()));
    let mut scratch = Box::new(Scratch::new());
    println!(
        "audit value: {}",
        black_box(audit(&input, &mut grids, &mut scratch))
    );
    Ok(())
}
