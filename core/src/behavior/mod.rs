//! DriveLM behaviour: speed and steering bins of the ego's future, the sentence that states
//! them, the challenge's multiple-choice form, and behaviour accuracy.

mod accuracy;
mod bins;
mod choice;
mod sentence;
mod text;

pub use accuracy::{BehaviorAccuracy, BehaviorAccuracyReport};
pub use bins::{Behavior, BehaviorThresholds, SpeedBin, SteerBin, ThresholdError};
pub use choice::{parse_behavior_answer, parse_choice_letter, BehaviorChoices, OPTION_COUNT};
pub use sentence::{BehaviorParseError, Sentence, MAX_SENTENCE_LEN};
