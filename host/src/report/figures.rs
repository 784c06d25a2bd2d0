//! How the page writes numbers: fixed decimals, so the same run gives the same bytes, and a
//! dash or "not computed" where there is no figure.

use drivelm_core::behavior::Behavior;

/// A share in [0, 1] as a percentage with two decimals, `-` when absent.
pub fn pct(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), |v| format!("{:.2}", 100.0 * v))
}

/// Metres with three decimals.
pub fn metres(x: f64) -> String {
    format!("{x:.3}")
}

/// A challenge figure: four decimals, or scientific notation below 0.001 where four
/// decimals would print zero (BLEU-4 of a weak baseline is around 1e-13).
pub fn fig(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-3 {
        format!("{x:.3e}")
    } else {
        format!("{x:.4}")
    }
}

/// The DriveLM sentence of a behaviour, with its bin names.
pub fn behavior(b: &Behavior) -> String {
    format!(
        "{} ({} / {})",
        b.sentence().as_str(),
        b.speed.name(),
        b.steer.name()
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_fixed_width() {
        assert_eq!(pct(Some(0.775)), "77.50");
        assert_eq!(pct(None), "-");
        assert_eq!(fig(0.8875), "0.8875");
        assert_eq!(fig(0.0), "0.0000");
        assert_eq!(fig(1.6035414773613744e-13), "1.604e-13");
        assert_eq!(metres(2.4616), "2.462");
    }
}
