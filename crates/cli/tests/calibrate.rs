//! `fracfit calibrate` run as a user would: its JSON and plot, a bad budget refused, and
//! replicate data files fitted jointly.

mod support {
    pub mod run;
}
use support::run::{example, fracfit, fracfit_json};

#[test]
fn calibrate_json_has_the_documented_keys_and_the_plot_overlays_two_curves() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let plot = scratch.path().join("fit.svg");
    let svg_arg = plot.to_string_lossy().to_string();
    let (scene, data) = (
        example("dct_homogeneous.json"),
        example("dct_synthetic_lab.tsv"),
    );
    let (v, _) = fracfit_json(&[
        "calibrate",
        "--scene",
        &scene,
        "--data",
        &data,
        "--set",
        "packing.radius_mm=1.5",
        "--json",
        "--quiet",
        "--plot",
        &svg_arg,
    ]);
    for key in [
        "parameters",
        "correlation",
        "rms_error_pct_of_peak",
        "peak_force_error_pct",
        "evaluations",
        "wall_s",
        "converged",
        "warnings",
        "curve_fit",
        "curve_measured",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    for p in ["strength_mpa", "fracture_energy_j_m2"] {
        for k in ["value", "std_error", "lower", "upper"] {
            assert!(
                v["parameters"][p][k].is_number(),
                "parameters.{p}.{k}: {}",
                v["parameters"]
            );
        }
    }
    assert_eq!(v["converged"], true);
    let text = std::fs::read_to_string(&plot).expect("plot written");
    assert_eq!(text.matches("<polyline").count(), 2, "measured and fitted");
    let bad = fracfit(&[
        "calibrate",
        "--scene",
        &scene,
        "--data",
        &data,
        "--fit",
        "toughness",
    ]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("fit"));
}

/// `--time-budget-s 1e20` passed validation and then panicked in `Duration::from_secs_f64`
/// (the CLI aborted). It must be an error naming the field, before any forward run.
#[test]
fn regression_a_huge_time_budget_panicked_in_duration_from_secs_f64() {
    let scene = example("dct_homogeneous.json");
    let data = example("dct_synthetic_lab.tsv");
    for budget in ["1e20", "inf", "0"] {
        let out = fracfit(&[
            "calibrate",
            "--scene",
            &scene,
            "--data",
            &data,
            "--time-budget-s",
            budget,
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{budget}: {stderr}");
        assert!(stderr.contains("time_budget_s"), "{budget}: {stderr}");
        assert!(!stderr.contains("panicked"), "{budget}: {stderr}");
    }
    assert_eq!(
        fracfit_calib::calibrate::time_budget(Some(60.0))
            .ok()
            .flatten(),
        Some(std::time::Duration::from_secs(60))
    );
}

/// The bundled lab file with every force scaled (decimal commas and tabs kept).
fn scaled_lab_file(scale: f64, tag: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string(example("dct_synthetic_lab.tsv")).expect("example");
    let lines: Vec<String> = text
        .lines()
        .map(|line| {
            let cells: Vec<&str> = line.split('\t').collect();
            let numbers: Option<Vec<f64>> = cells
                .iter()
                .map(|c| c.replace(',', ".").parse::<f64>().ok())
                .collect();
            match numbers {
                Some(v) if v.len() == 3 => format!(
                    "{}\t{}\t{}",
                    cells[0],
                    cells[1],
                    format!("{:.5}", scale * v[2]).replace('.', ",")
                ),
                _ => line.to_string(),
            }
        })
        .collect();
    let path = std::env::temp_dir().join(format!("fracfit-{tag}-{}.tsv", std::process::id()));
    std::fs::write(&path, lines.join("\n")).expect("write");
    path
}

#[test]
fn calibrate_with_several_data_files_fits_replicates_and_plots_every_curve() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let plot = scratch.path().join("reps.svg");
    let (scene, data) = (
        example("dct_homogeneous.json"),
        example("dct_synthetic_lab.tsv"),
    );
    let (soft, strong) = (
        scaled_lab_file(0.92, "soft"),
        scaled_lab_file(1.08, "strong"),
    );
    let files = [
        data.clone(),
        soft.display().to_string(),
        strong.display().to_string(),
    ];
    let mut args = vec![
        "calibrate",
        "--scene",
        &scene,
        "--set",
        "packing.radius_mm=1.5",
    ];
    for f in &files {
        args.extend(["--data", f.as_str()]);
    }
    let svg_arg = plot.display().to_string();
    args.extend(["--json", "--quiet", "--plot", &svg_arg]);
    let (v, _) = fracfit_json(&args);
    let curves = v["replicates"]["curves"].as_array().expect("replicates");
    assert_eq!(curves.len(), 3);
    for (c, f) in curves.iter().zip(&files) {
        assert_eq!(c["label"].as_str(), Some(f.as_str()));
    }
    let own = |k: usize| {
        curves[k]["parameters"]["strength_mpa"]
            .as_f64()
            .expect("strength")
    };
    assert!(own(1) < own(0) && own(0) < own(2), "{}", v["replicates"]);
    for key in ["mean", "std_dev", "cv_pct"] {
        assert!(v["replicates"]["spread"]["fracture_energy_j_m2"][key].is_number());
    }
    // Three measured curves and the joint fit.
    let text = std::fs::read_to_string(&plot).expect("plot written");
    assert_eq!(text.matches("<polyline").count(), 4);
    // The table form lists each replicate and the spread.
    let mut table_args: Vec<&str> = args[..args.len() - 4].to_vec();
    table_args.push("--quiet");
    let table = fracfit(&table_args);
    let stdout = String::from_utf8_lossy(&table.stdout);
    assert!(stdout.contains("between-specimen spread"), "{stdout}");
    // A bad replicate file is an error naming that file and its line, before any run.
    let scratch = tempfile::tempdir().expect("temp dir");
    let broken = scratch.path().join("nan.tsv");
    let text = std::fs::read_to_string(&data).expect("example");
    std::fs::write(
        &broken,
        text.replacen("0,118\t0,00200\t-0,07674", "0,118\t0,00200\tNaN", 1),
    )
    .expect("write");
    let broken_arg = broken.display().to_string();
    let bad = fracfit(&[
        "calibrate",
        "--scene",
        &scene,
        "--data",
        &data,
        "--data",
        &broken_arg,
    ]);
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        stderr.contains(&broken_arg) && stderr.contains("line"),
        "{stderr}"
    );
    // Realisations of a scene without a generated microstructure: refused, naming the flag.
    let bad = fracfit(&[
        "calibrate",
        "--scene",
        &scene,
        "--data",
        &data,
        "--realisations",
        "4",
    ]);
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        stderr.contains("realisations") && stderr.contains("generated microstructure"),
        "{stderr}"
    );
    for p in [soft, strong, broken, plot] {
        let _ = std::fs::remove_file(p);
    }
}
