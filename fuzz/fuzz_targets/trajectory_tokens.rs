//! The trajectory token decoder on arbitrary token sequences, with a tokenizer table also
//! taken from the input; a sequence that decodes must re-encode to the same bins.
#![no_main]

use drivelm_core::tokenizer::{AxisBins, TrajectoryTokenizer};
use drivelm_core::HORIZON;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let word = |i: usize| -> u32 {
        let mut w = [0u8; 4];
        for (k, b) in w.iter_mut().enumerate() {
            *b = data.get(i * 4 + k).copied().unwrap_or(0);
        }
        u32::from_le_bytes(w)
    };
    let f = |i: usize| f32::from_bits(word(i));
    let tok = AxisBins::new(f(0), f(1), word(2) as u16)
        .and_then(|x| AxisBins::new(f(3), f(4), word(5) as u16).map(|y| (x, y)))
        .ok()
        .and_then(|(x, y)| TrajectoryTokenizer::new(x, y, word(6) % 4096).ok())
        .unwrap_or_default();
    let ids: Vec<u32> = (7..data.len() / 4)
        .map(|i| {
            // Mostly ids near the trajectory vocabulary, so that the grammar is explored.
            let w = word(i);
            if w & 0x8000_0000 == 0 {
                tok.layout().offset + w % (tok.layout().len() + 3)
            } else {
                w
            }
        })
        .collect();
    if let Ok(t) = tok.decode::<HORIZON>(&ids) {
        let enc = tok.encode(&t);
        let again: Vec<u32> = enc.tokens().collect();
        assert_eq!(tok.decode::<HORIZON>(&again), Ok(t));
    }
});
