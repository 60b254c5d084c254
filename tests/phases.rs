//! Per-phase parameters of the microfabric (issue 19): a heterogeneous twin's mastic and
//! interface strengths fitted from one DC(T) curve, and the identifiability report checked
//! against the recovery: each parameter's truth lies within three half-widths of its
//! profile-likelihood interval, and a parameter the profile determines to 5 % is recovered to
//! 5 % (a tight interval around a wrong value fails). Case 2 at R = 1.5 mm to CMOD 0.5 mm (2.5–4 s a run), so the suite stays in its budget.
//!
//! Print the figures with `cargo test --release -p fracfit-tests --test phases -- --nocapture`.

use std::sync::Arc;

use fracfit_calib::twin::{TwinOptions, twin_curve};
use fracfit_calib::{Param, SceneForward, SolverConfig, Space, calibrate};
use fracfit_tests::case2_coarse;

#[test]
fn mastic_and_interface_strengths_are_recovered_or_reported_as_undetermined() {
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
    // ln(fit / truth), projected on each eigen-direction.
    let error: Vec<(&str, f64)> = truths
        .iter()
        .map(|&(key, t)| (key, (r.parameters[key].value / t).ln()))
        .collect();
    let profile = id
        .profile
        .as_ref()
        .expect("every fit profiles its parameters");
    for (key, e) in &error {
        println!(
            "{key}: ln(fit/truth) {e:+.4}; profile ±{:?}, interval {:?}; sandwich ±{:?}",
            profile.relative_std_error[*key],
            profile.interval[*key],
            r.parameters[*key]
                .std_error
                .map(|s| s / r.parameters[*key].value)
        );
    }
    for s in &r.starts {
        println!(
            "start from {:?}: cost {:.5e}, reached {:?}",
            s.from, s.best_cost, s.reached
        );
    }
    if id.identifiable {
        // Reported as determined: each truth within 5 % and within three profile half-widths.
        for (key, e) in &error {
            let se = profile.relative_std_error[*key].expect("determined, so bounded");
            assert!(
                e.abs() <= 0.05,
                "{key} reported as determined but off by {e:.4}"
            );
            assert!(
                e.abs() <= 3.0 * se,
                "{key}: off by {e:.4}, beyond 3 × ±{se:.4}"
            );
        }
    } else {
        assert!(
            r.warnings.iter().any(|w| w.starts_with("not identifiable")
                && w.contains("mastic.strength_mpa")
                && w.contains("interface.strength_mpa")),
            "{:?}",
            r.warnings
        );
    }
}
