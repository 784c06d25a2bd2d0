//! Reading the behaviour (B) answer into the core's [`Behavior`]: the DriveLM sentence, the
//! letter of a multiple-choice question's option, or the speed and steering phrases found
//! in free text, tried in that order. An answer none of them reads is an error with the
//! reason; it is never mapped to a default.

use drivelm_core::behavior::{parse_choice_letter, Behavior, BehaviorChoices};
use serde::{Deserialize, Serialize};

/// How a behaviour was read from an answer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BehaviorSource {
    /// The answer is the DriveLM sentence.
    Sentence,
    /// The answer is a letter of the question's options.
    Letter,
    /// Speed and steering phrases were found in free text.
    Phrases,
}

/// Reads the behaviour an answer to `question` gives.
pub fn read(question: &str, answer: &str) -> Result<(Behavior, BehaviorSource), String> {
    if let Ok(b) = Behavior::parse_sentence(answer) {
        return Ok((b, BehaviorSource::Sentence));
    }
    if let Ok(i) = parse_choice_letter(answer) {
        return match BehaviorChoices::parse(question) {
            Ok(c) => c
                .get(i)
                .map(|b| (b, BehaviorSource::Letter))
                .ok_or_else(|| format!("option {i} is not offered")),
            Err(e) => Err(format!(
                "the answer is an option letter, but the question's options cannot be read: {e}"
            )),
        };
    }
    Behavior::spot_in_text(answer)
        .map(|b| (b, BehaviorSource::Phrases))
        .map_err(|e| {
            format!("not a behaviour sentence, option letter or speed and steering phrases: {e}")
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelm_core::behavior::{SpeedBin, SteerBin};

    #[test]
    fn reads_each_form_and_rejects_the_rest() {
        let fast = Behavior::new(SpeedBin::Fast1, SteerBin::Straight);
        let s = "The ego vehicle is going straight. The ego vehicle is driving fast.";
        assert_eq!(read("q", s).unwrap(), (fast, BehaviorSource::Sentence));
        let q = format!(
            "Predict the behavior of the ego vehicle. Please select the correct answer from the following options: A. The ego vehicle is going straight. The ego vehicle is not moving. B. {s} C. The ego vehicle is steering to the left. The ego vehicle is driving slowly. D. The ego vehicle is going straight. The ego vehicle is driving slowly."
        );
        assert_eq!(read(&q, "B").unwrap(), (fast, BehaviorSource::Letter));
        assert_eq!(
            read("q", "I think it is going straight while driving fast.").unwrap(),
            (fast, BehaviorSource::Phrases)
        );
        assert!(read("q", "B")
            .unwrap_err()
            .contains("options cannot be read"));
        assert!(read("q", "Accelerate.")
            .unwrap_err()
            .contains("not a behaviour"));
    }
}
