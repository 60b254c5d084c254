//! `fracfit calibrate` with several `--scene`s: a DC(T) and an SE(B) curve of one mixture
//! (noise-free twins made by `fracfit simulate`) fitted with shared strength and Gf, the
//! report and picture per scene, and the counts of scenes and curves that do not pair.

mod support {
    pub mod run;
}

use support::run::{example, fracfit, fracfit_json};

const TRUTH: [&str; 3] = [
    "packing.radius_mm=1.0",
    "material.strength_mpa=2.9",
    "material.fracture_energy_j_m2=420",
];

/// A curve file (`{cmod_mm, force_n}`) of `scene` simulated with the truth's values.
fn twin(scene: &str, tag: &str) -> std::path::PathBuf {
    let mut args = vec!["simulate", scene, "--json", "--quiet"];
    for s in TRUTH {
        args.extend(["--set", s]);
    }
    let (v, _) = fracfit_json(&args);
    let curve = v["curve"].as_array().expect("curve");
    let column = |k: usize| -> Vec<f64> {
        curve
            .iter()
            .map(|p| p[k].as_f64().expect("number"))
            .collect()
    };
    let body = serde_json::json!({ "cmod_mm": column(0), "force_n": column(1) });
    let path =
        std::env::temp_dir().join(format!("fracfit-joint-{tag}-{}.json", std::process::id()));
    std::fs::write(&path, body.to_string()).expect("write");
    path
}

/// `fracfit calibrate ARGS`, which must fail: its stderr.
fn refused(args: &[&str]) -> String {
    let out = fracfit(&[&["calibrate"], args].concat());
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success(), "accepted: {args:?}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}

#[test]
fn calibrate_with_two_scenes_fits_one_material_and_reports_each_scene() {
    let (dct, seb) = (example("dct_homogeneous.json"), example("seb_asphalt.json"));
    let (a, b) = (twin(&dct, "dct"), twin(&seb, "seb"));
    let (a, b) = (a.display().to_string(), b.display().to_string());
    let scratch = tempfile::tempdir().expect("temp dir");
    let plot = scratch.path().join("joint.svg");
    let plot_arg = plot.display().to_string();
    let mut args = vec![
        "calibrate",
        "--scene",
        &dct,
        "--scene",
        &seb,
        "--data",
        &a,
        "--data",
        &b,
        "--set",
        TRUTH[0],
    ];
    let table_args = args.clone();
    args.extend(["--json", "--quiet", "--plot", &plot_arg]);
    let (v, _) = fracfit_json(&args);
    let value = |key: &str| v["parameters"][key]["value"].as_f64().expect(key);
    let errors = [
        value("strength_mpa") / 2.9 - 1.0,
        value("fracture_energy_j_m2") / 420.0 - 1.0,
    ];
    assert!(errors.iter().all(|e| e.abs() < 0.02), "{errors:?}");
    assert!(
        v.get("replicates").is_none(),
        "two scenes are not replicates"
    );
    let specimens = v["specimens"].as_array().expect("specimens");
    assert_eq!(specimens.len(), 2);
    assert_eq!(specimens[0]["scene"].as_str(), Some(dct.as_str()));
    assert_eq!(specimens[1]["scene"].as_str(), Some(seb.as_str()));
    assert_eq!(specimens[1]["curves"], serde_json::json!([1]));
    // Two measured curves, two fitted ones.
    let svg = std::fs::read_to_string(&plot).expect("plot written");
    assert_eq!(svg.matches("<polyline").count(), 4);
    assert!(
        svg.contains("fit: ") && svg.contains("seb_asphalt.json"),
        "{svg}"
    );
    let mut quiet = table_args;
    quiet.push("--quiet");
    let table = fracfit(&quiet);
    let stdout = String::from_utf8_lossy(&table.stdout);
    assert!(
        stdout.contains("scene ") && stdout.contains("seb_asphalt.json"),
        "{stdout}"
    );
    // Three curves for two scenes: refused before any run, naming --data.
    let two = ["--scene", &dct, "--scene", &seb];
    let stderr = refused(&[&two[..], &["--data", &a, "--data", &b, "--data", &a]].concat());
    assert!(
        stderr.contains("--data: 3 curve files for 2 --scene files"),
        "{stderr}"
    );
    assert!(!stderr.contains("calibrate: joint start"), "ran: {stderr}");
    // A phase's value with a homogeneous second scene: refused naming that scene.
    let case2 = example("dct_heterogeneous_case2.json");
    let stderr = refused(&[
        "--scene",
        &case2,
        "--scene",
        &seb,
        "--data",
        &a,
        "--data",
        &b,
        "--fit",
        "mastic.strength",
        "--set",
        TRUTH[0],
    ]);
    assert!(
        stderr.contains("scene[1]") && stderr.contains("needs a heterogeneous scene"),
        "{stderr}"
    );
    // Strength free in each scene, Gf shared: both scenes are of the one truth here.
    let (v, _) = fracfit_json(
        &[
            &["calibrate"],
            &two[..],
            &[
                "--data",
                &a,
                "--data",
                &b,
                "--set",
                TRUTH[0],
                "--per-scene",
                "strength",
            ],
            &["--json", "--quiet"],
        ]
        .concat(),
    );
    for key in ["strength_mpa@0", "strength_mpa@1"] {
        let s = v["parameters"][key]["value"].as_f64().expect(key);
        assert!((s / 2.9 - 1.0).abs() < 0.02, "{key} {s}");
    }
    assert!(
        v["parameters"].get("strength_mpa").is_none(),
        "{}",
        v["parameters"]
    );
    // A parameter of each scene needs several scenes, and must be fitted.
    let stderr = refused(&["--scene", &dct, "--data", &a, "--per-scene", "strength"]);
    assert!(
        stderr.contains("per_scene: needs several scenes"),
        "{stderr}"
    );
    let stderr = refused(
        &[
            &two[..],
            &["--data", &a, "--data", &b, "--per-scene", "youngs_modulus"],
        ]
        .concat(),
    );
    assert!(
        stderr.contains("youngs_modulus_gpa is not a fitted parameter"),
        "{stderr}"
    );
    let stderr = refused(&[&two[..], &["--data", &a, "--data", &b, "--per-scene", "x"]].concat());
    assert!(
        stderr.contains("--per-scene: unknown parameter 'x'"),
        "{stderr}"
    );
    // The beam's curve, its file saying so, given as a replicate of the DC(T): refused.
    let scratch = tempfile::tempdir().expect("temp dir");
    let said = scratch.path().join("joint-said.json");
    let mut text: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&b).expect("read")).expect("JSON");
    text["specimen"] = "SE(B)".into();
    std::fs::write(&said, text.to_string()).expect("write");
    let said = said.display().to_string();
    let stderr = refused(&["--scene", &dct, "--data", &a, "--data", &said]);
    assert!(
        stderr.contains(&format!("--data {said}: was measured on a seb specimen"))
            && stderr.contains("is a dct"),
        "{stderr}"
    );
    for p in [a, b, plot_arg, said] {
        let _ = std::fs::remove_file(p);
    }
}
