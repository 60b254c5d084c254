//! One vocabulary on the command line: `--optimizer` (the old `--solver` still read, with a
//! warning), the scene positional or `--scene` in both `simulate` and `calibrate`, and choice
//! flags whose `--help` lists their values.

mod support {
    pub mod run;
}
use support::run::{example, fracfit, fracfit_json};

/// A short fit of the coarse DC(T) with extra arguments.
fn short_fit(scene_args: &[&str], extra: &[&str]) -> std::process::Output {
    let data = example("dct_synthetic_lab.tsv");
    let mut args = vec!["calibrate"];
    args.extend(scene_args);
    args.extend([
        "--data",
        &data,
        "--set",
        "packing.radius_mm=1.5",
        "--fit",
        "strength,fracture_energy",
        "--max-evals",
        "4",
        "--json",
        "--quiet",
    ]);
    args.extend(extra);
    fracfit(&args)
}

#[test]
fn the_optimiser_is_named_optimizer_and_the_old_solver_flag_still_works_with_a_warning() {
    let scene = example("dct_homogeneous.json");
    let new = short_fit(&["--scene", &scene], &["--optimizer", "nelder_mead"]);
    let stderr = String::from_utf8_lossy(&new.stderr);
    assert!(new.status.success(), "{stderr}");
    assert!(!stderr.contains("deprecated"), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&new.stdout).expect("JSON");
    assert_eq!(v["config"]["method"], "nelder_mead");

    // The old flag and the old spelling, the scene given without its flag.
    let old = short_fit(&[&scene], &["--solver", "nelder-mead"]);
    let stderr = String::from_utf8_lossy(&old.stderr);
    assert!(old.status.success(), "{stderr}");
    assert!(
        stderr.contains("--solver is deprecated") && stderr.contains("--optimizer"),
        "{stderr}"
    );
    let w: serde_json::Value = serde_json::from_slice(&old.stdout).expect("JSON");
    assert_eq!(w["config"]["method"], "nelder_mead");
    assert_eq!(w["parameters"], v["parameters"], "the same fit either way");

    let both = short_fit(
        &["--scene", &scene],
        &["--solver", "lm", "--optimizer", "lm"],
    );
    assert!(!both.status.success());
    let stderr = String::from_utf8_lossy(&both.stderr);
    assert!(
        stderr.contains("--solver") && stderr.contains("--optimizer"),
        "{stderr}"
    );
}

#[test]
fn simulate_takes_its_scene_as_calibrate_does_with_the_scene_flag() {
    let scene = example("dct_homogeneous.json");
    let run = |args: &[&str]| {
        let mut all = vec!["simulate"];
        all.extend(args);
        all.extend([
            "--set",
            "packing.radius_mm=1.5",
            "--set",
            "loading.max_cmod_mm=0.05",
            "--json",
            "--quiet",
        ]);
        fracfit_json(&all).0
    };
    let positional = run(&[&scene]);
    let flagged = run(&["--scene", &scene]);
    assert_eq!(positional["peak_force_n"], flagged["peak_force_n"]);
    assert!(positional["peak_force_n"].as_f64().is_some_and(|f| f > 0.0));
    let neither = fracfit(&["simulate", "--json"]);
    assert!(!neither.status.success());
    assert!(String::from_utf8_lossy(&neither.stderr).contains("SCENE"));
}

#[test]
fn every_choice_flag_lists_its_values_in_help() {
    for (command, listed) in [
        (vec!["calibrate"], "[possible values: lm, nelder_mead]"),
        (vec!["calibrate"], "[possible values: N, kN]"),
        (vec!["calibrate"], "[possible values: auto, none]"),
        (vec!["simulate"], "auto, full, reduced, lazy, explicit"),
        (
            vec!["bench"],
            "ligament, everywhere, heterogeneous, viscoelastic, fit",
        ),
    ] {
        let mut args = command.clone();
        args.push("-h");
        let out = fracfit(&args);
        let help = String::from_utf8_lossy(&out.stdout);
        assert!(
            help.contains(listed),
            "{command:?} -h lacks {listed}:\n{help}"
        );
    }
    let bad = fracfit(&["bench", "--only", "everything"]);
    assert!(!bad.status.success());
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains("--only") && stderr.contains("possible values"),
        "{stderr}"
    );
}

/// Scene fields renamed to say their unit or what they are a share of (`stop_force_kn` →
/// `stop_force_n`, `w_mm` → `load_line_to_back_mm`, `solver.tolerance` →
/// `solver.tolerance_of_strength`): a scene saved with the old names runs as the new one
/// does, with a warning naming each old field.
#[test]
fn a_scene_saved_with_the_old_field_names_runs_the_same_with_warnings() {
    let new = std::fs::read_to_string(example("dct_homogeneous.json")).expect("example");
    let old = new
        .replace("\"stop_force_n\": 100.0", "\"stop_force_kn\": 0.1")
        .replace("\"load_line_to_back_mm\"", "\"w_mm\"");
    assert_ne!(old, new);
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("old-scene");
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("old.json");
    std::fs::write(&path, old).expect("write");
    let run = |scene: &str, set: &[&str]| {
        let mut args = vec![
            "simulate",
            scene,
            "--set",
            "packing.radius_mm=1.5",
            "--json",
        ];
        for s in set {
            args.extend(["--set", s]);
        }
        let out = fracfit(&args);
        let stderr = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(out.status.success(), "{stderr}");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
        (v, stderr)
    };
    let scene_new = example("dct_homogeneous.json");
    let (a, quiet) = run(&scene_new, &["solver.tolerance_of_strength=2e-4"]);
    let (b, said) = run(&path.to_string_lossy(), &["solver.tolerance=2e-4"]);
    std::fs::remove_dir_all(&dir).ok();
    assert!(!quiet.contains("deprecated"), "{quiet}");
    for field in ["loading.stop_force_kn", "specimen.w_mm", "solver.tolerance"] {
        assert!(
            said.contains(&format!("`{field}` is deprecated")),
            "{field}: {said}"
        );
    }
    assert_eq!(a["peak_force_n"], b["peak_force_n"]);
    assert_eq!(a["curve"], b["curve"], "the same run");
}
