//! Random valid scenes at coarse radii (issue "numerical stability on hard cases"): every
//! run ends with a finite curve and a balanced energy account, or with a typed error; never
//! a panic, a NaN or an unbalanced curve. Shrunk failures become named regression tests.

use fracfit_specimen::Scene;
use fracfit_specimen::simulate::simulate;
use fracfit_tests::example;
use proptest::prelude::*;

/// One random scene: the overrides on a bundled example.
#[derive(Debug, Clone)]
struct Case {
    example: &'static str,
    set: Vec<String>,
}

fn softening() -> impl Strategy<Value = Vec<String>> {
    prop_oneof![
        Just(vec!["material.softening=linear".to_string()]),
        Just(vec!["material.softening=exponential".to_string()]),
        (0.02f64..0.98, 0.02f64..0.98).prop_map(|(w, f)| vec![
            "material.softening=bilinear".to_string(),
            format!("material.softening_kink.opening_ratio={w}"),
            format!("material.softening_kink.force_ratio={f}"),
        ]),
    ]
}

/// The specimens drawn from, and the range of the friction coefficient.
type Examples = (&'static [&'static str], std::ops::Range<f64>);

/// Both specimens over the documented ranges, μ from 0.05 (a slipping SE(B) nose, DC(T) pins
/// that flip between open, stuck and sliding at zero gap). Until the residual had to be within
/// 0.1 % of the load too, a DC(T) whose first step was cut to a fraction of a newton ended up
/// to 100 % out of balance there (see the regressions below).
const BOTH: Examples = (
    &["dct_homogeneous.json", "seb_gregoire2013.json"],
    0.05..1.0,
);

fn case((examples, friction): Examples) -> impl Strategy<Value = Case> {
    (
        proptest::sample::select(examples),
        1.0f64..1.2,
        1.0f64..60.0,
        0.0f64..0.3,
        0.5f64..10.0,
        20.0f64..2000.0,
        friction,
        softening(),
    )
        .prop_map(|(example, r, e, nu, s, gf, mu, soft)| {
            let mut set = vec![
                format!("packing.radius_mm={r}"),
                format!("material.youngs_modulus_gpa={e}"),
                format!("material.poisson_ratio={nu}"),
                format!("material.strength_mpa={s}"),
                format!("material.fracture_energy_j_m2={gf}"),
                format!("material.friction={mu}"),
                // To just past the peak and a little beyond: enough to meet every branch.
                "loading.max_cmod_mm=0.4".to_string(),
            ];
            set.extend(soft);
            Case { example, set }
        })
}

/// Wall time a random case may take (s): the slowest of a draw takes a few seconds here.
const CASE_TIME_CAP_S: u64 = 60;

/// A run of a random case: balanced, or a typed error, within [`CASE_TIME_CAP_S`].
fn check(c: &Case) -> Result<(), TestCaseError> {
    let parsed = Scene::parse(&example(c.example), &c.set).and_then(|s| s.validate().map(|_| s));
    let Ok(scene) = parsed else {
        // A refused scene is a typed error naming its field: an allowed end.
        return Ok(());
    };
    let (tx, rx) = std::sync::mpsc::channel();
    // A run past its cap is left behind: the case fails either way.
    std::thread::spawn(move || {
        let _ = tx.send(simulate(&scene, &mut |_| {}));
    });
    let cap = std::time::Duration::from_secs(CASE_TIME_CAP_S);
    let Ok(result) = rx.recv_timeout(cap) else {
        return Err(TestCaseError::fail(format!(
            "still running after {CASE_TIME_CAP_S} s: {c:?}"
        )));
    };
    match result {
        Ok(sim) => {
            let s = &sim.summary;
            prop_assert!(
                s.curve
                    .iter()
                    .chain(&s.traced_curve)
                    .chain(&s.curve_load_point)
                    .flatten()
                    .all(|v| v.is_finite()),
                "NaN in {c:?}"
            );
            prop_assert!(s.peak_force_n.is_finite() && s.peak_force_n > 0.0, "{c:?}");
            prop_assert!(
                s.energy_balance_error <= 0.01,
                "energy balance {:.3} % in {c:?}",
                100.0 * s.energy_balance_error
            );
        }
        // Typed errors (the solver's, naming the step and CMOD, or a scene's) are allowed.
        Err(e) => prop_assert!(!e.to_string().is_empty(), "{c:?}"),
    }
    Ok(())
}

/// The suite's draw is fixed (the same 64 scenes every run), so that CI does not pass or fail
/// by the luck of the draw; `PROPTEST_RNG_SEED` and `PROPTEST_CASES` draw others.
fn fixed_config() -> ProptestConfig {
    let var = |name: &str| std::env::var(name).ok().and_then(|v| v.parse().ok());
    let seed = var("PROPTEST_RNG_SEED").unwrap_or(20_261_215);
    ProptestConfig {
        cases: var("PROPTEST_CASES").map_or(64, |n: u64| n as u32),
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(fixed_config())]

    #[test]
    fn random_scenes_end_with_a_balanced_curve_or_a_typed_error(c in case(BOTH)) {
        check(&c)?;
    }
}

/// The nightly-style draw: 512 other scenes (`cargo test --release -p fracfit-tests --test
/// fuzz_scenes -- --ignored`, about 3 minutes here).
fn nightly_config() -> ProptestConfig {
    ProptestConfig {
        cases: 512,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20_261_221),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(nightly_config())]

    #[test]
    #[ignore = "nightly: 512 scenes, run with --ignored"]
    fn many_random_scenes_end_with_a_balanced_curve_or_a_typed_error(c in case(BOTH)) {
        check(&c)?;
    }
}

/// Balance of a scene that must run to the end.
fn balance(example_name: &str, set: &[&str]) -> f64 {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let scene = Scene::parse(&example(example_name), &set).expect("valid scene");
    simulate(&scene, &mut |_| {})
        .expect("runs")
        .summary
        .energy_balance_error
}

/// Shrunk by the fuzz: a slipping contact's friction work was the end-of-step force times the
/// slip, twice the work of a force that rose from zero over the step; the DC(T)'s pins
/// (μ = 0.93) put the first step 1.25 % out of balance.
#[test]
fn regression_friction_work_was_counted_twice_in_the_first_step() {
    let e = balance(
        "dct_homogeneous.json",
        &[
            "packing.radius_mm=1.0137586573142898",
            "material.youngs_modulus_gpa=1",
            "material.poisson_ratio=0",
            "material.strength_mpa=0.5",
            "material.fracture_energy_j_m2=20",
            "material.friction=0.9289703327647103",
            "loading.max_cmod_mm=0.4",
        ],
    );
    assert!(e <= 0.01, "balance {:.3} %", 100.0 * e);
}

/// Shrunk by the fuzz: a weak beam (σt = 0.5 MPa) passed its elastic limit within the first
/// step, whose chord then missed 14 % of the work; steps whose balance worsens are now retaken
/// smaller before the peak too, when bonds soften in them.
#[test]
fn regression_the_first_step_jumped_past_the_elastic_limit() {
    let e = balance(
        "seb_gregoire2013.json",
        &[
            "packing.radius_mm=1",
            "material.youngs_modulus_gpa=50.26580608408431",
            "material.poisson_ratio=0",
            "material.strength_mpa=0.5",
            "material.fracture_energy_j_m2=20",
            "material.friction=0.05",
            "loading.max_cmod_mm=0.4",
        ],
    );
    assert!(e <= 0.01, "balance {:.3} %", 100.0 * e);
}

/// Found by the fuzz: the reduced level's first step on a soft DC(T) (E = 2 GPa, μ = 0.5)
/// did not converge and was cut to 0.06 µm of CMOD, 0.33 N, where the absolute force
/// tolerance (0.022 N) is 7 % of the load: it "converged" there and the run ended 2.2 % out of
/// balance. The residual must now also be within 0.1 % of the load, so that step fails and
/// the run falls back to the full level, which says so.
#[test]
fn regression_a_first_step_cut_to_a_tiny_load_converged_on_noise() {
    let set: Vec<String> = [
        "packing.radius_mm=1.1",
        "material.youngs_modulus_gpa=2",
        "material.friction=0.5",
        "loading.max_cmod_mm=0.4",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let scene = Scene::parse(&example("dct_homogeneous.json"), &set).expect("valid scene");
    let s = simulate(&scene, &mut |_| {}).expect("runs").summary;
    assert!(
        s.energy_balance_error <= 0.01,
        "balance {:.3} %",
        100.0 * s.energy_balance_error
    );
    let first = s.curve.get(1).expect("a first step");
    assert!(
        first[1] > 1.0,
        "the first step stopped at {:.3} N ({} )",
        first[1],
        s.solver
    );
}

/// Found by the fuzz: an SE(B) on nearly frictionless supports (μ = 0.05) ended 2.3 % out of
/// balance on the reduced level (and, once contacts a failed step left open were taken out,
/// in a zero curve: the nose's contact alone held the beam). Such contacts now stay in, and
/// `"auto"` runs the full level when the reduced one ends more than 1 % out of balance.
#[test]
fn regression_a_slipping_seb_ended_out_of_balance_on_the_reduced_level() {
    let e = balance(
        "seb_gregoire2013.json",
        &[
            "packing.radius_mm=1.126862463292378",
            "material.youngs_modulus_gpa=25.936490968359358",
            "material.poisson_ratio=0.12696221461666074",
            "material.strength_mpa=4.780869345879825",
            "material.fracture_energy_j_m2=20",
            "material.friction=0.05",
            "loading.max_cmod_mm=0.4",
        ],
    );
    assert!(e <= 0.01, "balance {:.3} %", 100.0 * e);
}
