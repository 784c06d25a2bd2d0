//! The behaviour parsers (sentence, free-text spotting, multiple-choice options, answer
//! letters) on arbitrary text; a sentence that parses must format back to one that parses
//! to the same behaviour.
#![no_main]

use drivelm_core::behavior::{
    parse_behavior_answer, parse_choice_letter, Behavior, BehaviorChoices,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(b) = Behavior::parse_sentence(text) {
        assert_eq!(Behavior::parse_sentence(&b.sentence()), Ok(b));
    }
    let _ = Behavior::spot_in_text(text);
    let _ = BehaviorChoices::parse(text);
    let _ = parse_choice_letter(text);
    // A question and an answer, split at the first newline.
    let (q, a) = text.split_once('\n').unwrap_or((text, ""));
    let _ = parse_behavior_answer(q, a);
});
