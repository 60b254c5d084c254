//! The consistent tangents Newton's iteration uses, against finite differences of the forces
//! they differentiate: every bond law (linear, bilinear, exponential, the effective-opening
//! mode mix; loading, unloading, reloading, compression), a failed bond's face contact and the
//! pin, roller and nose contacts (stick and slip), and the 6×6 element matrix.

use crate::elements::{cohesive, contact, element};
use fracfit_dem::cohesive::{CohesiveBond, CohesiveState};
use fracfit_dem::contact::{ContactState, FrictionalContact, Response, Tangent};
use fracfit_dem::element::ElementLaw;
use proptest::prelude::*;

/// Forces (Fn, Fs) at a trial from a committed state.
type Forces<'a> = dyn Fn(f64, f64) -> (Response, [f64; 2]) + 'a;

fn forces_of(r: &Response) -> [f64; 2] {
    [r.normal_n, r.shear_n]
}

/// Forward and backward differences of the forces along each of (δn, δs), step h.
fn one_sided(f: &Forces<'_>, x: [f64; 2], h: f64) -> (Tangent, Tangent) {
    let mut fwd = [[0.0; 2]; 2];
    let mut bwd = [[0.0; 2]; 2];
    let (_, f0) = f(x[0], x[1]);
    for b in 0..2 {
        let mut xp = x;
        let mut xm = x;
        xp[b] += h;
        xm[b] -= h;
        let (_, fp) = f(xp[0], xp[1]);
        let (_, fm) = f(xm[0], xm[1]);
        for a in 0..2 {
            fwd[a][b] = (fp[a] - f0[a]) / h;
            bwd[a][b] = (f0[a] - fm[a]) / h;
        }
    }
    (fwd, bwd)
}

/// Checks the tangent at x against the central difference where the force is smooth over
/// [x − h, x + h] (one-sided differences agree); returns false where a kink lies inside.
fn check_smooth(f: &Forces<'_>, x: [f64; 2], h: f64, k: f64) -> Result<bool, TestCaseError> {
    let (t, _) = f(x[0], x[1]);
    let (fwd, bwd) = one_sided(f, x, h);
    for a in 0..2 {
        for b in 0..2 {
            let scale = fwd[a][b].abs() + bwd[a][b].abs();
            if (fwd[a][b] - bwd[a][b]).abs() > 1e-4 * scale + 1e-7 * k {
                return Ok(false);
            }
        }
    }
    for a in 0..2 {
        for b in 0..2 {
            let central = 0.5 * (fwd[a][b] + bwd[a][b]);
            let got = t.tangent[a][b];
            prop_assert!(
                (got - central).abs() <= 1e-5 * central.abs() + 1e-6 * k,
                "T[{a}][{b}] = {got:e}, finite difference {central:e} at {x:?} (k {k:e})"
            );
        }
    }
    Ok(true)
}

/// A committed state reached by loading along (cos θ, sin θ) to effective opening p·δc.
fn loaded(bond: &CohesiveBond, p: f64, theta: f64) -> ([f64; 2], CohesiveState) {
    let ks_kn = bond.ks_n_per_m / bond.law.stiffness_n_per_m();
    let (c, s) = (theta.cos(), theta.sin());
    let per_unit = (c.max(0.0).powi(2) + ks_kn * s * s).sqrt().max(1e-3);
    let t = p * bond.law.failure_opening_m() / per_unit;
    let x = [t * c, t * s];
    let (_, state) = bond.response(x[0], x[1], CohesiveState::default());
    (x, state)
}

/// Cohesive laws with ks > 0.05·kn, so shear is not degenerate for the mode-mix checks.
fn bond() -> impl Strategy<Value = CohesiveBond> {
    cohesive().prop_filter("a shear stiffness", |b| {
        b.ks_n_per_m > 0.05 * b.law.stiffness_n_per_m()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2048, ..ProptestConfig::default() })]

    /// Any committed history (virgin, softening, failed) and any trial near it: the trial may
    /// load further, unload, reload, close into compression or slide on the failed faces.
    #[test]
    fn a_bond_tangent_is_the_derivative_of_its_force(
        bond in bond(),
        p in 0.0..1.4f64,
        theta in -1.4..1.4f64,
        trial_fraction in 0.0..0.6f64,
        trial_angle in 0.0..std::f64::consts::TAU,
    ) {
        let (x0, state) = loaded(&bond, p, theta);
        let fail = bond.law.failure_opening_m();
        let x = [
            x0[0] + trial_fraction * fail * trial_angle.cos(),
            x0[1] + trial_fraction * fail * trial_angle.sin(),
        ];
        let f = |dn: f64, ds: f64| {
            let (r, _) = bond.response(dn, ds, state);
            (r, forces_of(&r))
        };
        let smooth = check_smooth(&f, x, 1e-7 * fail, bond.law.stiffness_n_per_m())?;
        prop_assume!(smooth, "a kink within the difference step");
    }

    /// Pins, rollers and the nose: open, closed and stuck, closed and slipping, from a
    /// committed slip.
    #[test]
    fn a_contact_tangent_is_the_derivative_of_its_force(
        c in contact(),
        history in prop::array::uniform2(-5e-6..5e-6f64),
        dn in -5e-6..2e-6f64,
        ds in -5e-5..5e-5f64,
    ) {
        let (_, state) = c.response(history[0], history[1], ContactState::default());
        let f = |n: f64, s: f64| {
            let (r, _) = c.response(n, s, state);
            (r, forces_of(&r))
        };
        let smooth = check_smooth(&f, [dn, ds], 1e-12, c.kn_n_per_m)?;
        prop_assume!(smooth, "a kink within the difference step");
    }

    /// At a kink (δ₀, a bilinear law's kink, the committed largest opening where unloading
    /// turns to loading) the tangent is the derivative along a growing opening.
    #[test]
    fn at_a_kink_the_tangent_follows_the_growing_opening(
        bond in bond(),
        which in 0usize..3,
        p_switch in 0.1..0.9f64,
        theta in -1.2..1.2f64,
    ) {
        let law = bond.law;
        let fail = law.failure_opening_m();
        let kink = match which {
            0 => law.elastic_limit_m(),
            1 => kink_opening_m(&bond).unwrap_or(law.elastic_limit_m()),
            _ => law.elastic_limit_m() + p_switch * (fail - law.elastic_limit_m()),
        };
        // For δ₀ and the bilinear kink, a hair beyond it, so rounding puts the point on the far
        // branch; the switch is exact (the trial is the committed point itself).
        let beyond = if which == 2 { 1.0 } else { 1.0 + 1e-10 };
        let (x, state) = loaded(&bond, beyond * kink / fail, theta);
        let committed = if which == 2 { state } else { CohesiveState::default() };
        let h = 1e-7 * fail;
        let (r, _) = bond.response(x[0], x[1], committed);
        let norm = (x[0] * x[0] + x[1] * x[1]).sqrt();
        let d = [x[0] / norm, x[1] / norm];
        let (rp, _) = bond.response(x[0] + h * d[0], x[1] + h * d[1], committed);
        let k = law.stiffness_n_per_m();
        for a in 0..2 {
            let fd = (forces_of(&rp)[a] - forces_of(&r)[a]) / h;
            let t = r.tangent[a][0] * d[0] + r.tangent[a][1] * d[1];
            prop_assert!(
                (t - fd).abs() <= 1e-4 * fd.abs() + 1e-6 * k,
                "kink {which}: T·d[{a}] = {t:e}, forward difference {fd:e}"
            );
        }
    }

    /// The element matrix: the derivative of the six generalised forces by the six DOFs.
    #[test]
    fn an_element_tangent_matrix_is_the_derivative_of_its_generalised_force(
        bond in bond(),
        angle in 0.0..std::f64::consts::TAU,
        p in 0.3..1.2f64,
        q in prop::array::uniform6(-1.0..1.0f64),
    ) {
        let e = element(ElementLaw::Cohesive(bond), angle);
        let fail = bond.law.failure_opening_m();
        // Scale the DOFs so the opening is about p·δc; rotations by the lever arm.
        let q: [f64; 6] = std::array::from_fn(|i| {
            q[i] * p * fail / if i % 3 == 2 { 5e-4 } else { 1.0 }
        });
        let state = e.initial_state();
        let generalised = |q: &[f64; 6]| {
            let (r, _) = e.evaluate(q, state);
            (r, e.geometry.generalised_force(r.normal_n, r.shear_n))
        };
        let (r, _) = generalised(&q);
        let k6 = e.geometry.tangent_stiffness(&r.tangent);
        let h = 1e-8 * fail;
        let k = bond.law.stiffness_n_per_m();
        for b in 0..6 {
            let hb = if b % 3 == 2 { h / 5e-4 } else { h };
            let (mut qp, mut qm) = (q, q);
            qp[b] += hb;
            qm[b] -= hb;
            let (_, fp) = generalised(&qp);
            let (_, fm) = generalised(&qm);
            let (_, f0) = generalised(&q);
            let fwd: [f64; 6] = std::array::from_fn(|a| (fp[a] - f0[a]) / hb);
            let bwd: [f64; 6] = std::array::from_fn(|a| (f0[a] - fm[a]) / hb);
            let kinked = (0..6).any(|a| {
                (fwd[a] - bwd[a]).abs() > 1e-4 * (fwd[a].abs() + bwd[a].abs()) + 1e-7 * k
            });
            prop_assume!(!kinked, "a kink within the difference step");
            for a in 0..6 {
                let central = 0.5 * (fwd[a] + bwd[a]);
                prop_assert!(
                    (k6[a][b] - central).abs() <= 1e-5 * central.abs() + 1e-6 * k,
                    "K[{a}][{b}] = {:e}, finite difference {central:e}", k6[a][b]
                );
            }
        }
    }
}

/// Opening of a bilinear law's kink, if the law has one.
fn kink_opening_m(bond: &CohesiveBond) -> Option<f64> {
    match bond.law.softening() {
        fracfit_dem::bond_law::Softening::Bilinear {
            kink_opening_ratio, ..
        } => {
            let d0 = bond.law.elastic_limit_m();
            Some(d0 + kink_opening_ratio * (bond.law.failure_opening_m() - d0))
        }
        _ => None,
    }
}

/// A contact's tangent while it slides is not symmetric: the shear force follows the closure.
#[test]
fn a_sliding_contact_has_the_unsymmetric_coulomb_tangent() {
    let c = FrictionalContact {
        kn_n_per_m: 1e8,
        ks_n_per_m: 5e7,
        friction: 0.5,
        gap_m: 0.0,
    };
    let (r, _) = c.response(-1e-6, 1e-5, ContactState::default());
    assert!(r.shear_n.abs() > 0.0);
    assert_eq!(r.tangent[1], [-0.5 * 1e8, 0.0]);
    assert_eq!(r.tangent[0], [1e8, 0.0]);
}
