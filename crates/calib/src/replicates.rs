//! Replicate specimens (ASTM D7313 asks for several): each curve's own fit beside the joint
//! one, the spread of every parameter between specimens, and which replicate is an outlier.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Modified z-score past which a replicate is an outlier (Iglewicz & Hoaglin 1993).
pub const OUTLIER_Z: f64 = 3.5;

/// Fewest replicates the outlier rule needs: with two, neither is the odd one.
pub const OUTLIER_MIN_REPLICATES: usize = 3;

/// The rule, as the report states it.
pub const OUTLIER_RULE: &str = "a replicate is an outlier when, for any fitted parameter, its \
own fit's modified z-score |0.6745·(x − median)/MAD| exceeds 3.5 (Iglewicz & Hoaglin 1993; \
MAD the median absolute deviation of the replicates' own fits, floored at 0.1 % of the \
median); needs at least 3 replicates";

/// One replicate: its own fit, and how the joint fit meets it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplicateFit {
    /// Position in the request (0-based).
    pub index: usize,
    /// What the caller called it (a file name, an experiment id).
    pub label: String,
    /// Measured peak force (N).
    pub peak_force_n: f64,
    /// The replicate's own fitted values, by key.
    pub parameters: BTreeMap<String, f64>,
    /// RMS of the own fit's force residuals, % of this curve's peak.
    pub rms_error_pct_of_peak: f64,
    /// RMS of the joint fit against this curve, % of its peak.
    pub joint_rms_error_pct_of_peak: f64,
    /// Forward runs of the own fit.
    pub evaluations: usize,
    /// Whether the own fit met its tolerance.
    pub converged: bool,
    /// Flagged by [`OUTLIER_RULE`].
    pub outlier: bool,
    /// Why it was flagged: each parameter and its modified z-score.
    pub outlier_reasons: Vec<String>,
    /// The measured (cleaned) curve `[[cmod_mm, force_n], …]`.
    pub curve_measured: Vec<[f64; 2]>,
    /// The own fit's curve.
    pub curve_fit: Vec<[f64; 2]>,
}

/// Spread of one parameter over the replicates' own fits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for one replicate.
    pub std_dev: f64,
    /// Coefficient of variation, % of the mean.
    pub cv_pct: f64,
    /// Smallest own-fit value.
    pub min: f64,
    /// Largest own-fit value.
    pub max: f64,
}

/// The replicate part of a joint calibration's result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplicateReport {
    /// Each replicate, in the order given.
    pub curves: Vec<ReplicateFit>,
    /// Between-specimen spread of each parameter (all replicates, outliers included).
    pub spread: BTreeMap<String, Spread>,
    /// Indices of the outliers.
    pub outliers: Vec<usize>,
    /// The rule that flags them.
    pub outlier_rule: String,
}

/// Mean, sample standard deviation, CV and range of `values` (not empty).
pub fn spread(values: &[f64]) -> Spread {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
    let std_dev = if values.len() > 1 {
        (ss / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Spread {
        mean,
        std_dev,
        cv_pct: if mean != 0.0 {
            100.0 * std_dev / mean.abs()
        } else {
            0.0
        },
        min: values.iter().copied().fold(f64::INFINITY, f64::min),
        max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    }
}

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

/// Modified z-scores 0.6745·(x − median)/MAD, or `None` below
/// [`OUTLIER_MIN_REPLICATES`]. The MAD is floored at 0.1 % of |median| so that replicates
/// that agree to the last digit do not make every small difference infinite.
pub fn modified_z(values: &[f64]) -> Option<Vec<f64>> {
    if values.len() < OUTLIER_MIN_REPLICATES {
        return None;
    }
    let m = median(values);
    let deviations: Vec<f64> = values.iter().map(|v| (v - m).abs()).collect();
    let mad = median(&deviations).max(1e-3 * m.abs());
    if mad <= 0.0 {
        return Some(vec![0.0; values.len()]);
    }
    Some(values.iter().map(|v| 0.6745 * (v - m) / mad).collect())
}

/// The report of replicates' own fits: spread per parameter and the outliers flagged.
pub fn report(mut curves: Vec<ReplicateFit>) -> ReplicateReport {
    let keys: Vec<String> = curves
        .first()
        .map(|c| c.parameters.keys().cloned().collect())
        .unwrap_or_default();
    let mut spreads = BTreeMap::new();
    for key in &keys {
        let values: Vec<f64> = curves.iter().map(|c| c.parameters[key]).collect();
        spreads.insert(key.clone(), spread(&values));
        if let Some(z) = modified_z(&values) {
            for (c, z) in curves.iter_mut().zip(z) {
                if z.abs() > OUTLIER_Z {
                    c.outlier = true;
                    c.outlier_reasons
                        .push(format!("{key}: modified z-score {z:+.2}"));
                }
            }
        }
    }
    ReplicateReport {
        outliers: curves
            .iter()
            .filter(|c| c.outlier)
            .map(|c| c.index)
            .collect(),
        curves,
        spread: spreads,
        outlier_rule: OUTLIER_RULE.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spread_is_the_sample_statistics() {
        let s = spread(&[2.8, 2.9, 3.0]);
        assert!((s.mean - 2.9).abs() < 1e-12);
        assert!((s.std_dev - 0.1).abs() < 1e-12);
        assert!((s.cv_pct - 100.0 * 0.1 / 2.9).abs() < 1e-9);
        assert_eq!((s.min, s.max), (2.8, 3.0));
        assert_eq!(spread(&[5.0]).std_dev, 0.0);
    }

    #[test]
    fn the_odd_replicate_has_a_large_modified_z_and_two_replicates_have_none() {
        let z = modified_z(&[2.8, 2.9, 3.0, 4.0]).expect("four replicates");
        // median 2.95, MAD 0.1: 4.0 lies 7.08 MADs-scaled out, the others within 1.1.
        assert!((z[3] - 0.6745 * 1.05 / 0.1).abs() < 1e-9);
        assert!(z[..3].iter().all(|z| z.abs() < 1.1));
        assert!(modified_z(&[1.0, 2.0]).is_none());
        let same = modified_z(&[3.0, 3.0, 3.0]).expect("three replicates");
        assert!(same.iter().all(|z| *z == 0.0));
    }
}
