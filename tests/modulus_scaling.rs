//! E without recondensing (issue 37): every elastic stiffness of a homogeneous elastic scene
//! is proportional to E at fixed ν, so the condensed operator at E is the one at E₀ rescaled.
//! Checked against a fresh condensation, entry by entry.

use fracfit_dem::reduced::{Condensed, condense};
use fracfit_specimen::simulate::build;
use fracfit_tests::example_scene;

fn condensed(set: &[&str]) -> Condensed {
    let scene = example_scene("dct_homogeneous.json", set);
    let model = build(&scene).expect("model");
    condense(&model.problem()).expect("condensed")
}

/// Largest |a − b| over the largest |b| (–).
fn relative(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// `tolerance`: the round-off of two K0 factorisations, which grows with their size.
fn compare(radius: &str, tolerance: f64) {
    let r = format!("packing.radius_mm={radius}");
    let base = condensed(&[&r, "material.youngs_modulus_gpa=14.2"]);
    let fresh = condensed(&[&r, "material.youngs_modulus_gpa=20.0"]);
    let model = build(&example_scene(
        "dct_homogeneous.json",
        &[&r, "material.youngs_modulus_gpa=20.0"],
    ))
    .expect("model");
    let scaled = base.scaled(20.0 / 14.2, &model.elements);
    // An elastic element's force is exactly d0·δ, as at a fresh condensation.
    assert_eq!(
        scaled.operator.d0, fresh.operator.d0,
        "R = {radius} mm: d0 bit for bit"
    );
    let (s, f) = (&scaled.operator, &fresh.operator);
    assert_eq!(s.size, f.size);
    let a: Vec<f64> = (0..s.size).flat_map(|j| s.column(j).to_vec()).collect();
    let b: Vec<f64> = (0..f.size).flat_map(|j| f.column(j).to_vec()).collect();
    let errors = [
        ("A", relative(&a, &b)),
        ("alpha", relative(&s.alpha, &f.alpha)),
        ("gamma", relative(&s.gamma, &f.gamma)),
        ("d0", relative(&s.d0, &f.d0)),
        ("c0", relative(&[s.c0], &[f.c0])),
        ("beta0", relative(&[s.beta0], &[f.beta0])),
    ];
    println!("R = {radius} mm: {errors:?}");
    for (name, e) in errors {
        assert!(e <= tolerance, "R = {radius} mm: {name} differs by {e:e}");
    }
}

#[test]
fn the_operator_rescaled_for_another_modulus_is_a_fresh_condensation() {
    compare("1.0", 1e-12);
}

#[test]
fn the_operator_rescaled_at_the_seed_scale_is_a_fresh_condensation() {
    // α, γ, c0 and β0 differ by 3–5·10⁻¹² here: the factorisation's round-off at 38,000
    // particles, not a model difference (which would show at 10⁻⁶ and above).
    compare("0.35", 1e-11);
}

/// A calibration's forward model at the seed's scale, run at the scene's E and then at
/// others: every run stays on the reduced level and the model condenses once.
#[test]
fn regression_a_seed_scale_fit_with_e_free_fell_back_to_the_full_level() {
    use fracfit_calib::curve::{MeasuredCurve, ReadOptions};
    use fracfit_calib::params::{Param, Space};
    use fracfit_calib::{Forward, SceneForward};
    let record = fracfit_tests::example("dct_synthetic_lab.tsv");
    let curve = MeasuredCurve::read(&record, &ReadOptions::default()).expect("record");
    for law in ["linear", "exponential"] {
        let softening = format!("material.softening=\"{law}\"");
        let scene = example_scene("dct_homogeneous.json", &[&softening]);
        let forward = SceneForward::for_curves(&scene, std::slice::from_ref(&curve));
        let space = Space::new(
            &scene,
            &[Param::Strength, Param::YoungsModulus],
            &Default::default(),
        )
        .expect("space");
        // Before: linear at 20 GPa and exponential at 16 GPa stalled at their first step,
        // and the full level they fell back to took 85 s a run.
        for (strength, e) in [(3.3, 14.2), (3.3, 16.0), (3.3, 20.0)] {
            forward
                .curve(&space, &space.unbounded(&[strength, e]))
                .unwrap_or_else(|why| panic!("{law} at {e} GPa: {why}"));
            let info = forward.last_run().expect("a run");
            assert_eq!(info.solver, "quasi-static reduced", "{law} at {e} GPa");
            assert_eq!(info.condensations, 1, "{law} at {e} GPa: condensed again");
        }
        let info = forward.last_run().expect("a run");
        assert_eq!(info.rescaled, 2, "{law}");
        let reduced = info.runs_by_level.get("quasi-static reduced").copied();
        assert_eq!(reduced, Some(3), "{law}: {:?}", info.runs_by_level);
        assert_eq!(
            info.runs_by_level.len(),
            1,
            "{law}: {:?}",
            info.runs_by_level
        );
    }
}
