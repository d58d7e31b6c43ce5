//! Ensemble statistics: RMS values with 95% confidence intervals from the spread of
//! independent samples' time averages, reduced in sample order.

/// The quantities whose RMS a simulation estimates, in this order.
pub const QUANTITIES: [&str; 5] = [
    "rms_acceleration",
    "rms_stroke",
    "rms_tyre_deflection",
    "rms_control_force",
    "road_rms",
];

/// One estimate: the RMS over samples and time, and the half-width of its 95% confidence
/// interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// sqrt of the ensemble mean of the samples' mean squares.
    pub rms: f64,
    /// Half-width of the 95% confidence interval of `rms` (Student's t on the samples'
    /// mean squares, carried to the RMS by the delta method: `ci(ms) / (2 rms)`).
    pub ci95: f64,
    /// The ensemble mean of the samples' mean squares.
    pub mean_square: f64,
    /// Half-width of the 95% confidence interval of `mean_square`.
    pub mean_square_ci95: f64,
}

/// The five estimates of one time window (or of the whole measured time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Statistics {
    /// Sprung-mass acceleration y1'', m/s^2.
    pub acceleration: Estimate,
    /// Suspension stroke q = y1 - y2, m.
    pub stroke: Estimate,
    /// Tyre deflection y2 - h, m.
    pub tyre_deflection: Estimate,
    /// Control force u, N.
    pub control_force: Estimate,
    /// Road height h, m.
    pub road: Estimate,
}

impl Statistics {
    /// The estimates in the order of [`QUANTITIES`].
    pub fn all(&self) -> [Estimate; 5] {
        [
            self.acceleration,
            self.stroke,
            self.tyre_deflection,
            self.control_force,
            self.road,
        ]
    }

    /// Estimates from the samples' mean squares (`per_sample[i][q]`), in sample order.
    pub fn from_mean_squares(per_sample: &[[f64; 5]]) -> Self {
        let e = |q: usize| estimate(per_sample.iter().map(|s| s[q]));
        Self {
            acceleration: e(0),
            stroke: e(1),
            tyre_deflection: e(2),
            control_force: e(3),
            road: e(4),
        }
    }
}

/// Mean and confidence interval of independent values, summed in their order.
fn estimate(values: impl Iterator<Item = f64> + Clone) -> Estimate {
    let n = values.clone().count();
    let mean = values.clone().sum::<f64>() / n as f64;
    let var = if n > 1 {
        values.map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1) as f64
    } else {
        0.0
    };
    let ms_ci = student_975(n.saturating_sub(1).max(1)) * (var / n as f64).sqrt();
    let rms = mean.max(0.0).sqrt();
    Estimate {
        rms,
        ci95: if rms > 0.0 { ms_ci / (2.0 * rms) } else { 0.0 },
        mean_square: mean,
        mean_square_ci95: ms_ci,
    }
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom: a table to 30, then the
/// Cornish-Fisher expansion (error below 1e-4 there).
pub fn student_975(df: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if (1..=30).contains(&df) {
        return TABLE[df - 1];
    }
    let z: f64 = 1.959_963_984_540_054;
    let d = df.max(1) as f64;
    z + (z.powi(3) + z) / (4.0 * d)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * d * d)
        + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / (384.0 * d.powi(3))
}

/// `(mc - el) / el`; 0 when both are 0, `None` when only the reference is.
pub fn relative_difference(mc: f64, el: f64) -> Option<f64> {
    if el != 0.0 {
        Some((mc - el) / el)
    } else if mc == 0.0 {
        Some(0.0)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_quantile_expansion_meets_the_table_and_the_normal_limit() {
        assert!((student_975(30) - 2.042).abs() < 5e-4);
        assert!((student_975(31) - 2.0395).abs() < 5e-4);
        assert!((student_975(999) - 1.9623).abs() < 2e-4);
        let e = estimate([1.0, 3.0].into_iter());
        assert_eq!(e.mean_square, 2.0);
        assert!((e.mean_square_ci95 - 12.706 * 1.0).abs() < 1e-12);
        assert_eq!(relative_difference(0.0, 0.0), Some(0.0));
        assert_eq!(relative_difference(1.0, 0.0), None);
    }
}
