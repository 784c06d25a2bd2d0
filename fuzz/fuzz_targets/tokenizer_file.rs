//! A `tokenizer.json` (the local model's vocabulary, also inside its checkpoints) from
//! arbitrary text: parsing and the special-token checks, then encoding a prompt with
//! c-tags and decoding its ids and arbitrary ids. Each either succeeds or returns an error,
//! never panics.
#![no_main]

use drivelm::vlm::tokenizer::DriveTokenizer;
use libfuzzer_sys::fuzz_target;

/// A prompt as the agent writes it.
const PROMPT: &str = "Context: Q: What is the moving status of <c1,CAM_FRONT,812.5,401.0>? A: Going ahead.\nQuestion: Predict the behavior of the ego vehicle.";

fuzz_target!(|bytes: &[u8]| {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return;
    };
    let Ok(tokenizer) = DriveTokenizer::from_json(text) else {
        return;
    };
    if let Ok(ids) = tokenizer.encode(PROMPT) {
        let _ = tokenizer.decode(&ids);
    }
    let n = u32::try_from(tokenizer.vocab_size()).unwrap_or(u32::MAX);
    let _ = tokenizer.decode(&[0, n.saturating_sub(1), n, u32::MAX]);
});
