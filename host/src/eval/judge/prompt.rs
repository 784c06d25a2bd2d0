//! The judge's messages, verbatim from the official `challenge/gpt_eval.py` (DriveLM,
//! 2024-05-03): the parts are joined with no separators, the ground truth comes first.

/// The system message.
pub const SYSTEM: &str = "an evaluator who rates my answer based on the correct answer";

/// The instruction that opens the user message (no space in "41,etc.", no final period).
pub const INSTRUCTION: &str = "Rate my answer based on the correct answer out of 100, with higher scores indicating that the answer is closer to the correct answer, and you should be accurate to single digits like 62, 78, 41,etc. Output the number only";

/// The user message for a predicted `answer` and the ground truth `gt`.
pub fn user_message(answer: &str, gt: &str) -> String {
    format!("{INSTRUCTION}This is the correct answer: {gt}This is my answer: {answer}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn parts_are_concatenated_without_separators() {
        let m = super::user_message("B", "A");
        assert!(
            m.ends_with("Output the number onlyThis is the correct answer: AThis is my answer: B")
        );
    }
}
