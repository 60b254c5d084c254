//! A viscoelastic bulk in the DC(T) (issue 23's acceptance): its limits are elastic runs, a
//! colder run is a faster one at the reference temperature, the energy account closes with
//! the viscous dissipation booked at every step, and bad input is refused naming the field.
//!
//! Runs at R = 1.5 mm on the full level (the only level that steps the bulk in time so far).

use fracfit_specimen::scene::Scene;
use fracfit_specimen::simulate::{Simulation, curve_difference_pct, simulate};
use fracfit_tests::{assert_curves_close, example_with, snapshot};

/// SBS-AC13 at 20 °C (Adv. Civ. Eng. 2022, article 9405338, table 2): its relative moduli
/// times its instantaneous 1550 MPa, τ from 10⁻⁵ to 10³ s; shifted by Arrhenius with
/// 205 kJ/mol (our choice; the paper gives no shift).
const LITERATURE: &str = r#"{"equilibrium_modulus_gpa": 0.0212815, "prony": [
 {"modulus_gpa": 0.484964, "tau_s": 1e-5}, {"modulus_gpa": 0.313286, "tau_s": 1e-4},
 {"modulus_gpa": 0.3313435, "tau_s": 1e-3}, {"modulus_gpa": 0.224719, "tau_s": 1e-2},
 {"modulus_gpa": 0.1054465, "tau_s": 1e-1}, {"modulus_gpa": 0.0415245, "tau_s": 1},
 {"modulus_gpa": 0.016709, "tau_s": 10}, {"modulus_gpa": 0.006634, "tau_s": 100},
 {"modulus_gpa": 0.004092, "tau_s": 1000}],
 "shift": {"law": "arrhenius", "activation_j_mol": 205000, "reference_temperature_c": 20}}"#;

/// Its glassy modulus (GPa): the cohesive bonds' elastic branch in these runs.
const LITERATURE_GLASSY_GPA: &str = "1.55";

/// A series whose limits are the scene's default modulus (14.2 GPa glassy) and 4 GPa.
const LIMITS: &str = r#"{"equilibrium_modulus_gpa": 4.0, "prony": [
 {"modulus_gpa": 6.0, "tau_s": 1.0}, {"modulus_gpa": 4.2, "tau_s": 30.0}]}"#;

fn compact(json: &str) -> String {
    json.chars().filter(|c| !c.is_whitespace()).collect()
}

fn scene(set: &[String]) -> Result<Scene, fracfit_specimen::scene::SceneError> {
    let base = ["packing.radius_mm=1.5", "solver.level=full"];
    example_with("dct_homogeneous.json", &base, set)
}

fn run(set: &[String]) -> Simulation {
    let s = scene(set).expect("scene parses");
    simulate(&s, &mut |_| {}).expect("runs")
}

fn viscoelastic(series: &str, more: &[&str]) -> Vec<String> {
    let mut set = vec![format!("material.viscoelastic={}", compact(series))];
    set.extend(more.iter().map(|s| s.to_string()));
    set
}

#[test]
fn at_a_very_high_rate_the_dct_is_the_elastic_run_with_the_glassy_modulus() {
    // Every step lasts ~10⁻⁹ s against τ ≥ 1 s: the arms have no time to relax.
    let fast = run(&viscoelastic(LIMITS, &["loading.cmod_rate_mm_per_s=1e6"]));
    let glassy = run(&["material.youngs_modulus_gpa=14.2".to_string()]);
    assert_curves_close("glassy limit", &fast, &glassy, 1.0);
    let v = fast.summary.viscoelastic.expect("a viscoelastic summary");
    assert!((v.glassy_modulus_gpa - 14.2).abs() < 1e-12, "{v:?}");
}

#[test]
fn at_a_very_low_rate_the_dct_is_the_elastic_run_with_the_equilibrium_modulus() {
    // Every step lasts ≥ 10⁶ s against τ ≤ 30 s: the arms have relaxed. The cohesive bonds'
    // elastic branch is the scene's modulus in both runs.
    let slow = run(&viscoelastic(
        LIMITS,
        &[
            "loading.cmod_rate_mm_per_s=1e-9",
            "material.youngs_modulus_gpa=4.0",
        ],
    ));
    let relaxed = run(&["material.youngs_modulus_gpa=4.0".to_string()]);
    assert_curves_close("equilibrium limit", &slow, &relaxed, 1.0);
}

#[test]
fn a_colder_run_is_the_reference_temperature_run_at_the_rate_times_a_t() {
    let glassy = format!("material.youngs_modulus_gpa={LITERATURE_GLASSY_GPA}");
    let cold = run(&viscoelastic(
        LITERATURE,
        &["loading.temperature_c=-10", &glassy],
    ));
    let a_t = cold.summary.viscoelastic.expect("summary").shift_factor;
    // ln a_T = (E_a/R)(1/T − 1/T_ref), 263.15 K against 293.15 K.
    let expected = (205_000.0_f64 / 8.314_462_618 * (1.0 / 263.15 - 1.0 / 293.15)).exp();
    assert!(
        (a_t / expected - 1.0).abs() < 1e-12,
        "a_T {a_t} against {expected}"
    );
    let rate = format!("loading.cmod_rate_mm_per_s={}", 0.017 * a_t);
    let fast = run(&viscoelastic(
        LITERATURE,
        &["loading.temperature_c=20", &rate, &glassy],
    ));
    let (rms, _) = curve_difference_pct(&cold.summary.curve, &fast.summary.curve);
    println!("TTS: RMS {rms:.2e} % of peak");
    assert!(rms <= 0.5, "TTS: RMS {rms} % of peak");
    // The shift matters: at 20 °C and the cold run's rate the mixture is far softer.
    let warm = run(&viscoelastic(
        LITERATURE,
        &["loading.temperature_c=20", &glassy],
    ));
    assert!(
        warm.summary.peak_force_n < 0.8 * cold.summary.peak_force_n,
        "warm {} N, cold {} N",
        warm.summary.peak_force_n,
        cold.summary.peak_force_n
    );
}

#[test]
fn the_energy_account_closes_at_every_step_with_the_viscous_dissipation_booked() {
    let glassy = format!("material.youngs_modulus_gpa={LITERATURE_GLASSY_GPA}");
    let sim = run(&viscoelastic(
        LITERATURE,
        &["loading.temperature_c=-10", &glassy],
    ));
    let worst = sim
        .records
        .iter()
        .map(|r| r.energy_balance_error())
        .fold(0.0, f64::max);
    println!("worst balance {:.3} %", 100.0 * worst);
    assert!(worst <= 0.01, "energy balance {worst}");
    let last = sim.records.last().expect("records");
    // The viscous term is a large share of the work: without it the account is far out.
    let without = (last.external_work_j - last.stored_j - last.dissipated_j - last.friction_j)
        / last.external_work_j;
    println!(
        "viscous {:.4} J of {:.4} J work",
        last.viscous_j, last.external_work_j
    );
    assert!(without > 0.2, "viscous share {without}");
    assert_eq!(sim.summary.energy.viscous_j, Some(last.viscous_j));
    // It grows step by step (a dashpot only dissipates).
    assert!(
        sim.records
            .windows(2)
            .all(|w| w[1].viscous_j >= w[0].viscous_j),
        "viscous dissipation fell"
    );
}

#[test]
fn bad_viscoelastic_input_is_refused_naming_the_field() {
    let one = |tau: &str| format!(r#"{{"prony": [{{"modulus_gpa": 1.0, "tau_s": {tau}}}]}}"#);
    let two_bad =
        r#"{"prony": [{"modulus_gpa": 1.0, "tau_s": 1.0}, {"modulus_gpa": 1.0, "tau_s": -2.0}]}"#;
    let overflow = r#"{"prony": [{"modulus_gpa": 1.0, "tau_s": 1.0}], "shift": {"law": "arrhenius", "activation_j_mol": 1e9, "reference_temperature_c": 20}}"#;
    let pole = r#"{"prony": [{"modulus_gpa": 1.0, "tau_s": 1.0}], "shift": {"law": "wlf", "c1": 19, "c2_k": 92, "reference_temperature_c": 20}}"#;
    let good = one("1.0");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            viscoelastic(two_bad, &[]),
            "material.viscoelastic.prony[1].tau_s",
        ),
        (
            viscoelastic(&one("0"), &[]),
            "material.viscoelastic.prony[0].tau_s",
        ),
        (
            viscoelastic(r#"{"prony": []}"#, &[]),
            "material.viscoelastic.prony",
        ),
        (
            viscoelastic(r#"{"prony": [{"modulus_gpa": -1, "tau_s": 1}]}"#, &[]),
            "material.viscoelastic.prony[0].modulus_gpa",
        ),
        (
            viscoelastic(overflow, &["loading.temperature_c=-50"]),
            "material.viscoelastic.shift",
        ),
        (
            viscoelastic(pole, &["loading.temperature_c=-80"]),
            "material.viscoelastic.shift",
        ),
        (
            viscoelastic(&good, &["loading.temperature_c=-300"]),
            "loading.temperature_c",
        ),
        (viscoelastic(&good, &["solver.level=lazy"]), "solver.level"),
        (
            viscoelastic(&good, &["fracture_region=everywhere"]),
            "fracture_region",
        ),
        (
            viscoelastic(r#"{"prony": [{"modulus_gpa": 1, "tau": 1}]}"#, &[]),
            "material.viscoelastic.prony[0]",
        ),
    ];
    for (set, field) in cases {
        match scene(&set) {
            Ok(_) => panic!("{set:?} was accepted"),
            Err(e) => assert!(
                e.field_name().starts_with(field),
                "{set:?}: {e} (expected {field})"
            ),
        }
    }
    // And the good one parses, so the refusals above are each their field's.
    scene(&viscoelastic(&good, &["loading.temperature_c=-10"])).expect("a good series");
}

/// An elastic scene runs as it did before the viscoelastic bulk: the curves of the commit
/// before it (bf8a9c7^) were bit-identical to this code's. The four runs' curves are now a
/// snapshot (`tests/snapshots/elastic_curves.json`; regenerate after a change meant to move
/// them with `FRACFIT_UPDATE_SNAPSHOTS=1 cargo test --release -p fracfit-tests --test suite
/// regression_an_elastic_scene`), compared point by point within 10⁻⁹ of the peak: pinning
/// sums to 10⁻¹² against values copied from an old binary failed on any change of step
/// control, with no way to renew them.
#[test]
fn regression_an_elastic_scene_gives_the_curves_it_gave_before_the_viscoelastic_bulk() {
    let cases: [(&str, &[&str]); 4] = [
        (
            "dct_homogeneous.json",
            &["packing.radius_mm=1.5", "solver.level=full"],
        ),
        (
            "dct_homogeneous.json",
            &["packing.radius_mm=1.5", "solver.level=reduced"],
        ),
        (
            "dct_heterogeneous_case2.json",
            &["packing.radius_mm=1.5", "fracture_region=ligament"],
        ),
        ("seb_asphalt.json", &["packing.radius_mm=1.0"]),
    ];
    let mut runs = serde_json::Map::new();
    for (example, set) in cases {
        let sim = simulate(
            &example_with(example, set, &[]).expect("scene"),
            &mut |_| {},
        )
        .expect("runs");
        let key = format!("{example} {}", set.join(" "));
        runs.insert(key, serde_json::json!(sim.summary.curve));
    }
    snapshot(
        "elastic_curves",
        &serde_json::Value::Object(runs),
        same_curves,
    );
}

/// Two snapshots of curves (`[[cmod_mm, force_n], …]` by run) agree: the same runs, the same
/// points, each force within 10⁻⁹ of the run's peak and each CMOD within 10⁻⁹ mm.
fn same_curves(now: &serde_json::Value, stored: &serde_json::Value) -> Result<(), String> {
    let (now, stored) = (now.as_object(), stored.as_object());
    let (Some(now), Some(stored)) = (now, stored) else {
        return Err("not a map of runs".into());
    };
    if now.keys().ne(stored.keys()) {
        return Err(format!("runs {:?} against {:?}", now.keys(), stored.keys()));
    }
    let points = |v: &serde_json::Value| -> Vec<[f64; 2]> {
        serde_json::from_value(v.clone()).unwrap_or_default()
    };
    for (run, curve) in now {
        let (a, b) = (points(curve), points(&stored[run]));
        if a.len() != b.len() || a.is_empty() {
            return Err(format!("{run}: {} points against {}", a.len(), b.len()));
        }
        let peak = b.iter().map(|p| p[1].abs()).fold(0.0, f64::max);
        for (k, (p, q)) in a.iter().zip(&b).enumerate() {
            if (p[0] - q[0]).abs() > 1e-9 || (p[1] - q[1]).abs() > 1e-9 * peak {
                return Err(format!("{run}: point {k} is {p:?}, was {q:?}"));
            }
        }
    }
    Ok(())
}

/// The snapshot comparison fails on a moved point, a missing point and another run.
#[test]
fn the_curve_snapshot_comparison_finds_a_moved_point() {
    let stored = serde_json::json!({"a": [[0.0, 0.0], [0.1, 1000.0], [0.2, 500.0]]});
    assert!(same_curves(&stored, &stored).is_ok());
    let moved = serde_json::json!({"a": [[0.0, 0.0], [0.1, 1000.0], [0.2, 500.00001]]});
    assert!(same_curves(&moved, &stored).is_err());
    let shorter = serde_json::json!({"a": [[0.0, 0.0], [0.1, 1000.0]]});
    assert!(same_curves(&shorter, &stored).is_err());
    let other = serde_json::json!({"b": [[0.0, 0.0], [0.1, 1000.0], [0.2, 500.0]]});
    assert!(same_curves(&other, &stored).is_err());
}
