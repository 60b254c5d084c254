//! The optimiser's own behaviour on an analytic forward model (milliseconds per run, so
//! budgets, failures and cancellation can be driven precisely): recovery, penalties for
//! failed runs, cancellation, budgets, determinism, the uncertainty estimate and the
//! parameter transform. The particle model's twin experiments are in `tests/calibration.rs`.

use std::sync::Arc;
use std::sync::atomic::Ordering;

use fracfit_calib::curve::MeasuredCurve;
use fracfit_calib::halton::Rng;
use fracfit_calib::uncertainty::estimate;
use fracfit_calib::{
    CalibError, Calibrator, Control, Forward, Method, Param, ProgressSink, SolverConfig, Space,
    Stop,
};
use fracfit_specimen::Scene;
use proptest::prelude::*;

/// F = 1000·σ·(c/cp)·e^(1 − c/cp) N with cp = Gf/1000 mm: peak from the strength, spread
/// from the fracture energy, like the real curve. Fails where the strength exceeds `fail_above`.
struct Analytic {
    fail_above: f64,
    delay: Option<std::time::Duration>,
}

fn analytic_curve(strength: f64, gf: f64) -> Vec<[f64; 2]> {
    let cp = gf / 1000.0;
    (0..=300)
        .map(|i| {
            let c = 3.0 * i as f64 / 300.0;
            [c, 1000.0 * strength * (c / cp) * (1.0 - c / cp).exp()]
        })
        .collect()
}

impl Forward for Analytic {
    fn curve(&self, space: &Space, u: &[f64]) -> Result<Vec<[f64; 2]>, String> {
        if let Some(d) = self.delay {
            std::thread::sleep(d);
        }
        let v = space.values(u);
        if v[0] > self.fail_above {
            return Err(format!("strength {} above {}", v[0], self.fail_above));
        }
        Ok(analytic_curve(v[0], v[1]))
    }
}

fn measured(strength: f64, gf: f64) -> MeasuredCurve {
    let c = analytic_curve(strength, gf);
    MeasuredCurve::from_points(
        c.iter().map(|p| p[0]).collect(),
        c.iter().map(|p| p[1]).collect(),
    )
    .expect("analytic curve loads")
}

/// Initial guess 3.56 MPa and 344 J/m² (the DC(T) example's), default bounds.
fn space() -> Space {
    Space::new(
        &Scene::default(),
        &[Param::Strength, Param::FractureEnergy],
        &Default::default(),
    )
    .expect("space")
}

fn run(
    forward: &dyn Forward,
    target: &MeasuredCurve,
    config: SolverConfig,
    control: &Control,
    sink: ProgressSink,
) -> Result<fracfit_calib::Calibration, CalibError> {
    Calibrator {
        forward,
        space: space(),
        measured: std::slice::from_ref(target),
        replicate: None,
        config,
        candidate: None,
    }
    .run(control, sink)
}

fn quiet() -> ProgressSink {
    Arc::new(|_| {})
}

fn config(method: Method) -> SolverConfig {
    SolverConfig {
        method,
        ..SolverConfig::default()
    }
}

const FINE: Analytic = Analytic {
    fail_above: f64::INFINITY,
    delay: None,
};

/// The analytic curve with Gf held at 450 J/m²: a model of the strength alone.
struct StrengthOnly;

impl Forward for StrengthOnly {
    fn curve(&self, space: &Space, u: &[f64]) -> Result<Vec<[f64; 2]>, String> {
        Ok(analytic_curve(space.values(u)[0], 450.0))
    }
}

/// Regression: a fit of one parameter (`--fit strength`) panicked in its profile, where the
/// Gauss–Newton step of the other parameters took an LU of a 0×0 matrix.
#[test]
fn regression_a_one_parameter_fit_panicked_in_the_profile() {
    let mut rng = Rng::new(3);
    let exact = analytic_curve(2.5, 450.0);
    let target = MeasuredCurve::from_points(
        exact.iter().map(|p| p[0]).collect(),
        exact
            .iter()
            .map(|p| p[1] * (1.0 + 0.02 * rng.normal()))
            .collect(),
    )
    .expect("loads");
    let space =
        Space::new(&Scene::default(), &[Param::Strength], &Default::default()).expect("space");
    for method in [Method::Lm, Method::NelderMead] {
        let r = Calibrator {
            forward: &StrengthOnly,
            space: space.clone(),
            measured: std::slice::from_ref(&target),
            replicate: None,
            config: config(method),
            candidate: None,
        }
        .run(&Control::new(200, None), quiet())
        .expect("a one-parameter fit");
        let s = r.parameters["strength_mpa"].value;
        assert!((s / 2.5 - 1.0).abs() < 5e-3, "{method:?}: {s}");
        let profile = r
            .identifiability
            .as_ref()
            .and_then(|i| i.profile.as_ref())
            .expect("a profile");
        let [lo, hi] = profile.interval["strength_mpa"].expect("bounded");
        assert!(lo < s && s < hi, "{method:?}: {lo} – {hi} about {s}");
    }
}

#[test]
fn both_solvers_recover_an_analytic_curve() {
    let target = measured(2.5, 450.0);
    for method in [Method::Lm, Method::NelderMead] {
        let control = Control::new(200, None);
        let r = run(&FINE, &target, config(method), &control, quiet()).expect("fit");
        assert!(r.converged, "{method:?}: {}", r.termination);
        let s = r.parameters["strength_mpa"].value;
        let g = r.parameters["fracture_energy_j_m2"].value;
        assert!((s / 2.5 - 1.0).abs() < 1e-3, "{method:?}: strength {s}");
        assert!((g / 450.0 - 1.0).abs() < 1e-3, "{method:?}: Gf {g}");
        assert!(r.rms_error_pct_of_peak < 0.05);
    }
}

#[test]
fn a_failed_forward_run_is_a_finite_penalty_and_the_fit_still_converges() {
    // Truth 3.0 MPa; every run above 3.8 MPa fails, and the initial simplex reaches there.
    let forward = Analytic {
        fail_above: 3.8,
        delay: None,
    };
    let target = measured(3.0, 300.0);
    let control = Control::new(300, None);
    let r = run(
        &forward,
        &target,
        config(Method::NelderMead),
        &control,
        quiet(),
    )
    .expect("fit");
    assert!(r.failed_evaluations > 0, "no run failed");
    assert!(r.cost.is_finite());
    assert!(
        (r.parameters["strength_mpa"].value / 3.0 - 1.0).abs() < 1e-3,
        "{:?}",
        r.parameters
    );
    assert!(
        r.warnings.iter().any(|w| w.contains("failed")),
        "{:?}",
        r.warnings
    );
}

#[test]
fn regression_lm_singular_step_gave_nan_parameters_where_every_run_fails() {
    // From 3.56 MPa with every run above 3.0 failing, the Jacobian is zero. LM solved the
    // singular system into a NaN step, ran the forward model at NaN and reported NaN values as
    // converged; now the step is refused and the failure named.
    let forward = Analytic {
        fail_above: 3.0,
        delay: None,
    };
    let target = measured(2.5, 300.0);
    let control = Control::new(300, None);
    let r = run(&forward, &target, config(Method::Lm), &control, quiet());
    match r {
        Err(CalibError::Solver(why)) => assert!(why.contains("strength"), "{why}"),
        other => panic!("{other:?}"),
    }
    assert!(control.evaluations() < 20, "{} runs", control.evaluations());
}

#[test]
fn cancelling_from_the_progress_sink_stops_at_the_next_evaluation() {
    let target = measured(2.5, 450.0);
    for method in [Method::NelderMead, Method::Lm] {
        let control = Control::new(1000, None);
        let cancel = Arc::clone(&control.cancel);
        let sink: ProgressSink = Arc::new(move |p| {
            if p.iteration >= 2 {
                cancel.store(true, Ordering::Relaxed);
            }
        });
        let r = run(&FINE, &target, config(method), &control, sink).expect("best so far");
        assert!(!r.converged);
        assert_eq!(r.termination, Stop::Cancelled.to_string(), "{method:?}");
        assert!(r.evaluations < 40, "{method:?}: {} runs", r.evaluations);
        assert!(r.warnings.iter().any(|w| w.contains("cancelled")));
    }
}

#[test]
fn cancelled_before_any_run_is_an_error_not_a_result() {
    let target = measured(2.5, 450.0);
    for method in [Method::NelderMead, Method::Lm] {
        let control = Control::new(100, None);
        control.cancel.store(true, Ordering::Relaxed);
        let r = run(&FINE, &target, config(method), &control, quiet());
        assert!(
            matches!(r, Err(CalibError::Stopped(Stop::Cancelled))),
            "{method:?}: {r:?}"
        );
    }
}

#[test]
fn evaluation_and_time_budgets_end_the_fit_with_the_best_point_so_far() {
    let target = measured(2.5, 450.0);
    let control = Control::new(8, None);
    let r = run(
        &FINE,
        &target,
        config(Method::NelderMead),
        &control,
        quiet(),
    )
    .expect("fit");
    assert_eq!(r.termination, Stop::EvaluationBudget.to_string());
    // The budget, plus the Jacobian at the best point for the uncertainty.
    assert!(r.evaluations <= 8 + 2, "{} runs", r.evaluations);
    let slow = Analytic {
        fail_above: f64::INFINITY,
        delay: Some(std::time::Duration::from_millis(50)),
    };
    let control = Control::new(1000, Some(std::time::Duration::from_millis(200)));
    let r = run(&slow, &target, config(Method::Lm), &control, quiet()).expect("fit");
    assert_eq!(r.termination, Stop::TimeBudget.to_string());
    // Not a timing assertion: each run sleeps at least 50 ms, so a budget of 200 ms that is
    // honoured leaves room for at most four runs, the one it passes in, and the Jacobian at
    // the best point (1 + 2 runs).
    println!("time budget: {} runs in {:.3} s", r.evaluations, r.wall_s);
    assert!(r.evaluations <= 4 + 1 + 3, "{} runs", r.evaluations);
}

#[test]
fn the_same_seed_repeats_bit_for_bit_and_the_config_is_in_the_result() {
    let target = measured(2.5, 450.0);
    let cfg = SolverConfig {
        method: Method::NelderMead,
        starts: 3,
        seed: 5,
        ..SolverConfig::default()
    };
    let a = run(&FINE, &target, cfg, &Control::new(500, None), quiet()).expect("fit");
    let b = run(&FINE, &target, cfg, &Control::new(500, None), quiet()).expect("fit");
    assert_eq!(a.parameters, b.parameters);
    assert_eq!(a.starts, b.starts);
    assert_eq!(a.starts.len(), 3);
    assert_eq!(a.config, cfg);
    let other = SolverConfig { seed: 6, ..cfg };
    let c = run(&FINE, &target, other, &Control::new(500, None), quiet()).expect("fit");
    assert_ne!(
        a.starts[1].from, c.starts[1].from,
        "the seed moves the design"
    );
}

#[test]
fn sandwich_errors_stay_honest_when_noise_is_larger_near_the_peak() {
    // Linear least squares y = a·f + b·g + ε, f a bump at the peak, g a broad tail, and
    // σᵢ ∝ f(xᵢ): a is set by the few points where the noise is: one σ² over all the points
    // understates its scatter. The scatter of a over many seeds against the reported errors.
    let n = 100;
    let x: Vec<f64> = (0..n).map(|i| 3.0 * i as f64 / (n - 1) as f64).collect();
    let f: Vec<f64> = x
        .iter()
        .map(|x| (-((x - 1.0) / 0.15).powi(2)).exp())
        .collect();
    let g: Vec<f64> = x.iter().map(|x| (-x).exp()).collect();
    let jac = vec![f.clone(), g.clone()];
    let mut fitted = Vec::new();
    let (mut sandwich, mut plain) = (0.0, 0.0);
    let trials = 400;
    for seed in 0..trials {
        let mut rng = Rng::new(seed);
        let y: Vec<f64> = (0..n)
            .map(|i| 2.0 * f[i] + 0.5 * g[i] + 0.05 * f[i] * rng.normal())
            .collect();
        // Normal equations for the 2 × 2 problem.
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
        let (ff, fg, gg, fy, gy) = (
            dot(&f, &f),
            dot(&f, &g),
            dot(&g, &g),
            dot(&f, &y),
            dot(&g, &y),
        );
        let det = ff * gg - fg * fg;
        let a = (gg * fy - fg * gy) / det;
        let b = (ff * gy - fg * fy) / det;
        let r: Vec<f64> = (0..n).map(|i| a * f[i] + b * g[i] - y[i]).collect();
        let u = estimate(&jac, &r, &[1.0, 1.0]).expect("estimate");
        fitted.push(a);
        sandwich += u.std_error[0] / trials as f64;
        plain += u.std_error_jtj[0] / trials as f64;
    }
    let mean = fitted.iter().sum::<f64>() / trials as f64;
    let sd = (fitted.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (trials - 1) as f64).sqrt();
    println!("true scatter {sd:.5}, sandwich {sandwich:.5}, plain JᵀJ {plain:.5}");
    assert!(
        (0.85..1.2).contains(&(sandwich / sd)),
        "sandwich {sandwich} against scatter {sd}"
    );
    assert!(
        plain / sd < 0.6,
        "plain JᵀJ {plain} should understate scatter {sd}"
    );
}

proptest! {
    #[test]
    fn the_transform_maps_every_u_inside_the_bounds_and_back(
        u in prop::collection::vec(-30.0..30.0f64, 2),
    ) {
        let s = space();
        let v = s.values(&u);
        for (spec, v) in s.specs.iter().zip(&v) {
            prop_assert!(*v >= spec.lower && *v <= spec.upper);
        }
        // Back and forth where the logistic is not saturated.
        if u.iter().all(|u| u.abs() < 8.0) {
            let back = s.unbounded(&v);
            for (a, b) in u.iter().zip(&back) {
                prop_assert!((a - b).abs() < 1e-6, "{a} against {b}");
            }
            // dv/du against a central difference.
            let d = s.derivative(&u);
            for k in 0..2 {
                let h = 1e-6;
                let mut up = u.clone();
                up[k] += h;
                let mut dn = u.clone();
                dn[k] -= h;
                let fd = (s.values(&up)[k] - s.values(&dn)[k]) / (2.0 * h);
                prop_assert!((fd - d[k]).abs() <= 1e-5 * d[k].abs().max(1e-12), "{fd} against {}", d[k]);
            }
        }
    }
}

#[test]
fn bounds_that_exclude_the_guess_name_the_field() {
    let mut overrides = std::collections::BTreeMap::new();
    overrides.insert(
        "strength_mpa".to_string(),
        fracfit_calib::ParamOverride {
            lower: Some(4.0),
            upper: Some(6.0),
            initial: None,
        },
    );
    let e = Space::new(&Scene::default(), &[Param::Strength], &overrides)
        .expect_err("3.56 lies outside (4, 6)");
    assert!(
        e.to_string().starts_with("bounds.strength_mpa.initial"),
        "{e}"
    );
    let e = Param::parse_list("strength,toughness").expect_err("unknown");
    assert!(e.to_string().starts_with("fit:"), "{e}");
    let e = Space::new(
        &Scene::default(),
        &[Param::KinkForceRatio],
        &Default::default(),
    )
    .expect_err("linear softening has no kink");
    assert!(e.to_string().contains("bilinear"), "{e}");
}
