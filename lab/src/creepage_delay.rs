//! A research setting moved out of the product's classifier: pairing each force estimate
//! with the creepage estimate of some samples earlier (`LAG`, once the classifier's
//! `force_lag_s`). The filter's force states are driven through the dynamics while the
//! creepage comes straight from measured states; with the full-state tuning the force error
//! is smallest against the truth 3 ms earlier, the moment's 4 ms (`errstats`). Aligning
//! (4 ms) cut the largest evidence in dry and wet running by more than half but delayed the
//! low-adhesion alerts on the low-level track by up to 1 s (docs/experiments/monitor.md), so
//! the product never shipped it.

use adhesion_monitor::EstimateInput;
use vehicle_model::body::N_WHEELSETS;

/// Delay line of the creepage estimates, so that each force estimate is paired with the
/// creepage of the instant it describes.
pub struct CreepageDelay {
    ring: Vec<[f64; N_WHEELSETS]>,
    head: usize,
    filled: usize,
}

impl CreepageDelay {
    /// A line of `samples` estimates (0: the input passes through).
    pub fn new(samples: usize) -> Self {
        CreepageDelay {
            ring: vec![[f64::NAN; N_WHEELSETS]; samples + 1],
            head: 0,
            filled: 0,
        }
    }

    /// The input with its creepage replaced by the one `samples` estimates earlier (NaN until
    /// the line is full, and after an unusable estimate).
    pub fn push(&mut self, e: &EstimateInput) -> EstimateInput {
        let len = self.ring.len();
        if len == 1 {
            return *e;
        }
        if !e.is_usable() {
            self.filled = 0;
            return *e;
        }
        self.ring[self.head] = e.creepage;
        self.head = (self.head + 1) % len;
        self.filled = (self.filled + 1).min(len);
        let mut out = *e;
        out.creepage = if self.filled == len {
            self.ring[self.head]
        } else {
            [f64::NAN; N_WHEELSETS]
        };
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::EstimateHealth;

    fn input(i: u64, health: EstimateHealth) -> EstimateInput {
        EstimateInput {
            seq: i,
            t: i as f64 * 1e-3,
            speed: 20.0,
            position: f64::NAN,
            force: [i as f64; N_WHEELSETS],
            moment: [0.0; N_WHEELSETS],
            creepage: [i as f64 * 1e-6; N_WHEELSETS],
            creepage_x: None,
            health,
            not_smoothed: false,
        }
    }

    #[test]
    fn creepage_delay_pairs_each_force_with_the_creepage_samples_earlier() {
        let mut d = CreepageDelay::new(3);
        for i in 0..10 {
            let out = d.push(&input(i, EstimateHealth::empty()));
            assert_eq!(
                out.force, [i as f64; N_WHEELSETS],
                "the force is not delayed"
            );
            if i < 3 {
                assert!(
                    out.creepage[0].is_nan(),
                    "no creepage before the line is full"
                );
            } else {
                assert_eq!(out.creepage, input(i - 3, EstimateHealth::empty()).creepage);
            }
        }
        // An unusable estimate empties the line: no pairing across a reset.
        d.push(&input(10, EstimateHealth::RESET));
        for i in 11..14 {
            assert!(d.push(&input(i, EstimateHealth::empty())).creepage[0].is_nan());
        }
        assert_eq!(
            d.push(&input(14, EstimateHealth::empty())).creepage,
            input(11, EstimateHealth::empty()).creepage
        );
    }

    #[test]
    fn no_delay_passes_the_input_through() {
        let mut d = CreepageDelay::new(0);
        let e = input(5, EstimateHealth::empty());
        let out = d.push(&e);
        assert_eq!((out.force, out.creepage), (e.force, e.creepage));
    }
}
