//! Specimens of one material (issue 19, "joint specimens"): a DC(T) twin and an SE(B) twin
//! made from one strength and fracture energy, fitted together with those two parameters
//! shared, each curve against its own scene; and the bad inputs of a joint fit.
//!
//! Print the figures with `cargo test --release -p fracfit-tests --test suite joint -- --nocapture`.

use std::sync::Arc;

use fracfit_calib::curve::MeasuredCurve;
use fracfit_calib::joint::Joint;
use fracfit_calib::{CalibError, Calibration, Param, SceneForward, SolverConfig, Space, calibrate};
use fracfit_specimen::Scene;
use fracfit_tests::{example_scene, noisy_twin};

/// The truth: one asphalt mixture.
const STRENGTH_MPA: f64 = 2.9;
const GF_J_M2: f64 = 420.0;

/// The DC(T) at R = 1.0 mm with the bundled values (3.56 MPa, 344 J/m²) as the guess.
fn dct() -> Scene {
    example_scene("dct_homogeneous.json", &["packing.radius_mm=1.0"])
}

/// The bundled SE(B) beam of the DC(T)'s mixture (Grégoire et al.'s geometry) at R = 1.0 mm.
fn seb() -> Scene {
    example_scene("seb_asphalt.json", &["packing.radius_mm=1.0"])
}

fn twin(scene: &Scene, seed: u64) -> MeasuredCurve {
    noisy_twin(scene, STRENGTH_MPA, GF_J_M2, seed)
}

fn space(scene: &Scene) -> Space {
    Space::new(
        scene,
        &[Param::Strength, Param::FractureEnergy],
        &Default::default(),
    )
    .expect("space")
}

/// The fit of curve k against scene k, all of `space` at once.
fn joint_fit(scenes: &[(String, Scene)], curves: &[MeasuredCurve], space: Space) -> Calibration {
    let order: Vec<usize> = (0..curves.len()).collect();
    let joint = Joint::new(scenes, &order, 1, curves, &space).expect("joint model");
    calibrate(
        &joint,
        space,
        curves,
        SolverConfig::default(),
        Arc::new(|_| {}),
    )
    .expect("calibration runs")
}

/// A fit's values against their truths (`errors`, %), runs, time, warnings and profile
/// intervals, for the note.
fn print_fit(label: &str, r: &Calibration, errors: &[f64]) {
    println!(
        "{label}: {} runs, {:.1} s; errors {errors:+.2?} %; warnings {:?}",
        r.evaluations, r.wall_s, r.warnings
    );
    let intervals = r.identifiability.as_ref().and_then(|i| i.profile.as_ref());
    for (key, p) in &r.parameters {
        let interval = intervals.and_then(|i| i.interval.get(key).copied().flatten());
        println!("  {key}: {:.4}, profile interval {interval:?}", p.value);
    }
}

fn pct(value: f64, truth: f64) -> f64 {
    100.0 * (value / truth - 1.0)
}

#[test]
fn the_bundled_beam_is_the_dcts_mixture() {
    let (d, s) = (dct(), seb());
    assert_eq!(s.material, d.material);
    assert_eq!(s.plane, d.plane);
}

#[test]
fn a_dct_and_an_seb_of_one_material_recover_the_shared_strength_and_gf() {
    let scenes = [("dct".to_string(), dct()), ("seb".to_string(), seb())];
    let curves = [twin(&scenes[0].1, 31), twin(&scenes[1].1, 32)];
    let space = space(&scenes[0].1);
    let r = joint_fit(&scenes, &curves, space);
    let errors = [
        pct(r.parameters["strength_mpa"].value, STRENGTH_MPA),
        pct(r.parameters["fracture_energy_j_m2"].value, GF_J_M2),
    ];
    print_fit("joint DC(T) + SE(B)", &r, &errors);
    assert!(errors.iter().all(|e| e.abs() <= 2.0), "{errors:?}");
    assert!(r.converged, "{}", r.termination);
    assert!(r.replicates.is_none(), "two scenes are not replicates");
    let specimens = r.specimens.as_ref().expect("a report per scene");
    assert_eq!(specimens.len(), 2);
    for (s, (name, _)) in specimens.iter().zip(&scenes) {
        println!(
            "{}: RMS {:.2} % of peak, peak {:+.2} %, {} fitted points",
            s.scene,
            s.rms_error_pct_of_peak,
            s.peak_force_error_pct,
            s.curve_fit.len()
        );
        assert_eq!(&s.scene, name);
        // 2 % noise on each point: the RMS of a right fit is about 2 % of the force there.
        // (The peak error is not checked: the largest of many noisy points near the peak
        // lies some 2σ above the true peak, so a right fit reads 3–4 % low there.)
        assert!(s.rms_error_pct_of_peak < 2.0, "{}", s.rms_error_pct_of_peak);
    }
    assert_eq!(specimens[0].curves, [0]);
    assert_eq!(specimens[1].curves, [1]);
    // Each scene ran its own specimen: the SE(B)'s peak is well below the DC(T)'s.
    let peak = |c: &[[f64; 2]]| c.iter().map(|p| p[1]).fold(0.0, f64::max);
    assert!(peak(&specimens[1].curve_fit) < 0.6 * peak(&specimens[0].curve_fit));
    assert_eq!(r.curve_fit, specimens[0].curve_fit);
}

#[test]
fn the_joint_information_is_at_least_either_specimens_alone() {
    // Fisher information adds over independent specimens: the joint fit's smallest
    // eigenvalue cannot be below either specimen's alone (same parameters, same scaling).
    let scenes = [("dct".to_string(), dct()), ("seb".to_string(), seb())];
    let curves = [twin(&scenes[0].1, 41), twin(&scenes[1].1, 42)];
    let smallest = |r: &fracfit_calib::Calibration| {
        let id = r.identifiability.as_ref().expect("identifiability");
        id.eigenvalues.iter().copied().fold(f64::INFINITY, f64::min)
    };
    let joint = joint_fit(&scenes, &curves, space(&scenes[0].1));
    for (k, (name, scene)) in scenes.iter().enumerate() {
        let own = std::slice::from_ref(&curves[k]);
        let forward = SceneForward::for_curves(scene, own);
        let alone = calibrate(
            &forward,
            space(scene),
            own,
            SolverConfig::default(),
            Arc::new(|_| {}),
        )
        .expect("fit alone");
        println!(
            "{name} alone: smallest eigenvalue {:.4e}; joint {:.4e}",
            smallest(&alone),
            smallest(&joint)
        );
        assert!(smallest(&joint) >= 0.9 * smallest(&alone));
    }
}

#[test]
fn two_temperatures_share_gf_and_each_fits_its_own_strength() {
    // Warm: the bundled modulus, 2.6 MPa; cold: stiffer and stronger, 3.4 MPa; Gf 420 J/m²
    // at both. Strength is free per scene, Gf shared.
    let warm = dct();
    let mut cold = dct();
    cold.material.youngs_modulus_gpa = 20.0;
    let curves = [
        noisy_twin(&warm, 2.6, GF_J_M2, 61),
        noisy_twin(&cold, 3.4, GF_J_M2, 62),
    ];
    let space = space(&warm)
        .per_scene(&[Param::Strength], &[&warm, &cold], &Default::default())
        .expect("per-scene space");
    let scenes = [("warm".to_string(), warm), ("cold".to_string(), cold)];
    let r = joint_fit(&scenes, &curves, space);
    let errors = [
        pct(r.parameters["strength_mpa@0"].value, 2.6),
        pct(r.parameters["strength_mpa@1"].value, 3.4),
        pct(r.parameters["fracture_energy_j_m2"].value, GF_J_M2),
    ];
    print_fit("two temperatures", &r, &errors);
    assert!(errors.iter().all(|e| e.abs() <= 2.0), "{errors:?}");
    assert!(r.converged, "{}", r.termination);
    assert_eq!(r.parameters.len(), 3);
}

fn refused(result: Result<Joint, CalibError>) -> String {
    match result {
        Ok(_) => panic!("a bad joint request was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_joint_requests_name_the_field() {
    let scenes = [("dct".to_string(), dct()), ("seb".to_string(), seb())];
    let curve = twin(&scenes[0].1, 51);
    let curves = [curve.clone(), curve.clone()];
    let space = space(&scenes[0].1);
    // A scene without a curve.
    let why = refused(Joint::new(&scenes, &[0, 0], 1, &curves, &space));
    assert!(
        why.starts_with("scene[1]: seb has no measured curve"),
        "{why}"
    );
    // A curve naming a scene that is not there.
    let why = refused(Joint::new(&scenes, &[0, 2], 1, &curves, &space));
    assert!(why.starts_with("data[1]: names scene 2 of 2"), "{why}");
    // More curves than scene assignments.
    let why = refused(Joint::new(&scenes, &[0], 1, &curves, &space));
    assert!(
        why.starts_with("data: 2 curves but 1 scene assignments"),
        "{why}"
    );
    // A phase's value where the second scene is homogeneous.
    let case2 = example_scene("dct_heterogeneous_case2.json", &["packing.radius_mm=1.0"]);
    let phase = Space::new(
        &case2,
        &Param::parse_list("mastic.strength").expect("names"),
        &Default::default(),
    )
    .expect("space");
    let mixed = [("case2".to_string(), case2), scenes[1].clone()];
    let why = refused(Joint::new(&mixed, &[0, 1], 1, &curves, &phase));
    assert!(why.starts_with("scene[1]: "), "{why}");
    assert!(why.contains("needs a heterogeneous scene"), "{why}");
    // Realisations of a scene that has no generated microstructure.
    let why = refused(Joint::new(&scenes, &[0, 1], 2, &curves, &space));
    assert!(why.starts_with("realisations: "), "{why}");
}
