//! The challenge's final score: 0.4 x ChatGPT / 100, plus 0.2 x language, plus 0.2 x
//! match / 100, plus 0.2 x accuracy, where language is BLEU-1..4 each / 4 / 3, plus
//! ROUGE_L / 3, plus CIDEr / 10 / 3, each term evaluated in the script's order.

use super::language::LanguageScores;

/// Weights of ChatGPT, language, match, accuracy.
pub const WEIGHTS: [f64; 4] = [0.4, 0.2, 0.2, 0.2];

/// The normalised language part.
pub fn language_score(l: &LanguageScores) -> f64 {
    let mut score = 0.0;
    for b in l.bleu {
        score += b / 4. / 3.;
    }
    score += l.rouge_l / 3.;
    score += l.cider / 10. / 3.;
    score
}

/// The final score from the four parts as the script reports them.
pub fn final_score(chatgpt: f64, language: f64, match_score: f64, accuracy: f64) -> f64 {
    let parts = [chatgpt / 100., language, match_score / 100., accuracy];
    let mut total = 0.0;
    for (x, w) in parts.iter().zip(WEIGHTS) {
        total += x * w;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_and_normalisation() {
        let l = LanguageScores {
            bleu: [0.6, 0.6, 0.6, 0.6],
            rouge_l: 0.3,
            cider: 1.5,
        };
        let ls = language_score(&l);
        assert!((ls - (0.2 + 0.1 + 0.05)).abs() < 1e-15);
        assert_eq!(final_score(50.0, 0.0, 0.0, 0.0), 0.2);
        assert_eq!(final_score(100.0, 1.0, 100.0, 1.0), 0.4 + 0.2 + 0.2 + 0.2);
    }
}
