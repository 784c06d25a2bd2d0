//! The multiple-choice form of the behaviour question used by the DriveLM challenge:
//! "Predict the behavior of the ego vehicle. Please select the correct answer from the
//! following options: A. <sentence> B. <sentence> C. <sentence> D. <sentence>", answered with
//! a letter ("B", "B.", "B. The ego vehicle is ...").

use super::bins::Behavior;
use super::sentence::{parse_sentence_at, BehaviorParseError};

/// Number of options in a challenge question.
pub const OPTION_COUNT: usize = 4;
const LETTERS: [u8; OPTION_COUNT] = [b'A', b'B', b'C', b'D'];

/// The four behaviours offered by a multiple-choice question, in letter order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct BehaviorChoices {
    /// Option A, B, C, D.
    pub options: [Behavior; OPTION_COUNT],
}

/// Finds `needle` (ASCII, case-insensitive) in `hay` and returns the offset just after it.
fn find_after(hay: &[u8], needle: &[u8]) -> Option<usize> {
    if needle.is_empty() || hay.len() < needle.len() {
        return None;
    }
    (0..=hay.len() - needle.len()).find_map(|i| {
        let window = hay.get(i..i + needle.len())?;
        window
            .eq_ignore_ascii_case(needle)
            .then_some(i + needle.len())
    })
}

/// Offset of the option marker `letter` + "." at or after `from`: the letter must follow a
/// whitespace byte or ':' (or start the text) and be followed by whitespace or the end.
fn find_marker(bytes: &[u8], from: usize, letter: u8) -> Option<usize> {
    (from..bytes.len()).find(|&i| {
        let starts_word = i == 0
            || bytes
                .get(i - 1)
                .is_some_and(|b| b.is_ascii_whitespace() || *b == b':');
        starts_word
            && bytes.get(i) == Some(&letter)
            && bytes.get(i + 1) == Some(&b'.')
            && bytes.get(i + 2).is_none_or(|b| b.is_ascii_whitespace())
    })
}

impl BehaviorChoices {
    /// Reads the four options of a challenge question. Options are looked for after the
    /// words "following options:" when present (the challenge wording), else anywhere.
    pub fn parse(question: &str) -> Result<BehaviorChoices, BehaviorParseError> {
        let bytes = question.as_bytes();
        let from = find_after(bytes, b"options:").unwrap_or(0);
        let mut starts = [0usize; OPTION_COUNT];
        let mut cursor = from;
        for (slot, &letter) in starts.iter_mut().zip(LETTERS.iter()) {
            let at = find_marker(bytes, cursor, letter).ok_or(if letter == b'A' {
                BehaviorParseError::NoOptions
            } else {
                BehaviorParseError::MissingOption { letter }
            })?;
            *slot = at;
            cursor = at + 2;
        }
        let mut options =
            [Behavior::new(super::SpeedBin::Slow2, super::SteerBin::Straight); OPTION_COUNT];
        for i in 0..OPTION_COUNT {
            let start = starts.get(i).copied().unwrap_or(0) + 2;
            let end = starts.get(i + 1).copied().unwrap_or(bytes.len());
            let letter = LETTERS.get(i).copied().unwrap_or(b'?');
            let text = bytes.get(start..end).unwrap_or(&[]);
            let parsed = parse_sentence_at(text, 0)
                .map_err(|_| BehaviorParseError::BadOption {
                    letter,
                    offset: start,
                })?
                .0;
            if let Some(slot) = options.get_mut(i) {
                *slot = parsed;
            }
        }
        Ok(BehaviorChoices { options })
    }

    /// The behaviour behind an option index (0 = A).
    pub fn get(&self, index: usize) -> Option<Behavior> {
        self.options.get(index).copied()
    }

    /// The letter of the first option equal to `behavior`, if offered.
    pub fn letter_of(&self, behavior: Behavior) -> Option<u8> {
        self.options
            .iter()
            .position(|b| *b == behavior)
            .and_then(|i| LETTERS.get(i).copied())
    }
}

/// Reads the option letter that opens an answer: "B", "B.", "B)", "B: ...", "B. The ego ...".
/// Lower case is accepted only when the letter is the whole answer (so that the article "a"
/// never reads as option A). Returns the option index (0 = A).
pub fn parse_choice_letter(answer: &str) -> Result<usize, BehaviorParseError> {
    let bytes = answer.as_bytes();
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    let first = bytes.get(start).copied();
    let rest = bytes.get(start + 1..).unwrap_or(&[]);
    let rest_blank = rest.iter().all(|b| b.is_ascii_whitespace() || *b == b'.');
    let index = match first {
        Some(c @ b'A'..=b'D') => {
            let boundary = rest
                .first()
                .is_none_or(|b| b.is_ascii_whitespace() || matches!(b, b'.' | b')' | b':'));
            boundary.then_some(usize::from(c - b'A'))
        }
        Some(c @ b'a'..=b'd') if rest_blank => Some(usize::from(c - b'a')),
        _ => None,
    };
    index.ok_or(BehaviorParseError::NotALetter { offset: start })
}

/// The behaviour an answer gives to a behaviour question: the sentence itself when the
/// answer is one, else the option its letter picks from `question`.
pub fn parse_behavior_answer(question: &str, answer: &str) -> Result<Behavior, BehaviorParseError> {
    match Behavior::parse_sentence(answer) {
        Ok(b) => Ok(b),
        Err(sentence_err) => {
            let index = match parse_choice_letter(answer) {
                Ok(i) => i,
                Err(_) => return Err(sentence_err),
            };
            BehaviorChoices::parse(question)?
                .get(index)
                .ok_or(BehaviorParseError::NotALetter { offset: 0 })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behavior::{SpeedBin, SteerBin};

    const Q: &str = "Predict the behavior of the ego vehicle. Please select the correct answer \
        from the following options: A. The ego vehicle is slightly steering to the left. The ego \
        vehicle is driving fast. B. The ego vehicle is going straight. The ego vehicle is driving \
        fast. C. The ego vehicle is slightly steering to the left. The ego vehicle is driving \
        with normal speed. D. The ego vehicle is going straight. The ego vehicle is driving with \
        normal speed.";

    #[test]
    fn reads_options_in_order() {
        let c = BehaviorChoices::parse(Q).unwrap();
        assert_eq!(
            c.options[0],
            Behavior::new(SpeedBin::Fast1, SteerBin::Left1)
        );
        assert_eq!(
            c.options[1],
            Behavior::new(SpeedBin::Fast1, SteerBin::Straight)
        );
        assert_eq!(
            c.options[2],
            Behavior::new(SpeedBin::Moderate, SteerBin::Left1)
        );
        assert_eq!(
            c.options[3],
            Behavior::new(SpeedBin::Moderate, SteerBin::Straight)
        );
        assert_eq!(c.letter_of(c.options[2]), Some(b'C'));
    }

    #[test]
    fn letters() {
        for (a, want) in [
            ("B", 1),
            (" C. ", 2),
            ("D) x", 3),
            ("A. The ego", 0),
            ("b", 1),
            ("c.", 2),
        ] {
            assert_eq!(parse_choice_letter(a), Ok(want), "{a:?}");
        }
        for a in ["", "E", "a car", "Both", "AB"] {
            assert!(parse_choice_letter(a).is_err(), "{a:?}");
        }
    }

    #[test]
    fn answers_by_letter_or_sentence() {
        assert_eq!(
            parse_behavior_answer(Q, "B"),
            Ok(Behavior::new(SpeedBin::Fast1, SteerBin::Straight))
        );
        assert_eq!(
            parse_behavior_answer(
                Q,
                "The ego vehicle is going straight. The ego vehicle is not moving."
            ),
            Ok(Behavior::new(SpeedBin::Slow2, SteerBin::Straight))
        );
        assert!(parse_behavior_answer(Q, "I am not sure").is_err());
    }

    #[test]
    fn malformed_questions() {
        assert_eq!(
            BehaviorChoices::parse("Predict the behavior."),
            Err(BehaviorParseError::NoOptions)
        );
        let three = &Q[..Q.find(" D.").unwrap()];
        assert_eq!(
            BehaviorChoices::parse(three),
            Err(BehaviorParseError::MissingOption { letter: b'D' })
        );
        let bad = Q.replace(
            "B. The ego vehicle is going straight.",
            "B. The ego vehicle is flying.",
        );
        assert!(matches!(
            BehaviorChoices::parse(&bad),
            Err(BehaviorParseError::BadOption { letter: b'B', .. })
        ));
    }
}
