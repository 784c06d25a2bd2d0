//! The link's frame decoder on arbitrary bytes, fed in pieces whose sizes the input picks:
//! it must never panic, every message it yields must encode again, and a valid frame sent
//! after the garbage (behind a delimiter) must come out intact.

#![no_main]

use drivelm_core::link::{encode, Decoder, Message, MAX_FRAME_LEN};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (piece, bytes) = match data.split_first() {
        Some((p, rest)) => (usize::from(*p).max(1), rest),
        None => return,
    };
    let mut decoder = Decoder::new();
    let mut out = [0u8; MAX_FRAME_LEN];
    for chunk in bytes.chunks(piece) {
        let mut rest = chunk;
        loop {
            let (item, r) = decoder.feed(rest);
            if let Some(Ok(m)) = item {
                encode(&m, &mut out).expect("a decoded message encodes again");
            }
            if r.is_empty() {
                break;
            }
            rest = r;
        }
    }
    let probe = Message::Hello { version: 1 };
    let mut tail = vec![0u8];
    tail.extend_from_slice(encode(&probe, &mut out).expect("encode"));
    let mut last = None;
    let mut rest = &tail[..];
    loop {
        let (item, r) = decoder.feed(rest);
        if item.is_some() {
            last = item;
        }
        if r.is_empty() {
            break;
        }
        rest = r;
    }
    assert_eq!(
        last,
        Some(Ok(probe)),
        "the frame after the garbage was not recovered"
    );
});
