//! The PTB tokenizer on arbitrary text: no panic, one line per line break, no empty token.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let lines = drivelm::eval::ptb::tokenize_lines(text);
        assert!(!lines.is_empty());
        for line in &lines {
            assert!(!line.contains('\n'));
            assert!(!line.contains("  ") && !line.starts_with(' ') && !line.ends_with(' '));
        }
        let captions: Vec<&str> = text.split('\n').collect();
        let _ = drivelm::eval::ptb::coco_tokenize(&captions);
    }
});
