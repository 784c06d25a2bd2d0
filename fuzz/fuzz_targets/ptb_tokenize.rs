//! The PTB tokenizer on arbitrary text: no panic, one line per line break, no empty token,
//! and on ASCII text the precompiled ASCII tables give the tokens of the Unicode automata.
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
        if text.is_ascii() {
            use drivelm::eval::ptb::{scan_in, Alphabet, Piece};
            let pieces = |alphabet| {
                let mut out: Vec<Piece<'static>> = Vec::new();
                scan_in(alphabet, text, |p| {
                    out.push(match p {
                        Piece::Word(w) => Piece::Word(w.into_owned().into()),
                        Piece::Newline => Piece::Newline,
                    })
                });
                out
            };
            assert_eq!(pieces(Alphabet::Ascii), pieces(Alphabet::Unicode));
        }
        let captions: Vec<&str> = text.split('\n').collect();
        let _ = drivelm::eval::ptb::coco_tokenize(&captions);
    }
});
