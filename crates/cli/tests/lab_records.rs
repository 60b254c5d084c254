//! `fracfit calibrate` on a test machine's export (issue 37): by default E and the softening
//! law come from the data, the standard's figures are printed beside the fit, progress goes
//! through every stage, and a broken export is refused naming its line and column.

mod support {
    pub mod run;
}

use support::run::{example, fracfit, fracfit_json};

/// ASTM D7313's Gf of a lab file computed here on its own rows, independently of the
/// reader: tab-separated, force in kN (negative), CMOD in mm; trapezoids up to `end_mm` (the
/// reader's 0.1 kN point: in a tail falling 50 N/mm, a ±5 N ripple moves the first raw row
/// below 0.1 kN by up to 0.1 mm, so the end is checked apart), over the ligament (82.5 mm)
/// and thickness (50 mm). The
/// seating toe is compensated the textbook way (ASTM D638): below the last row of the
/// elastic stretch (10–15 % of the peak, where the bundled record is linear) the curve is the
/// least-squares line through that stretch, from where it meets zero force.
fn d7313_by_hand(text: &str, end_mm: f64) -> f64 {
    let rows: Vec<(f64, f64)> = text
        .lines()
        .filter_map(|l| {
            let cells: Vec<f64> = l.split('\t').map_while(|c| c.trim().parse().ok()).collect();
            (cells.len() == 5).then(|| (cells[3], -1e3 * cells[2]))
        })
        .collect();
    let peak_at = rows
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .map(|(i, _)| i)
        .expect("rows");
    let peak = rows[peak_at].1;
    let stretch: Vec<usize> = (0..peak_at)
        .filter(|&i| rows[i].1 >= 0.10 * peak && rows[i].1 <= 0.15 * peak)
        .collect();
    let m = stretch.len() as f64;
    let (mx, my) = stretch.iter().fold((0.0, 0.0), |(a, b), &i| {
        (a + rows[i].0 / m, b + rows[i].1 / m)
    });
    let (sxy, sxx) = stretch.iter().fold((0.0, 0.0), |(a, b), &i| {
        let (dx, dy) = (rows[i].0 - mx, rows[i].1 - my);
        (a + dx * dy, b + dx * dx)
    });
    let zero = mx - my * sxx / sxy;
    let k = *stretch.last().expect("an elastic stretch");
    // The reader's CMOD starts where the line meets zero force.
    let end = end_mm + zero;
    let triangle = 0.5 * rows[k].1 * (rows[k].0 - zero);
    let work: f64 = rows[k..]
        .windows(2)
        .filter(|w| w[1].0 <= end)
        .map(|w| 0.5 * (w[0].1 + w[1].1) * (w[1].0 - w[0].0))
        .sum();
    1e3 * (triangle + work) / (82.5 * 50.0)
}

#[test]
fn calibrate_by_default_chooses_e_and_the_law_and_prints_the_standard_figures() {
    let (scene, data) = (
        example("dct_homogeneous.json"),
        example("dct_lab_export.tsv"),
    );
    let (v, stderr) = fracfit_json(&[
        "calibrate",
        "--scene",
        &scene,
        "--data",
        &data,
        "--set",
        "packing.radius_mm=1.5",
        "--json",
    ]);
    let selection = &v["selection"];
    let laws: Vec<&str> = selection["candidates"]
        .as_array()
        .expect("candidates")
        .iter()
        .filter_map(|c| c["law"].as_str())
        .collect();
    assert_eq!(laws, ["linear", "bilinear", "exponential"]);
    assert_eq!(selection["chosen"], "bilinear", "{selection}");
    assert!(v["parameters"]["youngs_modulus_gpa"]["value"].is_number());
    assert_eq!(v["modulus"]["fitted"], true);
    assert_eq!(v["run"]["condensations"], 1, "{}", v["run"]);
    // Progress through every stage: the candidates' iterations and the profiles.
    for law in laws {
        assert!(
            stderr.contains(&format!("[{law}] joint start 1 iteration")),
            "{law}"
        );
    }
    assert!(stderr.contains("profile of strength_mpa"), "{stderr}");
    // The standard's Gf of the data, against an integration of the file's own rows.
    let text = std::fs::read_to_string(&data).expect("export");
    let measured = &v["standard"]["measured"];
    let end_mm = measured["end_cmod_mm"].as_f64().expect("end");
    // A ±40-row moving average of the export's force crosses 0.1 kN at 2.138 mm (after the
    // toe's 0.015 mm): the reader's end, filtered over fewer rows, lies within 0.05 mm.
    assert!((end_mm - 2.13).abs() <= 0.05, "end at {end_mm} mm");
    let by_hand = d7313_by_hand(&text, end_mm);
    let read = measured["fracture_energy_j_m2"]
        .as_f64()
        .expect("measured Gf");
    assert!(
        (read - by_hand).abs() <= 1e-3 * by_hand,
        "D7313 Gf {read} J/m² against {by_hand} by hand"
    );
    let t = v["standard"]["temperature_c"]
        .as_f64()
        .expect("temperature");
    assert!((t + 16.0).abs() < 0.1, "{t} °C");
}

#[test]
fn a_broken_export_is_refused_naming_its_line_and_column() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("broken");
    std::fs::create_dir_all(&dir).expect("dir");
    let good = std::fs::read_to_string(example("dct_lab_export.tsv")).expect("export");
    let lines: Vec<&str> = good.lines().collect();
    // Without the CMOD channel (the 4th column); time running back at line 400; only the
    // rows from 15 before the peak's (too few before it).
    let no_cmod: String = lines
        .iter()
        .map(|l| {
            let cells: Vec<&str> = l.split('\t').collect();
            if cells.len() == 5 {
                format!("{}\t{}\t{}\t{}\n", cells[0], cells[1], cells[2], cells[4])
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let time_back: String = lines
        .iter()
        .enumerate()
        .map(|(i, l)| {
            if i + 1 == 400 {
                format!("0.000{}\n", &l[l.find('\t').unwrap_or(0)..])
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    let peak_line = lines
        .iter()
        .enumerate()
        .filter_map(|(i, l)| Some((i, l.split('\t').nth(2)?.trim().parse::<f64>().ok()?)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
        .expect("a peak");
    let short: String = lines[..6]
        .iter()
        .chain(&lines[peak_line - 15..])
        .map(|l| format!("{l}\n"))
        .collect();
    for (name, text, says) in [
        (
            "no_cmod.tsv",
            no_cmod,
            "line 6: no CMOD column among 'Time (s)'",
        ),
        (
            "time_back.tsv",
            time_back,
            "line 400, column 'Time (s)': time goes back",
        ),
        ("short.tsv", short, "column 'Force (kN)': only"),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, text).expect("write");
        let out = fracfit(&[
            "calibrate",
            "--scene",
            &example("dct_homogeneous.json"),
            "--data",
            &path.to_string_lossy(),
            "--quiet",
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name} was accepted");
        assert!(stderr.contains(says), "{name}: {stderr}");
        assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    }
}
