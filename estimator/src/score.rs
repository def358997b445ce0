//! Fit quality, eq 57: R² = 1 − var(F̂ − F) / var(F), after a settling time.

/// R² and rms error of one estimated quantity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    /// Coefficient of determination, eq 57.
    pub r2: f64,
    /// Root-mean-square error (same unit as the quantity).
    pub rms_error: f64,
    /// Number of samples scored.
    pub n: usize,
}

/// Seconds skipped at the start of a run before scoring (eq 57 "after the first 2 s").
pub const SETTLE_S: f64 = 2.0;

fn variance(v: impl Iterator<Item = f64> + Clone) -> f64 {
    let (n, sum) = v.clone().fold((0usize, 0.0), |(n, s), x| (n + 1, s + x));
    if n < 2 {
        return f64::NAN;
    }
    let mean = sum / n as f64;
    v.map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64
}

/// Fit of `estimate` against `truth`, sample by sample.
pub fn fit(estimate: &[f64], truth: &[f64]) -> Fit {
    let n = estimate.len().min(truth.len());
    let err = estimate[..n].iter().zip(&truth[..n]).map(|(e, t)| e - t);
    let var_err = variance(err.clone());
    let var_truth = variance(truth[..n].iter().copied());
    let rms = (err.map(|e| e * e).sum::<f64>() / n.max(1) as f64).sqrt();
    Fit {
        r2: 1.0 - var_err / var_truth,
        rms_error: rms,
        n,
    }
}

/// Pair up estimate and truth rows by sequence number, keeping rows with t ≥ `settle` (s).
/// Both inputs are (seq, t) sorted by seq. Returns (estimate row, truth row) index pairs.
pub fn join_by_seq(
    est_seq: &[f64],
    truth_seq: &[f64],
    truth_t: &[f64],
    settle: f64,
) -> Vec<(usize, usize)> {
    let mut pairs = Vec::with_capacity(est_seq.len());
    let mut j = 0;
    for (i, &s) in est_seq.iter().enumerate() {
        while j < truth_seq.len() && truth_seq[j] < s {
            j += 1;
        }
        if j < truth_seq.len() && truth_seq[j] == s && truth_t[j] >= settle {
            pairs.push((i, j));
        }
    }
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perfect_and_useless_fits() {
        let truth: Vec<f64> = (0..100).map(|i| (i as f64 * 0.1).sin()).collect();
        assert_eq!(fit(&truth, &truth).r2, 1.0);
        let zeros = vec![0.0; 100];
        assert!(fit(&zeros, &truth).r2.abs() < 1e-12);
        let offset: Vec<f64> = truth.iter().map(|v| v + 5.0).collect();
        // eq 57 uses the variance of the residual: a constant offset does not lower R²,
        // but it shows in the rms error.
        let f = fit(&offset, &truth);
        assert!((f.r2 - 1.0).abs() < 1e-12 && (f.rms_error - 5.0).abs() < 1e-12);
    }

    #[test]
    fn joins_on_seq_after_settling() {
        let pairs = join_by_seq(
            &[0.0, 1.0, 3.0, 4.0],
            &[0.0, 1.0, 2.0, 3.0, 4.0],
            &[0.0, 1.0, 2.0, 3.0, 4.0],
            1.0,
        );
        assert_eq!(pairs, vec![(1, 1), (2, 3), (3, 4)]);
    }
}
