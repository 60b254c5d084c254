//! The lazy reduced level against the full quasi-static level (issue 16): elements join the
//! iterated set as they load, so it must give the full level's curve, failures and energy on
//! a scene whose crack path is not known in advance, and say so when it cannot.

use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{Simulation, curve_difference_pct, simulate};
use fracfit_tests::example;

fn run(
    name: &str,
    level: &str,
    set: &[&str],
) -> Result<Simulation, fracfit_specimen::simulate::SimulateError> {
    let mut all: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    all.push(format!("solver.level={level}"));
    let scene = Scene::parse(&example(name), &all).expect("scene");
    simulate(&scene, &mut |_| {})
}

/// Failed bonds as their midpoints, rounded to 1 µm (the two levels number elements alike,
/// but positions say what the crack is).
fn failed(sim: &Simulation) -> std::collections::BTreeSet<(i64, i64)> {
    sim.crack_events
        .iter()
        .map(|e| ((e.x_mm * 1e3).round() as i64, (e.y_mm * 1e3).round() as i64))
        .collect()
}

#[test]
fn lazy_matches_full_on_heterogeneous_case2_with_the_same_failed_bonds() {
    let set = ["packing.radius_mm=1.5", "loading.max_cmod_mm=0.8"];
    let full = run("dct_heterogeneous_case2.json", "full", &set).expect("full");
    let lazy = run("dct_heterogeneous_case2.json", "lazy", &set).expect("lazy");
    let (f, l) = (&full.summary, &lazy.summary);
    assert_eq!(l.solver, "quasi-static lazy");
    let (rms, worst) = curve_difference_pct(&f.curve, &l.curve);
    let peak = (l.peak_force_n / f.peak_force_n - 1.0).abs() * 100.0;
    let (a, b) = (failed(&full), failed(&lazy));
    let iou = a.intersection(&b).count() as f64 / a.union(&b).count().max(1) as f64;
    let outside = l
        .max_utilisation_outside
        .expect("the lazy level reports it");
    let report = l.lazy.expect("lazy report");
    println!(
        "case 2, R = 1.5 mm: RMS {rms:.4} %, worst {worst:.4} % of peak, peak {peak:.4} %; \
         failed {} / {}, IoU {iou:.3}; worst outside {outside:.3}; {report:?}; full {:.1} s, lazy {:.1} s",
        a.len(),
        b.len(),
        f.wall_s,
        l.wall_s
    );
    assert!(a.len() >= 10, "too few failures to compare: {}", a.len());
    assert!(rms <= 0.1, "curves differ by {rms} % RMS of peak");
    assert!(peak <= 0.1, "peaks differ by {peak} %");
    assert!(iou >= 0.95, "failed bonds overlap by {iou}");
    assert!(outside < 0.95, "an element outside reached {outside}");
    assert!(l.energy_balance_error <= 0.01);
    assert!(report.iterated_elements < l.cohesive_bonds / 2);
}

#[test]
fn lazy_redoes_a_step_when_an_element_outside_passes_the_activation_threshold() {
    // With watch = activation no element joins ahead of time: every one that loads makes its
    // step be redone, and the result must not change.
    let set = [
        "packing.radius_mm=1.5",
        "fracture_region=everywhere",
        "loading.max_cmod_mm=0.12",
        "solver.max_step_mm=0.005",
    ];
    let mut eager = set.to_vec();
    eager.extend([
        "solver.lazy_watch_of_strength=0.9",
        "solver.lazy_activation_of_strength=0.9",
    ]);
    let full = run("dct_homogeneous.json", "full", &set)
        .expect("full")
        .summary;
    let lazy = run("dct_homogeneous.json", "lazy", &eager)
        .expect("lazy")
        .summary;
    let report = lazy.lazy.expect("lazy report");
    let (rms, _) = curve_difference_pct(&full.curve, &lazy.curve);
    println!("redo: {report:?}, RMS {rms:.4} %");
    assert!(report.redone_steps > 0, "no step was redone");
    assert!(lazy.max_utilisation_outside.is_some_and(|u| u < 0.9));
    assert!(rms <= 0.1, "curves differ by {rms} % RMS of peak");
}

#[test]
fn a_lazy_set_past_its_limit_is_an_error_naming_the_field() {
    let err = run(
        "dct_homogeneous.json",
        "lazy",
        &[
            "packing.radius_mm=1.5",
            "fracture_region=everywhere",
            "solver.lazy_max_variables=40",
        ],
    )
    .expect_err("the set must outgrow 40 variables");
    assert!(
        matches!(
            err,
            fracfit_specimen::simulate::SimulateError::Solver(
                fracfit_dem::DemError::ActiveSetLimit { limit: 40, .. }
            )
        ),
        "{err}"
    );
    assert!(err.to_string().contains("lazy_max_variables"), "{err}");
}

#[test]
fn bad_lazy_thresholds_name_their_field() {
    for (set, field) in [
        (
            "solver.lazy_watch_of_strength=1.2",
            "solver.lazy_watch_of_strength",
        ),
        (
            "solver.lazy_activation_of_strength=0",
            "solver.lazy_activation_of_strength",
        ),
        (
            "solver.lazy_watch_of_strength=0.9",
            "solver.lazy_watch_of_strength",
        ),
    ] {
        let mut all = vec![set.to_string()];
        if field == "solver.lazy_watch_of_strength" && set.ends_with("0.9") {
            all.push("solver.lazy_activation_of_strength=0.8".into());
        }
        let err = Scene::parse(&example("dct_homogeneous.json"), &all).expect_err(set);
        assert_eq!(err.field_name(), field, "{set}: {err}");
    }
}
