//! Reading a score from an arbitrary judge reply, and coordinates from arbitrary answers.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(v) = drivelm::eval::judge::parse_score(text) {
            assert!(v.is_finite());
        }
        let mut mid = text.len() / 2;
        while !text.is_char_boundary(mid) {
            mid -= 1;
        }
        let (answer, gt) = text.split_at(mid);
        if let Ok(r) = drivelm::eval::coords::match_result(answer, gt) {
            assert!((0.0..1.0).contains(&r.f1));
        }
    }
});
