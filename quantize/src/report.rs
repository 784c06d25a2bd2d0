//! The per-tensor table `drivelm-quantize` prints.

use crate::stats::ErrorStats;
use crate::QuantizedTensor;
use std::fmt::Write;

fn snr(v: f64) -> String {
    if v.is_infinite() {
        "exact".into()
    } else {
        format!("{v:.2}")
    }
}

/// `64x128`.
pub fn shape_text(shape: &[usize]) -> String {
    shape
        .iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join("x")
}

/// The table: one line per tensor (shape, dtype and why, bytes, RMSE, max abs error, SNR),
/// then totals.
pub fn table(tensors: &[QuantizedTensor], input_bytes: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<36} {:<14} {:<6} {:<28} {:>10} {:>11} {:>11} {:>8}",
        "tensor", "shape", "dtype", "why", "bytes", "rmse", "max_abs", "snr_db"
    );
    for t in tensors {
        let _ = writeln!(
            s,
            "{:<36} {:<14} {:<6} {:<28} {:>10} {:>11.4e} {:>11.4e} {:>8}",
            t.name,
            shape_text(&t.shape),
            t.choice.dtype.name(),
            t.choice.reason,
            t.bytes.len(),
            t.stats.rmse,
            t.stats.max_abs,
            snr(t.stats.snr_db)
        );
    }
    let total = ErrorStats::combine(tensors.iter().map(|t| &t.stats));
    let out_bytes: usize = tensors.iter().map(|t| t.bytes.len()).sum();
    let _ = writeln!(
        s,
        "total: {} tensors, {} values, {} -> {} bytes ({:.2}x), rmse {:.4e}, max_abs {:.4e}, snr {} dB",
        tensors.len(),
        total.count,
        input_bytes,
        out_bytes,
        input_bytes as f64 / out_bytes.max(1) as f64,
        total.rmse,
        total.max_abs,
        snr(total.snr_db)
    );
    s
}
