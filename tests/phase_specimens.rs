//! Per-phase strengths from two tests (issue 19, microfabric): the mastic and interface
//! strengths of case 2 fitted from its DC(T) curve and, beside it, the curve of a beam
//! (SE(B), Grégoire et al.'s geometry) of the same microfabric. The beam loads the
//! microfabric in flexure: a stress gradient across the ligament and a crack that starts at
//! the notch of a 25 mm ligament, so it meets another mix of mastic and interface bonds
//! than the DC(T)'s. The information adds up over the two tests; the test measures by how
//! much the smallest eigenvalue grows, and checks the joint fit's report against its recovery
//! as `tests/phases.rs` does for the DC(T) alone. (The joint fit used to land in the second
//! basin at mastic 2.61 MPa and say so; since the forward runs go on to the record's last
//! CMOD it finds the other basin from the profile and lands near the truth.)
//!
//! Print the figures with `cargo test --release -p fracfit-tests --test suite phase_specimens -- --nocapture`.

use std::sync::{Arc, Mutex};

use fracfit_calib::joint::Joint;
use fracfit_calib::objective::{Log, Objective};
use fracfit_calib::residuals::Targets;
use fracfit_calib::twin::{TwinOptions, twin_curve};
use fracfit_calib::uncertainty::identifiability;
use fracfit_calib::{Control, MeasuredCurve, Param, SceneForward, SolverConfig, Space, calibrate};
use fracfit_specimen::Scene;
use fracfit_tests::{case2_coarse, example_scene, report_agrees_with_recovery};

/// A beam of case 2's microfabric (its phases, plane and fracture region) at R = 1.2 mm
/// (ten particles across the 25 mm ligament), to CMOD 0.3 mm.
fn beam(case2: &Scene) -> Scene {
    let mut s = example_scene(
        "seb_asphalt.json",
        &[
            "packing.radius_mm=1.2",
            "loading.max_cmod_mm=0.3",
            "solver.tolerance_of_strength=1e-3",
        ],
    );
    s.material = case2.material.clone();
    s.plane = case2.plane;
    s.fracture_region = case2.fracture_region;
    s.microstructure = case2.microstructure.clone();
    s
}

fn twin(scene: &Scene, seed: u64) -> MeasuredCurve {
    twin_curve(
        scene,
        &TwinOptions {
            relative_noise: 0.02,
            seed,
            max_step_mm: 0.005,
        },
    )
    .expect("twin")
}

/// The information's eigenvalues (largest first) of `forward` against `curves` at `u`.
fn eigenvalues(
    forward: &dyn fracfit_calib::Forward,
    space: &Space,
    curves: &[MeasuredCurve],
    u: &[f64],
) -> Vec<f64> {
    let scenes: Vec<usize> = (0..curves.len()).map(|k| forward.scene_of(k)).collect();
    let targets = Targets::of_scenes(curves, &scenes, SolverConfig::default().residuals);
    let log = Arc::new(Mutex::new(Log::default()));
    let objective = Objective::new(
        forward,
        space,
        &targets,
        Control::new(usize::MAX, None),
        log,
    );
    let r = objective.residual_vector(u).expect("residuals");
    let jac = objective.jacobian(u, &r, 1e-2).expect("Jacobian");
    let keys: Vec<&str> = space.specs.iter().map(|s| s.param.key()).collect();
    identifiability(&jac, &r, &space.derivative(u), &space.values(u), &keys)
        .expect("information")
        .eigenvalues
}

#[test]
fn a_beam_beside_the_dct_adds_information_on_the_phase_strengths() {
    let dct = case2_coarse();
    let seb = beam(&dct);
    let curves = [twin(&dct, 5), twin(&seb, 6)];
    let fit = Param::parse_list("mastic.strength,interface.strength").expect("phase names");
    let guess = |truth: &Scene| {
        let mut g = truth.clone();
        fit[0].set(&mut g, 2.31 * 1.2);
        fit[1].set(&mut g, 2.11 * 0.85);
        g
    };
    let scenes = [
        ("dct".to_string(), guess(&dct)),
        ("seb".to_string(), guess(&seb)),
    ];
    let space = Space::new(&scenes[0].1, &fit, &Default::default()).expect("space");
    let joint = Joint::new(&scenes, &[0, 1], 1, &curves, &space).expect("joint model");
    let r = calibrate(
        &joint,
        space.clone(),
        &curves,
        SolverConfig::default(),
        Arc::new(|_| {}),
    )
    .expect("joint fit");
    let values: Vec<f64> = space
        .specs
        .iter()
        .map(|s| r.parameters[s.param.key()].value)
        .collect();
    let u = space.unbounded(&values);
    // The same point, each test alone and both.
    let alone: Vec<Vec<f64>> = scenes
        .iter()
        .zip(&curves)
        .map(|((_, scene), curve)| {
            let own = std::slice::from_ref(curve);
            eigenvalues(&SceneForward::for_curves(scene, own), &space, own, &u)
        })
        .collect();
    let both = eigenvalues(&joint, &space, &curves, &u);
    println!(
        "joint fit: {} runs, {:.1} s; mastic {:.4} MPa (truth 2.31), interface {:.4} MPa \
         (truth 2.11)",
        r.evaluations, r.wall_s, values[0], values[1]
    );
    println!(
        "eigenvalues: DC(T) alone {:?}, beam alone {:?}, both {both:?}",
        alone[0], alone[1]
    );
    for w in &r.warnings {
        println!("warning: {w}");
    }
    // Information adds over independent tests, so with the beam the smallest eigenvalue
    // cannot fall; it grows by more than the beam's own smallest only where the beam
    // determines another combination than the DC(T). How much it grows depends on where it
    // is measured: 3.1× at the second basin (mastic 2.61 MPa) where the joint fit landed
    // until the forward runs went on to the record's last CMOD (issue 37's only change that
    // touches this fit: the runs used to stop at 0.1 kN), 1.32× at the point
    // near the truth where it lands since (2.285 / 2.117 MPa). At least 1.25× is asked for.
    let smallest = |e: &[f64]| e.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        smallest(&both) >= 1.25 * smallest(&alone[0]),
        "both {both:?}, DC(T) alone {:?}",
        alone[0]
    );
    assert!(smallest(&both) > smallest(&alone[0]) + smallest(&alone[1]));
    // The report and the recovery agree, as for the DC(T) alone.
    report_agrees_with_recovery(
        &r,
        &[
            ("mastic.strength_mpa", 2.31),
            ("interface.strength_mpa", 2.11),
        ],
    );
}
