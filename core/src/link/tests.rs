extern crate std;

use super::*;
use crate::motion::{RawAgent, MAX_AGENTS};
use proptest::prelude::*;
use std::vec;
use std::vec::Vec;

fn agent(i: u8) -> RawAgent {
    RawAgent {
        class: i % 4,
        x: f32::from(i) - 3.5,
        y: 12.25 + f32::from(i),
        yaw: 0.125 * f32::from(i),
        vx: -1.5,
        vy: 4.0,
        accel: 0.5,
        length: 4.6,
        width: 1.9,
    }
}

fn request(seq: u32, agents: u8) -> Message {
    Message::Request(LinkRequest {
        seq,
        behavior: Some((2, 1)),
        speed: Some(7.5),
        acceleration: Some(-0.25),
        yaw_rate: Some(0.01),
        command: 3,
        agents: (0..agents).map(agent).collect(),
        light: Some(LightAhead {
            state: LIGHT_RED,
            distance: 18.5,
        }),
    })
}

fn response(seq: u32) -> Message {
    Message::Response(LinkResponse {
        seq,
        waypoints: [
            [0.0, 1.5],
            [0.1, 3.0],
            [0.2, 4.5],
            [0.3, 6.0],
            [0.4, 7.5],
            [0.5, 9.0],
        ],
        flags: 0b101,
        behavior: (2, 2),
        cost: 2_345_678,
    })
}

fn frame(m: &Message) -> Vec<u8> {
    let mut out = [0u8; MAX_FRAME_LEN];
    encode(m, &mut out).expect("encode").to_vec()
}

/// Every message and error the decoder produces for `bytes`, fed in pieces of `piece`.
fn decode_all(bytes: &[u8], piece: usize) -> Vec<Result<Message, LinkError>> {
    let mut d = Decoder::new();
    let mut out = Vec::new();
    for chunk in bytes.chunks(piece.max(1)) {
        let mut rest = chunk;
        loop {
            let (item, r) = d.feed(rest);
            if let Some(item) = item {
                out.push(item);
            }
            if r.is_empty() {
                break;
            }
            rest = r;
        }
    }
    out
}

#[test]
fn every_message_round_trips() {
    let messages = [
        Message::Hello {
            version: PROTOCOL_VERSION,
        },
        Message::Version(ModuleInfo {
            version: PROTOCOL_VERSION,
            model_id: 0xDEAD_BEEF,
            arena_f32: 12_345,
            arena_bytes: 678,
        }),
        request(7, 3),
        response(7),
        Message::Error(ErrorReply {
            seq: 9,
            code: ErrorCode::OverBudget,
        }),
        Message::StatusQuery,
        Message::Status(ModuleStatus {
            requests: u32::MAX,
            planned: 1_000,
            errors: 2,
            bad_frames: 3,
            over_budget: 4,
            max_cost: 9_218_960,
            budget: 10_000_000,
            flash: 186_440,
            ram_static: 28_140,
            stack_peak: 16_648,
            behavior_lock: true,
        }),
        Message::Configure(ModuleConfig {
            behavior_lock: true,
        }),
    ];
    for m in &messages {
        let f = frame(m);
        assert_eq!(f.iter().filter(|b| **b == 0).count(), 1, "one delimiter");
        assert_eq!(f.last(), Some(&0));
        assert_eq!(decode_all(&f, f.len()), vec![Ok(m.clone())]);
    }
}

#[test]
fn golden_bytes_of_a_hello() {
    // body = protocol version 2, variant 0, version 2; CRC-32 of [02 00 02] little-endian;
    // the byte string's length 7 in front; COBS; the delimiter.
    assert_eq!(PROTOCOL_VERSION, 2);
    let crc = crate::container::CRC32.checksum(&[2, 0, 2]).to_le_bytes();
    let mut block = vec![7u8, 2, 0, 2];
    block.extend_from_slice(&crc);
    let f = frame(&Message::Hello { version: 2 });
    let mut decoded = f[..f.len() - 1].to_vec();
    let n = cobs_decode(&mut decoded);
    assert_eq!(&decoded[..n], &block[..]);
}

/// A plain COBS decoder for the golden test (the reading side of the format description).
fn cobs_decode(buf: &mut [u8]) -> usize {
    let src = buf.to_vec();
    let (mut i, mut o) = (0, 0);
    while i < src.len() {
        let code = src[i] as usize;
        i += 1;
        for _ in 1..code {
            buf[o] = src[i];
            o += 1;
            i += 1;
        }
        if code < 0xFF && i < src.len() {
            buf[o] = 0;
            o += 1;
        }
    }
    o
}

#[test]
fn the_largest_request_fits_a_frame() {
    let f = frame(&request(u32::MAX, MAX_AGENTS as u8));
    assert!(f.len() <= MAX_FRAME_LEN, "{} bytes", f.len());
    assert_eq!(f.len(), 569);
}

#[test]
fn corruptions_have_their_errors() {
    let good = frame(&request(1, 2));
    // Any flipped bit (that does not make a delimiter): one error, the CRC's or, where it
    // hit a COBS code or the length, the framing's.
    for at in 0..good.len() - 1 {
        let mut bad = good.clone();
        bad[at] ^= 0x80;
        if bad[at] == 0 {
            continue;
        }
        let got = decode_all(&bad, 64);
        assert!(
            matches!(
                got[..],
                [Err(LinkError::Crc { .. })]
                    | [Err(LinkError::BadFrame)]
                    | [Err(LinkError::Truncated)]
            ),
            "byte {at}: {got:?}"
        );
    }
    // A wrong CRC on an intact body.
    let mut inner = postcard::to_slice(
        &(PROTOCOL_VERSION, &Message::Hello { version: 1 }),
        &mut [0u8; 64],
    )
    .unwrap()
    .to_vec();
    let crc = crate::container::CRC32.checksum(&inner);
    inner.extend_from_slice(&(crc ^ 1).to_le_bytes());
    let mut out = [0u8; 64];
    let f = postcard::to_slice_cobs(&inner[..], &mut out)
        .unwrap()
        .to_vec();
    assert_eq!(
        decode_all(&f, 3),
        vec![Err(LinkError::Crc {
            found: crc ^ 1,
            computed: crc
        })]
    );
    // Bytes lost in the middle: the byte string is short.
    let mut cut = good[..20].to_vec();
    cut.extend_from_slice(&good[30..]);
    assert_eq!(decode_all(&cut, 7), vec![Err(LinkError::BadFrame)]);
    // Another protocol version, correctly framed.
    let other = PROTOCOL_VERSION + 1;
    let mut inner =
        postcard::to_slice(&(other, &Message::Hello { version: other }), &mut [0u8; 64])
            .unwrap()
            .to_vec();
    let crc = crate::container::CRC32.checksum(&inner);
    inner.extend_from_slice(&crc.to_le_bytes());
    let f = postcard::to_slice_cobs(&inner[..], &mut out)
        .unwrap()
        .to_vec();
    assert_eq!(
        decode_all(&f, 3),
        vec![Err(LinkError::UnknownVersion(other))]
    );
    // An unknown message tag.
    let mut inner = vec![PROTOCOL_VERSION as u8, 9];
    let crc = crate::container::CRC32.checksum(&inner);
    inner.extend_from_slice(&crc.to_le_bytes());
    let f = postcard::to_slice_cobs(&inner[..], &mut out)
        .unwrap()
        .to_vec();
    assert_eq!(decode_all(&f, 3), vec![Err(LinkError::UnknownTag)]);
    // Trailing bytes after the message.
    let mut inner = postcard::to_slice(
        &(PROTOCOL_VERSION, &Message::Hello { version: 1 }),
        &mut [0u8; 64],
    )
    .unwrap()
    .to_vec();
    inner.push(5);
    let crc = crate::container::CRC32.checksum(&inner);
    inner.extend_from_slice(&crc.to_le_bytes());
    let f = postcard::to_slice_cobs(&inner[..], &mut out)
        .unwrap()
        .to_vec();
    assert_eq!(decode_all(&f, 3), vec![Err(LinkError::Malformed)]);
    // Too short for a CRC.
    let f = postcard::to_slice_cobs(&[1u8, 0][..], &mut out)
        .unwrap()
        .to_vec();
    assert_eq!(decode_all(&f, 3), vec![Err(LinkError::Truncated)]);
}

#[test]
fn out_of_range_values_are_refused() {
    let Message::Request(mut r) = request(3, 1) else {
        unreachable!()
    };
    r.behavior = Some((5, 0));
    let got = decode_all(&frame(&Message::Request(r.clone())), 100);
    assert!(
        matches!(got[..], [Err(LinkError::OutOfRange(_))]),
        "{got:?}"
    );
    r.behavior = None;
    r.agents[0].x = f32::NAN;
    let got = decode_all(&frame(&Message::Request(r.clone())), 100);
    assert!(
        matches!(got[..], [Err(LinkError::OutOfRange(_))]),
        "{got:?}"
    );
    r.agents[0].x = 1.0;
    r.light = Some(LightAhead {
        state: 4,
        distance: 3.0,
    });
    let got = decode_all(&frame(&Message::Request(r)), 100);
    assert!(
        matches!(got[..], [Err(LinkError::OutOfRange(_))]),
        "{got:?}"
    );
    let Message::Response(mut p) = response(1) else {
        unreachable!()
    };
    p.waypoints[3][1] = f32::INFINITY;
    assert_eq!(
        decode_all(&frame(&Message::Response(p)), 100),
        vec![Err(LinkError::BadResponse)]
    );
}

#[test]
fn an_oversized_frame_is_skipped_to_its_end() {
    let mut bytes = vec![0x55u8; 3 * MAX_FRAME_LEN];
    bytes.push(0);
    let good = frame(&response(4));
    bytes.extend_from_slice(&good);
    for piece in [1, 7, 64, bytes.len()] {
        let got = decode_all(&bytes, piece);
        assert_eq!(got.last(), Some(&Ok(response(4))), "piece {piece}");
        assert!(
            got[..got.len() - 1]
                .iter()
                .all(|e| *e == Err(LinkError::Oversized)),
            "piece {piece}: {got:?}"
        );
    }
}

#[test]
fn idle_zeros_are_not_frames() {
    let mut bytes = vec![0, 0, 0];
    bytes.extend_from_slice(&frame(&response(1)));
    bytes.extend_from_slice(&[0, 0]);
    bytes.extend_from_slice(&frame(&response(2)));
    assert_eq!(
        decode_all(&bytes, 5),
        vec![Ok(response(1)), Ok(response(2))]
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// Garbage, truncated frames and whole frames in any order: never a panic, and every
    /// whole frame that follows a delimiter comes out intact, in order.
    #[test]
    fn valid_frames_survive_any_garbage(
        parts in proptest::collection::vec(
            prop_oneof![
                (0u32..1000, 0u8..=16).prop_map(|(s, n)| (0u8, s, n, Vec::new())),
                proptest::collection::vec(any::<u8>(), 0..200).prop_map(|g| (1u8, 0, 0, g)),
                (0u32..1000, 1usize..60).prop_map(|(s, cut)| (2u8, s, cut as u8, Vec::new())),
            ],
            1..12,
        ),
        piece in 1usize..80,
    ) {
        let mut bytes = Vec::new();
        let mut want = Vec::new();
        for (kind, seq, n, garbage) in &parts {
            match kind {
                0 => {
                    // A delimiter first ends whatever came before, so this frame is whole.
                    bytes.push(0);
                    let m = request(*seq, *n);
                    bytes.extend_from_slice(&frame(&m));
                    want.push(m);
                }
                1 => bytes.extend_from_slice(garbage),
                _ => {
                    let f = frame(&response(*seq));
                    bytes.extend_from_slice(&f[..(*n as usize).min(f.len() - 1)]);
                }
            }
        }
        let got: Vec<Message> = decode_all(&bytes, piece).into_iter().filter_map(Result::ok).collect();
        // Garbage can itself hold a valid frame only with a matching CRC; none of ours do.
        prop_assert_eq!(got, want);
    }

    /// Any bytes at all: the decoder never panics and never yields more items than frames.
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..2000), piece in 1usize..300) {
        let items = decode_all(&bytes, piece);
        prop_assert!(items.len() <= bytes.iter().filter(|b| **b == 0).count() + bytes.len() / MAX_FRAME_LEN + 1);
    }
}

#[test]
fn a_stop_sign_becomes_the_planners_stop_line_and_lights_do_not() {
    let Message::Request(mut r) = request(1, 0) else {
        unreachable!()
    };
    for (state, line) in [(0, None), (1, None), (2, None), (3, Some(18.5))] {
        r.light = Some(LightAhead {
            state,
            distance: 18.5,
        });
        assert_eq!(r.motion_request().unwrap().stop_line, line, "state {state}");
    }
    r.light = None;
    assert_eq!(r.motion_request().unwrap().stop_line, None);
}
