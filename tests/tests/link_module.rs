//! The onboard module as a served module: 1,000 seeded requests through the link protocol
//! to the host-simulated target (`serve` built for this host, on stdin / stdout) and to the
//! Cortex-M4 firmware under QEMU (`serve` on UART0, a Unix socket), answered with exactly
//! the plans of the core runtime in process (every waypoint bit, flags, bins; only the
//! cost differs: nanoseconds against instructions). The firmware's status is its size
//! report: within the onboard budgets.

use drivelm::onboard::ModuleClient;
use drivelm_core::container::Container;
use drivelm_core::link::{LightAhead, LinkRequest, LinkResponse, LIGHT_RED, LIGHT_STOP_SIGN};
use drivelm_core::motion::GuardFlags;
use drivelm_core::motion::{Arena, MotionModel, MotionPlanner};
use drivelm_core::workload::generator;
use drivelm_core::workload::motion::generate_request;
use drivelm_tests::{
    build_firmware, build_host_firmware, connect_when_ready, spawn_qemu_serial, workspace_root,
    Reaped,
};
use std::process::{Command, Stdio};
use std::time::Duration;

/// Requests streamed through each target.
const REQUESTS: u32 = 1_000;
/// Seed of the requests.
const SEED: u64 = 0x4C49_4E4B;
/// Per request: generous, since QEMU emulates a few hundred million instructions a second.
const TIMEOUT: Duration = Duration::from_secs(30);

/// Every third request has a stop sign ahead (the guard holds plans short of its line),
/// every third after it a red light (carried, not a line): 0 to 19.5 m ahead.
fn requests() -> Vec<LinkRequest> {
    let mut rng = generator(SEED);
    (1..=REQUESTS)
        .map(|seq| {
            let mut r = generate_request(&mut rng).to_link(seq);
            let distance = (seq % 40) as f32 * 0.5;
            r.light = match seq % 3 {
                0 => Some(LightAhead {
                    state: LIGHT_STOP_SIGN,
                    distance,
                }),
                1 => Some(LightAhead {
                    state: LIGHT_RED,
                    distance,
                }),
                _ => None,
            };
            r
        })
        .collect()
}

/// What the core runtime plans in process (cost 0), or `None` for a request it refuses.
fn expected(model: &[u8], reqs: &[LinkRequest]) -> Vec<Option<LinkResponse>> {
    let c = Container::parse(model).unwrap();
    let planner = MotionPlanner::new(MotionModel::from_container(&c).unwrap());
    let (fl, bl) = planner.model().arena_len();
    let (mut f, mut b) = (vec![0.0f32; fl], vec![0u8; bl]);
    reqs.iter()
        .map(|r| {
            let req = r.motion_request().ok()?;
            let plan = planner.plan(&req, &mut Arena::new(&mut f, &mut b)).ok()?;
            Some(LinkResponse::from_plan(r.seq, &plan, 0))
        })
        .collect()
}

/// Streams every request through `client`; the answers with their costs set to 0.
fn stream(
    client: &mut ModuleClient,
    reqs: &[LinkRequest],
    target: &str,
) -> Vec<Option<LinkResponse>> {
    client
        .handshake()
        .unwrap_or_else(|e| panic!("{target}: no handshake: {e}"));
    reqs.iter()
        .map(|r| match client.plan(r.clone()) {
            Ok(resp) => Some(LinkResponse { cost: 0, ..resp }),
            Err(drivelm::onboard::Fallback::Module(_)) => None,
            Err(e) => panic!("{target}: request {}: {e}", r.seq),
        })
        .collect()
}

fn assert_same(target: &str, got: &[Option<LinkResponse>], want: &[Option<LinkResponse>]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        let bits = |r: &Option<LinkResponse>| {
            r.map(|r| {
                (
                    r.seq,
                    r.waypoints.map(|p| p.map(f32::to_bits)),
                    r.flags,
                    r.behavior,
                )
            })
        };
        assert_eq!(bits(g), bits(w), "{target} differs from the core runtime");
    }
}

#[test]
fn a_thousand_requests_give_the_core_runtimes_plans_on_both_targets() {
    let model = std::fs::read(workspace_root().join("models/motion-q4_0.dlmc")).unwrap();
    let reqs = requests();
    let want = expected(&model, &reqs);
    assert!(
        want.iter().filter(|r| r.is_some()).count() > 900,
        "the workload plans"
    );

    // The host-simulated target on stdin / stdout, its watchdog out of the way of a loaded
    // machine (the budget is the device's concern here).
    let sim = build_host_firmware("serve");
    let mut child = Reaped(
        Command::new(&sim)
            .args(["--budget-ns", "60000000000"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("start the simulated target"),
    );
    let (input, output) = (
        child.0.stdin.take().unwrap(),
        child.0.stdout.take().unwrap(),
    );
    let mut client = ModuleClient::new(output, input, TIMEOUT);
    let got = stream(&mut client, &reqs, "simulated target");
    let status = client.status().expect("simulated target status");
    assert_eq!(status.requests, REQUESTS);
    drop(client);
    drop(child);
    assert_same("the simulated target", &got, &want);

    // The firmware under QEMU, UART0 on a Unix socket.
    let image = build_firmware("serve");
    let socket = std::env::temp_dir().join(format!("drivelm-link-{}.sock", std::process::id()));
    let _ = std::fs::remove_file(&socket);
    let qemu = Reaped(spawn_qemu_serial(&image, &socket));
    let stream_ = connect_when_ready(&socket, Duration::from_secs(30));
    let mut client = ModuleClient::new(stream_.try_clone().unwrap(), stream_, TIMEOUT);
    let got = stream(&mut client, &reqs, "QEMU firmware");
    let status = client.status().expect("firmware status");
    drop(client);
    drop(qemu);
    let _ = std::fs::remove_file(&socket);
    assert_same("the QEMU firmware", &got, &want);
    // The stop line is exercised on both targets.
    let held = want
        .iter()
        .flatten()
        .filter(|r| GuardFlags(r.flags).has(GuardFlags::STOP_LINE))
        .count();
    assert!(held >= 20, "{held} plans held at a stop line");
    let planned = want.iter().filter(|r| r.is_some()).count() as u32;
    assert_eq!(
        (status.requests, status.planned, status.bad_frames),
        (REQUESTS, planned, 0)
    );
    assert_eq!(status.over_budget, 0, "{status:?}");
    assert!(status.max_cost <= status.budget, "{status:?}");
    assert!(status.flash > 0 && status.flash <= 256 * 1024, "{status:?}");
    assert!(status.stack_peak > 0, "{status:?}");
    assert!(
        status.ram_static + status.stack_peak <= 64 * 1024,
        "{status:?}"
    );
    println!("firmware size report: {status:?}");
}
