//! `fracfit calibrate --realisations 2` on case 2 at a coarse radius: a short, budgeted fit of
//! the strength scale against the mean of two microstructure draws, whose band the JSON and
//! the picture carry.

mod support {
    pub mod run;
}

use support::run::{example, fracfit_json};

const COARSE: [&str; 3] = [
    "packing.radius_mm=1.5",
    "loading.max_cmod_mm=0.5",
    "solver.tolerance_of_strength=1e-3",
];

#[test]
fn calibrate_with_realisations_fits_their_mean_and_draws_their_band() {
    let scene = example("dct_heterogeneous_case2.json");
    let mut args = vec!["simulate", scene.as_str(), "--json", "--quiet"];
    for s in COARSE {
        args.extend(["--set", s]);
    }
    let (v, _) = fracfit_json(&args);
    let curve = v["curve"].as_array().expect("curve");
    let column = |k: usize| -> Vec<f64> { curve.iter().filter_map(|p| p[k].as_f64()).collect() };
    let scratch = tempfile::tempdir().expect("temp dir");
    let data = scratch.path().join("realisations.json");
    let body = serde_json::json!({ "cmod_mm": column(0), "force_n": column(1) });
    std::fs::write(&data, body.to_string()).expect("write");
    let scratch = tempfile::tempdir().expect("temp dir");
    let plot = scratch.path().join("realisations.svg");
    let (data_arg, plot_arg) = (data.display().to_string(), plot.display().to_string());
    let mut args = vec![
        "calibrate",
        "--scene",
        &scene,
        "--data",
        &data_arg,
        "--fit",
        "strength",
        "--realisations",
        "2",
        "--max-evals",
        "3",
        "--time-budget-s",
        "30",
        "--json",
        "--quiet",
        "--plot",
        &plot_arg,
    ];
    for s in COARSE {
        args.extend(["--set", s]);
    }
    let (v, _) = fracfit_json(&args);
    let band = &v["realisations"];
    assert_eq!(band["realisations"], 2, "{band}");
    assert_eq!(band["seeds"], serde_json::json!([1, 2]));
    let points = band["curve"].as_array().expect("band");
    assert!(points.len() > 20, "{band}");
    assert!(
        points
            .iter()
            .all(|p| p[2].as_f64() <= p[1].as_f64() && p[1].as_f64() <= p[3].as_f64()),
        "the band holds the mean"
    );
    // Measured, fitted (the mean) and the band's two edges.
    let svg = std::fs::read_to_string(&plot).expect("plot written");
    assert_eq!(svg.matches("<polyline").count(), 4, "{svg}");
    assert!(svg.contains("band, upper 95 %"), "{svg}");
    for p in [data, plot] {
        let _ = std::fs::remove_file(p);
    }
}
