//! Anderson acceleration (type II) of a fixed-point iteration z ← G(z).
//!
//! The secant iteration with a kept factor is a contraction, but a slow one once bonds soften;
//! mixing the last m steps by least squares makes it converge in a few iterations. With
//! weights summing to one, a mix of iterates that each meet the (affine) CMOD constraint
//! meets it too. Both the full level's secant iteration and the reduced levels use it.

use faer::Mat;
use faer::linalg::solvers::SolveLstsq;

/// History of the last `depth` steps.
#[derive(Debug, Clone)]
pub struct Anderson {
    depth: usize,
    last: Option<(Vec<f64>, Vec<f64>)>,
    df: Vec<Vec<f64>>,
    dg: Vec<Vec<f64>>,
}

impl Anderson {
    /// An empty history keeping `depth` steps.
    pub fn new(depth: usize) -> Self {
        Self {
            depth,
            last: None,
            df: Vec::new(),
            dg: Vec::new(),
        }
    }

    /// Forgets the history (after the iteration matrix changed).
    pub fn clear(&mut self) {
        self.last = None;
        self.df.clear();
        self.dg.clear();
    }

    /// Given g = G(z) and f = g − z, returns the next iterate.
    pub fn next(&mut self, g: Vec<f64>, f: Vec<f64>) -> Vec<f64> {
        if let Some((g0, f0)) = self.last.take() {
            self.df
                .push(f.iter().zip(&f0).map(|(a, b)| a - b).collect());
            self.dg
                .push(g.iter().zip(&g0).map(|(a, b)| a - b).collect());
            if self.df.len() > self.depth {
                self.df.remove(0);
                self.dg.remove(0);
            }
        }
        let out = match least_squares(&self.df, &f) {
            Some(gamma) => {
                let mut z = g.clone();
                for (c, dg) in gamma.iter().zip(&self.dg) {
                    for (zk, d) in z.iter_mut().zip(dg) {
                        *zk -= c * d;
                    }
                }
                z
            }
            None => g.clone(),
        };
        self.last = Some((g, f));
        out
    }
}

/// γ minimising ‖f − Σ γ_i df_i‖² + λ²‖γ‖², λ = 1e-6·max‖df_i‖ (Tikhonov: nearly dependent
/// steps get small weights, not huge ones), by faer's Householder QR of the stacked
/// [df; λI] (not the normal equations, whose condition number is the square of it); None if
/// there is no history or it is not finite.
fn least_squares(df: &[Vec<f64>], f: &[f64]) -> Option<Vec<f64>> {
    let m = df.len();
    let n = f.len();
    if m == 0 || df.iter().any(|c| c.len() != n) {
        return None;
    }
    let scale = df
        .iter()
        .map(|c| c.iter().map(|v| v * v).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let lambda = 1e-6 * scale;
    let a = Mat::from_fn(n + m, m, |i, j| {
        if i < n {
            df[j][i]
        } else if i - n == j {
            lambda
        } else {
            0.0
        }
    });
    let b = Mat::from_fn(n + m, 1, |i, _| if i < n { f[i] } else { 0.0 });
    let x = a.qr().solve_lstsq(&b);
    let gamma: Vec<f64> = (0..m).map(|k| x[(k, 0)]).collect();
    gamma.iter().all(|v| v.is_finite()).then_some(gamma)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accelerates_a_slow_linear_contraction() {
        // z ← z + 0.05·(b − A z) with A = diag(1, 3): plain iteration needs hundreds of steps.
        let b = [1.0, 2.0];
        let step = |z: &[f64]| -> Vec<f64> {
            vec![
                z[0] + 0.05 * (b[0] - z[0]),
                z[1] + 0.05 * (b[1] - 3.0 * z[1]),
            ]
        };
        let mut aa = Anderson::new(4);
        let mut z = vec![0.0, 0.0];
        for _ in 0..12 {
            let g = step(&z);
            let f: Vec<f64> = g.iter().zip(&z).map(|(a, b)| a - b).collect();
            z = aa.next(g, f);
        }
        assert!((z[0] - 1.0).abs() < 1e-9, "{z:?}");
        assert!((z[1] - 2.0 / 3.0).abs() < 1e-9, "{z:?}");
    }
}
