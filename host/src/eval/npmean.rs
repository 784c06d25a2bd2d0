//! numpy's `mean` of a float64 array, to the last bit: numpy sums with pairwise summation
//! (8 interleaved accumulators in blocks of up to 128 values, halves recursed above that),
//! and a plain left-to-right sum differs in the last bits.

/// Pairwise sum in numpy's order (`pairwise_sum_DOUBLE`, block size 128).
pub fn pairwise_sum(a: &[f64]) -> f64 {
    let n = a.len();
    if n < 8 {
        let mut res = 0.0;
        for &x in a {
            res += x;
        }
        res
    } else if n <= 128 {
        let mut r = [0.0f64; 8];
        r.copy_from_slice(&a[..8]);
        let whole = n - n % 8;
        let mut i = 8;
        while i < whole {
            for (j, acc) in r.iter_mut().enumerate() {
                *acc += a[i + j];
            }
            i += 8;
        }
        let mut res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[whole..] {
            res += x;
        }
        res
    } else {
        let mut n2 = n / 2;
        n2 -= n2 % 8;
        pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
    }
}

/// `np.mean(np.array(a))`; NaN for an empty slice, as numpy gives.
pub fn np_mean(a: &[f64]) -> f64 {
    pairwise_sum(a) / a.len() as f64
}

/// Python's `sum(a) / len(a)`: a left-to-right sum (what the challenge script uses for its
/// own means). `None` when empty (the script divides by zero there).
pub fn py_mean(a: &[f64]) -> Option<f64> {
    if a.is_empty() {
        return None;
    }
    let mut s = 0.0;
    for &x in a {
        s += x;
    }
    Some(s / a.len() as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differs_from_a_plain_sum_where_numpy_does() {
        // 1/(k+1) for k in 0..24: numpy.mean gives ...947, a plain sum ...944 (measured).
        let a: Vec<f64> = (0..24).map(|k| 1.0 / (k as f64 + 1.0)).collect();
        assert_eq!(np_mean(&a), 0.15733159073972947);
        assert_eq!(py_mean(&a), Some(0.15733159073972944));
        // Small arrays are summed in order.
        assert_eq!(pairwise_sum(&[0.1, 0.2, 0.3]), (0.1 + 0.2) + 0.3);
    }

    #[test]
    fn recursion_splits_at_multiples_of_eight() {
        let a: Vec<f64> = (0..300).map(|k| 1.0 / (k as f64 + 1.0)).collect();
        let n2 = 144; // 300 / 2 = 150 -> 144
        assert_eq!(
            pairwise_sum(&a),
            pairwise_sum(&a[..n2]) + pairwise_sum(&a[n2..])
        );
        assert!(np_mean(&[]).is_nan());
        assert_eq!(py_mean(&[]), None);
    }
}
