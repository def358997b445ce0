//! Lateral track alignment from the ERRI B176 spectrum (MODEL.md §5).
//!
//! The alignment is a seeded sum of sinusoids over wavelengths 3–70 m. For speed it is
//! tabulated once along the run at a fine spacing and evaluated by cubic Hermite interpolation
//! of the exact values and slopes at the nodes (relative error < 1e-6 at the shortest
//! wavelength), so every wheelset sees the same alignment at its own position.

use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

/// Irregularity level of the ERRI B176 spectrum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrackLevel {
    /// A = 2.119e-7 m·rad (the default; about 1.4 mm rms in 3–70 m).
    Low,
    /// A = 6.125e-7 m·rad.
    High,
    /// Perfectly straight track (no irregularity).
    None,
}

impl TrackLevel {
    /// The spectrum's A (m·rad).
    pub fn spectrum_a(self) -> f64 {
        match self {
            TrackLevel::Low => 2.119e-7,
            TrackLevel::High => 6.125e-7,
            TrackLevel::None => 0.0,
        }
    }
}

/// Ω_c of ERRI B176 (rad/m).
pub const OMEGA_C: f64 = 0.8246;
/// Ω_r of ERRI B176 (rad/m).
pub const OMEGA_R: f64 = 0.0206;
/// Shortest wavelength in the alignment (m).
pub const MIN_WAVELENGTH: f64 = 3.0;
/// Longest wavelength in the alignment (m).
pub const MAX_WAVELENGTH: f64 = 70.0;
/// Number of sinusoids.
pub const N_COMPONENTS: usize = 400;
/// Spacing of the interpolation table (m).
pub const TABLE_SPACING: f64 = 0.05;

/// ERRI B176 one-sided lateral alignment PSD S(Ω) (m²/(rad/m)) at spatial frequency Ω (rad/m).
pub fn erri_b176_psd(a: f64, omega: f64) -> f64 {
    let w2 = omega * omega;
    a * OMEGA_C * OMEGA_C / ((w2 + OMEGA_R * OMEGA_R) * (w2 + OMEGA_C * OMEGA_C))
}

/// One realisation of the alignment as a sum of sinusoids.
#[derive(Clone, Debug)]
pub struct TrackAlignment {
    /// (amplitude m, spatial frequency rad/m, phase rad)
    components: Vec<(f64, f64, f64)>,
}

impl TrackAlignment {
    /// A seeded realisation at the given level.
    pub fn new(level: TrackLevel, seed: u64) -> Self {
        let a = level.spectrum_a();
        if a == 0.0 {
            return TrackAlignment {
                components: Vec::new(),
            };
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(0x7261_636b); // "rack": independent of the noise streams
        let w_min = 2.0 * std::f64::consts::PI / MAX_WAVELENGTH;
        let w_max = 2.0 * std::f64::consts::PI / MIN_WAVELENGTH;
        let dw = (w_max - w_min) / N_COMPONENTS as f64;
        let components = (0..N_COMPONENTS)
            .map(|k| {
                let w = w_min + (k as f64 + 0.5) * dw;
                let amp = (2.0 * erri_b176_psd(a, w) * dw).sqrt();
                let phase = rng.random_range(0.0..2.0 * std::f64::consts::PI);
                (amp, w, phase)
            })
            .collect();
        TrackAlignment { components }
    }

    /// Lateral alignment y_t (m) and its slope dy_t/dx (rad) at position x (m), exact sum.
    pub fn exact(&self, x: f64) -> (f64, f64) {
        let mut y = 0.0;
        let mut dy = 0.0;
        for &(amp, w, ph) in &self.components {
            let (s, c) = (w * x + ph).sin_cos();
            y += amp * s;
            dy += amp * w * c;
        }
        (y, dy)
    }

    /// Standard deviation of the alignment implied by the components (m).
    pub fn rms(&self) -> f64 {
        self.components
            .iter()
            .map(|c| 0.5 * c.0 * c.0)
            .sum::<f64>()
            .sqrt()
    }

    /// Tabulate over [x_start, x_end] (m) for fast evaluation.
    ///
    /// Each component's phasor is advanced node to node by an exact rotation and re-synchronised
    /// with `sin_cos` every [`RESYNC_NODES`] nodes, so round-off stays below 1e-13 relative.
    pub fn tabulate(&self, x_start: f64, x_end: f64) -> TrackTable {
        let h = TABLE_SPACING;
        let n = ((x_end - x_start) / h).ceil().max(1.0) as usize + 1;
        let mut nodes = vec![(0.0, 0.0); n];
        // Components go in groups of `LANES` whose phasors advance side by side (independent
        // recurrences, so the CPU overlaps them); each node still adds its components one by
        // one in their order, so the table is the same to the bit as one component at a time.
        const LANES: usize = 4;
        for group in self.components.chunks(LANES) {
            let k = group.len();
            let mut amp = [0.0; LANES];
            let mut w = [0.0; LANES];
            let mut ph = [0.0; LANES];
            let mut rot = [(0.0, 0.0); LANES];
            for (j, &(a, wj, pj)) in group.iter().enumerate() {
                (amp[j], w[j], ph[j]) = (a, wj, pj);
                rot[j] = (wj * h).sin_cos();
            }
            let mut s = [0.0; LANES];
            let mut c = [0.0; LANES];
            for (i, node) in nodes.iter_mut().enumerate() {
                if i % RESYNC_NODES == 0 {
                    for j in 0..k {
                        (s[j], c[j]) = (w[j] * (x_start + i as f64 * h) + ph[j]).sin_cos();
                    }
                } else {
                    for j in 0..LANES {
                        let (sd, cd) = rot[j];
                        (s[j], c[j]) = (s[j] * cd + c[j] * sd, c[j] * cd - s[j] * sd);
                    }
                }
                for j in 0..k {
                    node.0 += amp[j] * s[j];
                    node.1 += amp[j] * w[j] * c[j];
                }
            }
        }
        TrackTable {
            x_start,
            spacing: h,
            nodes,
        }
    }
}

/// Nodes between exact re-synchronisations of the phasor recurrence in [`TrackAlignment::tabulate`].
pub const RESYNC_NODES: usize = 512;

/// The alignment tabulated at regular nodes (value and slope), Hermite-interpolated.
#[derive(Clone, Debug)]
pub struct TrackTable {
    x_start: f64,
    spacing: f64,
    nodes: Vec<(f64, f64)>,
}

impl TrackTable {
    /// Lateral alignment y_t (m) and slope dy_t/dx (rad) at x (m). Outside the table the
    /// alignment is held at its end values (and zero slope).
    #[inline]
    pub fn at(&self, x: f64) -> (f64, f64) {
        let n = self.nodes.len();
        let u = (x - self.x_start) / self.spacing;
        if u.is_nan() || u < 0.0 {
            return (self.nodes[0].0, 0.0);
        }
        let i = u.floor() as usize;
        if i + 1 >= n {
            return (self.nodes[n - 1].0, 0.0);
        }
        let t = u - i as f64;
        let h = self.spacing;
        let (y0, d0) = self.nodes[i];
        let (y1, d1) = self.nodes[i + 1];
        let t2 = t * t;
        let t3 = t2 * t;
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        let y = h00 * y0 + h10 * h * d0 + h01 * y1 + h11 * h * d1;
        let dh00 = 6.0 * t2 - 6.0 * t;
        let dh10 = 3.0 * t2 - 4.0 * t + 1.0;
        let dh01 = -6.0 * t2 + 6.0 * t;
        let dh11 = 3.0 * t2 - 2.0 * t;
        let dy = (dh00 * y0 + dh01 * y1) / h + dh10 * d0 + dh11 * d1;
        (y, dy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn low_level_is_about_1_4_mm_rms() {
        let t = TrackAlignment::new(TrackLevel::Low, 1);
        let rms = t.rms();
        assert!((1.2e-3..1.6e-3).contains(&rms), "rms {rms}");
        // Sampled rms over 2 km agrees with the spectral one.
        let n = 20000;
        let sampled = ((0..n)
            .map(|i| t.exact(i as f64 * 0.1).0.powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
        assert!(
            (sampled / rms - 1.0).abs() < 0.15,
            "sampled {sampled} vs {rms}"
        );
        let high = TrackAlignment::new(TrackLevel::High, 1).rms();
        assert!((high / rms - (6.125f64 / 2.119).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn table_matches_exact_sum() {
        let t = TrackAlignment::new(TrackLevel::High, 3);
        let table = t.tabulate(-10.0, 200.0);
        let mut worst: f64 = 0.0;
        for i in 0..5000 {
            let x = -9.0 + i as f64 * 0.0417;
            let (y, dy) = table.at(x);
            let (ye, dye) = t.exact(x);
            worst = worst
                .max((y - ye).abs() / t.rms())
                .max((dy - dye).abs() / 1e-3);
        }
        assert!(worst < 1e-5, "worst relative error {worst}");
    }

    #[test]
    fn seeds_differ_and_repeat() {
        let a = TrackAlignment::new(TrackLevel::Low, 1).exact(12.3);
        let b = TrackAlignment::new(TrackLevel::Low, 1).exact(12.3);
        let c = TrackAlignment::new(TrackLevel::Low, 2).exact(12.3);
        assert_eq!(a, b);
        assert_ne!(a, c);
    }
}
