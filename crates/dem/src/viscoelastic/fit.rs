//! A Prony series from a dynamic-modulus table: |E*| and the phase angle at frequencies,
//! the usual output of a lab's dynamic-modulus test and master curve (AASHTO T 342).
//!
//! The collocation method (Schapery; Park & Schapery 1999): relaxation times fixed at
//! `per_decade` a decade over the table's span, τ from 1/(2π·f_max)/10 to 1/(2π·f_min)·10,
//! and the moduli E∞, Eᵢ ≥ 0 by non-negative least squares (Lawson & Hanson 1974) on the
//! storage and loss moduli, each row over the point's |E*| (relative errors):
//! E′(ω) = E∞ + Σ Eᵢω²τᵢ²/(1 + ω²τᵢ²), E″(ω) = Σ Eᵢωτᵢ/(1 + ω²τᵢ²). Both are linear in the
//! moduli, so the fit is one small dense problem. Terms whose modulus comes out zero are
//! dropped. (Hand-rolled over faer's QR: the `nnls` crate brings ndarray.)

use faer::Mat;
use faer::linalg::solvers::SolveLstsq;

use super::{Prony, PronyTerm, ViscoelasticError};

/// One row of a dynamic-modulus table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicPoint {
    /// Loading frequency (Hz).
    pub frequency_hz: f64,
    /// Dynamic modulus |E*| (Pa).
    pub modulus_pa: f64,
    /// Phase angle (degrees, 0–90).
    pub phase_deg: f64,
}

/// The dynamic modulus |E*| and phase angle of `prony` at `frequency_hz`:
/// E′ = E∞ + Σ Eᵢω²τᵢ²/(1 + ω²τᵢ²), E″ = Σ Eᵢωτᵢ/(1 + ω²τᵢ²).
pub fn dynamic_point(prony: &Prony, frequency_hz: f64) -> DynamicPoint {
    let w = 2.0 * std::f64::consts::PI * frequency_hz;
    let (mut storage, mut loss) = (prony.equilibrium_pa, 0.0);
    for t in &prony.terms {
        let wt = w * t.tau_s;
        storage += t.modulus_pa * wt * wt / (1.0 + wt * wt);
        loss += t.modulus_pa * wt / (1.0 + wt * wt);
    }
    DynamicPoint {
        frequency_hz,
        modulus_pa: storage.hypot(loss),
        phase_deg: loss.atan2(storage).to_degrees(),
    }
}

/// Fits a Prony series to `points` with `per_decade` relaxation times a decade.
pub fn fit_dynamic(points: &[DynamicPoint], per_decade: usize) -> Result<Prony, ViscoelasticError> {
    let bad = |why: String| Err(ViscoelasticError::Table(why));
    if points.len() < 2 {
        return bad(format!("needs at least 2 rows, got {}", points.len()));
    }
    if !(1..=4).contains(&per_decade) {
        return bad(format!("per_decade must be 1–4, got {per_decade}"));
    }
    for (k, p) in points.iter().enumerate() {
        if !(p.frequency_hz.is_finite() && p.frequency_hz > 0.0) {
            return bad(format!(
                "row {k}: frequency_hz must be > 0, got {}",
                p.frequency_hz
            ));
        }
        if !(p.modulus_pa.is_finite() && p.modulus_pa > 0.0) {
            return bad(format!(
                "row {k}: modulus must be > 0, got {} Pa",
                p.modulus_pa
            ));
        }
        if !(0.0..=90.0).contains(&p.phase_deg) {
            return bad(format!(
                "row {k}: phase_deg must lie in 0–90, got {}",
                p.phase_deg
            ));
        }
    }
    let taus = relaxation_times(points, per_decade);
    // Moduli in units of the table's largest |E*|, so every column is of order one.
    let unit_pa = points.iter().fold(0.0_f64, |m, p| m.max(p.modulus_pa));
    let (mut a, b) = collocation(points, &taus);
    a.iter_mut().flatten().for_each(|v| *v *= unit_pa);
    let x: Vec<f64> = nnls(&a, &b).into_iter().map(|v| v * unit_pa).collect();
    let terms: Vec<PronyTerm> = taus
        .iter()
        .zip(&x[1..])
        .filter(|(_, e)| **e > 0.0)
        .map(|(&tau_s, &modulus_pa)| PronyTerm { modulus_pa, tau_s })
        .collect();
    Prony::new(x[0], terms)
}

/// τ at `per_decade` a decade from a decade below 1/(2π·f_max) to a decade above
/// 1/(2π·f_min) (s).
fn relaxation_times(points: &[DynamicPoint], per_decade: usize) -> Vec<f64> {
    let (lo, hi) = points.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), p| {
        (lo.min(p.frequency_hz), hi.max(p.frequency_hz))
    });
    let tau = |f: f64| 1.0 / (2.0 * std::f64::consts::PI * f);
    let (first, last) = (tau(hi).log10() - 1.0, tau(lo).log10() + 1.0);
    let step = 1.0 / per_decade as f64;
    let count = ((last - first) / step).ceil() as usize + 1;
    (0..count)
        .map(|k| 10f64.powf(first + step * k as f64))
        .collect()
}

/// The weighted rows (storage, then loss, of each point) over unknowns [E∞, E₁ … Eₙ].
fn collocation(points: &[DynamicPoint], taus: &[f64]) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut a = Vec::with_capacity(2 * points.len());
    let mut b = Vec::with_capacity(2 * points.len());
    for p in points {
        let w = 2.0 * std::f64::consts::PI * p.frequency_hz;
        let phase = p.phase_deg.to_radians();
        let scale = 1.0 / p.modulus_pa;
        let storage: Vec<f64> = std::iter::once(scale)
            .chain(taus.iter().map(|t| {
                let wt = w * t;
                scale * wt * wt / (1.0 + wt * wt)
            }))
            .collect();
        let loss: Vec<f64> = std::iter::once(0.0)
            .chain(taus.iter().map(|t| {
                let wt = w * t;
                scale * wt / (1.0 + wt * wt)
            }))
            .collect();
        a.push(storage);
        b.push(phase.cos());
        a.push(loss);
        b.push(phase.sin());
    }
    (a, b)
}

/// Least squares over the columns `set` of rows `a` (the others held at zero).
fn least_squares_on(a: &[Vec<f64>], b: &[f64], set: &[usize], n: usize) -> Vec<f64> {
    let m = Mat::from_fn(a.len(), set.len(), |i, j| a[i][set[j]]);
    let rhs = Mat::from_fn(b.len(), 1, |i, _| b[i]);
    let z = m.qr().solve_lstsq(&rhs);
    let mut out = vec![0.0; n];
    for (j, &k) in set.iter().enumerate() {
        out[k] = z[(j, 0)];
    }
    out
}

/// min ‖Ax − b‖ over x ≥ 0 (Lawson & Hanson's active-set algorithm), rows `a`. A column
/// whose own least-squares value comes out ≤ 0 the moment it enters (near-collinear columns,
/// in rounding) is passed over until another enters, or the algorithm would cycle on it.
fn nnls(a: &[Vec<f64>], b: &[f64]) -> Vec<f64> {
    let n = a.first().map_or(0, Vec::len);
    let mut x = vec![0.0; n];
    let mut passive: Vec<usize> = Vec::new();
    let mut passed_over: Vec<usize> = Vec::new();
    let tolerance = 1e-12
        * a.iter()
            .flatten()
            .fold(0.0_f64, |m, v| m.max(v.abs()))
            .max(1.0);
    for _ in 0..10 * n.max(1) {
        let residual: Vec<f64> = a
            .iter()
            .zip(b)
            .map(|(row, bi)| bi - row.iter().zip(&x).map(|(r, xj)| r * xj).sum::<f64>())
            .collect();
        let gradient = |j: usize| {
            a.iter()
                .zip(&residual)
                .map(|(row, r)| row[j] * r)
                .sum::<f64>()
        };
        let next = (0..n)
            .filter(|j| !passive.contains(j) && !passed_over.contains(j))
            .map(|j| (j, gradient(j)))
            .filter(|&(_, g)| g > tolerance)
            .max_by(|p, q| p.1.total_cmp(&q.1));
        let Some((t, _)) = next else { break };
        passive.push(t);
        let z = least_squares_on(a, b, &passive, n);
        if z[t] <= 0.0 {
            passive.pop();
            passed_over.push(t);
            continue;
        }
        passed_over.clear();
        x = settle(a, b, &mut passive, x, z);
    }
    x
}

/// Lawson & Hanson's inner loop: from feasible `x` towards the least-squares `z` on the
/// `passive` columns, dropping those that reach zero, until z is positive on all of them.
fn settle(
    a: &[Vec<f64>],
    b: &[f64],
    passive: &mut Vec<usize>,
    mut x: Vec<f64>,
    mut z: Vec<f64>,
) -> Vec<f64> {
    let n = x.len();
    loop {
        if passive.iter().all(|&j| z[j] > 0.0) {
            return z;
        }
        let alpha = passive
            .iter()
            .filter(|&&j| z[j] <= 0.0)
            .map(|&j| x[j] / (x[j] - z[j]))
            .fold(1.0, f64::min);
        for (xj, zj) in x.iter_mut().zip(&z) {
            *xj += alpha * (zj - *xj);
        }
        // The one that set α is now zero, up to rounding.
        let floor = 1e-14 * x.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        passive.retain(|&j| x[j] > floor);
        for (j, xj) in x.iter_mut().enumerate() {
            if !passive.contains(&j) {
                *xj = 0.0;
            }
        }
        if passive.is_empty() {
            return x;
        }
        z = least_squares_on(a, b, passive, n);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nnls_keeps_the_unconstrained_solution_when_it_is_positive_and_clips_otherwise() {
        // x = (1, 2) solves it exactly.
        let a = vec![vec![1.0, 0.0], vec![0.0, 1.0], vec![1.0, 1.0]];
        let x = nnls(&a, &[1.0, 2.0, 3.0]);
        assert!(
            (x[0] - 1.0).abs() < 1e-12 && (x[1] - 2.0).abs() < 1e-12,
            "{x:?}"
        );
        // The unconstrained optimum (−1, 2) is not admissible: x₀ = 0, x₁ = 2.
        let x = nnls(&a, &[-1.0, 2.0, 1.0]);
        assert_eq!(x[0], 0.0);
        assert!((x[1] - 1.5).abs() < 1e-12, "{x:?}");
    }
}
