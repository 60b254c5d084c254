//! Per-phase parameters of the microfabric (issue 19): a heterogeneous twin's mastic and
//! interface strengths fitted from one DC(T) curve, and the identifiability report checked
//! against the recovery: each parameter's truth lies within three half-widths of its
//! profile-likelihood interval, and a parameter the profile determines to 5 % is recovered to
//! 5 % (a tight interval around a wrong value fails). This twin has two basins and the fit
//! lands in the one away from the truth: the test pins that it says so. Case 2 at R = 1.5 mm to CMOD 0.5 mm (2.5–4 s a run), so the suite stays in its budget.
//!
//! Print the figures with `cargo test --release -p fracfit-tests --test suite phases -- --nocapture`.

use std::sync::Arc;

use fracfit_calib::twin::{TwinOptions, twin_curve};
use fracfit_calib::{Param, SceneForward, SolverConfig, Space, calibrate};
use fracfit_tests::{case2_coarse, report_agrees_with_recovery};

#[test]
fn mastic_and_interface_strengths_of_a_two_basin_twin_are_reported_as_undetermined() {
    let truth = case2_coarse();
    let fit = Param::parse_list("mastic.strength,interface.strength").expect("phase names");
    let measured = twin_curve(
        &truth,
        &TwinOptions {
            relative_noise: 0.02,
            seed: 5,
            max_step_mm: 0.005,
        },
    )
    .expect("twin");
    let mut guess = truth.clone();
    fit[0].set(&mut guess, 2.31 * 1.2);
    fit[1].set(&mut guess, 2.11 * 0.85);
    let forward = SceneForward::new(&guess, measured.summary().final_cmod_mm);
    let space = Space::new(&guess, &fit, &Default::default()).expect("space");
    let r = calibrate(
        &forward,
        space,
        std::slice::from_ref(&measured),
        // One start: this twin's cost has two basins (mastic 2.69 MPa, where the fit lands,
        // and the truth's at Δχ² = 2.3); the profiles' far probes must find the second.
        SolverConfig::default(),
        Arc::new(|_| {}),
    )
    .expect("calibration runs");
    let truths = [
        ("mastic.strength_mpa", 2.31),
        ("interface.strength_mpa", 2.11),
    ];
    let id = r
        .identifiability
        .as_ref()
        .expect("an identifiability report");
    println!(
        "{} runs, {:.1} s; eigenvalues {:?}, relative std errors {:?}",
        r.evaluations, r.wall_s, id.eigenvalues, id.relative_std_error
    );
    println!("profile runs {:?}", id.profile.as_ref().map(|p| p.runs));
    for (key, t) in truths {
        println!(
            "{key}: {:.4} against {t} ({:+.2} %)",
            r.parameters[key].value,
            100.0 * (r.parameters[key].value / t - 1.0)
        );
    }
    for w in &r.warnings {
        println!("warning: {w}");
    }
    println!("converged {} ({})", r.converged, r.termination);
    for s in &r.starts {
        println!(
            "start from {:?}: cost {:.5e}, reached {:?}",
            s.from, s.best_cost, s.reached
        );
    }
    report_agrees_with_recovery(&r, &truths);
    // The branch is pinned: this twin's single start lands in the second basin (mastic
    // 2.69 MPa), so the report must say the data do not separate the two strengths; a fit
    // that reached the truth instead would be a change to look at, not a pass either way.
    assert!(
        !id.identifiable,
        "expected the second basin: {:?}",
        r.warnings
    );
    assert!(
        r.warnings
            .iter()
            .any(|w| w.starts_with("not identifiable") && w.contains("second basin")),
        "{:?}",
        r.warnings
    );
    let mastic = r.parameters["mastic.strength_mpa"].value;
    assert!((mastic / 2.69 - 1.0).abs() < 0.02, "mastic {mastic} MPa");
}
