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

/// The sums behind a [`Fit`] of one group of samples, each group's own means removed, so that
/// groups can be pooled: R² = 1 − Σ var(err)·n / Σ var(truth)·n over the groups.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FitSums {
    n: usize,
    /// Σ (err − mean err)².
    centred_error: f64,
    /// Σ (truth − mean truth)².
    centred_truth: f64,
    /// Σ err².
    squared_error: f64,
}

impl FitSums {
    /// The sums of the samples `estimate[i]`, `truth[i]` for `i` in `members`.
    pub fn of(estimate: &[f64], truth: &[f64], members: &[usize]) -> Self {
        let n = members.len();
        if n == 0 {
            return FitSums::default();
        }
        let mean = |f: &dyn Fn(usize) -> f64| members.iter().map(|&i| f(i)).sum::<f64>() / n as f64;
        let err = |i: usize| estimate[i] - truth[i];
        let (me, mt) = (mean(&err), mean(&|i| truth[i]));
        FitSums {
            n,
            centred_error: members.iter().map(|&i| (err(i) - me).powi(2)).sum(),
            centred_truth: members.iter().map(|&i| (truth[i] - mt).powi(2)).sum(),
            squared_error: members.iter().map(|&i| err(i).powi(2)).sum(),
        }
    }

    /// Both groups' sums: a pooled fit with each group's means removed.
    pub fn pooled(self, other: FitSums) -> Self {
        FitSums {
            n: self.n + other.n,
            centred_error: self.centred_error + other.centred_error,
            centred_truth: self.centred_truth + other.centred_truth,
            squared_error: self.squared_error + other.squared_error,
        }
    }

    /// The fit (NaN R² for fewer than two samples).
    pub fn fit(&self) -> Fit {
        Fit {
            r2: if self.n < 2 {
                f64::NAN
            } else {
                1.0 - self.centred_error / self.centred_truth
            },
            rms_error: (self.squared_error / self.n.max(1) as f64).sqrt(),
            n: self.n,
        }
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
    fn a_group_fit_is_the_fit_of_its_samples_and_pooling_removes_each_groups_mean() {
        let truth: Vec<f64> = (0..200).map(|i| (i as f64 * 0.1).sin()).collect();
        let est: Vec<f64> = truth
            .iter()
            .enumerate()
            .map(|(i, v)| v + 0.1 * (i as f64 * 0.37).cos())
            .collect();
        let all: Vec<usize> = (0..200).collect();
        let direct = fit(&est, &truth);
        let sums = FitSums::of(&est, &truth, &all).fit();
        assert!(
            (direct.r2 - sums.r2).abs() < 1e-12
                && (direct.rms_error - sums.rms_error).abs() < 1e-12
        );
        // Two groups whose truth differs by a large offset: pooled, the offset is no variance.
        let shifted: Vec<f64> = truth
            .iter()
            .enumerate()
            .map(|(i, v)| if i < 100 { *v } else { v + 100.0 })
            .collect();
        let est_shifted: Vec<f64> = est
            .iter()
            .enumerate()
            .map(|(i, v)| if i < 100 { *v } else { v + 100.0 })
            .collect();
        let (a, b): (Vec<usize>, Vec<usize>) = all.iter().partition(|&&i| i < 100);
        let pooled = FitSums::of(&est_shifted, &shifted, &a)
            .pooled(FitSums::of(&est_shifted, &shifted, &b))
            .fit();
        let whole = fit(&est_shifted, &shifted);
        assert!(whole.r2 > 0.9999, "the offset inflates R²: {}", whole.r2);
        assert!(
            pooled.r2 < 0.99 && (pooled.r2 - direct.r2).abs() < 0.02,
            "pooled {} direct {}",
            pooled.r2,
            direct.r2
        );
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
