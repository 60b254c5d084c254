//! Mesh objectivity of both specimens and the SE(B) against a handbook compliance: a
//! calibrated strength must not depend on the particle radius the user picked.

use fracfit_specimen::Scene;
use fracfit_specimen::scene::SpecimenSpec;
use fracfit_specimen::simulate::{Summary, simulate};
use fracfit_tests::{example, guinea_slope_n_per_m};

fn summary(name: &str, set: &[String]) -> Summary {
    let scene = Scene::parse(&example(name), set).expect("valid scene");
    simulate(&scene, &mut |_| {})
        .expect("simulation runs")
        .summary
}

/// Peak force and CMOD at peak of `name` at each radius (to just past the peak).
fn sweep(name: &str, radii_mm: &[f64], max_cmod_mm: f64) -> Vec<(f64, f64, f64)> {
    radii_mm
        .iter()
        .map(|r| {
            let set = [
                format!("packing.radius_mm={r}"),
                format!("loading.max_cmod_mm={max_cmod_mm}"),
            ];
            let s = summary(name, &set);
            // `"auto"` picks the reduced level here; a silent fallback to the full level
            // would pass the curve checks, only slower, and hide a regression.
            assert_eq!(s.solver, "quasi-static reduced", "{name} R = {r} mm");
            println!(
                "{name} R = {r} mm: peak {:.1} N at CMOD {:.4} mm",
                s.peak_force_n, s.cmod_at_peak_mm
            );
            (*r, s.peak_force_n, s.cmod_at_peak_mm)
        })
        .collect()
}

/// (max − min) / mean.
fn spread(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let n = values.clone().count() as f64;
    let mean = values.clone().sum::<f64>() / n;
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    (hi - lo) / mean
}

fn assert_objective(name: &str, runs: &[(f64, f64, f64)]) {
    let peak = spread(runs.iter().map(|r| r.1));
    let cmod = spread(runs.iter().map(|r| r.2));
    assert!(
        peak <= 0.03,
        "{name}: peak spread {:.2} % over {runs:?}",
        100.0 * peak
    );
    assert!(
        cmod <= 0.05,
        "{name}: CMOD-at-peak spread {:.2} % over {runs:?}",
        100.0 * cmod
    );
}

/// The SE(B) peak jumped by up to ±10 % between neighbouring radii (1533 N at R = 0.75 mm,
/// 1875 N at 0.5 mm): the rollers and nose were glued to a whole layer of particles, their
/// reactions tilted along the line of centres, and the notch tip and top face fell up to R
/// off their places. README: within 3 % (measured 1.0 %) from R = 1.0 to 0.4 mm.
#[test]
fn regression_seb_peak_jumped_with_the_radius() {
    let runs = sweep(
        "seb_gregoire2013.json",
        &[1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.4],
        0.1,
    );
    assert_objective("SE(B)", &runs);
}

/// README: the DC(T) peak within 3 % (measured 1.0 %) from R = 1.0 to 0.4 mm.
#[test]
fn dct_peak_does_not_depend_on_the_radius() {
    let runs = sweep(
        "dct_homogeneous.json",
        &[1.0, 0.9, 0.8, 0.6, 0.5, 0.4],
        0.35,
    );
    assert_objective("DC(T)", &runs);
}

#[test]
fn guinea_reduces_to_tadas_v1_at_a_span_of_four_depths() {
    // Tada: V₁(0.5) = 0.76 − 1.14 + 0.9675 − 0.255 + 2.64 = 2.9725.
    let slope = guinea_slope_n_per_m(1.0, (1.0, 1.0, 4.0, 0.5));
    assert!((1.0 / (6.0 * 4.0 * 0.5 * slope) - 2.9725).abs() < 1e-12);
}

/// README: the SE(B)'s elastic F–CMOD slope within 3 % of the handbook at R = 0.3 mm
/// (measured 2.4 % below).
#[test]
fn seb_elastic_compliance_matches_the_handbook() {
    let set = [
        "packing.radius_mm=0.3".to_string(),
        "loading.max_cmod_mm=0.004".to_string(),
    ];
    let scene = Scene::parse(&example("seb_gregoire2013.json"), &set).expect("scene");
    let SpecimenSpec::Seb(g) = &scene.specimen else {
        panic!("the example is an SE(B)")
    };
    let mm = |v: f64| 1e-3 * v;
    // Plane stress: E′ = E.
    let handbook = guinea_slope_n_per_m(
        1e9 * scene.material.youngs_modulus_gpa,
        (
            mm(g.thickness_mm),
            mm(g.depth_mm),
            mm(g.span_mm),
            mm(g.notch_depth_mm),
        ),
    );
    let s = simulate(&scene, &mut |_| {}).expect("runs").summary;
    // The first step is elastic: no bond has reached its strength.
    let [cmod_mm, force_n] = s.curve[1];
    let slope = force_n / (1e-3 * cmod_mm);
    let error = slope / handbook - 1.0;
    println!(
        "SE(B) R = 0.3 mm: slope {:.1} kN/mm, handbook {:.1} kN/mm ({:+.2} %)",
        1e-6 * slope,
        1e-6 * handbook,
        100.0 * error
    );
    assert!(error.abs() <= 0.03, "{:.2} %", 100.0 * error);
}

/// With frictionless rollers and a frictionless nose the SE(B) is free to slide along its
/// length: at R = 0.5 mm it returned a curve of zero force and no error.
#[test]
fn regression_frictionless_seb_returned_a_zero_curve() {
    for r in ["1.0", "0.5", "0.35"] {
        let set = [
            format!("packing.radius_mm={r}"),
            "material.friction=0".to_string(),
        ];
        let err = Scene::parse(&example("seb_gregoire2013.json"), &set)
            .and_then(|s| s.validate().map(|_| s))
            .expect_err("a frictionless SE(B) must be refused");
        assert_eq!(err.field_name(), "material.friction", "R = {r}: {err}");
        assert!(err.to_string().contains("rigid-body mode"), "{err}");
    }
}
