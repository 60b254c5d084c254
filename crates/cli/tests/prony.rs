//! `fracfit prony`: a Prony series from a dynamic-modulus table, run as a user would.

mod support {
    #[allow(dead_code)] // `example` is for the tests that read the bundled files.
    pub mod run;
}
use support::run::{fracfit, fracfit_json};

/// A master curve over 10⁻⁴–10⁴ Hz, three rows a decade, of a smooth spectrum (33 arms four
/// a decade, log-normal about 3 s, E∞ 0.1 GPa): |E*| (MPa) and phase (degrees) per row, and
/// the spectrum's glassy modulus (GPa).
fn master_curve() -> (String, f64) {
    let arms: Vec<(f64, f64)> = (0..=32)
        .map(|k| {
            let log_tau = -3.0 + f64::from(k) / 4.0;
            let z = (log_tau - 0.5) / 1.5;
            (1.33e9 * (-0.5 * z * z).exp(), 10f64.powf(log_tau))
        })
        .collect();
    let glassy_gpa = 1e-9 * (0.1e9 + arms.iter().map(|a| a.0).sum::<f64>());
    let mut text = String::from("frequency_hz,modulus_mpa,phase_deg\n");
    for k in 0..=24 {
        let f = 10f64.powf(-4.0 + f64::from(k) / 3.0);
        let w = 2.0 * std::f64::consts::PI * f;
        let (mut storage, mut loss) = (0.1e9, 0.0);
        for &(e, tau) in &arms {
            let wt = w * tau;
            storage += e * wt * wt / (1.0 + wt * wt);
            loss += e * wt / (1.0 + wt * wt);
        }
        let modulus_mpa = 1e-6 * storage.hypot(loss);
        let phase_deg = loss.atan2(storage).to_degrees();
        text.push_str(&format!("{f:e},{modulus_mpa:.6},{phase_deg:.6}\n"));
    }
    (text, glassy_gpa)
}

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("fracfit-{name}-{}.csv", std::process::id()));
    std::fs::write(&path, text).expect("write");
    path
}

#[test]
fn prony_fits_a_master_curve_and_prints_the_arms_in_gpa_and_s() {
    let (text, glassy_gpa) = master_curve();
    let path = write("master", &text);
    let (v, _) = fracfit_json(&["prony", path.to_str().expect("path"), "--json"]);
    let num = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k}: {v}"));
    println!(
        "{} terms: |E*| within {:.3} %, phase within {:.3}°, glassy {:.3} GPa (truth {glassy_gpa:.3})",
        v["terms"].as_array().map_or(0, Vec::len),
        num("max_modulus_error_pct"),
        num("max_phase_error_deg"),
        num("glassy_modulus_gpa")
    );
    assert_eq!(v["rows"], 25);
    assert!(num("max_modulus_error_pct") < 0.5, "{v}");
    assert!(num("max_phase_error_deg") < 0.2, "{v}");
    assert!(
        (num("glassy_modulus_gpa") / glassy_gpa - 1.0).abs() < 0.02,
        "{v}"
    );
    let terms = v["terms"].as_array().expect("terms");
    assert!(!terms.is_empty());
    for t in terms {
        assert!(t["modulus_gpa"].as_f64().is_some_and(|e| e > 0.0), "{t}");
        assert!(t["tau_s"].as_f64().is_some_and(|tau| tau > 0.0), "{t}");
    }
    // The table form names its units.
    let out = fracfit(&["prony", path.to_str().expect("path")]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains("tau (s)") && text.contains("E_i (GPa)"),
        "{text}"
    );
}

#[test]
fn prony_refuses_a_bad_table_naming_the_row_and_the_column() {
    let (good, _) = master_curve();
    let mut lines: Vec<String> = good.lines().map(str::to_string).collect();
    lines[2] = "1e-3,nan,30".into();
    for (text, says) in [
        (lines.join("\n"), "row 2, modulus_mpa"),
        (
            "frequency_hz,modulus_mpa\n1,100\n".to_string(),
            "phase_deg: no such column",
        ),
        (
            "frequency_hz,modulus_mpa,phase_deg\n1,100,30\n10,abc,20\n".to_string(),
            "row 2, modulus_mpa",
        ),
        (
            "frequency_hz,modulus_mpa,phase_deg\n1,100,30\n-10,200,20\n".to_string(),
            "row 1: frequency_hz",
        ),
    ] {
        let path = write("bad", &text);
        let out = fracfit(&["prony", path.to_str().expect("path")]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{text}");
        assert!(stderr.contains(says), "{says} not in: {stderr}");
    }
}
