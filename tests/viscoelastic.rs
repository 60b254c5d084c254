//! The viscoelastic bulk law (issue 23, first part) against closed forms: a strain ramp and a
//! step strain of the Prony series, the hereditary integral for any piecewise-linear history
//! (proptest), the energy account (stored + dissipated = work, the work by quadrature of the
//! hereditary stress), the incremental modulus' limits, the shift laws, and the bad inputs.

use fracfit_dem::viscoelastic::{
    Prony, PronyState, PronyTerm, Shift, ViscoelasticError, hereditary_stress_pa,
};
use proptest::prelude::*;

/// A three-arm series of asphalt's order (E∞ 0.1 GPa, glassy 20 GPa, τ 0.1–100 s).
fn asphalt() -> Prony {
    Prony::new(
        0.1e9,
        vec![
            PronyTerm {
                modulus_pa: 10e9,
                tau_s: 0.1,
            },
            PronyTerm {
                modulus_pa: 6e9,
                tau_s: 5.0,
            },
            PronyTerm {
                modulus_pa: 3.9e9,
                tau_s: 100.0,
            },
        ],
    )
    .expect("a valid series")
}

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn a_strain_ramp_follows_the_closed_form_whatever_the_steps() {
    // σ(t) = ṙ·[E∞·t + Σ Eᵢτᵢ(1 − e^(−t/τᵢ))].
    let p = asphalt();
    let rate = 1e-4;
    let exact = |t: f64| {
        rate * (p.equilibrium_pa * t
            + p.terms
                .iter()
                .map(|k| k.modulus_pa * k.tau_s * (1.0 - (-t / k.tau_s).exp()))
                .sum::<f64>())
    };
    for dt in [1e-3, 0.37, 10.0] {
        let mut s = PronyState::new(&p);
        let mut t = 0.0;
        while t < 200.0 {
            s.advance(&p, dt, rate * dt);
            t += dt;
            assert!(close(s.stress_pa(&p), exact(t), 1e-10), "Δt {dt}, t {t}");
        }
    }
}

#[test]
fn a_step_strain_relaxes_as_the_relaxation_modulus() {
    let p = asphalt();
    let mut s = PronyState::new(&p);
    s.advance(&p, 0.0, 1e-4);
    assert!(close(s.stress_pa(&p), 1e-4 * p.glassy_pa(), 1e-14));
    let mut t = 0.0;
    for dt in [0.01, 0.05, 0.3, 2.0, 20.0, 200.0] {
        s.advance(&p, dt, 0.0);
        t += dt;
        assert!(
            close(s.stress_pa(&p), 1e-4 * p.relaxation_pa(t), 1e-12),
            "t {t}"
        );
    }
    // Relaxed at last to the equilibrium spring alone.
    s.advance(&p, 1e5, 0.0);
    assert!(close(s.stress_pa(&p), 1e-4 * p.equilibrium_pa, 1e-9));
}

#[test]
fn the_incremental_modulus_runs_from_glassy_to_equilibrium() {
    let p = asphalt();
    assert!(close(p.incremental_pa(1e-15), p.glassy_pa(), 1e-12));
    assert!(close(p.incremental_pa(1e12), p.equilibrium_pa, 1e-8));
    let mut last = f64::INFINITY;
    for k in -6..6 {
        let e = p.incremental_pa(10f64.powi(k));
        assert!(e < last, "falls with the step");
        last = e;
    }
}

/// Composite Simpson's rule for ∫ σ dε over one linear step of `history` (the work, J/m³), σ from the
/// hereditary integral: a reference independent of the recursion.
fn work_of_step(
    p: &Prony,
    history: &[(f64, f64)],
    (ta, ea): (f64, f64),
    (tb, eb): (f64, f64),
) -> f64 {
    // Fine enough for the shortest relaxation time: 32 intervals per τ, 64 at least.
    let tau_min = p
        .terms
        .iter()
        .map(|t| t.tau_s)
        .fold(f64::INFINITY, f64::min);
    let n = (((tb - ta) / tau_min * 32.0).ceil() as usize)
        .max(64)
        .next_multiple_of(2);
    let h = (tb - ta) / n as f64;
    let rate = (eb - ea) / (tb - ta);
    let sigma = |t: f64| {
        // The history up to t: the points before, then the point on this segment at t.
        let mut pts: Vec<(f64, f64)> = history.iter().copied().filter(|q| q.0 <= ta).collect();
        pts.push((t, ea + rate * (t - ta)));
        hereditary_stress_pa(p, &pts, t)
    };
    let mut sum = sigma(ta) + sigma(tb);
    for i in 1..n {
        sum += if i % 2 == 1 { 4.0 } else { 2.0 } * sigma(ta + i as f64 * h);
    }
    sum * h / 3.0 * rate
}

prop_compose! {
    /// A piecewise-linear history: 1–8 segments of 0.01–50 s, strain steps of ±2·10⁻⁴.
    fn history()(steps in prop::collection::vec((0.01f64..50.0, -2e-4f64..2e-4), 1..8)) -> Vec<(f64, f64)> {
        let (mut t, mut e) = (0.0, 0.0);
        steps.iter().map(|&(dt, de)| { t += dt; e += de; (t, e) }).collect()
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn the_recursion_is_the_hereditary_integral_of_any_piecewise_linear_history(points in history()) {
        let p = asphalt();
        let mut s = PronyState::new(&p);
        let mut last = (0.0, 0.0);
        let scale = p.glassy_pa() * 2e-4 * 8.0;
        for &(t, e) in &points {
            s.advance(&p, t - last.0, e - last.1);
            last = (t, e);
            let exact = hereditary_stress_pa(&p, &points, t);
            prop_assert!((s.stress_pa(&p) - exact).abs() <= 1e-10 * scale,
                "t {t}: {} against {exact}", s.stress_pa(&p));
        }
    }

    /// The mean stress over a step, whose product with Δε books the work the trapezoid
    /// misses in the quasi-static driver, is the quadrature of the hereditary integral.
    #[test]
    fn the_mean_stress_of_a_step_times_its_strain_is_the_work_of_the_step(points in history()) {
        let p = asphalt();
        let mut s = PronyState::new(&p);
        let mut last = (0.0, 0.0);
        for &point in &points {
            let (dt, de) = (point.0 - last.0, point.1 - last.1);
            let mean_work = s.mean_stress_pa(&p, dt, de) * de;
            let exact = work_of_step(&p, &points, last, point);
            let scale = 0.5 * p.glassy_pa() * (16e-4f64).powi(2);
            prop_assert!((mean_work - exact).abs() <= 1e-7 * scale.max(exact.abs()),
                "step to {point:?}: {mean_work} against {exact}");
            s.advance(&p, dt, de);
            last = point;
        }
    }

    #[test]
    fn stored_plus_dissipated_energy_is_the_work_done(points in history()) {
        let p = asphalt();
        let mut s = PronyState::new(&p);
        let (mut last, mut work) = ((0.0, 0.0), 0.0);
        for &point in &points {
            s.advance(&p, point.0 - last.0, point.1 - last.1);
            work += work_of_step(&p, &points, last, point);
            last = point;
        }
        prop_assert!(s.dissipated_j_m3 >= 0.0);
        let account = s.stored_j_m3(&p) + s.dissipated_j_m3;
        let scale = 0.5 * p.glassy_pa() * (16e-4f64).powi(2);
        prop_assert!((account - work).abs() <= 1e-7 * scale.max(work.abs()),
            "stored {} + dissipated {} against work {work}", s.stored_j_m3(&p), s.dissipated_j_m3);
    }
}

#[test]
fn the_shift_laws_give_the_textbook_factors() {
    // WLF with the "universal" constants (C₁ 17.44, C₂ 51.6 K), 10 K below the reference:
    // log₁₀ a_T = 174.4 / 41.6.
    let wlf = Shift::Wlf {
        c1: 17.44,
        c2_k: 51.6,
        reference_temperature_c: -24.0,
    };
    assert!(close(
        wlf.factor(-24.0).expect("at the reference"),
        1.0,
        1e-15
    ));
    let a = wlf.factor(-34.0).expect("10 K below");
    assert!(close(a.log10(), 174.4 / 41.6, 1e-12), "{a}");
    // Arrhenius: a_T(T₁→T₃) = a_T(T₁→T₂)·a_T(T₂→T₃), colder is slower (a_T > 1).
    let at = |reference_temperature_c: f64, t: f64| {
        Shift::Arrhenius {
            activation_j_mol: 2e5,
            reference_temperature_c,
        }
        .factor(t)
        .expect("finite")
    };
    assert!(at(-12.0, -24.0) > 1.0);
    assert!(close(
        at(-12.0, -36.0),
        at(-12.0, -24.0) * at(-24.0, -36.0),
        1e-12
    ));
    // A shifted series at t is the reference one at t / a_T.
    let p = asphalt();
    let q = p.shifted(a);
    assert!(close(q.relaxation_pa(3.0 * a), p.relaxation_pa(3.0), 1e-12));
}

#[test]
fn bad_series_and_shifts_name_the_field() {
    let term = |modulus_pa, tau_s| PronyTerm { modulus_pa, tau_s };
    let cases: [(Result<Prony, ViscoelasticError>, &str); 5] = [
        (Prony::new(1e8, vec![]), "prony: no term"),
        (
            Prony::new(-1.0, vec![term(1e9, 1.0)]),
            "equilibrium_modulus: -1",
        ),
        (
            Prony::new(1e8, vec![term(1e9, 1.0), term(1e9, -2.0)]),
            "prony[1].tau: -2",
        ),
        (Prony::new(1e8, vec![term(0.0, 1.0)]), "prony[0].modulus: 0"),
        (
            Prony::new(1e8, vec![term(1e9, f64::NAN)]),
            "prony[0].tau: NaN",
        ),
    ];
    for (result, start) in cases {
        let e = result.expect_err("refused");
        assert!(e.to_string().starts_with(start), "{e}");
    }
    let pole = Shift::Wlf {
        c1: 17.44,
        c2_k: 51.6,
        reference_temperature_c: 0.0,
    }
    .factor(-60.0);
    assert!(pole.expect_err("pole").to_string().contains("pole"));
    let overflow = Shift::Arrhenius {
        activation_j_mol: 1e8,
        reference_temperature_c: 20.0,
    }
    .factor(-40.0);
    assert!(
        overflow
            .expect_err("overflow")
            .to_string()
            .contains("overflows")
    );
}

/// |E*| (Pa) and the phase angle (degrees) of a series at `frequency_hz`.
fn dynamic(p: &Prony, frequency_hz: f64) -> (f64, f64) {
    let d = fracfit_dem::viscoelastic::fit::dynamic_point(p, frequency_hz);
    (d.modulus_pa, d.phase_deg)
}

#[test]
fn a_dynamic_modulus_table_gives_back_its_series() {
    use fracfit_dem::viscoelastic::fit::{DynamicPoint, fit_dynamic};
    // A master curve over 10⁻⁴–10⁴ Hz, three rows a decade, of a smooth spectrum (33 arms
    // four a decade, log-normal about 3 s, glassy ≈ 20 GPa): a mixture's, unlike a few
    // isolated arms, whose loss peaks a grid of two a decade cannot place.
    let terms: Vec<PronyTerm> = (0..=32)
        .map(|k| {
            let log_tau = -3.0 + f64::from(k) / 4.0;
            let z = (log_tau - 0.5) / 1.5;
            PronyTerm {
                modulus_pa: 1.33e9 * (-0.5 * z * z).exp(),
                tau_s: 10f64.powf(log_tau),
            }
        })
        .collect();
    let truth = Prony::new(0.1e9, terms).expect("smooth spectrum");
    let table: Vec<DynamicPoint> = (0..=24)
        .map(|k| {
            let frequency_hz = 10f64.powf(-4.0 + f64::from(k) / 3.0);
            let (modulus_pa, phase_deg) = dynamic(&truth, frequency_hz);
            DynamicPoint {
                frequency_hz,
                modulus_pa,
                phase_deg,
            }
        })
        .collect();
    let fitted = fit_dynamic(&table, 2).expect("fit");
    let mut worst = (0.0_f64, 0.0_f64);
    for row in &table {
        let (m, ph) = dynamic(&fitted, row.frequency_hz);
        worst.0 = worst.0.max((m / row.modulus_pa - 1.0).abs());
        worst.1 = worst.1.max((ph - row.phase_deg).abs());
    }
    // Its relaxation modulus over the table's span of times, 1/(2π·10⁴ Hz) to 1/(2π·10⁻⁴ Hz).
    let mut worst_e = 0.0_f64;
    for k in 0..=14 {
        let t = 10f64.powf(-4.0 + 0.5 * f64::from(k));
        let (a, b) = (fitted.relaxation_pa(t), truth.relaxation_pa(t));
        worst_e = worst_e.max((a / b - 1.0).abs());
    }
    println!(
        "{} terms: |E*| within {:.2} %, phase within {:.2}°, E(t) within {:.2} %",
        fitted.terms.len(),
        100.0 * worst.0,
        worst.1,
        100.0 * worst_e
    );
    assert!(worst.0 < 0.005, "|E*| off by {}", worst.0);
    assert!(worst.1 < 0.2, "phase off by {}°", worst.1);
    assert!(worst_e < 0.01, "E(t) off by {worst_e}");
    assert!(
        fitted
            .terms
            .iter()
            .all(|t| t.modulus_pa > 0.0 && t.tau_s > 0.0)
    );
}

#[test]
fn a_bad_dynamic_modulus_table_is_refused_naming_the_row() {
    use fracfit_dem::viscoelastic::fit::{DynamicPoint, fit_dynamic};
    let row = |frequency_hz, modulus_pa, phase_deg| DynamicPoint {
        frequency_hz,
        modulus_pa,
        phase_deg,
    };
    let good = row(1.0, 1e9, 30.0);
    for (table, says) in [
        (vec![good], "at least 2 rows"),
        (vec![good, row(-1.0, 1e9, 30.0)], "row 1: frequency_hz"),
        (vec![good, row(10.0, f64::NAN, 30.0)], "row 1: modulus"),
        (vec![row(10.0, 1e9, 95.0), good], "row 0: phase_deg"),
    ] {
        let e = fit_dynamic(&table, 2).expect_err("refused").to_string();
        assert!(e.contains(says), "{e}");
    }
}
