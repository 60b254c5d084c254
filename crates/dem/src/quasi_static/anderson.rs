//! Anderson acceleration (type II) of a fixed-point iteration z ← G(z).
//!
//! The secant iteration with a kept factor is a contraction, but a slow one once bonds soften;
//! mixing the last m steps by least squares makes it converge in a few iterations. With
//! weights summing to one, a mix of iterates that each meet the (affine) CMOD constraint
//! meets it too.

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

/// γ minimising ‖f − Σ γ_i df_i‖ by the regularised normal equations; None if empty or
/// degenerate.
fn least_squares(df: &[Vec<f64>], f: &[f64]) -> Option<Vec<f64>> {
    let m = df.len();
    if m == 0 {
        return None;
    }
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut a = vec![vec![0.0; m + 1]; m];
    for i in 0..m {
        for j in 0..m {
            a[i][j] = dot(&df[i], &df[j]);
        }
        a[i][m] = dot(&df[i], f);
    }
    let scale = (0..m).map(|i| a[i][i]).fold(0.0, f64::max);
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    for (i, row) in a.iter_mut().enumerate() {
        row[i] += 1e-12 * scale;
    }
    // Gaussian elimination with partial pivoting on the small m×m system.
    for c in 0..m {
        let p = (c..m).max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))?;
        a.swap(c, p);
        let piv = a[c][c];
        if piv.abs() <= 1e-14 * scale {
            return None;
        }
        let pivot_row = a[c].clone();
        for row in a.iter_mut().skip(c + 1) {
            let k = row[c] / piv;
            for (v, p) in row.iter_mut().zip(&pivot_row).skip(c) {
                *v -= k * p;
            }
        }
    }
    let mut x = vec![0.0; m];
    for r in (0..m).rev() {
        let s: f64 = (r + 1..m).map(|j| a[r][j] * x[j]).sum();
        x[r] = (a[r][m] - s) / a[r][r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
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
