//! A viscoelastic bulk per phase (issue 23): in the seed's microfabric the mastic and the
//! interface relax by their own Prony series while the aggregate stays elastic. Its limits
//! are elastic heterogeneous runs, the reduced level gives the full level's curve, the energy
//! account closes, and bad input is refused naming the phase's field.
//!
//! The seed's case 2 microstructure on its ligament at R = 1.5 mm.

use fracfit_calib::Param;
use fracfit_specimen::scene::{Scene, SceneError};
use fracfit_specimen::simulate::{Simulation, curve_difference_pct, simulate};
use fracfit_tests::{assert_curves_close, example_with, same_steps_difference, worst_balance};

/// A series whose limits are 14.2 GPa (glassy) and 4 GPa (equilibrium).
const LIMITS: &str = r#"{"equilibrium_modulus_gpa":4.0,"prony":[{"modulus_gpa":6.0,"tau_s":1.0},{"modulus_gpa":4.2,"tau_s":30.0}]}"#;

/// SBS-AC13 at 20 °C (Adv. Civ. Eng. 2022, article 9405338, table 2) with an Arrhenius
/// shift of 205 kJ/mol, as in `examples/dct_viscoelastic.json`; glassy 1.55 GPa.
const LITERATURE: &str = r#"{"equilibrium_modulus_gpa":0.0212815,"prony":[{"modulus_gpa":0.484964,"tau_s":1e-5},{"modulus_gpa":0.313286,"tau_s":1e-4},{"modulus_gpa":0.3313435,"tau_s":1e-3},{"modulus_gpa":0.224719,"tau_s":1e-2},{"modulus_gpa":0.1054465,"tau_s":1e-1},{"modulus_gpa":0.0415245,"tau_s":1},{"modulus_gpa":0.016709,"tau_s":10},{"modulus_gpa":0.006634,"tau_s":100},{"modulus_gpa":0.004092,"tau_s":1000}],"shift":{"law":"arrhenius","activation_j_mol":205000,"reference_temperature_c":20}}"#;

fn scene(set: &[String]) -> Result<Scene, SceneError> {
    let base = ["packing.radius_mm=1.5", "fracture_region=ligament"];
    example_with("dct_heterogeneous_case2.json", &base, set)
}

fn run(set: &[String]) -> Simulation {
    simulate(&scene(set).expect("scene parses"), &mut |_| {}).expect("runs")
}

/// The mastic and the interface at modulus `e_gpa` (their springs' and the cohesive bonds'
/// elastic branch), relaxing by `series` if given, on `level`.
fn binder_phases(e_gpa: f64, series: Option<&str>, level: &str, more: &[&str]) -> Vec<String> {
    let mut set = vec![format!("solver.level={level}")];
    for phase in ["mastic", "interface"] {
        set.push(format!(
            "microstructure.phases.{phase}.youngs_modulus_gpa={e_gpa}"
        ));
        if let Some(s) = series {
            set.push(format!("microstructure.phases.{phase}.viscoelastic={s}"));
        }
    }
    set.extend(more.iter().map(|s| s.to_string()));
    set
}

#[test]
fn at_a_very_high_rate_the_phased_bulk_is_the_elastic_microfabric_at_the_glassy_modulus() {
    // Steps of ~10⁻⁹ s against τ ≥ 1 s; the aggregate (56.8 GPa) is elastic in both runs.
    let fast = run(&binder_phases(
        14.2,
        Some(LIMITS),
        "full",
        &["loading.cmod_rate_mm_per_s=1e6"],
    ));
    let glassy = run(&binder_phases(14.2, None, "full", &[]));
    assert_curves_close("glassy limit", &fast, &glassy, 1.0);
    let v = fast.summary.viscoelastic.expect("the mastic's summary");
    assert!((v.glassy_modulus_gpa - 14.2).abs() < 1e-12, "{v:?}");
    assert!(worst_balance(&fast) <= 0.01, "{}", worst_balance(&fast));
}

#[test]
fn at_a_very_low_rate_the_phased_bulk_is_the_elastic_microfabric_at_the_equilibrium_modulus() {
    // Steps of ≥ 10⁶ s against τ ≤ 30 s: the mastic and interface bonds have relaxed to
    // 4 GPa, the aggregate's have not moved.
    let slow = run(&binder_phases(
        4.0,
        Some(LIMITS),
        "full",
        &["loading.cmod_rate_mm_per_s=1e-9"],
    ));
    let relaxed = run(&binder_phases(4.0, None, "full", &[]));
    assert_curves_close("equilibrium limit", &slow, &relaxed, 1.0);
    // The aggregate stays elastic: relaxing it too gives another, softer curve.
    let all_relaxed = run(&[
        binder_phases(4.0, None, "full", &[]),
        vec!["microstructure.phases.aggregate.youngs_modulus_gpa=4.0".to_string()],
    ]
    .concat());
    let (rms, _) = curve_difference_pct(&all_relaxed.summary.curve, &slow.summary.curve);
    assert!(
        rms > 2.0,
        "an elastic aggregate matters: RMS {rms} % of peak"
    );
}

#[test]
fn the_reduced_level_gives_the_full_levels_phased_viscoelastic_dct_within_0_1_percent() {
    // Each level on its own step control (the reduced one on its ladder): at the default
    // curve error (3·10⁻⁴) their time steps differ enough for 0.125 % RMS; at 10⁻⁴, 0.03 %.
    let at = [
        "loading.temperature_c=-10",
        "solver.max_curve_error_of_peak=1e-4",
    ];
    let full = run(&binder_phases(1.55, Some(LITERATURE), "full", &at));
    let reduced = run(&binder_phases(1.55, Some(LITERATURE), "reduced", &at));
    let (rms, worst) = curve_difference_pct(&reduced.summary.curve, &full.summary.curve);
    let peak = 100.0 * (reduced.summary.peak_force_n / full.summary.peak_force_n - 1.0);
    let (vr, vf) = (
        reduced.summary.energy.viscous_j.expect("viscous"),
        full.summary.energy.viscous_j.expect("viscous"),
    );
    println!(
        "phased, reduced against full: RMS {rms:.3} %, worst {worst:.3} %, peak {peak:.3} %; \
         viscous {vr:.4e} J against {vf:.4e} J; balance {:.3} % and {:.3} %; {:.1} s and {:.1} s",
        100.0 * worst_balance(&reduced),
        100.0 * worst_balance(&full),
        reduced.summary.wall_s,
        full.summary.wall_s
    );
    assert!(rms <= 0.1, "RMS {rms} % of peak");
    assert!(peak.abs() <= 0.1, "peak {peak} %");
    assert!(vf > 0.0 && (vr / vf - 1.0).abs() < 0.01, "{vr} J, {vf} J");
    for sim in [&full, &reduced] {
        assert!(worst_balance(sim) <= 0.01, "balance {}", worst_balance(sim));
    }
}

#[test]
fn with_the_same_steps_the_reduced_level_is_the_full_levels_phased_equilibrium() {
    let fixed = [
        "loading.temperature_c=-10",
        "solver.initial_step_mm=0.01",
        "solver.min_step_mm=0.01",
        "solver.max_step_mm=0.01",
        "loading.max_cmod_mm=0.3",
    ];
    let full = run(&binder_phases(1.55, Some(LITERATURE), "full", &fixed));
    let reduced = run(&binder_phases(1.55, Some(LITERATURE), "reduced", &fixed));
    let worst = same_steps_difference(&full, &reduced);
    println!("phased, same steps: worst force difference {worst:.2e} of peak");
    assert!(worst <= 1e-4, "worst {worst} of peak");
}

#[test]
fn bad_phase_series_are_refused_naming_the_phases_field() {
    let cases: [(Vec<String>, &str); 5] = [
        (
            vec![r#"microstructure.phases.mastic.viscoelastic={"prony":[{"modulus_gpa":1,"tau_s":-1}]}"#.into()],
            "microstructure.phases.mastic.viscoelastic.prony[0].tau_s",
        ),
        (
            vec![r#"microstructure.phases.interface.viscoelastic={"prony":[]}"#.into()],
            "microstructure.phases.interface.viscoelastic.prony",
        ),
        (
            vec![
                "loading.temperature_c=-50".into(),
                format!("microstructure.phases.mastic.viscoelastic={}", LITERATURE.replace("205000", "1e9")),
            ],
            "microstructure.phases.mastic.viscoelastic.shift",
        ),
        (
            vec![
                "microstructure.phases.interface.youngs_modulus_gpa=null".into(),
                "microstructure.phases.interface.poisson_ratio=null".into(),
                format!("microstructure.phases.interface.viscoelastic={LIMITS}"),
            ],
            "microstructure.phases.interface.youngs_modulus_gpa",
        ),
        (
            vec![format!("material.viscoelastic={LIMITS}")],
            "material.viscoelastic",
        ),
    ];
    for (set, field) in cases {
        let e = scene(&set).expect_err("refused");
        assert_eq!(e.field_name(), field, "{e}");
    }
    let everywhere = scene(&[
        format!("microstructure.phases.mastic.viscoelastic={LIMITS}"),
        "fracture_region=everywhere".into(),
    ])
    .expect_err("refused");
    assert_eq!(everywhere.field_name(), "fracture_region", "{everywhere}");
}

#[test]
fn the_relaxation_time_scale_multiplies_every_phases_times() {
    let mut s = scene(&binder_phases(1.55, Some(LITERATURE), "full", &[])).expect("scene");
    assert_eq!(Param::RelaxationTimeScale.get(&s), 1.0);
    Param::RelaxationTimeScale.set(&mut s, 3.0);
    assert_eq!(Param::RelaxationTimeScale.get(&s), 3.0);
    let bulk = s.bulk().expect("bulk").expect("viscoelastic");
    let [aggregate, mastic, interface] = &bulk.groups[..] else {
        panic!("three groups: {:?}", bulk.groups);
    };
    assert!(aggregate.prony.terms.is_empty(), "the aggregate is elastic");
    let base = scene(&binder_phases(1.55, Some(LITERATURE), "full", &[]))
        .expect("scene")
        .bulk()
        .expect("bulk")
        .expect("viscoelastic");
    for (g, b) in [mastic, interface].into_iter().zip(&base.groups[1..]) {
        for (a, b) in g.prony.terms.iter().zip(&b.prony.terms) {
            assert!((a.tau_s / b.tau_s - 3.0).abs() < 1e-12, "{a:?} {b:?}");
        }
    }
}

#[test]
fn a_calibration_of_the_phased_microfabric_recovers_strength_and_gf_with_the_bulk_fixed() {
    use fracfit_calib::twin::{TwinOptions, twin_curve};
    use fracfit_calib::{SceneForward, SolverConfig, Space, calibrate};
    let guess = scene(&binder_phases(
        1.55,
        Some(LITERATURE),
        "reduced",
        &["loading.temperature_c=-10"],
    ))
    .expect("scene");
    // The truth: every phase's strength 10 % down and Gf 15 % up (the calibration scales
    // the phases together, keeping their ratios).
    let mut truth = guess.clone();
    Param::Strength.set(&mut truth, 0.9 * Param::Strength.get(&guess));
    Param::FractureEnergy.set(&mut truth, 1.15 * Param::FractureEnergy.get(&guess));
    let options = TwinOptions {
        relative_noise: 0.02,
        seed: 7,
        max_step_mm: 0.005,
    };
    let measured = twin_curve(&truth, &options).expect("twin curve");
    let forward = SceneForward::new(&guess, measured.summary().final_cmod_mm);
    let params = [Param::Strength, Param::FractureEnergy];
    let space = Space::new(&guess, &params, &Default::default()).expect("space");
    let r = calibrate(
        &forward,
        space,
        std::slice::from_ref(&measured),
        SolverConfig::default(),
        std::sync::Arc::new(|_| {}),
    )
    .expect("calibration runs");
    let errors: Vec<f64> = params
        .iter()
        .zip(["strength_mpa", "fracture_energy_j_m2"])
        .map(|(p, name)| 100.0 * (r.parameters[name].value / p.get(&truth) - 1.0))
        .collect();
    println!(
        "phased calibration: {} runs, {:.1} s; errors {errors:+.2?} % (strength, Gf)",
        r.evaluations, r.wall_s
    );
    assert!(r.converged, "{}", r.termination);
    assert!(errors.iter().all(|e| e.abs() <= 2.0), "{errors:?}");
}
