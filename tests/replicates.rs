//! Replicate specimens (issue 19 acceptance, first part): twin curves of the DC(T) at
//! R = 1.0 mm from known strengths and fracture energies with 2 % noise, fitted jointly and
//! each alone; the spread of the own fits against the truths' spread; an odd fourth specimen
//! flagged as the outlier.
//!
//! Print the figures with `cargo test --release -p fracfit-tests --test suite replicates -- --nocapture`.

use std::sync::Arc;

use fracfit_calib::curve::MeasuredCurve;
use fracfit_calib::{Calibration, Param, SceneForward, SolverConfig, Space, calibrate};
use fracfit_specimen::Scene;
use fracfit_tests::noisy_twin;

fn base() -> Scene {
    let path = format!(
        "{}/../examples/dct_homogeneous.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    Scene::parse(&text, &["packing.radius_mm=1.0".to_string()]).expect("valid scene")
}

/// A noisy twin of the base scene with this strength (MPa) and Gf (J/m²).
fn twin(strength_mpa: f64, gf_j_m2: f64, seed: u64) -> MeasuredCurve {
    noisy_twin(&base(), strength_mpa, gf_j_m2, seed)
}

/// The joint fit of `curves`, from the base scene's values as the initial guess.
fn fit(curves: &[MeasuredCurve]) -> Calibration {
    let guess = base();
    let forward = SceneForward::for_curves(&guess, curves);
    let space = Space::new(
        &guess,
        &[Param::Strength, Param::FractureEnergy],
        &Default::default(),
    )
    .expect("space");
    calibrate(
        &forward,
        space,
        curves,
        SolverConfig::default(),
        Arc::new(|_| {}),
    )
    .expect("calibration runs")
}

const KEYS: [&str; 2] = ["strength_mpa", "fracture_energy_j_m2"];

fn pct(value: f64, truth: f64) -> f64 {
    100.0 * (value / truth - 1.0)
}

#[test]
fn three_replicates_fit_jointly_and_alone_and_their_spread_is_the_truths() {
    let truths = [(2.8, 400.0), (2.9, 420.0), (3.0, 440.0)];
    let curves: Vec<MeasuredCurve> = truths
        .iter()
        .enumerate()
        .map(|(k, &(s, g))| twin(s, g, 11 + k as u64))
        .collect();
    let r = fit(&curves);
    let rep = r.replicates.as_ref().expect("a replicate report");
    assert_eq!(rep.curves.len(), 3);
    // The joint fit against the mean truth: 2.9 MPa, 420 J/m².
    let joint = [
        pct(r.parameters["strength_mpa"].value, 2.9),
        pct(r.parameters["fracture_energy_j_m2"].value, 420.0),
    ];
    println!(
        "joint: strength {:+.2} %, Gf {:+.2} % of the mean truth; {} runs, {:.1} s in all",
        joint[0], joint[1], r.evaluations, r.wall_s
    );
    // The issue asks for 2 %; the seeds are fixed, so the README's 0.5 % is held.
    assert!(joint.iter().all(|e| e.abs() <= 0.5), "joint {joint:?}");
    for (c, &(s, g)) in rep.curves.iter().zip(&truths) {
        let own = [
            pct(c.parameters["strength_mpa"], s),
            pct(c.parameters["fracture_energy_j_m2"], g),
        ];
        println!(
            "{}: own strength {:+.2} %, Gf {:+.2} %; own RMS {:.2} %, joint RMS {:.2} %, {} runs",
            c.label,
            own[0],
            own[1],
            c.rms_error_pct_of_peak,
            c.joint_rms_error_pct_of_peak,
            c.evaluations
        );
        // The issue asks for 5 %; the README states 1 %.
        assert!(own.iter().all(|e| e.abs() <= 1.0), "{}: {own:?}", c.label);
        assert!(c.converged, "{}", c.label);
        // The joint fit cannot meet one replicate better than that replicate's own fit.
        assert!(c.joint_rms_error_pct_of_peak >= c.rms_error_pct_of_peak - 1e-9);
    }
    // The truths' sample standard deviations: 0.1 MPa and 20 J/m².
    for (key, true_sd) in KEYS.iter().zip([0.1, 20.0]) {
        let s = rep.spread[*key];
        println!(
            "{key}: spread mean {:.4}, std dev {:.4} (truth {true_sd}), CV {:.2} %",
            s.mean, s.std_dev, s.cv_pct
        );
        assert!(
            // The issue asks for 30 %; the README states 15 %.
            (s.std_dev / true_sd - 1.0).abs() <= 0.15,
            "{key}: std dev {} against {true_sd}",
            s.std_dev
        );
    }
    assert!(rep.outliers.is_empty(), "{:?}", rep.outliers);
}

#[test]
fn a_fourth_specimen_from_another_strength_is_flagged_as_the_outlier() {
    let truths = [(2.8, 400.0), (2.9, 420.0), (3.0, 440.0), (4.0, 420.0)];
    let curves: Vec<MeasuredCurve> = truths
        .iter()
        .enumerate()
        .map(|(k, &(s, g))| twin(s, g, 21 + k as u64))
        .collect();
    let r = fit(&curves);
    let rep = r.replicates.as_ref().expect("a replicate report");
    for c in &rep.curves {
        println!(
            "{}: strength {:.3} MPa, Gf {:.1} J/m², outlier {} {:?}",
            c.label,
            c.parameters["strength_mpa"],
            c.parameters["fracture_energy_j_m2"],
            c.outlier,
            c.outlier_reasons
        );
    }
    assert_eq!(rep.outliers, vec![3], "{:?}", rep.curves);
    assert!(
        rep.curves[3].outlier_reasons[0].starts_with("strength_mpa"),
        "{:?}",
        rep.curves[3].outlier_reasons
    );
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("curve 4 is an outlier")),
        "{:?}",
        r.warnings
    );
}
