//! Calibrating with a viscoelastic bulk (issue 23, "reports and calibration"): DC(T)
//! replicates at two temperatures share one Prony set through its shift, and a joint fit
//! of strength, fracture energy and a scale on the relaxation times recovers all three;
//! `relaxation_time_scale` is refused on an elastic scene, naming the field.
//!
//! Print the figures with
//! `cargo test --release -p fracfit-tests --test suite viscoelastic_calibration -- --nocapture`.

use std::sync::Arc;

use fracfit_calib::curve::MeasuredCurve;
use fracfit_calib::joint::Joint;
use fracfit_calib::twin::{TwinOptions, twin_curve};
use fracfit_calib::{CalibError, Param, SolverConfig, Space, calibrate};
use fracfit_specimen::Scene;
use fracfit_tests::example_scene;

/// The truth: the bundled series with its relaxation times doubled, and a mixture off the
/// scene's guesses (3.56 MPa, 344 J/m², scale 1).
const STRENGTH_MPA: f64 = 3.1;
const GF_J_M2: f64 = 400.0;
const TIME_SCALE: f64 = 2.0;

/// The bundled viscoelastic DC(T) at `temperature_c`, coarse enough for a fit in the suite.
fn dct_at(temperature_c: f64) -> Scene {
    example_scene(
        "dct_viscoelastic.json",
        &[
            "packing.radius_mm=1.5",
            &format!("loading.temperature_c={temperature_c}"),
        ],
    )
}

/// A "measured" curve of `scene` at the truth: 2 % noise on each force.
fn twin(scene: &Scene, seed: u64) -> MeasuredCurve {
    let mut truth = scene.clone();
    truth.material.strength_mpa = STRENGTH_MPA;
    truth.material.fracture_energy_j_m2 = GF_J_M2;
    if let Some(v) = truth.material.viscoelastic.as_mut() {
        v.relaxation_time_scale = TIME_SCALE;
    }
    let options = TwinOptions {
        relative_noise: 0.02,
        seed,
        max_step_mm: 0.005,
    };
    twin_curve(&truth, &options).expect("twin curve")
}

fn pct(value: f64, truth: f64) -> f64 {
    100.0 * (value / truth - 1.0)
}

fn peak_n(curve: &MeasuredCurve) -> f64 {
    curve.force_n.iter().copied().fold(0.0, f64::max)
}

#[test]
fn replicates_at_two_temperatures_recover_strength_gf_and_the_relaxation_time_scale() {
    let scenes = [
        ("-10 °C".to_string(), dct_at(-10.0)),
        ("-20 °C".to_string(), dct_at(-20.0)),
    ];
    let curves = [twin(&scenes[0].1, 51), twin(&scenes[1].1, 52)];
    // The colder specimen is stiffer: the two curves carry the shift.
    println!(
        "peaks: {:.0} N at -10 °C, {:.0} N at -20 °C",
        peak_n(&curves[0]),
        peak_n(&curves[1])
    );
    let params = [
        Param::Strength,
        Param::FractureEnergy,
        Param::RelaxationTimeScale,
    ];
    let space = Space::new(&scenes[0].1, &params, &Default::default()).expect("space");
    let joint = Joint::new(&scenes, &[0, 1], 1, &curves, &space).expect("joint model");
    let r = calibrate(
        &joint,
        space,
        &curves,
        SolverConfig::default(),
        Arc::new(|_| {}),
    )
    .expect("calibration runs");
    let errors = [
        pct(r.parameters["strength_mpa"].value, STRENGTH_MPA),
        pct(r.parameters["fracture_energy_j_m2"].value, GF_J_M2),
        pct(r.parameters["relaxation_time_scale"].value, TIME_SCALE),
    ];
    println!(
        "joint fit at two temperatures: {} runs, {:.1} s; errors {errors:+.2?} % \
         (strength, Gf, time scale); warnings {:?}",
        r.evaluations, r.wall_s, r.warnings
    );
    assert!(r.converged, "{}", r.termination);
    // σt and Gf within 2 %, as the elastic joint fit; the time scale within 5 %: the
    // curves see it only through the modulus at the test's times, which it moves slowly.
    assert!(
        errors[0].abs() <= 2.0 && errors[1].abs() <= 2.0,
        "{errors:?}"
    );
    assert!(errors[2].abs() <= 5.0, "{errors:?}");
    let specimens = r.specimens.as_ref().expect("a report per scene");
    for s in specimens {
        println!("{}: RMS {:.2} % of peak", s.scene, s.rms_error_pct_of_peak);
        assert!(s.rms_error_pct_of_peak < 2.0, "{}", s.rms_error_pct_of_peak);
    }
}

#[test]
fn the_relaxation_time_scale_is_refused_on_an_elastic_scene_naming_the_field() {
    let elastic = example_scene("dct_homogeneous.json", &[]);
    let e = Space::new(&elastic, &[Param::RelaxationTimeScale], &Default::default())
        .expect_err("an elastic scene has no relaxation times");
    let CalibError::Field { field, reason } = &e else {
        panic!("{e:?}");
    };
    assert_eq!(field, "fit");
    assert!(reason.contains("material.viscoelastic"), "{reason}");
}

#[test]
fn a_non_positive_relaxation_time_scale_is_refused_naming_the_field() {
    for value in ["0", "-2", "nan"] {
        let text = fracfit_tests::example("dct_viscoelastic.json");
        let set = [format!(
            "material.viscoelastic.relaxation_time_scale={value}"
        )];
        let e = Scene::parse(&text, &set).expect_err(value).to_string();
        assert!(
            e.contains("material.viscoelastic.relaxation_time_scale"),
            "{value}: {e}"
        );
    }
}

#[test]
fn the_scale_multiplies_every_relaxation_time() {
    let mut scene = dct_at(-10.0);
    let base = scene.bulk().expect("bulk").expect("viscoelastic");
    assert_eq!(Param::RelaxationTimeScale.get(&scene), 1.0);
    Param::RelaxationTimeScale.set(&mut scene, 3.0);
    assert_eq!(Param::RelaxationTimeScale.get(&scene), 3.0);
    let scaled = scene.bulk().expect("bulk").expect("viscoelastic");
    for (a, b) in base.groups[0]
        .prony
        .terms
        .iter()
        .zip(&scaled.groups[0].prony.terms)
    {
        assert!(
            (b.tau_s / a.tau_s - 3.0).abs() < 1e-12,
            "{} {}",
            a.tau_s,
            b.tau_s
        );
        assert_eq!(a.modulus_pa, b.modulus_pa);
    }
}
