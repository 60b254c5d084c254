//! Low-rank updates of a condensed operator by Woodbury's identity: taking a failed bond's
//! nominal springs out (release), and adding variables to an operator that has released some
//! (extend).

use super::operator::{Operator, axpy};

/// Sets the nominal springs of variables `vars` (one element's normal and shear) in `c` to
/// zero: with E the springs (those not zero already), A_k the columns of A on them and
/// M = (E⁻¹ − A_kk)⁻¹, A' = A + A_k·M·A_kᵀ, α' = α + A_k·M·α_k, γ' = γ + A_k·M·γ_k,
/// c0' = c0 + γ_kᵀ·M·α_k and β0' = β0 + α_kᵀ·M·α_k. Returns false (and changes nothing) if
/// the rest of the body would be unstable without them.
pub(crate) fn release(c: &mut Operator, vars: [usize; 2]) -> bool {
    release_keeping(c, vars, 1e-12)
}

/// [`release`], refused unless the body keeps at least `min_share` of its stiffness along
/// each released variable (1 − A_kk·E ≥ `min_share`): a spring that alone holds a part of the
/// body (a rigid nose on a nearly frictionless beam) would leave a near-mechanism.
pub(crate) fn release_keeping(c: &mut Operator, vars: [usize; 2], min_share: f64) -> bool {
    let n = c.size;
    let comps: Vec<usize> = vars.into_iter().filter(|&i| c.d0[i] > 0.0).collect();
    // S = E⁻¹ − A_kk, inverted in closed form (1×1 or 2×2).
    let m: Vec<Vec<f64>> = match comps.as_slice() {
        [] => return false,
        &[p] => {
            let s = 1.0 / c.d0[p] - c.at(p, p);
            if !(s.is_finite() && s > min_share / c.d0[p]) {
                return false;
            }
            vec![vec![1.0 / s]]
        }
        &[p, q] => {
            let s = [
                [1.0 / c.d0[p] - c.at(p, p), -c.at(p, q)],
                [-c.at(q, p), 1.0 / c.d0[q] - c.at(q, q)],
            ];
            let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
            let kept = s[0][0] * c.d0[p] > min_share && s[1][1] * c.d0[q] > min_share;
            if !(det.is_finite() && kept && det > min_share * (s[0][0] * s[1][1]).abs()) {
                return false;
            }
            vec![
                vec![s[1][1] / det, -s[0][1] / det],
                vec![-s[1][0] / det, s[0][0] / det],
            ]
        }
        _ => return false,
    };
    let u: Vec<Vec<f64>> = comps.iter().map(|&p| c.column(p).to_vec()).collect();
    let times_m = |x: &[f64]| -> Vec<f64> {
        m.iter()
            .map(|row| row.iter().zip(x).map(|(a, b)| a * b).sum())
            .collect()
    };
    let alpha_k: Vec<f64> = comps.iter().map(|&p| c.alpha[p]).collect();
    let gamma_k: Vec<f64> = comps.iter().map(|&p| c.gamma[p]).collect();
    let (ma, mg) = (times_m(&alpha_k), times_m(&gamma_k));
    let dot = |a: &[f64], b: &[f64]| -> f64 { a.iter().zip(b).map(|(x, y)| x * y).sum() };
    for i in 0..n {
        let ui: Vec<f64> = u.iter().map(|col| col[i]).collect();
        let w = times_m(&ui);
        let row = c.row_mut(i);
        for (col, wl) in u.iter().zip(&w) {
            axpy(row, *wl, col);
        }
        c.alpha[i] += dot(&ui, &ma);
        c.gamma[i] += dot(&ui, &mg);
    }
    c.c0 += dot(&gamma_k, &ma);
    c.beta0 += dot(&alpha_k, &ma);
    for p in comps {
        c.d0[p] = 0.0;
    }
    true
}

/// The nominal (unreleased) quantities of variables about to join an operator.
#[derive(Debug)]
pub(crate) struct NewColumns {
    /// Raw A between every old variable and each new one: `old[n][i]` = A(i, new n).
    pub old: Vec<Vec<f64>>,
    /// Raw A among the new variables, row-major (k × k).
    pub new: Vec<f64>,
    /// Raw α and γ of the new variables.
    pub alpha: Vec<f64>,
    /// Raw γ of the new variables.
    pub gamma: Vec<f64>,
    /// Nominal stiffness of the new variables (N/m).
    pub d0: Vec<f64>,
}

/// Appends variables to `c`, whose released variables `released` (their nominal springs
/// `d0_released`, nominal α and γ `alpha0`, `gamma0`) were taken out by [`release`].
///
/// With R the released variables and W = (D_R⁻¹ − A_RR)⁻¹, the released operator is
/// A' = A + A_·R W A_R·, and A'_·R = A_·R W D_R⁻¹, so for a new variable n
/// A'_·n = A_·n + A'_·R D_R A_Rn, and likewise α'_n = α_n + A'_nR D_R α_R and
/// γ'_n = γ_n + A'_nR D_R γ_R, all from A' and the nominal A_Rn: no refactoring.
pub(crate) fn extend(
    c: &mut Operator,
    released: &[usize],
    nominal_released: (&[f64], &[f64], &[f64]),
    cols: &NewColumns,
) {
    let (d0_r, alpha0, gamma0) = nominal_released;
    let old = c.size;
    let k = cols.d0.len();
    c.grow(k);
    for (q, raw) in cols.old.iter().enumerate() {
        // t = D_R A_Rn, then A'_·n = A_·n + A'_·R t over the old rows.
        let t: Vec<f64> = released.iter().map(|&r| d0_r[r] * raw[r]).collect();
        let mut col = raw.clone();
        for (&r, tr) in released.iter().zip(&t) {
            if *tr != 0.0 {
                axpy(&mut col, *tr, &c.column(r)[..old]);
            }
        }
        let n = old + q;
        for (i, v) in col.iter().enumerate() {
            c.set_symmetric(i, n, *v);
        }
        // A'_nR is now row n on R.
        let a_nr: Vec<f64> = released.iter().map(|&r| c.at(n, r)).collect();
        let corr = |nominal: &[f64]| -> f64 {
            released
                .iter()
                .zip(&a_nr)
                .map(|(&r, a)| a * d0_r[r] * nominal[r])
                .sum()
        };
        c.alpha[n] = cols.alpha[q] + corr(alpha0);
        c.gamma[n] = cols.gamma[q] + corr(gamma0);
        c.d0[n] = cols.d0[q];
    }
    // Among the new variables: A'_mn = A_mn + A'_mR D_R A_Rn.
    for p in 0..k {
        for q in 0..=p {
            let (m, n) = (old + p, old + q);
            let corr: f64 = released
                .iter()
                .map(|&r| c.at(m, r) * d0_r[r] * cols.old[q][r])
                .sum();
            c.set_symmetric(m, n, cols.new[p * k + q] + corr);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, DVector};

    /// A small SPD K0 (n unknowns), m element gradients B, load e and gauge g from a seed.
    struct Case {
        k0: DMatrix<f64>,
        b: DMatrix<f64>,
        e: DVector<f64>,
        g: DVector<f64>,
        d0: Vec<f64>,
    }

    fn case(n: usize, m: usize, seed: u64) -> Case {
        let mut rng = crate::rng::Rng::new(seed);
        let mut next = move || rng.uniform() - 0.5;
        let r = DMatrix::from_fn(n, n, |_, _| next());
        let b = DMatrix::from_fn(n, m, |_, _| next());
        let d0: Vec<f64> = (0..m).map(|_| 0.2 + 0.1 * next()).collect();
        // K0 = K_el + B D0 Bᵀ with K_el SPD, so every release leaves K SPD.
        let d = DMatrix::from_diagonal(&DVector::from_vec(d0.clone()));
        let k0 = &r * r.transpose() + DMatrix::identity(n, n) * n as f64 + &b * d * b.transpose();
        let e = DVector::from_fn(n, |_, _| next());
        let g = DVector::from_fn(n, |_, _| next());
        Case { k0, b, e, g, d0 }
    }

    /// The operator of K on the variables `vars`, computed directly.
    fn direct(c: &Case, k: &DMatrix<f64>, vars: &[usize], d0: &[f64]) -> Operator {
        let inv = k.clone().try_inverse().expect("SPD");
        let cols: Vec<DVector<f64>> = vars.iter().map(|&v| c.b.column(v).into_owned()).collect();
        let size = vars.len();
        let mut op = Operator {
            size,
            stride: size,
            d0: d0.to_vec(),
            a: vec![0.0; size * size],
            alpha: cols
                .iter()
                .map(|b| (b.transpose() * &inv * &c.e)[0])
                .collect(),
            gamma: cols
                .iter()
                .map(|b| (b.transpose() * &inv * &c.g)[0])
                .collect(),
            c0: (c.g.transpose() * &inv * &c.e)[0],
            beta0: (c.e.transpose() * &inv * &c.e)[0],
        };
        for (i, bi) in cols.iter().enumerate() {
            for (j, bj) in cols.iter().enumerate() {
                op.a[i * size + j] = (bi.transpose() * &inv * bj)[0];
            }
        }
        op
    }

    fn assert_close(a: &Operator, b: &Operator) {
        assert_eq!(a.size, b.size);
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-10 * (1.0 + x.abs().max(y.abs()));
        for i in 0..a.size {
            for j in 0..a.size {
                assert!(close(a.at(i, j), b.at(i, j)), "A({i},{j})");
            }
            assert!(close(a.alpha[i], b.alpha[i]), "alpha {i}");
            assert!(close(a.gamma[i], b.gamma[i]), "gamma {i}");
            assert_eq!(a.d0[i], b.d0[i], "d0 {i}");
        }
        assert!(close(a.c0, b.c0) && close(a.beta0, b.beta0));
    }

    /// K0 without the springs of variables `released`.
    fn released_k(c: &Case, released: &[usize]) -> DMatrix<f64> {
        let mut k = c.k0.clone();
        for &r in released {
            let b = c.b.column(r);
            k -= b * b.transpose() * c.d0[r];
        }
        k
    }

    #[test]
    fn release_equals_condensing_the_body_without_the_springs() {
        for seed in 1..6 {
            let c = case(12, 8, seed);
            let all: Vec<usize> = (0..8).collect();
            let mut op = direct(&c, &c.k0, &all, &c.d0);
            assert!(release(&mut op, [2, 3]));
            assert!(release(&mut op, [6, 7]));
            let mut d0 = c.d0.clone();
            for r in [2, 3, 6, 7] {
                d0[r] = 0.0;
            }
            assert_close(&op, &direct(&c, &released_k(&c, &[2, 3, 6, 7]), &all, &d0));
        }
    }

    #[test]
    fn extending_a_released_operator_equals_condensing_everything_at_once() {
        for seed in 1..6 {
            let c = case(14, 10, seed);
            let first: Vec<usize> = (0..6).collect();
            let mut op = direct(&c, &c.k0, &first, &c.d0[..6]);
            assert!(release(&mut op, [0, 1]));
            assert!(release(&mut op, [4, 5]));
            // The new variables' nominal columns, as the lazy level makes them from K0.
            let inv = c.k0.clone().try_inverse().expect("SPD");
            let new: Vec<usize> = (6..10).collect();
            let dot = |i: usize, j: usize| (c.b.column(i).transpose() * &inv * c.b.column(j))[0];
            let cols = NewColumns {
                old: new
                    .iter()
                    .map(|&n| first.iter().map(|&i| dot(i, n)).collect())
                    .collect(),
                new: new
                    .iter()
                    .flat_map(|&p| new.iter().map(move |&q| (p, q)))
                    .map(|(p, q)| dot(p, q))
                    .collect(),
                alpha: new
                    .iter()
                    .map(|&n| (c.b.column(n).transpose() * &inv * &c.e)[0])
                    .collect(),
                gamma: new
                    .iter()
                    .map(|&n| (c.b.column(n).transpose() * &inv * &c.g)[0])
                    .collect(),
                d0: new.iter().map(|&n| c.d0[n]).collect(),
            };
            let nominal = direct(&c, &c.k0, &first, &c.d0[..6]);
            extend(
                &mut op,
                &[0, 1, 4, 5],
                (&c.d0[..6], &nominal.alpha, &nominal.gamma),
                &cols,
            );
            let all: Vec<usize> = (0..10).collect();
            let mut d0 = c.d0.clone();
            for r in [0, 1, 4, 5] {
                d0[r] = 0.0;
            }
            assert_close(&op, &direct(&c, &released_k(&c, &[0, 1, 4, 5]), &all, &d0));
        }
    }
}
