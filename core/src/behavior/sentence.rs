//! The DriveLM behaviour sentence: "The ego vehicle is going straight. The ego vehicle is
//! driving fast." Formatting is exact; parsing is tolerant of ASCII case and spacing.

use super::bins::{Behavior, SpeedBin, SteerBin};
use super::text::{Scanner, Tok};

/// The words that open each of the two clauses.
const CLAUSE_OPENING: [&str; 4] = ["the", "ego", "vehicle", "is"];
const CLAUSE_PREFIX: &str = "The ego vehicle is ";

/// Longest sentence [`Behavior::write_sentence`] produces, in bytes.
pub const MAX_SENTENCE_LEN: usize = 96;

/// A formatted sentence, on the stack.
pub type Sentence = heapless::String<MAX_SENTENCE_LEN>;

const STEER_WORDS: [(SteerBin, &[&str]); 5] = [
    (
        SteerBin::Left1,
        &["slightly", "steering", "to", "the", "left"],
    ),
    (
        SteerBin::Right1,
        &["slightly", "steering", "to", "the", "right"],
    ),
    (SteerBin::Left2, &["steering", "to", "the", "left"]),
    (SteerBin::Right2, &["steering", "to", "the", "right"]),
    (SteerBin::Straight, &["going", "straight"]),
];

const SPEED_WORDS: [(SpeedBin, &[&str]); 5] = [
    (SpeedBin::Fast2, &["driving", "very", "fast"]),
    (SpeedBin::Fast1, &["driving", "fast"]),
    (SpeedBin::Moderate, &["driving", "with", "normal", "speed"]),
    (SpeedBin::Slow1, &["driving", "slowly"]),
    (SpeedBin::Slow2, &["not", "moving"]),
];

/// Why a text is not a behaviour (offsets are byte offsets into the text that was parsed).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum BehaviorParseError {
    /// Nothing but whitespace.
    Empty,
    /// "The ego vehicle is" was expected here.
    ExpectedClause {
        /// Byte offset.
        offset: usize,
    },
    /// The words after "is" are neither a steering nor a speed phrase.
    UnknownPhrase {
        /// Byte offset.
        offset: usize,
    },
    /// A period was expected between the two clauses.
    ExpectedPeriod {
        /// Byte offset.
        offset: usize,
    },
    /// Both clauses describe steering.
    DuplicateSteer {
        /// Byte offset of the second one.
        offset: usize,
    },
    /// Both clauses describe speed.
    DuplicateSpeed {
        /// Byte offset of the second one.
        offset: usize,
    },
    /// Text follows the second clause.
    TrailingText {
        /// Byte offset.
        offset: usize,
    },
    /// No steering phrase found (free-text spotting).
    MissingSteer,
    /// No speed phrase found (free-text spotting).
    MissingSpeed,
    /// Two different steering phrases found (free-text spotting).
    AmbiguousSteer {
        /// Byte offset of the second one.
        offset: usize,
    },
    /// Two different speed phrases found (free-text spotting).
    AmbiguousSpeed {
        /// Byte offset of the second one.
        offset: usize,
    },
    /// The question lists no "A." ... "D." options.
    NoOptions,
    /// An option letter is missing from the question.
    MissingOption {
        /// The missing letter, `b'A'..=b'D'`.
        letter: u8,
    },
    /// An option's text is not a behaviour sentence.
    BadOption {
        /// The option's letter.
        letter: u8,
        /// Byte offset in the question where the option's text starts.
        offset: usize,
    },
    /// The answer does not start with an option letter A-D.
    NotALetter {
        /// Byte offset.
        offset: usize,
    },
}

impl core::error::Error for BehaviorParseError {}

impl core::fmt::Display for BehaviorParseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        use BehaviorParseError::*;
        match *self {
            Empty => f.write_str("empty behaviour text"),
            ExpectedClause { offset } => {
                write!(f, "byte {offset}: expected \"The ego vehicle is\"")
            }
            UnknownPhrase { offset } => {
                write!(f, "byte {offset}: not a DriveLM steering or speed phrase")
            }
            ExpectedPeriod { offset } => write!(f, "byte {offset}: expected '.' between clauses"),
            DuplicateSteer { offset } => write!(f, "byte {offset}: steering given twice"),
            DuplicateSpeed { offset } => write!(f, "byte {offset}: speed given twice"),
            TrailingText { offset } => {
                write!(f, "byte {offset}: unexpected text after the sentence")
            }
            MissingSteer => f.write_str("no steering phrase"),
            MissingSpeed => f.write_str("no speed phrase"),
            AmbiguousSteer { offset } => {
                write!(f, "byte {offset}: a second, different steering phrase")
            }
            AmbiguousSpeed { offset } => {
                write!(f, "byte {offset}: a second, different speed phrase")
            }
            NoOptions => f.write_str("the question lists no A-D options"),
            MissingOption { letter } => write!(f, "option {} is missing", char::from(letter)),
            BadOption { letter, offset } => write!(
                f,
                "byte {offset}: option {} is not a behaviour sentence",
                char::from(letter)
            ),
            NotALetter { offset } => write!(f, "byte {offset}: expected an option letter A-D"),
        }
    }
}

fn eat_steer(sc: &mut Scanner<'_>) -> Option<SteerBin> {
    STEER_WORDS
        .iter()
        .find(|(_, words)| sc.eat_words(words))
        .map(|(bin, _)| *bin)
}

fn eat_speed(sc: &mut Scanner<'_>) -> Option<SpeedBin> {
    SPEED_WORDS
        .iter()
        .find(|(_, words)| sc.eat_words(words))
        .map(|(bin, _)| *bin)
}

impl Behavior {
    /// Writes the exact DriveLM sentence, steering first:
    /// "The ego vehicle is going straight. The ego vehicle is driving fast."
    pub fn write_sentence<W: core::fmt::Write>(&self, w: &mut W) -> core::fmt::Result {
        w.write_str(CLAUSE_PREFIX)?;
        w.write_str(self.steer.phrase())?;
        w.write_str(". ")?;
        w.write_str(CLAUSE_PREFIX)?;
        w.write_str(self.speed.phrase())?;
        w.write_str(".")
    }

    /// The DriveLM sentence in a stack buffer.
    pub fn sentence(&self) -> Sentence {
        let mut s = Sentence::new();
        // Cannot fail: MAX_SENTENCE_LEN is the longest sentence (checked by a test).
        let _ = self.write_sentence(&mut s);
        s
    }

    /// Parses a DriveLM behaviour sentence: two clauses "The ego vehicle is <phrase>." in
    /// either order, one steering and one speed, ignoring ASCII case and runs of whitespace;
    /// the final period may be missing. Anything else is an error with a byte offset.
    pub fn parse_sentence(text: &str) -> Result<Behavior, BehaviorParseError> {
        parse_sentence_at(text.as_bytes(), 0).map(|(b, _)| b)
    }

    /// Finds one steering and one speed phrase anywhere in free text ("The ego vehicle is
    /// driving with normal speed and is steering to the left."), for scoring model answers
    /// that paraphrase the sentence. Two different phrases of the same kind are an error.
    pub fn spot_in_text(text: &str) -> Result<Behavior, BehaviorParseError> {
        let bytes = text.as_bytes();
        let mut sc = Scanner::new(bytes);
        let mut steer: Option<SteerBin> = None;
        let mut speed: Option<SpeedBin> = None;
        loop {
            let here = sc.peek();
            if let Tok::End(_) = here {
                break;
            }
            if let Some(b) = eat_steer(&mut sc) {
                match steer {
                    Some(prev) if prev != b => {
                        return Err(BehaviorParseError::AmbiguousSteer {
                            offset: here.offset(),
                        })
                    }
                    _ => steer = Some(b),
                }
            } else if let Some(b) = eat_speed(&mut sc) {
                match speed {
                    Some(prev) if prev != b => {
                        return Err(BehaviorParseError::AmbiguousSpeed {
                            offset: here.offset(),
                        })
                    }
                    _ => speed = Some(b),
                }
            } else {
                sc.next_tok();
            }
        }
        match (speed, steer) {
            (Some(speed), Some(steer)) => Ok(Behavior::new(speed, steer)),
            (_, None) => Err(BehaviorParseError::MissingSteer),
            (None, _) => Err(BehaviorParseError::MissingSpeed),
        }
    }
}

/// Parses a sentence that starts at byte `start` of `bytes` and runs to the end of `bytes`.
/// Returns the behaviour and the offset where parsing ended.
pub(crate) fn parse_sentence_at(
    bytes: &[u8],
    start: usize,
) -> Result<(Behavior, usize), BehaviorParseError> {
    let mut sc = Scanner::at(bytes, start);
    if let Tok::End(_) = sc.peek() {
        return Err(BehaviorParseError::Empty);
    }
    let mut steer: Option<SteerBin> = None;
    let mut speed: Option<SpeedBin> = None;
    for clause in 0..2 {
        let opening = sc.peek().offset();
        if !sc.eat_words(&CLAUSE_OPENING) {
            return Err(BehaviorParseError::ExpectedClause { offset: opening });
        }
        let at = sc.peek().offset();
        if let Some(b) = eat_steer(&mut sc) {
            if steer.replace(b).is_some() {
                return Err(BehaviorParseError::DuplicateSteer { offset: at });
            }
        } else if let Some(b) = eat_speed(&mut sc) {
            if speed.replace(b).is_some() {
                return Err(BehaviorParseError::DuplicateSpeed { offset: at });
            }
        } else {
            return Err(BehaviorParseError::UnknownPhrase { offset: at });
        }
        let after = sc.peek().offset();
        if !sc.eat_punct(b'.') && clause == 0 {
            return Err(BehaviorParseError::ExpectedPeriod { offset: after });
        }
    }
    let end = sc.peek();
    match (end, speed, steer) {
        (Tok::End(o), Some(speed), Some(steer)) => Ok((Behavior::new(speed, steer), o)),
        (Tok::End(_), _, _) => Err(BehaviorParseError::UnknownPhrase { offset: start }),
        (other, _, _) => Err(BehaviorParseError::TrailingText {
            offset: other.offset(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_exactly() {
        let b = Behavior::new(SpeedBin::Fast1, SteerBin::Straight);
        assert_eq!(
            b.sentence().as_str(),
            "The ego vehicle is going straight. The ego vehicle is driving fast."
        );
    }

    #[test]
    fn every_behaviour_round_trips_and_fits() {
        let mut longest = 0;
        for b in Behavior::all() {
            let s = b.sentence();
            longest = longest.max(s.len());
            assert_eq!(Behavior::parse_sentence(&s), Ok(b), "{s}");
            assert_eq!(Behavior::spot_in_text(&s), Ok(b), "{s}");
        }
        assert_eq!(
            longest, MAX_SENTENCE_LEN,
            "buffer is exactly the longest sentence"
        );
    }

    #[test]
    fn tolerant_of_case_spacing_and_order() {
        let want = Behavior::new(SpeedBin::Slow2, SteerBin::Left1);
        for text in [
            "the ego vehicle is slightly steering to the left. the ego vehicle is not moving.",
            "  THE  EGO VEHICLE IS Slightly   Steering to the LEFT .The ego vehicle is not moving  ",
            "The ego vehicle is not moving. The ego vehicle is slightly steering to the left.",
            "The ego vehicle is slightly steering to the left.\nThe ego vehicle is not moving",
        ] {
            assert_eq!(Behavior::parse_sentence(text), Ok(want), "{text:?}");
        }
    }

    #[test]
    fn typed_errors_with_offsets() {
        use BehaviorParseError::*;
        let cases: [(&str, BehaviorParseError); 8] = [
            ("", Empty),
            ("   ", Empty),
            ("A car is going straight.", ExpectedClause { offset: 0 }),
            (
                "The ego vehicle is turning around. The ego vehicle is not moving.",
                UnknownPhrase { offset: 19 },
            ),
            (
                "The ego vehicle is going straight The ego vehicle is not moving.",
                ExpectedPeriod { offset: 34 },
            ),
            (
                "The ego vehicle is going straight. The ego vehicle is steering to the left.",
                DuplicateSteer { offset: 54 },
            ),
            (
                "The ego vehicle is going straight. The ego vehicle is not moving. Yes.",
                TrailingText { offset: 66 },
            ),
            (
                "The ego vehicle is going straight.",
                ExpectedClause { offset: 34 },
            ),
        ];
        for (text, err) in cases {
            assert_eq!(Behavior::parse_sentence(text), Err(err), "{text:?}");
        }
    }

    #[test]
    fn spotting_reads_paraphrases() {
        let b = Behavior::spot_in_text(
            "The ego vehicle is driving with normal speed and is steering to the left.",
        );
        assert_eq!(b, Ok(Behavior::new(SpeedBin::Moderate, SteerBin::Left2)));
        let b = Behavior::spot_in_text(
            "The ego vehicle is slightly steering to the left, and it is driving slowly.",
        );
        assert_eq!(b, Ok(Behavior::new(SpeedBin::Slow1, SteerBin::Left1)));
        assert_eq!(
            Behavior::spot_in_text("going straight, maybe steering to the right, driving fast"),
            Err(BehaviorParseError::AmbiguousSteer { offset: 22 })
        );
        assert_eq!(
            Behavior::spot_in_text("going straight"),
            Err(BehaviorParseError::MissingSpeed)
        );
    }
}
