//! Standard errors and correlations at the optimum.
//!
//! Plain: Cov = σ²(JᵀJ)⁻¹, σ² = Σr²/(n − p). With noise larger near the peak than in the tail
//! one σ² understates the scatter, so the reported standard errors are the sandwich (HC1)
//! estimate Cov = n/(n−p)·(JᵀJ)⁻¹ (Σ rᵢ² Jᵢᵀ Jᵢ) (JᵀJ)⁻¹, honest under unequal noise.
//! Both are mapped from the unbounded u to physical values by dv/du.

use nalgebra::DMatrix;

use crate::profile::Profile;
use serde::{Deserialize, Serialize};

/// The uncertainty of the fitted values (physical units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Uncertainty {
    /// Sandwich standard errors.
    pub std_error: Vec<f64>,
    /// Plain JᵀJ standard errors with one σ².
    pub std_error_jtj: Vec<f64>,
    /// Correlation matrix (from the sandwich covariance).
    pub correlation: Vec<Vec<f64>>,
    /// σ of the residuals, in units of the measured peak (–).
    pub residual_sigma: f64,
}

/// Estimates the uncertainty from Jacobian columns in u (`jac[k][i]`), residuals `r` and the
/// derivative dv/du of each parameter. `None` when JᵀJ is singular (a parameter without
/// influence on the curve).
pub fn estimate(jac: &[Vec<f64>], r: &[f64], dv_du: &[f64]) -> Option<Uncertainty> {
    let p = jac.len();
    let n = r.len();
    if n <= p {
        return None;
    }
    let j = DMatrix::<f64>::from_fn(n, p, |i, k| jac[k][i] / dv_du[k]);
    let jtj = j.transpose() * &j;
    let inv = jtj.clone().try_inverse()?;
    let dof = (n - p) as f64;
    let sigma2 = r.iter().map(|x| x * x).sum::<f64>() / dof;
    let plain = &inv * sigma2;
    let mut meat = DMatrix::<f64>::zeros(p, p);
    for (i, ri) in r.iter().enumerate() {
        let row = j.row(i);
        meat += row.transpose() * row * (ri * ri);
    }
    let sandwich = &inv * meat * &inv * (n as f64 / dof);
    let se = |c: &DMatrix<f64>| {
        (0..p)
            .map(|k| c[(k, k)].max(0.0).sqrt())
            .collect::<Vec<_>>()
    };
    let std_error = se(&sandwich);
    let correlation = (0..p)
        .map(|a| {
            (0..p)
                .map(|b| {
                    let d = std_error[a] * std_error[b];
                    if d > 0.0 { sandwich[(a, b)] / d } else { 0.0 }
                })
                .collect()
        })
        .collect();
    let all_finite = std_error.iter().all(|x| x.is_finite());
    all_finite.then(|| Uncertainty {
        std_error,
        std_error_jtj: se(&plain),
        correlation,
        residual_sigma: sigma2.sqrt(),
    })
}

/// Largest relative standard error (in ln units, about a fraction) of a combination of
/// parameters that still counts as determined by the data.
pub const DETERMINED_RELATIVE_ERROR: f64 = 0.05;

/// What the data determine: the eigen-decomposition of the scaled Fisher information
/// F = Jₗᵀ Jₗ / σ², Jₗ the residuals' sensitivities to the logarithms of the parameters
/// (so directions mix relative changes), σ² the residual variance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Identifiability {
    /// Eigenvalues of F, largest first.
    pub eigenvalues: Vec<f64>,
    /// Unit eigenvectors, one per eigenvalue, as parameter key → component on its ln.
    pub eigenvectors: Vec<std::collections::BTreeMap<String, f64>>,
    /// Standard error along each eigenvector, 1/√λ (ln units: about a relative error).
    pub relative_std_error: Vec<f64>,
    /// Each parameter's profile-likelihood interval ([`crate::profile`]); none when the
    /// fit was stopped before the profiles ran.
    pub profile: Option<Profile>,
    /// Other starts that ended as well as the best within the noise but elsewhere
    /// ([`crate::identify::rival_minima`]): the local intervals are then not the whole story.
    #[serde(default)]
    pub equally_good_starts: Vec<usize>,
    /// Whether every parameter is determined within [`DETERMINED_RELATIVE_ERROR`]: by its
    /// profile where made, else every direction by the information matrix.
    pub identifiable: bool,
}

impl Identifiability {
    /// Sets `identifiable` from the profiles, or without them from the information.
    pub fn settle(&mut self) {
        self.identifiable = self.equally_good_starts.is_empty()
            && match &self.profile {
                Some(p) => {
                    p.second_basin.values().all(Option::is_none)
                        && p.relative_std_error
                            .values()
                            .all(|w| w.is_some_and(|w| w <= DETERMINED_RELATIVE_ERROR))
                }
                None => self
                    .relative_std_error
                    .iter()
                    .all(|&e| e <= DETERMINED_RELATIVE_ERROR),
            };
    }
}

/// The eigen-analysis of the information at the optimum (Jacobian columns in u, residuals,
/// dv/du, the values and their keys); `None` without residual degrees of freedom.
pub fn identifiability(
    jac: &[Vec<f64>],
    r: &[f64],
    dv_du: &[f64],
    values: &[f64],
    keys: &[&str],
) -> Option<Identifiability> {
    let p = jac.len();
    let n = r.len();
    if n <= p || p == 0 {
        return None;
    }
    let sigma2 = r.iter().map(|x| x * x).sum::<f64>() / (n - p) as f64;
    let j = DMatrix::<f64>::from_fn(n, p, |i, k| jac[k][i] / dv_du[k] * values[k]);
    let info = j.transpose() * &j / sigma2.max(f64::MIN_POSITIVE);
    let eigen = info.symmetric_eigen();
    let mut order: Vec<usize> = (0..p).collect();
    order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
    let eigenvalues: Vec<f64> = order.iter().map(|&k| eigen.eigenvalues[k]).collect();
    if !eigenvalues.iter().all(|x| x.is_finite()) {
        return None;
    }
    let eigenvectors = order
        .iter()
        .map(|&k| {
            let v = eigen.eigenvectors.column(k);
            // Sign: the largest component positive, so a report reads the same every run.
            let big = (0..p).max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()));
            let sign = big.map_or(1.0, |b| v[b].signum());
            keys.iter()
                .enumerate()
                .map(|(i, key)| (key.to_string(), sign * v[i]))
                .collect()
        })
        .collect();
    let relative_std_error: Vec<f64> = eigenvalues
        .iter()
        .map(|&l| {
            if l > 0.0 {
                l.sqrt().recip()
            } else {
                f64::INFINITY
            }
        })
        .collect();
    let mut id = Identifiability {
        identifiable: false,
        eigenvalues,
        eigenvectors,
        relative_std_error,
        profile: None,
        equally_good_starts: Vec::new(),
    };
    id.settle();
    Some(id)
}

/// A direction as text: `0.71·ln mastic.strength_mpa − 0.70·ln interface.strength_mpa`.
pub fn combination(vector: &std::collections::BTreeMap<String, f64>) -> String {
    let mut terms: Vec<(&String, f64)> = vector
        .iter()
        .map(|(k, v)| (k, *v))
        .filter(|(_, v)| v.abs() >= 0.05)
        .collect();
    terms.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    // A direction's sign is arbitrary: lead with a positive term.
    let flip = terms.first().map_or(1.0, |t| t.1.signum());
    let mut out = String::new();
    for (i, (key, v)) in terms.iter().enumerate() {
        let v = flip * v;
        if i > 0 {
            out.push_str(if v < 0.0 { " − " } else { " + " });
        }
        out.push_str(&format!("{:.2}·ln {key}", v.abs()));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Residuals that depend only on the sum of the two logs: the difference is not
    /// determined, the sum is.
    #[test]
    fn a_combination_the_residuals_ignore_is_reported_as_undetermined() {
        let n = 40;
        let values = [2.0, 3.0];
        // ∂r/∂u = ∂r/∂ln v · (dv/du)/v; with dv/du = v, the columns are the log sensitivities.
        let col: Vec<f64> = (0..n).map(|i| (i as f64 / n as f64).sin() + 0.5).collect();
        let jac = vec![col.clone(), col];
        let r: Vec<f64> = (0..n).map(|i| 0.01 * ((i * 7 % 5) as f64 - 2.0)).collect();
        let id = identifiability(&jac, &r, &values, &values, &["a", "b"]).expect("analysis");
        assert!(!id.identifiable);
        assert!(id.relative_std_error[0] < DETERMINED_RELATIVE_ERROR);
        assert!(id.relative_std_error[1].is_infinite() || id.relative_std_error[1] > 1.0);
        let strong = combination(&id.eigenvectors[0]);
        let weak = combination(&id.eigenvectors[1]);
        assert_eq!(strong, "0.71·ln a + 0.71·ln b");
        assert_eq!(weak, "0.71·ln a − 0.71·ln b");
    }

    #[test]
    fn independent_sensitivities_are_determined() {
        let n = 40;
        let values = [1.0, 1.0];
        let a: Vec<f64> = (0..n).map(|i| if i < n / 2 { 1.0 } else { 0.0 }).collect();
        let b: Vec<f64> = (0..n).map(|i| if i < n / 2 { 0.0 } else { 1.0 }).collect();
        let r: Vec<f64> = (0..n).map(|i| 0.001 * ((i % 3) as f64 - 1.0)).collect();
        let id = identifiability(&[a, b], &r, &values, &values, &["a", "b"]).expect("analysis");
        assert!(id.identifiable, "{id:?}");
    }
}
