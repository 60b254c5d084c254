//! DC(T) and SE(B) forward runs (issue 3 acceptance): energy, mesh objectivity, energy
//! balance, hard cases, pins that let the arms rotate, and bad scenes.

use fracfit_dem::constraints::Component;
use fracfit_dem::element::ElementLaw;
use fracfit_dem::quasi_static;
use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{Simulation, build, settings, simulate};
use fracfit_tests::example;

fn run(name: &str, set: &[&str]) -> Simulation {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let scene = Scene::parse(&example(name), &set).expect("valid scene");
    simulate(&scene, &mut |_| {}).expect("simulation runs")
}

fn assert_clean(sim: &Simulation, label: &str) {
    let s = &sim.summary;
    assert!(
        s.curve.iter().flatten().all(|v| v.is_finite()),
        "{label}: NaN in the curve"
    );
    assert!(s.peak_force_n > 0.0, "{label}: no load");
    for r in &sim.records {
        assert!(
            r.energy_balance_error() <= 0.01,
            "{label}: energy balance {:.3} % at CMOD {:.4} mm",
            100.0 * r.energy_balance_error(),
            1e3 * r.cmod_m
        );
    }
}

const TO_SEPARATION: [&str; 2] = ["loading.stop_force_n=2", "loading.max_cmod_mm=12"];

#[test]
fn dct_work_of_fracture_matches_gf_and_peak_is_mesh_objective() {
    let coarse = run(
        "dct_homogeneous.json",
        &[&["packing.radius_mm=1.0"][..], &TO_SEPARATION].concat(),
    );
    let fine = run(
        "dct_homogeneous.json",
        &[&["packing.radius_mm=0.5"][..], &TO_SEPARATION].concat(),
    );
    for (sim, label) in [(&coarse, "R = 1.0 mm"), (&fine, "R = 0.5 mm")] {
        let s = &sim.summary;
        println!(
            "DC(T) {label}: peak {:.1} N at {:.4} mm, work of fracture {:.1} J/m², ASTM {:.1} J/m², {} of {} bonds failed, {} steps",
            s.peak_force_n,
            s.cmod_at_peak_mm,
            s.work_of_fracture_j_m2,
            s.fracture_energy_astm_j_m2,
            s.failed_bonds,
            s.cohesive_bonds,
            s.steps
        );
        assert_clean(sim, label);
        let err = (s.work_of_fracture_j_m2 / s.input_fracture_energy_j_m2 - 1.0).abs();
        assert!(
            err <= 0.03,
            "{label}: work of fracture off by {:.2} %",
            100.0 * err
        );
        // The ASTM figure integrates over CMOD, which opens faster than the load line.
        assert!(
            s.fracture_energy_astm_j_m2 > 1.1 * s.work_of_fracture_j_m2,
            "{label}"
        );
    }
    let diff = (coarse.summary.peak_force_n / fine.summary.peak_force_n - 1.0).abs();
    assert!(
        diff <= 0.05,
        "peak differs by {:.2} % between R = 1.0 and 0.5 mm",
        100.0 * diff
    );
}

#[test]
fn seb_example_work_of_fracture_matches_gf() {
    let sim = run(
        "seb_gregoire2013.json",
        &[
            "packing.radius_mm=0.5",
            "loading.stop_force_n=1",
            "loading.max_cmod_mm=5",
        ],
    );
    let s = &sim.summary;
    println!(
        "SE(B) R = 0.5 mm: peak {:.1} N at {:.4} mm, work of fracture {:.1} J/m², ASTM {:.1} J/m²",
        s.peak_force_n, s.cmod_at_peak_mm, s.work_of_fracture_j_m2, s.fracture_energy_astm_j_m2
    );
    assert_clean(&sim, "SE(B)");
    let err = (s.work_of_fracture_j_m2 / s.input_fracture_energy_j_m2 - 1.0).abs();
    assert!(
        err <= 0.03,
        "SE(B) work of fracture off by {:.2} %",
        100.0 * err
    );
}

#[test]
fn examples_keep_energy_balance_within_one_percent_at_every_step() {
    for name in ["dct_homogeneous.json", "seb_gregoire2013.json"] {
        for level in ["solver.level=full", "solver.level=reduced"] {
            let sim = run(name, &["packing.radius_mm=1.0", level]);
            assert_clean(&sim, name);
            assert!(sim.summary.energy_balance_error <= 0.01, "{name} {level}");
        }
    }
}

#[test]
fn hard_cases_run_to_the_end_without_nan() {
    let cases: [(&str, &[&str]); 6] = [
        (
            "brittle",
            &[
                "material.fracture_energy_j_m2=30",
                "material.strength_mpa=6",
            ],
        ),
        (
            "ductile",
            &[
                "material.fracture_energy_j_m2=2000",
                "material.strength_mpa=1",
            ],
        ),
        ("ks = 0", &["material.poisson_ratio=0.25"]),
        ("bilinear", &["material.softening=bilinear"]),
        ("exponential", &["material.softening=exponential"]),
        ("everywhere", &["fracture_region=everywhere"]),
    ];
    for (label, set) in cases {
        let sim = run(
            "dct_homogeneous.json",
            &[&["packing.radius_mm=1.0"][..], set].concat(),
        );
        let s = &sim.summary;
        println!(
            "{label}: peak {:.1} N at {:.4} mm, final {:.1} N at {:.3} mm, {} steps, {}",
            s.peak_force_n,
            s.cmod_at_peak_mm,
            s.final_force_n,
            s.final_cmod_mm,
            s.steps,
            s.stop_reason
        );
        assert_clean(&sim, label);
        assert!(
            s.final_force_n < 0.5 * s.peak_force_n,
            "{label}: never softened"
        );
    }
}

#[test]
fn pins_let_the_arms_rotate() {
    let scene = Scene::parse(
        &example("dct_homogeneous.json"),
        &["packing.radius_mm=1.0".into()],
    )
    .expect("scene");
    let stiffness = |clamp: bool| -> (f64, f64) {
        let mut model = build(&scene).expect("model");
        let pins = [model.particles, model.particles + 1];
        if clamp {
            // A pin glued to its rim: no rotation, no slip.
            for p in pins {
                model
                    .constraints
                    .prescribe(p, Component::Theta, 0.0)
                    .expect("pin");
            }
            for e in &mut model.elements {
                if let ElementLaw::Contact(c) = &mut e.law {
                    c.friction = 1e6;
                }
            }
        }
        let mut st = settings(&scene, &model);
        st.max_cmod_m = 0.02e-3;
        let problem = quasi_static::Problem {
            assembly: &model.assembly,
            elements: &model.elements,
            constraints: &model.constraints,
            load_group: model.load_group,
            gauge: &model.gauge,
        };
        let r = quasi_static::run(&problem, &st, &mut |_| {}).expect("elastic run");
        let last = r.records.last().copied().expect("records");
        let pin_theta = r.displacement[3 * pins[0] + 2];
        (last.force_n / last.cmod_m, pin_theta)
    };
    let (free_k, free_theta) = stiffness(false);
    let (clamped_k, _) = stiffness(true);
    println!("free pin: {free_k:.4e} N/m, θ = {free_theta:.3e} rad; clamped: {clamped_k:.4e} N/m");
    assert!(
        free_theta.abs() > 1e-6,
        "the pin should roll with the arm, θ = {free_theta:e}"
    );
    assert!(
        // The README: a glued pin makes the specimen 49 % stiffer.
        clamped_k > 1.45 * free_k && clamped_k < 1.55 * free_k,
        "a clamping pin stiffens the specimen by {:.1} %, not about 49 %",
        100.0 * (clamped_k / free_k - 1.0)
    );
}

#[test]
fn bad_scenes_name_the_field() {
    let cases = [
        ("packing.radius_mm=-1", "packing.radius_mm"),
        ("packing.radius_mm=1.6", "packing.radius_mm"),
        ("material.poisson_ratio=0.3", "material.poisson_ratio"),
        ("material.colour=\"red\"", "material"),
        ("material.strength_mpa=\"NaN\"", "material.strength_mpa"),
        (
            "specimen.load_line_to_back_mm=200",
            "specimen.load_line_to_back_mm",
        ),
        ("loading.stop_force_n=0", "loading.stop_force_n"),
    ];
    for (set, field) in cases {
        let err =
            Scene::parse(&example("dct_homogeneous.json"), &[set.to_string()]).expect_err(set);
        assert!(err.field_name().starts_with(field), "{set}: {err}");
        println!("{set}: {err}");
    }
    let err = Scene::parse("{\"specimen\": {\"type\": \"seb\", \"span_mm\": 100}}", &[])
        .expect_err("missing SE(B) geometry");
    assert!(err.to_string().contains("length_mm"), "{err}");
    let err = Scene::parse(
        "{\"specimen\": {\"type\": \"dct\"}}",
        &["material.friction".into()],
    )
    .expect_err("bad --set");
    assert_eq!(err.field_name(), "--set");
}

#[test]
fn a_step_that_cannot_converge_is_a_typed_error_not_nan() {
    let scene = Scene::parse(
        &example("dct_homogeneous.json"),
        &[
            "packing.radius_mm=1.5".into(),
            "solver.max_iterations=1".into(),
            "solver.min_step_mm=0.001".into(),
        ],
    )
    .expect("scene");
    let err = simulate(&scene, &mut |_| {}).expect_err("one iteration cannot converge");
    match err.solver_error() {
        Some(fracfit_dem::DemError::NoConvergence {
            step, residual_n, ..
        }) => {
            assert!(*step >= 1);
            assert!(residual_n.is_finite());
        }
        // One iteration leaves the first step's residual in proportion to it at every cut.
        Some(fracfit_dem::DemError::ScaleFreeFirstStep { residual_n, .. }) => {
            assert!(residual_n.is_finite() && *residual_n > 0.0);
        }
        other => panic!("expected NoConvergence, got {other:?}"),
    }
}

/// Fixed rollers with friction held the beam ends together (arch action): the SE(B) example
/// peaked at 5.7 kN instead of 1.8 kN. The rollers now roll (frictionless).
#[test]
fn regression_seb_rollers_held_the_beam_ends_together() {
    let peak = |mu: &str| {
        run(
            "seb_gregoire2013.json",
            &["packing.radius_mm=1.0", "loading.max_cmod_mm=0.1", mu],
        )
        .summary
        .peak_force_n
    };
    // A frictionless nose leaves the beam free to slide (refused). The nose touches the beam
    // at one point, so its friction matters only if it slips; the arch action made it 3.2×.
    let (with, without) = (
        peak("material.friction=0.5"),
        peak("material.friction=0.05"),
    );
    assert!(
        with / without < 1.10,
        "friction raised the peak: {with} vs {without} N"
    );
}

/// Once the beam had broken through, the loading nose lost contact and its position, held by
/// nothing, came out as 1.8e6 mm, giving a work of fracture of −1.4e8 J/m².
#[test]
fn regression_load_point_after_loss_of_contact_was_garbage() {
    let sim = run(
        "seb_gregoire2013.json",
        &[
            "packing.radius_mm=1.0",
            "loading.stop_force_n=0.5",
            "loading.max_cmod_mm=5",
        ],
    );
    let s = &sim.summary;
    let largest = s
        .curve_load_point
        .iter()
        .map(|p| p[0].abs())
        .fold(0.0, f64::max);
    assert!(
        largest < 2.0 * s.final_cmod_mm,
        "load point reached {largest} mm"
    );
    assert!(
        s.work_of_fracture_j_m2 > 0.9 * s.input_fracture_energy_j_m2,
        "{}",
        s.work_of_fracture_j_m2
    );
}

/// Pins seated on the whole rim of their holes diverged at the first step: the half in
/// tension opened, leaving the arms held by nothing but the matrix floor.
#[test]
fn regression_pins_seated_on_the_whole_rim_diverged() {
    let sim = run(
        "dct_homogeneous.json",
        &[
            "packing.radius_mm=1.5",
            "loading.max_cmod_mm=0.01",
            "solver.level=full",
        ],
    );
    let first = sim.records[1];
    assert!(
        first.iterations <= 15,
        "first step took {} iterations",
        first.iterations
    );
}

/// The reduced level took the last hinge bonds of the broken SE(B) from intact to failed in one
/// step with no force left, dissipating energy no work had supplied (balance 2.7 %). Steps
/// whose imbalance grows past the peak are now retaken smaller.
#[test]
fn regression_reduced_level_skipped_the_last_hinge_bonds() {
    let sim = run(
        "seb_gregoire2013.json",
        &[
            "packing.radius_mm=0.5",
            "solver.level=reduced",
            "loading.stop_force_n=1",
            "loading.max_cmod_mm=5",
        ],
    );
    assert_clean(&sim, "SE(B) reduced");
}

/// `dem` once named its inputs with made-up scene paths (`material.fracture_energy`,
/// `material.softening.kink_opening_ratio`, `loading.initial_step`) that are not fields of a
/// scene. It now names quantities and the scene layer maps them: every mapped path must be a
/// field a scene file has.
#[test]
fn regression_dem_errors_named_scene_fields_that_do_not_exist() {
    use fracfit_specimen::error::scene_field;
    let scene = serde_json::to_value(Scene::default()).expect("a scene serialises");
    let quantities = [
        "youngs_modulus",
        "poisson_ratio",
        "strength",
        "fracture_energy",
        "bond_stiffness",
        "bond_strength",
        "bond_work_to_failure",
        "kink_opening_ratio",
        "kink_force_ratio",
        "radius",
        "initial_step",
        "min_step",
        "max_step",
        "tolerance",
        "max_force_change",
        "max_curve_error",
        "max_iterations",
        "lazy_watch",
        "lazy_activation",
        "lazy_max_variables",
        "max_cmod",
        "stop_force",
        "local_damping",
        "safety",
        "density_scale",
        "servo_gain",
        "cmod_per_step",
        "record_every",
    ];
    for q in quantities {
        let path = scene_field(q, "material");
        let found = path.split('.').try_fold(&scene, |node, key| node.get(key));
        assert!(
            found.is_some(),
            "{q} maps to {path}, which a scene does not have"
        );
    }
    // A bond that would snap back (Gf too small for its strength) names the real field.
    let text = example("dct_homogeneous.json");
    let tiny = ["material.fracture_energy_j_m2=0.001".to_string()];
    let err = Scene::parse(&text, &tiny)
        .and_then(|s| build(&s).map(|_| ()))
        .expect_err("refused");
    assert_eq!(err.field_name(), "material.fracture_energy_j_m2", "{err}");
}

/// A run that fails after converged steps keeps them: its curve, crack events and energy
/// account to the last one, the error beside them.
#[test]
fn regression_a_failed_run_returned_nothing_it_computed() {
    let scene = fracfit_tests::example_scene(
        "dct_homogeneous.json",
        &[
            "packing.radius_mm=1.5",
            "solver.level=full",
            "solver.max_iterations=14",
            "solver.initial_step_mm=0.01",
            "solver.min_step_mm=0.01",
            "solver.max_step_mm=0.01",
            "loading.max_cmod_mm=0.3",
        ],
    );
    let err = simulate(&scene, &mut |_| {}).expect_err("the run cannot go on");
    let partial = err.partial().expect("the converged steps");
    let Some(fracfit_dem::DemError::NoConvergence { step, .. }) = err.solver_error() else {
        panic!("expected NoConvergence, got {err}");
    };
    let s = &partial.summary;
    println!("{err}");
    assert!(s.steps >= 2, "{} steps", s.steps);
    assert_eq!(
        *step,
        s.steps + 1,
        "the error names the step after the last converged one"
    );
    assert_eq!(partial.records.len(), s.steps + 1);
    assert_eq!(s.curve.len(), partial.records.len());
    assert!(s.peak_force_n > 0.0);
    assert!(s.energy_balance_error < 0.01);
    assert_eq!(s.error, err.solver_error().map(ToString::to_string));
    assert!(err.to_string().contains("last converged step"), "{err}");
}

/// The progress figure fell ("89.9 %" then "87.7 %"): past the peak it is the share of the
/// way from the peak down to the stop force, which falls when the force climbs back after a
/// snap-back. A brittle DC(T), which snaps back, now reports a figure that never falls.
#[test]
fn regression_the_progress_figure_went_backwards() {
    let scene = Scene::parse(
        &example("dct_homogeneous.json"),
        &[
            "packing.radius_mm=1.5".into(),
            "material.strength_mpa=10".into(),
            "material.fracture_energy_j_m2=20".into(),
        ],
    )
    .expect("scene");
    let mut shown = Vec::new();
    let sim = simulate(&scene, &mut |p| shown.push(p.fraction)).expect("runs");
    assert!(shown.len() > 20, "{} reports", shown.len());
    for w in shown.windows(2) {
        assert!(w[1] >= w[0], "progress fell from {} to {}", w[0], w[1]);
    }
    // The case it guards: the force past the peak climbs back at least once, where the old
    // figure fell.
    let curve = &sim.summary.curve;
    let peak_at = curve
        .iter()
        .enumerate()
        .max_by(|a, b| a.1[1].total_cmp(&b.1[1]))
        .map_or(0, |(k, _)| k);
    let climbs = curve[peak_at..]
        .windows(2)
        .any(|w| w[1][1] > w[0][1] + 1e-6);
    assert!(
        climbs,
        "no climb after the peak: the run no longer tests the fall"
    );
    assert!(shown.last().is_some_and(|f| *f > 0.9), "{:?}", shown.last());
}
