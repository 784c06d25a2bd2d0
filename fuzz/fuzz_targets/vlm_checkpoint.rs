//! The local model's checkpoint reader on damaged checkpoints. A small valid checkpoint is
//! made once (a seeded model of 16 px images, a tokenizer trained on a few words); the
//! input's first byte picks the damage and the rest is its material:
//!
//! - 0: byte patches (3 bytes of offset, 1 of value) anywhere in the file;
//! - 1: byte patches in the length prefix and the JSON header (names, shapes, offsets,
//!   metadata);
//! - 2: the text replaces the model configuration in the metadata;
//! - 3: the text replaces the tokenizer in the metadata.
//!
//! Every damaged file either loads or is refused with an error naming the file, never a
//! panic.
#![no_main]

use drivelm::vlm::config::VlmConfig;
use drivelm::vlm::net::VlmNet;
use drivelm::vlm::tokenizer::{DriveTokenizer, TokenizerConfig};
use drivelm::vlm::train::{self, CONFIG_KEY, TOKENIZER_KEY};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

/// The name the errors must give.
const FILE: &str = "fuzz.safetensors";

/// The valid checkpoint, its model and its tokenizer.
struct Valid {
    bytes: Vec<u8>,
    net: VlmNet,
    tokenizer: DriveTokenizer,
}

fn valid() -> &'static Valid {
    static VALID: OnceLock<Valid> = OnceLock::new();
    VALID.get_or_init(|| {
        let texts = vec!["Is the road clear? Yes. No.".to_string(); 4];
        let config = TokenizerConfig {
            vocab_size: 280,
            min_frequency: 2,
        };
        let tokenizer = DriveTokenizer::train(&texts, config).expect("tokenizer");
        let cfg = VlmConfig {
            image_size: 16,
            patch: 8,
            d_model: 8,
            n_layers: 1,
            n_heads: 2,
            d_ff: 16,
            vocab: tokenizer.vocab_size(),
            max_text: 32,
        };
        let net = VlmNet::new(cfg, 1).expect("model");
        let bytes = train::to_bytes(&net, &tokenizer, &serde_json::json!({"steps": 0}))
            .expect("checkpoint");
        Valid {
            bytes,
            net,
            tokenizer,
        }
    })
}

/// `bytes` with `patches` applied at offsets taken modulo `span`.
fn patched(bytes: &[u8], patches: &[u8], span: usize) -> Vec<u8> {
    let mut out = bytes.to_vec();
    for p in patches.chunks_exact(4) {
        let at = usize::from(p[0]) | usize::from(p[1]) << 8 | usize::from(p[2]) << 16;
        out[at % span] = p[3];
    }
    out
}

/// The valid checkpoint with metadata `key` set to `text`.
fn with_metadata(v: &Valid, key: &str, text: &str) -> Vec<u8> {
    let mut meta = train::metadata(&v.net, &v.tokenizer, &serde_json::json!({})).unwrap();
    meta.insert(key.to_string(), text.to_string());
    drivelm::tensor_file::to_bytes(&v.net.tensors(), meta).expect("checkpoint")
}

fuzz_target!(|data: &[u8]| {
    let Some((&kind, rest)) = data.split_first() else {
        return;
    };
    let v = valid();
    let header = 8 + u64::from_le_bytes(v.bytes[..8].try_into().unwrap()) as usize;
    let bytes = match kind % 4 {
        0 => patched(&v.bytes, rest, v.bytes.len()),
        1 => patched(&v.bytes, rest, header),
        k => {
            let Ok(text) = std::str::from_utf8(rest) else {
                return;
            };
            with_metadata(v, if k == 2 { CONFIG_KEY } else { TOKENIZER_KEY }, text)
        }
    };
    if let Err(e) = train::parse(FILE, &bytes) {
        let message = format!("{e:#}");
        assert!(message.contains(FILE), "the error names no file: {message}");
    }
});
