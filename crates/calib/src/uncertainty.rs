//! Standard errors and correlations at the optimum.
//!
//! Plain: Cov = σ²(JᵀJ)⁻¹, σ² = Σr²/(n − p). With noise larger near the peak than in the tail
//! one σ² understates the scatter, so the reported standard errors are the sandwich (HC1)
//! estimate Cov = n/(n−p)·(JᵀJ)⁻¹ (Σ rᵢ² Jᵢᵀ Jᵢ) (JᵀJ)⁻¹, honest under unequal noise.
//! Both are mapped from the unbounded u to physical values by dv/du.

use nalgebra::DMatrix;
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
