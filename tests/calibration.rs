//! Calibration (issue 6 acceptance): twin experiments on a coarse DC(T) and the SE(B)
//! example with both solvers, coverage of the reported ±2σ over 20 noise seeds, and the real
//! Grégoire et al. (2013) curve.
//!
//! Print the figures with `cargo test -p fracfit-tests --test suite calibration -- --nocapture`.

use std::sync::Arc;

use fracfit_calib::curve::MeasuredCurve;
use fracfit_calib::residuals::interpolate;
use fracfit_calib::twin::{TwinOptions, noisy, twin_curve};
use fracfit_calib::{
    Calibration, ColumnChoice, Method, Param, ProgressSink, ReadOptions, SceneForward,
    SolverConfig, Space, calibrate,
};
use fracfit_specimen::Scene;

fn text(path: &str) -> String {
    let path = format!("{}/../{path}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn scene(name: &str, set: &[&str]) -> Scene {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    Scene::parse(&text(&format!("examples/{name}")), &set).expect("valid scene")
}

/// A twin case: the truth scene and the step of its dense "measured" curve.
struct Case {
    label: &'static str,
    truth: Scene,
    step_mm: f64,
}

fn cases() -> [Case; 2] {
    [
        Case {
            label: "DC(T) R = 1.0 mm",
            truth: scene("dct_homogeneous.json", &["packing.radius_mm=1.0"]),
            step_mm: 0.002,
        },
        Case {
            label: "SE(B) Grégoire example",
            truth: scene("seb_gregoire2013.json", &[]),
            step_mm: 0.001,
        },
    ]
}

/// The noiseless "measured" curve of a case.
fn clean_twin(case: &Case) -> MeasuredCurve {
    twin_curve(
        &case.truth,
        &TwinOptions {
            relative_noise: 0.0,
            seed: 0,
            max_step_mm: case.step_mm,
        },
    )
    .expect("twin curve")
}

/// The initial guess: strength 35% high, Gf 35% low.
fn guess(truth: &Scene) -> Scene {
    let mut g = truth.clone();
    g.material.strength_mpa *= 1.35;
    g.material.fracture_energy_j_m2 *= 0.65;
    g
}

fn fit(truth: &Scene, measured: &MeasuredCurve, method: Method) -> Calibration {
    let g = guess(truth);
    let forward = SceneForward::new(&g, measured.summary().final_cmod_mm);
    let space = Space::new(
        &g,
        &[Param::Strength, Param::FractureEnergy],
        &Default::default(),
    )
    .expect("space");
    let config = SolverConfig {
        method,
        ..SolverConfig::default()
    };
    let quiet: ProgressSink = Arc::new(|_| {});
    calibrate(
        &forward,
        space,
        std::slice::from_ref(measured),
        config,
        quiet,
    )
    .expect("calibration runs")
}

/// Relative errors (%) of strength and Gf against the truth.
fn errors(r: &Calibration, truth: &Scene) -> [f64; 2] {
    [
        100.0 * (r.parameters["strength_mpa"].value / truth.material.strength_mpa - 1.0),
        100.0
            * (r.parameters["fracture_energy_j_m2"].value / truth.material.fracture_energy_j_m2
                - 1.0),
    ]
}

#[test]
fn twin_without_noise_recovers_strength_and_gf_within_one_percent() {
    for case in cases() {
        let measured = clean_twin(&case);
        for method in [Method::Lm, Method::NelderMead] {
            let r = fit(&case.truth, &measured, method);
            let [es, eg] = errors(&r, &case.truth);
            println!(
                "{} {method:?}: strength {es:+.3} %, Gf {eg:+.3} %, {} runs, {:.2} s, RMS {:.3} %",
                case.label, r.evaluations, r.wall_s, r.rms_error_pct_of_peak
            );
            assert!(
                r.converged,
                "{}: {method:?} did not converge: {}",
                case.label, r.termination
            );
            assert!(
                es.abs() < 1.0 && eg.abs() < 1.0,
                "{} {method:?}: strength {es:+.3} %, Gf {eg:+.3} %",
                case.label
            );
        }
    }
}

/// One noisy fit's outcome: errors (%) and whether each ±2σ interval holds the truth.
struct Outcome {
    errors: [f64; 2],
    covered: [bool; 2],
    evaluations: usize,
    wall_s: f64,
}

fn noisy_fit(case: &Case, clean: &[[f64; 2]], method: Method, seed: u64) -> Outcome {
    let measured = noisy(clean, 0.02, seed).expect("noisy curve");
    let r = fit(&case.truth, &measured, method);
    let truth = [
        case.truth.material.strength_mpa,
        case.truth.material.fracture_energy_j_m2,
    ];
    let covered = ["strength_mpa", "fracture_energy_j_m2"]
        .into_iter()
        .zip(truth)
        .map(|(k, t)| {
            let p = r.parameters[k];
            p.std_error
                .is_some_and(|se| (p.value - t).abs() <= 2.0 * se)
        })
        .collect::<Vec<_>>();
    Outcome {
        errors: errors(&r, &case.truth),
        covered: [covered[0], covered[1]],
        evaluations: r.evaluations,
        wall_s: r.wall_s,
    }
}

#[test]
fn twin_with_two_percent_noise_recovers_within_five_percent_and_two_sigma_covers_the_truth() {
    const SEEDS: u64 = 20;
    for case in cases() {
        let clean = clean_twin(&case).points();
        for method in [Method::Lm, Method::NelderMead] {
            // Two threads, each with its own forward model and cache; seeds split odd/even.
            let outcomes: Vec<Outcome> = std::thread::scope(|s| {
                let handles: Vec<_> = (0..2u64)
                    .map(|t| {
                        let (case, clean) = (&case, &clean);
                        s.spawn(move || {
                            (1..=SEEDS)
                                .filter(|seed| seed % 2 == t)
                                .map(|seed| noisy_fit(case, clean, method, seed))
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                handles
                    .into_iter()
                    .flat_map(|h| h.join().expect("fit thread"))
                    .collect()
            });
            let worst = outcomes
                .iter()
                .flat_map(|o| o.errors)
                .fold(0.0_f64, |m, e| m.max(e.abs()));
            let coverage: Vec<usize> = (0..2)
                .map(|k| outcomes.iter().filter(|o| o.covered[k]).count())
                .collect();
            let runs: f64 =
                outcomes.iter().map(|o| o.evaluations as f64).sum::<f64>() / SEEDS as f64;
            let wall: f64 = outcomes.iter().map(|o| o.wall_s).sum::<f64>() / SEEDS as f64;
            println!(
                "{} {method:?}, 2 % noise, {SEEDS} seeds: worst error {worst:.2} %, ±2σ covers \
                 strength {}/{SEEDS}, Gf {}/{SEEDS}; {runs:.1} runs and {wall:.2} s per fit",
                case.label, coverage[0], coverage[1]
            );
            assert!(
                worst < 5.0,
                "{} {method:?}: worst error {worst:.2} %",
                case.label
            );
            for (k, name) in ["strength", "Gf"].iter().enumerate() {
                assert!(
                    coverage[k] * 100 >= 85 * SEEDS as usize,
                    "{} {method:?}: ±2σ covers {name} in {}/{SEEDS} fits",
                    case.label,
                    coverage[k]
                );
            }
        }
    }
}

/// The Grégoire envelope's min or max column, on the CMOD axis of the cleaned mean curve.
fn envelope_column(raw: &str, name: &str) -> MeasuredCurve {
    MeasuredCurve::read(
        raw,
        &ReadOptions {
            column: ColumnChoice::Named(name.into()),
            ..ReadOptions::default()
        },
    )
    .expect("envelope column")
}

#[test]
fn gregoire_envelope_calibration_converges_and_bilinear_softening_fits_it_better() {
    let raw = text("examples/gregoire2013_mean.csv");
    let measured = MeasuredCurve::read(&raw, &ReadOptions::default()).expect("example curve");
    let envelope_raw = text("examples/gregoire2013_beam4_half_notched_load_cmod_envelope.csv");
    let (lo, hi) = (
        envelope_column(&envelope_raw, "load_min"),
        envelope_column(&envelope_raw, "load_max"),
    );
    let shift = measured.source.cmod_shift_mm;
    let inside = |curve: &[[f64; 2]]| {
        let pts: Vec<&[f64; 2]> = curve
            .iter()
            .filter(|p| p[0] > 0.0 && p[0] <= measured.summary().final_cmod_mm)
            .collect();
        let n = pts
            .iter()
            .filter(|p| {
                let at = |c: &MeasuredCurve| {
                    interpolate(&c.points(), p[0] - shift + c.source.cmod_shift_mm)
                };
                at(&lo) <= p[1] && p[1] <= at(&hi)
            })
            .count();
        100.0 * n as f64 / pts.len().max(1) as f64
    };
    let base = scene("seb_gregoire2013.json", &[]);
    let run = |scene: &Scene, params: &[Param]| {
        let forward = SceneForward::new(scene, measured.summary().final_cmod_mm);
        let space = Space::new(scene, params, &Default::default()).expect("space");
        let config = SolverConfig {
            method: Method::Lm,
            ..SolverConfig::default()
        };
        calibrate(
            &forward,
            space,
            std::slice::from_ref(&measured),
            config,
            Arc::new(|_| {}),
        )
        .expect("calibration")
    };
    let linear = run(&base, &[Param::Strength, Param::FractureEnergy]);
    let mut bilinear_scene = base;
    bilinear_scene.material.softening = fracfit_specimen::scene::SofteningName::Bilinear;
    let bilinear = run(
        &bilinear_scene,
        &[
            Param::Strength,
            Param::FractureEnergy,
            Param::KinkOpeningRatio,
            Param::KinkForceRatio,
        ],
    );
    for (label, r) in [("linear", &linear), ("bilinear", &bilinear)] {
        let values: Vec<String> = r
            .parameters
            .iter()
            .map(|(k, p)| {
                format!(
                    "{k} {:.4} ± {:.4}",
                    p.value,
                    p.std_error.unwrap_or(f64::NAN)
                )
            })
            .collect();
        println!(
            "Grégoire, {label} softening: {}; RMS {:.2} % of peak, peak {:+.2} %, Gf {:+.2} %, \
             {:.0} % of the fitted curve inside the min–max envelope, {} runs, {:.2} s, \
             warnings {:?}",
            values.join(", "),
            r.rms_error_pct_of_peak,
            r.peak_force_error_pct,
            r.gf_error_pct,
            inside(&r.curve_fit),
            r.evaluations,
            r.wall_s,
            r.warnings
        );
        assert!(r.converged, "{label}: {}", r.termination);
        assert!(
            r.parameters.values().all(|p| p.std_error.is_some()),
            "{label}: no uncertainty"
        );
    }
    assert!(linear.rms_error_pct_of_peak < 15.0);
    // The share of the fitted curve inside the published min–max envelope: 47 % linear,
    // 82 % bilinear when written.
    let (linear_in, bilinear_in) = (inside(&linear.curve_fit), inside(&bilinear.curve_fit));
    assert!(
        bilinear_in >= 75.0 && bilinear_in >= linear_in + 20.0,
        "inside the envelope: bilinear {bilinear_in:.0} %, linear {linear_in:.0} %"
    );
    assert!(
        bilinear.rms_error_pct_of_peak < 0.5 * linear.rms_error_pct_of_peak,
        "bilinear softening should fit a concrete curve far better: {:.2} % against {:.2} %",
        bilinear.rms_error_pct_of_peak,
        linear.rms_error_pct_of_peak
    );
}

/// The Jacobian's columns run in parallel (issue 19): a Levenberg–Marquardt fit on one
/// thread and on the machine's threads gives the same result bit for bit — values, errors,
/// forward-run count and fitted curve — since the runs are counted, recorded and used in the
/// columns' order whatever order they finish in.
#[test]
fn a_fit_is_bit_identical_on_one_thread_and_on_many() {
    let case = &cases()[1];
    let measured = clean_twin(case);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("a pool")
        .install(|| fit(&case.truth, &measured, Method::Lm));
    let many = fit(&case.truth, &measured, Method::Lm);
    assert_eq!(one.evaluations, many.evaluations);
    assert_eq!(one.curve_fit, many.curve_fit);
    for (key, a) in &one.parameters {
        let b = &many.parameters[key];
        assert_eq!(a.value.to_bits(), b.value.to_bits(), "{key}");
        assert_eq!(a.std_error, b.std_error, "{key}");
    }
    assert_eq!(one.identifiability, many.identifiability);
}
