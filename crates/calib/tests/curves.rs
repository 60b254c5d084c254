//! The measured-curve reader, table-driven: lab formats that must load, and malformed files
//! that must fail naming the line and column.

use fracfit_calib::curve::{
    ColumnChoice, CurveError, Filter, ForceUnit, MeasuredCurve, ReadOptions,
};

/// A typical force–CMOD shape: F = peak·(c/cp)·e^(1 − c/cp), `n` points to 10·cp.
fn shape(n: usize, peak: f64, cp: f64) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let c = 10.0 * cp * i as f64 / (n - 1) as f64;
            (c, peak * (c / cp) * (1.0 - c / cp).exp())
        })
        .collect()
}

/// Rows of `shape` formatted by `row`, after a header and preamble.
fn file(preamble: &str, header: &str, n: usize, row: impl Fn(f64, f64) -> String) -> String {
    let mut s = String::from(preamble);
    s.push_str(header);
    s.push('\n');
    for (c, f) in shape(n, 3.5, 0.2) {
        s.push_str(&row(c, f));
        s.push('\n');
    }
    s
}

fn comma(c: f64, f: f64) -> String {
    format!("{c:.5},{f:.5}")
}

/// Replaces line `line` (1-based) of `text`.
fn with_line(text: &str, line: usize, new: &str) -> String {
    text.lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == line { new } else { l })
        .collect::<Vec<_>>()
        .join("\n")
}

enum Expect {
    /// Loads; peak force (N) and a check on the source.
    Loads(f64, fn(&MeasuredCurve) -> bool),
    /// Fails at this line and column, with this in the message.
    Fails(Option<usize>, Option<&'static str>, &'static str),
}

struct Case {
    name: &'static str,
    text: String,
    options: ReadOptions,
    expect: Expect,
}

fn gregoire() -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/gregoire2013_beam4_half_notched_load_cmod_envelope.csv"
    );
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The envelope file's rows (CMOD mm, load_min N, load_max N), read here with the `csv`
/// crate independently of the reader under test.
fn gregoire_rows() -> Vec<(f64, f64, f64)> {
    let text = gregoire();
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    reader
        .records()
        .map(|r| {
            let r = r.expect("a row");
            let v = |i: usize| r[i].parse::<f64>().expect("a number");
            (v(0), v(1), v(2))
        })
        .collect()
}

/// The largest of `f` over the file's rows.
fn gregoire_max(f: impl Fn(&(f64, f64, f64)) -> f64) -> f64 {
    gregoire_rows().iter().map(f).fold(f64::MIN, f64::max)
}

fn cases() -> Vec<Case> {
    let plain = file("", "CMOD (mm),Force (kN)", 250, comma);
    let default = ReadOptions::default;
    let mut out = vec![
        Case {
            name: "a preamble line states the specimen type",
            text: file(
                "Specimen: 12-3A\nSpecimen type: SE(B)\n",
                "CMOD (mm),Force (kN)",
                250,
                comma,
            ),
            options: default(),
            expect: Expect::Loads(3500.0, |c| {
                c.source.specimen == Some(fracfit_calib::curve::SpecimenKind::Seb)
            }),
        },
        Case {
            name: "no preamble, no specimen type",
            text: plain.clone(),
            options: default(),
            expect: Expect::Loads(3500.0, |c| c.source.specimen.is_none()),
        },
        Case {
            name: "a JSON curve's specimen that is none",
            text: r#"{"cmod_mm": [0, 0.1], "force_n": [0, 1], "specimen": "disk"}"#.into(),
            options: default(),
            expect: Expect::Fails(None, Some("specimen"), "not a specimen type"),
        },
        Case {
            name: "comma, kN from the header",
            text: plain.clone(),
            options: default(),
            expect: Expect::Loads(3500.0, |c| c.source.force_unit.starts_with("kN")),
        },
        Case {
            name: "semicolon, decimal comma, preamble, time column, Load [N]",
            text: file(
                "Machine: MTS 810\nOperator; J. Doe\nDate: 2026-12-13\n",
                "Time (s);CMOD (mm);Load [N]",
                250,
                |c, f| format!("{:.2};{c:.5};{:.2}", c / 0.017, f * 1e3).replace('.', ","),
            ),
            options: default(),
            expect: Expect::Loads(3500.0, |c| {
                c.source.decimal_comma && c.source.preamble_lines == 3
            }),
        },
        Case {
            name: "tab separated, force recorded negative",
            text: file("", "CMOD (mm)\tForce (kN)", 250, |c, f| {
                format!("{c}\t{}", -f)
            }),
            options: default(),
            expect: Expect::Loads(3500.0, |c| {
                c.source.sign_flipped && c.source.delimiter.as_deref() == Some("\t")
            }),
        },
        Case {
            name: "CMOD in µm",
            text: file("", "CMOD (µm),Force (kN)", 250, |c, f| {
                format!("{},{f}", c * 1e3)
            }),
            options: default(),
            expect: Expect::Loads(3500.0, |c| (c.summary().cmod_at_peak_mm - 0.2).abs() < 0.02),
        },
        Case {
            name: "no force unit, stated by the caller",
            text: file("", "cmod,force", 250, |c, f| format!("{c},{f}")),
            options: ReadOptions {
                force_unit: Some(ForceUnit::Kilonewton),
                ..default()
            },
            expect: Expect::Loads(3500.0, |c| c.source.force_unit.contains("caller")),
        },
        Case {
            name: "rows out of order and repeated CMODs",
            text: {
                let mut lines: Vec<String> = plain.lines().map(str::to_string).collect();
                lines.swap(3, 4);
                let dup = lines[10].clone();
                lines.insert(11, dup);
                lines.join("\n")
            },
            options: default(),
            expect: Expect::Loads(3500.0, |c| {
                c.source.reordered && c.source.duplicates_merged == 1
            }),
        },
        Case {
            name: "seating load of 0.2 kN before zeroing the gauge",
            // A linear rise to 3.5 kN at 0.2 mm, then decay; the gauge was zeroed at 0.2 kN,
            // 0.2/17.5 mm into it.
            text: file("", "CMOD (mm),Force (kN)", 400, |c, _| {
                let t = c + 0.2 / 17.5;
                let f = if t <= 0.2 {
                    17.5 * t
                } else {
                    3.5 * (-(t - 0.2) / 0.3).exp()
                };
                comma(c, f)
            }),
            options: default(),
            expect: Expect::Loads(3500.0, |c| {
                (c.source.seating_force_n - 200.0).abs() < 5.0
                    && (c.source.cmod_shift_mm - 0.2 / 17.5).abs() < 1e-4
                    && c.force_n[0] == 0.0
            }),
        },
        Case {
            name: "Grégoire envelope: mean of load_min and load_max",
            text: gregoire(),
            options: default(),
            expect: Expect::Loads(gregoire_max(|r| 0.5 * (r.1 + r.2)), |c| {
                c.source.force_columns == ["load_min", "load_max"] && c.source.reordered
            }),
        },
        Case {
            name: "Grégoire envelope: the load_max column by name",
            text: gregoire(),
            options: ReadOptions {
                column: ColumnChoice::Named("load_max".into()),
                ..default()
            },
            expect: Expect::Loads(gregoire_max(|r| r.2), |c| {
                c.source.force_columns == ["load_max"]
            }),
        },
        Case {
            name: "regression_a_load_line_displacement_column_was_read_as_the_force",
            text: file(
                "",
                "Time (s),Load line displacement (mm),CMOD (mm),Load (kN)",
                250,
                |c, f| format!("{:.3},{:.5},{c:.5},{f:.5}", 10.0 * c, 0.8 * c),
            ),
            options: default(),
            expect: Expect::Loads(3500.0, |c| {
                c.source.force_columns == ["Load (kN)"] && c.source.cmod_column == "CMOD (mm)"
            }),
        },
        Case {
            name: "quoted fields, semicolons and a decimal comma",
            text: file("", "\"CMOD (mm)\";\"Force (kN)\"", 250, |c, f| {
                format!("\"{c:.5}\";\"{f:.5}\"").replace('.', ",")
            }),
            options: default(),
            expect: Expect::Loads(3500.0, |c| {
                c.source.decimal_comma && c.source.delimiter.as_deref() == Some(";")
            }),
        },
        Case {
            name: "JSON in N",
            text: json("force_n", 1e3),
            options: default(),
            expect: Expect::Loads(3500.0, |c| c.source.format == "json"),
        },
        Case {
            name: "JSON in kN",
            text: json("force_kn", 1.0),
            options: default(),
            expect: Expect::Loads(3500.0, |c| c.source.force_unit.starts_with("kN")),
        },
    ];
    out.extend(malformed(&plain));
    out
}

fn json(field: &str, scale: f64) -> String {
    let (c, f): (Vec<f64>, Vec<f64>) = shape(250, 3.5, 0.2)
        .into_iter()
        .map(|(c, f)| (c, f * scale))
        .unzip();
    format!(
        "{{\"cmod_mm\": {}, \"{field}\": {}}}",
        serde_json::to_string(&c).unwrap_or_default(),
        serde_json::to_string(&f).unwrap_or_default()
    )
}

fn malformed(plain: &str) -> Vec<Case> {
    let default = ReadOptions::default;
    vec![
        Case {
            name: "a word where a number should be",
            text: with_line(plain, 8, "0.02373,abc"),
            options: default(),
            expect: Expect::Fails(Some(8), Some("Force (kN)"), "'abc' is not a number"),
        },
        Case {
            name: "NaN in a cell",
            text: with_line(plain, 12, "NaN,1.0"),
            options: default(),
            expect: Expect::Fails(Some(12), Some("CMOD (mm)"), "not a finite number"),
        },
        Case {
            name: "a short row",
            text: with_line(plain, 5, "0.0102"),
            options: default(),
            expect: Expect::Fails(Some(5), Some("Force (kN)"), "missing"),
        },
        Case {
            name: "fewer than 20 points",
            text: file("", "CMOD (mm),Force (kN)", 12, comma),
            options: default(),
            expect: Expect::Fails(Some(13), None, "at least 20"),
        },
        Case {
            name: "no peak: force still rising",
            text: file("", "CMOD (mm),Force (kN)", 250, |c, _| comma(c, 1.0 + c)),
            options: default(),
            expect: Expect::Fails(Some(251), Some("Force (kN)"), "no peak"),
        },
        Case {
            name: "CMOD decreasing overall",
            text: file("", "CMOD (mm),Force (kN)", 250, |c, f| comma(2.0 - c, f)),
            options: default(),
            expect: Expect::Fails(Some(251), Some("CMOD (mm)"), "does not increase"),
        },
        Case {
            name: "every force zero",
            text: file("", "CMOD (mm),Force (kN)", 250, |c, _| comma(c, 0.0)),
            options: default(),
            expect: Expect::Fails(None, Some("Force (kN)"), "every force is zero"),
        },
        Case {
            name: "no header naming CMOD and force",
            text: file("", "x,y", 250, comma),
            options: default(),
            expect: Expect::Fails(None, None, "no header line"),
        },
        Case {
            name: "unknown force unit",
            text: file("", "CMOD (mm),Force (tonnes)", 250, comma),
            options: default(),
            expect: Expect::Fails(Some(1), Some("Force (tonnes)"), "unknown force unit"),
        },
        Case {
            name: "several force columns and no choice",
            text: file("", "CMOD (mm),Force A (kN),Force B (kN)", 250, |c, f| {
                format!("{c},{f},{f}")
            }),
            options: default(),
            expect: Expect::Fails(Some(1), None, "several force columns"),
        },
        Case {
            name: "a named column that is not there",
            text: plain.to_string(),
            options: ReadOptions {
                column: ColumnChoice::Named("load_mean".into()),
                ..default()
            },
            expect: Expect::Fails(Some(1), Some("load_mean"), "no such column"),
        },
        Case {
            name: "a machine export without its CMOD channel",
            text: file("Test: ASTM D7313\n", "Time (s),Force (kN)", 250, comma),
            options: default(),
            expect: Expect::Fails(
                Some(2),
                None,
                "no CMOD column among 'Time (s)', 'Force (kN)'",
            ),
        },
        Case {
            name: "time running backwards",
            text: file("", "Time (s),CMOD (mm),Force (kN)", 250, |c, f| {
                // Row 35 (line 36, CMOD 0.2731 mm) goes back 2 s.
                let t = c / 0.017 - if (c - 0.27310).abs() < 1e-4 { 2.0 } else { 0.0 };
                format!("{t:.3},{c:.5},{f:.5}")
            }),
            options: default(),
            expect: Expect::Fails(Some(36), Some("Time (s)"), "time goes back"),
        },
        Case {
            name: "fewer than 20 points before the peak",
            text: file("", "CMOD (mm),Force (kN)", 150, comma),
            options: default(),
            expect: Expect::Fails(Some(17), Some("Force (kN)"), "points before the peak"),
        },
        Case {
            name: "JSON with a null force",
            text: json("force_n", 1e3).replacen("\"force_n\": [0.0", "\"force_n\": [null", 1),
            options: default(),
            expect: Expect::Fails(None, Some("force_n[0]"), "null or not finite"),
        },
    ]
}

fn check_error(name: &str, e: &CurveError, line: Option<usize>, column: Option<&str>, text: &str) {
    assert_eq!(e.line, line, "{name}: line in '{e}'");
    assert_eq!(e.column.as_deref(), column, "{name}: column in '{e}'");
    assert!(e.reason.contains(text), "{name}: '{e}' should say '{text}'");
    if let Some(l) = line {
        assert!(
            e.to_string().contains(&format!("line {l}")),
            "{name}: '{e}'"
        );
    }
}

#[test]
fn lab_formats_load_and_malformed_files_name_line_and_column() {
    let cases = cases();
    assert!(cases.len() >= 12);
    for case in &cases {
        let got = MeasuredCurve::read(&case.text, &case.options);
        match (&case.expect, got) {
            (Expect::Loads(peak_n, check), Ok(c)) => {
                let s = c.summary();
                assert!(
                    (s.peak_force_n - peak_n).abs() < 0.01 * peak_n,
                    "{}: peak {} N, expected {peak_n}",
                    case.name,
                    s.peak_force_n
                );
                assert!(check(&c), "{}: source {:?}", case.name, c.source);
                assert!(
                    c.cmod_mm.windows(2).all(|w| w[1] > w[0]) && c.cmod_mm[0] >= 0.0,
                    "{}: CMOD not increasing from ≥ 0",
                    case.name
                );
            }
            (Expect::Fails(line, column, text), Err(e)) => {
                println!("{}: {e}", case.name);
                check_error(case.name, &e, *line, *column, text);
            }
            (Expect::Loads(..), Err(e)) => panic!("{}: refused: {e}", case.name),
            (Expect::Fails(..), Ok(c)) => panic!("{}: loaded {:?}", case.name, c.summary()),
        }
    }
}

#[test]
fn gregoire_mean_is_the_mean_of_the_envelope_columns() {
    let text = gregoire();
    // Unfiltered: every kept point is then a CMOD of the file.
    let read = |column: ColumnChoice| {
        MeasuredCurve::read(
            &text,
            &ReadOptions {
                column,
                filter: Filter::None,
                ..ReadOptions::default()
            },
        )
        .expect("loads")
    };
    let mean = read(ColumnChoice::Mean);
    let lo = read(ColumnChoice::Named("load_min".into()));
    let hi = read(ColumnChoice::Named("load_max".into()));
    let (m, l, h) = (mean.summary(), lo.summary(), hi.summary());
    assert!(l.peak_force_n < m.peak_force_n && m.peak_force_n < h.peak_force_n);
    // Peaks against the file's own largest values (rows repeating a CMOD are averaged by the
    // reader, so allow 0.5 %).
    let near = |got: f64, want: f64| (got - want).abs() <= 0.005 * want;
    let (want_lo, want_hi) = (gregoire_max(|r| r.1), gregoire_max(|r| r.2));
    assert!(
        near(l.peak_force_n, want_lo),
        "{} vs {want_lo}",
        l.peak_force_n
    );
    assert!(
        near(h.peak_force_n, want_hi),
        "{} vs {want_hi}",
        h.peak_force_n
    );
    // Every point of the mean curve is the mean of the two columns over the rows at its CMOD
    // (the reader shifted CMOD by `cmod_shift_mm` for the seating load).
    let rows = gregoire_rows();
    let shift = mean.source.cmod_shift_mm;
    let mut checked = 0;
    for (&c, &f) in mean.cmod_mm.iter().zip(&mean.force_n) {
        let raw = c - shift;
        let at: Vec<f64> = rows
            .iter()
            .filter(|r| (r.0 - raw).abs() <= 1e-12)
            .map(|r| 0.5 * (r.1 + r.2))
            .collect();
        if at.is_empty() {
            // Only the origin the seating correction prepends has no row.
            assert!(c == 0.0 && f == 0.0, "no row at CMOD {raw} mm");
            continue;
        }
        let want = at.iter().sum::<f64>() / at.len() as f64;
        assert!(
            (f - want).abs() <= 1e-9 * want.abs().max(1.0),
            "{f} vs {want} at {raw}"
        );
        checked += 1;
    }
    assert!(
        checked + 1 >= mean.cmod_mm.len() && checked > 5000,
        "{checked}"
    );
    let last = rows.iter().map(|r| r.0).fold(f64::MIN, f64::max);
    assert!(
        (m.final_cmod_mm - (last + shift)).abs() < 1e-12,
        "{}",
        m.final_cmod_mm
    );
}
