//! Newton's iteration on the full level (`solver.iteration: "newton"`): its residuals fall
//! quadratically where bonds soften, and where both converge it traces the secant iteration's
//! curve.

use fracfit_dem::quasi_static;
use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{Simulation, build, settings, simulate};
use fracfit_tests::{assert_curves_close, example_scene, worst_balance};

fn run(scene: &Scene) -> Simulation {
    simulate(scene, &mut |_| {}).expect("simulation")
}

/// The estimated orders of convergence log(r₂/r₁)/log(r₁/r₀) of a step's residuals, over
/// the triples whose last residual is still well above rounding (`floor_n`).
fn orders(residuals_n: &[f64], floor_n: f64) -> Vec<f64> {
    residuals_n
        .windows(3)
        .filter(|w| w[2] > floor_n && w[1] < w[0] && w[2] < w[1])
        .map(|w| (w[2] / w[1]).ln() / (w[1] / w[0]).ln())
        .collect()
}

#[test]
fn newton_residuals_fall_quadratically_on_a_softening_step() {
    // A tight tolerance leaves iterates to watch; the tail (bonds softening at the crack tip)
    // is where the secant iteration converges linearly.
    let scene = example_scene(
        "dct_homogeneous.json",
        &[
            "packing.radius_mm=1.5",
            "loading.max_cmod_mm=0.3",
            "solver.level=full",
            "solver.iteration=newton",
            "solver.tolerance_of_strength=1e-9",
        ],
    );
    let model = build(&scene).expect("model");
    let st = settings(&scene, &model);
    let run = quasi_static::run(&model.problem(), &st, &mut |_| {}).expect("run");
    let peak_n = run.records.iter().map(|r| r.force_n).fold(0.0, f64::max);
    let mut all = Vec::new();
    for (k, residuals) in run.residuals_n.iter().enumerate() {
        let (before, after) = (&run.records[k], &run.records[k + 1]);
        let softening = after.dissipated_j > before.dissipated_j && after.force_n < peak_n;
        if !softening {
            continue;
        }
        let o = orders(residuals, 1e-6 * peak_n);
        if !o.is_empty() {
            println!("step {}: residuals {residuals:?}, orders {o:.2?}", k + 1);
        }
        all.extend(o);
    }
    all.sort_by(f64::total_cmp);
    assert!(all.len() >= 10, "only {} triples to judge", all.len());
    let median = all[all.len() / 2];
    println!(
        "{} triples on softening steps, median order {median:.2}",
        all.len()
    );
    assert!(median >= 1.7, "median order of convergence {median:.2}");
}

/// Newton's curve against the secant iteration's, both on the full level, within 0.05 % of
/// peak RMS and balanced.
fn same_curve(what: &str, name: &str, set: &[&str]) {
    let with = |iteration: &str| {
        let mut all: Vec<&str> = set.to_vec();
        all.push("solver.level=full");
        all.push(iteration);
        example_scene(name, &all)
    };
    let secant = run(&with("solver.iteration=secant"));
    let newton = run(&with("solver.iteration=newton"));
    assert_eq!(secant.summary.solver, "quasi-static full, secant");
    assert_eq!(newton.summary.solver, "quasi-static full, Newton");
    let (rms, _) = assert_curves_close(what, &newton, &secant, 0.5);
    assert!(rms <= 0.05, "{what}: RMS {rms} % of peak");
    let balance = worst_balance(&newton);
    assert!(balance <= 0.01, "{what}: Newton's energy balance {balance}");
    println!(
        "{what}: secant {} iterations, Newton {} iterations",
        secant.summary.iterations, newton.summary.iterations
    );
}

#[test]
fn newton_and_secant_give_the_same_dct_curve() {
    same_curve(
        "DC(T) R 1.5 mm",
        "dct_homogeneous.json",
        &["packing.radius_mm=1.5", "loading.max_cmod_mm=0.6"],
    );
}

#[test]
fn newton_and_secant_give_the_same_curve_with_an_exponential_law() {
    same_curve(
        "DC(T) exponential",
        "dct_homogeneous.json",
        &[
            "packing.radius_mm=1.5",
            "loading.max_cmod_mm=0.6",
            "material.softening=exponential",
        ],
    );
}

#[test]
fn newton_and_secant_give_the_same_curve_with_a_bilinear_law() {
    same_curve(
        "DC(T) bilinear",
        "dct_homogeneous.json",
        &[
            "packing.radius_mm=1.5",
            "loading.max_cmod_mm=0.6",
            "material.softening=bilinear",
        ],
    );
}

#[test]
fn newton_and_secant_give_the_same_seb_curve() {
    same_curve("SE(B)", "seb_asphalt.json", &["packing.radius_mm=1.0"]);
}

#[test]
fn newton_and_secant_give_the_same_case_2_curve() {
    same_curve(
        "case 2 R 1.5 mm",
        "dct_heterogeneous_case2.json",
        &["packing.radius_mm=1.5", "loading.max_cmod_mm=0.5"],
    );
}

#[test]
fn auto_is_the_secant_run_bit_for_bit_where_the_secant_iteration_never_fails() {
    let scene = |iteration: &str| {
        example_scene(
            "dct_homogeneous.json",
            &[
                "packing.radius_mm=1.5",
                "loading.max_cmod_mm=0.4",
                "solver.level=full",
                iteration,
            ],
        )
    };
    let secant = run(&scene("solver.iteration=secant"));
    let auto = run(&scene("solver.iteration=auto"));
    assert_eq!(
        auto.summary.solver,
        "quasi-static full, auto: secant throughout"
    );
    assert_eq!(secant.records, auto.records);
}
