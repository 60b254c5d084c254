//! `fracfit simulate` with a viscoelastic bulk, run as a user would: the summary states the
//! temperature, the rate and the viscous dissipation; bad input is refused naming the field.

mod support {
    pub mod run;
}
use support::run::{example, fracfit, fracfit_json};

#[test]
fn simulate_a_viscoelastic_dct_reports_its_temperature_rate_and_viscous_dissipation() {
    let scene = example("dct_viscoelastic.json");
    let (v, _) = fracfit_json(&[
        "simulate",
        &scene,
        "--set",
        "packing.radius_mm=1.5",
        "--json",
    ]);
    let ve = &v["viscoelastic"];
    assert_eq!(ve["temperature_c"], -10.0, "{ve}");
    assert_eq!(ve["cmod_rate_mm_per_s"], 0.017, "{ve}");
    assert!(ve["shift_factor"].as_f64().is_some_and(|a| a > 1e4), "{ve}");
    let viscous = v["energy"]["viscous_j"].as_f64().expect("viscous_j");
    assert!(viscous > 0.0, "{v}");
    assert!(v["energy_balance_error"].as_f64().is_some_and(|e| e < 0.01));
    // "auto" on a ligament: the reduced level, which condenses once per time step.
    assert_eq!(v["solver"], "quasi-static reduced");
    let scratch = tempfile::tempdir().expect("temp dir");
    let plot = scratch.path().join("viscoelastic.svg");
    let plot_arg = plot.display().to_string();
    let out = fracfit(&[
        "simulate",
        &scene,
        "--set",
        "packing.radius_mm=1.5",
        "--plot",
        &plot_arg,
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("viscoelastic at -10 °C and 0.017 mm/s"),
        "{text}"
    );
    // The plot's title gives the test's temperature and rate too.
    let svg = std::fs::read_to_string(&plot).expect("the plot is written");
    let _ = std::fs::remove_file(&plot);
    assert!(svg.contains("R = 1.5 mm, -10 °C, 0.017 mm/s"), "{svg}");
}

#[test]
fn simulate_refuses_a_bad_prony_series_naming_the_field() {
    let scene = example("dct_viscoelastic.json");
    for (set, field) in [
        (
            "material.viscoelastic.prony[2].tau_s=-1",
            "material.viscoelastic.prony[2].tau_s",
        ),
        (
            "material.viscoelastic.prony=[]",
            "material.viscoelastic.prony",
        ),
        (
            "material.viscoelastic.shift.activation_j_mol=1e9",
            "material.viscoelastic.shift",
        ),
        ("solver.level=lazy", "solver.level"),
    ] {
        let out = fracfit(&["simulate", &scene, "--set", set]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{set}: {stderr}");
        assert!(stderr.contains(field), "{set}: {stderr}");
        assert!(!stderr.contains("panicked"), "{set}: {stderr}");
    }
}

#[test]
fn simulate_refuses_a_bad_phase_series_naming_the_phases_field() {
    let scene = example("dct_heterogeneous_case2.json");
    let out = fracfit(&[
        "simulate",
        &scene,
        "--set",
        "fracture_region=ligament",
        "--set",
        r#"microstructure.phases.mastic.viscoelastic={"prony":[{"modulus_gpa":1,"tau_s":0}]}"#,
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(
        stderr.contains("microstructure.phases.mastic.viscoelastic.prony[0].tau_s"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}
