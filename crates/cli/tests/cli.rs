//! The `fracfit` binary, run as a user would.

mod support {
    pub mod run;
}
use support::run::{example, fracfit, fracfit_json};

#[test]
fn validate_json_has_the_documented_keys_and_rows() {
    let (v, _) = fracfit_json(&["validate", "--json"]);
    let axial = v["axial"].as_array().expect("axial array");
    let cantilever = v["cantilever"].as_array().expect("cantilever array");
    let table5 = v["table5"].as_array().expect("table5 array");
    assert_eq!((axial.len(), cantilever.len(), table5.len()), (12, 18, 9));
    for key in [
        "arrangement",
        "scale",
        "kn",
        "ks",
        "e_dem",
        "nu_dem",
        "e_theory",
        "nu_theory",
    ] {
        assert!(axial.iter().all(|r| !r[key].is_null()), "axial.{key}");
    }
    for key in [
        "arrangement",
        "refinement",
        "kn",
        "ks",
        "tip_displacement_dem",
        "tip_displacement_slender",
        "tip_displacement_timoshenko",
    ] {
        assert!(
            cantilever.iter().all(|r| !r[key].is_null()),
            "cantilever.{key}"
        );
    }
    for key in [
        "case",
        "phase",
        "kn_n_per_m",
        "ks_n_per_m",
        "bond_strength_n",
        "matches_seed",
    ] {
        assert!(table5.iter().all(|r| !r[key].is_null()), "table5.{key}");
    }
    let mismatches = table5.iter().filter(|r| r["matches_seed"] == false).count();
    assert_eq!(mismatches, 4, "cases 2–3 mastic and interface");
    assert!(
        axial
            .iter()
            .any(|r| r["arrangement"] == "vertical" && r["scale"] == 4)
    );
}

#[test]
fn validate_table_prints_all_five_tables() {
    let out = fracfit(&["validate"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for needle in ["Tables 1–2", "Tables 3–4", "Table 5", "wall time"] {
        assert!(text.contains(needle), "missing {needle}");
    }
}

#[test]
fn help_explains_units() {
    let out = fracfit(&["--help"]);
    let text = String::from_utf8_lossy(&out.stdout);
    // The top-level help states the convention and the suffixes that break it.
    assert!(text.contains("Units are SI"), "{text}");
    for suffix in ["`_mm`", "`_gpa`", "`_mpa`", "`_kn`"] {
        assert!(text.contains(suffix), "{suffix} not explained: {text}");
    }
    let out = fracfit(&["validate", "--help"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("units") && text.contains("GPa"), "{text}");
}

#[test]
fn unknown_subcommand_is_a_clear_error() {
    let out = fracfit(&["frobnicate"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("frobnicate"));
}

#[test]
fn simulate_json_has_the_documented_keys_and_writes_the_curve() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let csv = scratch.path().join("curve.csv");
    let csv_arg = csv.to_string_lossy().to_string();
    let scratch = tempfile::tempdir().expect("temp dir");
    let plot = scratch.path().join("curve.svg");
    let svg_arg = plot.to_string_lossy().to_string();
    let scene = example("dct_homogeneous.json");
    let (v, stderr) = fracfit_json(&[
        "simulate",
        &scene,
        "--set",
        "packing.radius_mm=1.5",
        "--json",
        "--curve-out",
        &csv_arg,
        "--plot",
        &svg_arg,
    ]);
    for key in [
        "specimen",
        "solver",
        "particles",
        "bonds",
        "cohesive_bonds",
        "peak_force_n",
        "cmod_at_peak_mm",
        "final_cmod_mm",
        "fracture_energy_astm_j_m2",
        "work_of_fracture_j_m2",
        "input_fracture_energy_j_m2",
        "energy_balance_error",
        "steps",
        "iterations",
        "wall_s",
        "curve",
        "curve_load_point",
    ] {
        assert!(!v[key].is_null(), "missing {key}");
    }
    assert_eq!(v["specimen"], "dct");
    assert_eq!(v["radius_mm"], 1.5, "--set applied");
    let curve = v["curve"].as_array().expect("curve");
    assert_eq!(
        curve.len(),
        v["steps"].as_u64().expect("steps") as usize + 1
    );
    let text = std::fs::read_to_string(&csv).expect("curve CSV");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("cmod_mm,force_n"));
    assert_eq!(lines.count(), curve.len());
    assert!(
        stderr.contains("simulate:") && stderr.contains('%'),
        "progress on stderr: {stderr}"
    );
    let svg = std::fs::read_to_string(&plot).expect("plot");
    assert!(svg.starts_with("<svg") && svg.matches("<polyline").count() == 2);
    let _ = std::fs::remove_file(csv);
    let _ = std::fs::remove_file(plot);
}

/// A brittle DC(T) snaps back: the JSON lists the snap-backs and the traced path beside the
/// machine's curve, the plot draws both, and the table says how many.
#[test]
fn simulate_a_snap_back_reports_the_jumps_and_plots_the_traced_path() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let plot = scratch.path().join("snap.svg");
    let svg_arg = plot.to_string_lossy().to_string();
    let scene = example("dct_homogeneous.json");
    let set = [
        "--set",
        "packing.radius_mm=1.5",
        "--set",
        "material.strength_mpa=10",
        "--set",
        "material.fracture_energy_j_m2=20",
        "--set",
        "loading.max_cmod_mm=0.065",
    ];
    let mut args = vec!["simulate", scene.as_str(), "--json", "--plot", &svg_arg];
    args.extend(set);
    let (v, _) = fracfit_json(&args);
    let jumps = v["snap_backs"].as_array().expect("snap_backs");
    assert!(!jumps.is_empty(), "no snap-back");
    for key in [
        "step",
        "cmod_mm",
        "force_before_n",
        "force_after_n",
        "released_j",
    ] {
        assert!(jumps[0][key].is_number(), "snap-back without {key}");
    }
    let traced = v["traced_curve"].as_array().expect("traced_curve");
    assert_eq!(
        traced.len(),
        v["steps"].as_u64().expect("steps") as usize + 1
    );
    assert!(v["followed_steps"].as_u64().expect("followed_steps") > 0);
    let svg = std::fs::read_to_string(&plot).expect("plot");
    assert_eq!(
        svg.matches("<polyline").count(),
        3,
        "machine, load point, traced"
    );
    assert!(svg.contains("traced path"));
    let _ = std::fs::remove_file(plot);
    let mut args = vec!["simulate", scene.as_str()];
    args.extend(set);
    let table = String::from_utf8_lossy(&fracfit(&args).stdout).to_string();
    let line = table
        .lines()
        .find(|l| l.starts_with("path following"))
        .unwrap_or_else(|| panic!("no path-following row: {table}"));
    assert!(
        line.contains(&format!("{} snap-backs", jumps.len())),
        "{line}"
    );
}

#[test]
fn simulate_heterogeneous_writes_the_crack_events_and_pictures_at_the_end_and_at_a_cmod() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("crack");
    std::fs::create_dir_all(&dir).expect("dir");
    let crack = dir.join("crack.json");
    let picture = dir.join("phases.svg");
    let scene = example("dct_heterogeneous_case2.json");
    let out = fracfit(&[
        "simulate",
        &scene,
        "--set",
        "packing.radius_mm=1.5",
        "--set",
        "loading.max_cmod_mm=1.0",
        "--crack-out",
        &crack.to_string_lossy(),
        "--picture",
        &picture.to_string_lossy(),
        "--picture-at-cmod-mm",
        "0.5",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("bonds by phase") && table.contains("interface"),
        "{table}"
    );
    assert!(table.contains("tortuosity"), "{table}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&crack).expect("crack file")).expect("JSON");
    let events = v["events"].as_array().expect("events");
    assert!(!events.is_empty(), "no bond failed by CMOD 1 mm");
    for key in [
        "cmod_mm",
        "force_n",
        "x_mm",
        "y_mm",
        "phase",
        "mode",
        "main_crack",
    ] {
        assert!(!events[0][key].is_null(), "event lacks {key}");
    }
    assert!(v["crack"]["tortuosity"].as_f64().is_some());
    let end = std::fs::read_to_string(&picture).expect("picture");
    let early = std::fs::read_to_string(dir.join("phases-cmod0.500mm.svg")).expect("picture");
    let faces = |s: &str| s.matches("<line").count();
    assert_eq!(faces(&end), events.len());
    let by_half: usize = events
        .iter()
        .filter(|e| e["cmod_mm"].as_f64().is_some_and(|c| c <= 0.5))
        .count();
    assert_eq!(faces(&early), by_half);
    let _ = std::fs::remove_dir_all(dir);
}

/// The explicit run of the DC(T) at `max_cmod_mm`, recording every `record_every_mm`.
fn explicit_json(max_cmod_mm: &str, record_every_mm: &str) -> serde_json::Value {
    let scene = example("dct_homogeneous.json");
    let cmod = format!("loading.max_cmod_mm={max_cmod_mm}");
    let record = format!("explicit.record_every_mm={record_every_mm}");
    fracfit_json(&[
        "simulate",
        &scene,
        "--solver",
        "explicit",
        "--set",
        "packing.radius_mm=1.5",
        "--set",
        &cmod,
        "--set",
        &record,
        "--json",
        "--quiet",
    ])
    .0
}

#[test]
fn simulate_explicit_adds_time_steps_dt_and_the_kinetic_to_strain_ratio() {
    let v = explicit_json("0.015", "0.001");
    assert_eq!(v["solver"], "explicit");
    assert!(
        v["time_steps"].as_u64().is_some_and(|n| n > 1000),
        "{}",
        v["time_steps"]
    );
    assert!(v["dt_s"].as_f64().is_some_and(|t| t > 0.0 && t < 1e-5));
    // Quasi-static: kinetic energy a small fraction of the strain energy (0.2 % when written),
    // but not zero (the pins do move).
    assert!(
        v["kinetic_to_strain_max"]
            .as_f64()
            .is_some_and(|k| k > 0.0 && k < 0.01),
        "{}",
        v["kinetic_to_strain_max"]
    );
    assert!(v["peak_force_n"].as_f64().is_some_and(|f| f > 100.0));
}

/// A run shorter than the indicator's start (ten record intervals of CMOD) reported a
/// kinetic-to-strain ratio of exactly 0, which read as a perfectly quasi-static run.
#[test]
fn regression_a_run_too_short_to_measure_reported_a_kinetic_ratio_of_zero() {
    let v = explicit_json("0.015", "0.002");
    assert!(
        v["kinetic_to_strain_max"].is_null(),
        "{}",
        v["kinetic_to_strain_max"]
    );
}

#[test]
fn simulate_bad_scene_names_the_field() {
    let scene = example("dct_homogeneous.json");
    // A level is one of the listed values (`clap::ValueEnum`), refused naming the flag.
    let out = fracfit(&["simulate", &scene, "--solver", "sideways"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("'sideways'") && stderr.contains("--solver"),
        "{stderr}"
    );
    assert!(
        stderr.contains("auto, full, reduced, lazy, explicit"),
        "{stderr}"
    );
    let out = fracfit(&["simulate", &scene, "--set", "material.poisson_ratio=0.3"]);
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("material.poisson_ratio"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let out = fracfit(&["simulate", "/nonexistent/scene.json"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read the scene file"));
}

#[test]
fn bench_quick_json_has_the_documented_keys_and_a_small_reduced_error() {
    let (rows, _) = fracfit_json(&["bench", "--quick", "--json"]);
    let rows = rows.as_array().expect("rows");
    assert_eq!(rows.len(), 3);
    for key in [
        "level",
        "radius_mm",
        "particles",
        "bonds",
        "setup_s",
        "solve_s",
        "peak_force_err_pct",
        "curve_rms_err_pct",
        "gf_err_pct",
        "reference",
    ] {
        assert!(rows.iter().all(|r| !r[key].is_null()), "missing {key}");
    }
    // The reduced level at the bench's fine steps, and with the scene's own step control.
    for (row, level) in [
        (1, "quasi-static reduced"),
        (2, "quasi-static reduced, own steps"),
    ] {
        let reduced = &rows[row];
        assert_eq!(reduced["level"], level);
        let number = |key: &str| reduced[key].as_f64().expect("number");
        assert!(number("curve_rms_err_pct") <= 0.1, "{reduced}");
        assert!(number("peak_force_err_pct").abs() <= 0.1, "{reduced}");
    }
}

/// A run that cannot go on (fixed 0.01 mm steps, no cuts, 14 iterations a step) fails at
/// step 5; what converged before it is written, with the error beside it.
#[test]
fn regression_a_failed_run_wrote_an_empty_json_and_no_curve() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("partial");
    std::fs::create_dir_all(&dir).expect("dir");
    let curve = dir.join("curve.csv");
    let scene = example("dct_homogeneous.json");
    let args = [
        "simulate",
        &scene,
        "--json",
        "--quiet",
        "--curve-out",
        curve.to_str().expect("path"),
    ];
    let mut all: Vec<&str> = args.to_vec();
    for s in failing_after_some_steps() {
        all.extend(["--set", s]);
    }
    let out = fracfit(&all);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the run must fail: {stderr}");
    assert!(stderr.contains("did not converge"), "{stderr}");
    assert!(stderr.contains("last converged step"), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let steps = v["steps"].as_u64().expect("steps");
    assert!(steps >= 2, "{v}");
    assert!(
        v["error"]
            .as_str()
            .expect("error")
            .contains("did not converge")
    );
    assert_eq!(
        v["stop_reason"],
        "stopped on a solver error after its last converged step"
    );
    assert_eq!(
        v["curve"].as_array().expect("curve").len() as u64,
        steps + 1
    );
    assert!(
        v["energy_balance_error"].as_f64().expect("balance") < 0.01,
        "{v}"
    );
    let rows = std::fs::read_to_string(&curve).expect("the curve file");
    assert_eq!(rows.lines().count() as u64, steps + 2, "{rows}");
}

/// Overrides under which the homogeneous DC(T) at R = 1.5 mm converges for a few steps and
/// then cannot.
fn failing_after_some_steps() -> [&'static str; 7] {
    [
        "packing.radius_mm=1.5",
        "solver.level=full",
        "solver.max_iterations=14",
        "solver.initial_step_mm=0.01",
        "solver.min_step_mm=0.01",
        "solver.max_step_mm=0.01",
        "loading.max_cmod_mm=0.3",
    ]
}
