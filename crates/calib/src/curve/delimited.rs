//! Delimited text as lab machines write it: comma, semicolon or tab separated, quoted or
//! not, with a decimal comma, preamble lines before the header and `#` comment lines. The
//! `csv` crate tokenises; this module finds the header, the columns and their units.

use csv::{ReaderBuilder, StringRecord};

use super::SpecimenKind;

use super::clean::clean;
use super::{
    ColumnChoice, CurveError, CurveSource, MeasuredCurve, PREAMBLE_KEPT, ReadOptions, Rows,
};

/// One column of the header: its name and unit.
struct Column {
    name: String,
    unit: Option<String>,
}

fn parse_header(fields: &[String]) -> Vec<Column> {
    fields
        .iter()
        .map(|f| {
            let name = f.trim().to_string();
            let unit = ['(', '['].iter().find_map(|&open| {
                let close = if open == '(' { ')' } else { ']' };
                let a = name.find(open)?;
                let b = name[a..].find(close)? + a;
                Some(name[a + 1..b].trim().to_string())
            });
            Column { name, unit }
        })
        .collect()
}

fn is_cmod(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.contains("cmod") || n.contains("crack mouth") || n.contains("opening")
}

/// A time column: `Time (s)`, `Elapsed time`, not a force or CMOD.
fn is_time(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.contains("time") && !is_force(name) && !is_cmod(name)
}

/// A temperature column: `Temperature (°C)`, `Temp`.
fn is_temperature(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.contains("temp") && !is_force(name) && !is_cmod(name) && !n.contains("time")
}

/// A time column's scale to seconds.
fn time_scale(unit: Option<&str>) -> f64 {
    match unit.map(|u| u.to_ascii_lowercase()).as_deref() {
        Some("ms") => 1e-3,
        Some("min") => 60.0,
        _ => 1.0,
    }
}

/// A force column says "force" or "load" and is not a displacement: "Load line
/// displacement" (LLD) is a length.
fn is_force(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    let length = [
        "displacement",
        "disp",
        "deflection",
        "opening",
        "position",
        "stroke",
    ]
    .iter()
    .any(|w| n.contains(w));
    (n.contains("force") || n.contains("load")) && !length && !is_cmod(name)
}

/// The fields of one line, tokenised as CSV (quotes honoured).
fn fields_of(line: &str, delimiter: u8) -> Vec<String> {
    let mut reader = ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(delimiter)
        .from_reader(line.as_bytes());
    let mut record = StringRecord::new();
    match reader.read_record(&mut record) {
        Ok(true) => record.iter().map(str::to_string).collect(),
        // A `&str` is UTF-8 and the reader is flexible: nothing to refuse, and an empty line
        // has no fields.
        Ok(false) | Err(_) => Vec::new(),
    }
}

/// The header line: the first line naming a CMOD column and a force column, and its
/// delimiter.
fn find_header(lines: &[&str]) -> Option<(usize, u8, Vec<String>)> {
    lines.iter().enumerate().find_map(|(i, line)| {
        if line.trim_start().starts_with('#') {
            return None;
        }
        [b'\t', b';', b','].into_iter().find_map(|d| {
            let fields = fields_of(line, d);
            (fields.len() >= 2
                && fields.iter().any(|f| is_cmod(f))
                && fields.iter().any(|f| is_force(f)))
            .then_some((i, d, fields))
        })
    })
}

/// Why no header was found: a line naming a force column but no CMOD column (a machine's
/// export without the clip gauge's channel) is named with its columns; else no header.
fn missing_column(lines: &[&str]) -> CurveError {
    let named = lines.iter().enumerate().find_map(|(i, line)| {
        [b'\t', b';', b','].into_iter().find_map(|d| {
            let fields = fields_of(line, d);
            (fields.len() >= 2 && fields.iter().any(|f| is_force(f))).then_some((i, fields))
        })
    });
    match named {
        Some((i, fields)) => CurveError::new(
            Some(i + 1),
            None,
            format!(
                "no CMOD column among {} (a column named 'CMOD', 'crack mouth' or 'opening')",
                fields
                    .iter()
                    .map(|f| format!("'{}'", f.trim()))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ),
        None => CurveError::new(
            None,
            None,
            "no header line naming a CMOD column ('CMOD', 'crack mouth', 'opening') and a \
             force column ('force', 'load')",
        ),
    }
}

fn parse_number(cell: &str, decimal_comma: bool) -> Option<f64> {
    let t = cell.trim();
    if decimal_comma {
        t.replace(',', ".").parse::<f64>().ok()
    } else {
        t.parse::<f64>().ok()
    }
}

fn cmod_scale(unit: Option<&str>, line: usize, name: &str) -> Result<f64, CurveError> {
    match unit.map(|u| u.to_ascii_lowercase()) {
        None => Ok(1.0),
        Some(u) => match u.as_str() {
            "mm" => Ok(1.0),
            "µm" | "um" | "μm" | "micron" => Ok(1e-3),
            "m" => Ok(1e3),
            "in" | "inch" => Ok(25.4),
            _ => Err(CurveError::new(
                Some(line),
                Some(name),
                format!("unknown CMOD unit '{u}' (use mm, µm, m or in)"),
            )),
        },
    }
}

fn force_unit_of(unit: Option<&str>, line: usize, name: &str) -> Result<Option<f64>, CurveError> {
    match unit.map(|u| u.to_ascii_lowercase()) {
        None => Ok(None),
        Some(u) => match u.as_str() {
            "n" => Ok(Some(1.0)),
            "kn" => Ok(Some(1e3)),
            "lbf" | "lb" => Ok(Some(4.448_221_615)),
            "kip" => Ok(Some(4_448.221_615)),
            _ => Err(CurveError::new(
                Some(line),
                Some(name),
                format!("unknown force unit '{u}' (use N, kN, lbf or kip)"),
            )),
        },
    }
}

/// The force columns to use, by the caller's choice.
fn choose_force_columns(
    columns: &[Column],
    choice: &ColumnChoice,
    line: usize,
) -> Result<Vec<usize>, CurveError> {
    let force: Vec<usize> = (0..columns.len())
        .filter(|&i| is_force(&columns[i].name))
        .collect();
    let names = || {
        force
            .iter()
            .map(|&i| columns[i].name.clone())
            .collect::<Vec<_>>()
            .join(", ")
    };
    match choice {
        ColumnChoice::Named(want) => columns
            .iter()
            .position(|c| c.name.eq_ignore_ascii_case(want))
            .map(|i| vec![i])
            .ok_or_else(|| {
                CurveError::new(
                    Some(line),
                    Some(want),
                    format!("no such column; force columns are: {}", names()),
                )
            }),
        ColumnChoice::Mean => Ok(force),
        ColumnChoice::Auto if force.len() == 1 => Ok(force),
        ColumnChoice::Auto => {
            let find = |tag: &str| {
                force
                    .iter()
                    .copied()
                    .find(|&i| columns[i].name.to_ascii_lowercase().contains(tag))
            };
            match (find("min"), find("max")) {
                (Some(a), Some(b)) if force.len() == 2 => Ok(vec![a, b]),
                _ => Err(CurveError::new(
                    Some(line),
                    None,
                    format!(
                        "several force columns ({}); choose one by name, or \"mean\"",
                        names()
                    ),
                )),
            }
        }
    }
}

/// The data rows after the header: each with its file line (1-based). Blank and `#` lines
/// are skipped.
fn data_records(
    lines: &[&str],
    header_at: usize,
    delimiter: u8,
) -> Result<Vec<(usize, StringRecord)>, CurveError> {
    let body = lines[header_at + 1..].join("\n");
    let mut reader = ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(delimiter)
        .from_reader(body.as_bytes());
    let mut out = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map(|p| header_at + 1 + p.line() as usize);
            CurveError::new(line, None, format!("unreadable row: {e}"))
        })?;
        let line = header_at + 1 + record.position().map_or(0, |p| p.line() as usize);
        let blank = record.iter().all(|f| f.trim().is_empty());
        let comment = record
            .get(0)
            .is_some_and(|f| f.trim_start().starts_with('#'));
        if !blank && !comment {
            out.push((line, record));
        }
    }
    Ok(out)
}

/// One number of a row, finite, or an error naming the line and column.
fn cell(
    record: &StringRecord,
    line: usize,
    column: &Column,
    index: usize,
    decimal_comma: bool,
) -> Result<f64, CurveError> {
    let name = column.name.as_str();
    let raw = record.get(index).ok_or_else(|| {
        CurveError::new(
            Some(line),
            Some(name),
            format!("missing: the row has {} fields", record.len()),
        )
    })?;
    let v = parse_number(raw, decimal_comma).ok_or_else(|| {
        CurveError::new(
            Some(line),
            Some(name),
            format!("'{}' is not a number", raw.trim()),
        )
    })?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(CurveError::new(
            Some(line),
            Some(name),
            format!("'{}' is not a finite number", raw.trim()),
        ))
    }
}

pub(super) fn read_csv(text: &str, options: &ReadOptions) -> Result<MeasuredCurve, CurveError> {
    let lines: Vec<&str> = text.lines().collect();
    let (header_at, delimiter, header) =
        find_header(&lines).ok_or_else(|| missing_column(&lines))?;
    let header_line = header_at + 1;
    let columns = parse_header(&header);
    let cmod_col = columns
        .iter()
        .position(|c| is_cmod(&c.name))
        .ok_or_else(|| CurveError::new(Some(header_line), None, "no CMOD column"))?;
    let force_cols = choose_force_columns(&columns, &options.column, header_line)?;
    let cmod_name = columns[cmod_col].name.clone();
    let cmod_to_mm = cmod_scale(columns[cmod_col].unit.as_deref(), header_line, &cmod_name)?;
    let mut header_unit = None;
    for &i in &force_cols {
        let u = force_unit_of(columns[i].unit.as_deref(), header_line, &columns[i].name)?;
        header_unit = header_unit.or(u);
    }
    let data = data_records(&lines, header_at, delimiter)?;
    // A decimal comma is only possible when commas do not separate fields.
    let decimal_comma = delimiter != b','
        && data
            .iter()
            .take(50)
            .any(|(_, r)| r.iter().any(|f| f.contains(',')));
    let time_col = columns.iter().position(|c| is_time(&c.name));
    let temperature_col = columns.iter().position(|c| is_temperature(&c.name));
    let mut rows = Rows {
        lines: Vec::with_capacity(data.len()),
        cmod: Vec::with_capacity(data.len()),
        force: Vec::with_capacity(data.len()),
        time: time_col.map(|_| Vec::with_capacity(data.len())),
        temperature: temperature_col.map(|_| Vec::with_capacity(data.len())),
        filter: options.filter,
    };
    let to_s = time_col.map_or(1.0, |i| time_scale(columns[i].unit.as_deref()));
    for (line, record) in &data {
        let c = cell(record, *line, &columns[cmod_col], cmod_col, decimal_comma)? * cmod_to_mm;
        let mut sum = 0.0;
        for &i in &force_cols {
            sum += cell(record, *line, &columns[i], i, decimal_comma)?;
        }
        if let (Some(i), Some(time)) = (time_col, rows.time.as_mut()) {
            let t = cell(record, *line, &columns[i], i, decimal_comma)? * to_s;
            if let Some(&before) = time.last().filter(|&&b| t < b) {
                return Err(CurveError::new(
                    Some(*line),
                    Some(&columns[i].name),
                    format!("time goes back, from {before} s to {t} s: rows must be in time order"),
                ));
            }
            time.push(t);
        }
        if let (Some(i), Some(temp)) = (temperature_col, rows.temperature.as_mut()) {
            temp.push(cell(record, *line, &columns[i], i, decimal_comma)?);
        }
        rows.lines.push(*line);
        rows.cmod.push(c);
        rows.force.push(sum / force_cols.len() as f64);
    }
    let mut source = CurveSource {
        format: "csv".into(),
        delimiter: Some(char::from(delimiter).to_string()),
        decimal_comma,
        preamble_lines: header_at,
        cmod_column: cmod_name,
        force_columns: force_cols
            .iter()
            .map(|&i| columns[i].name.clone())
            .collect(),
        cmod_unit: columns[cmod_col]
            .unit
            .clone()
            .unwrap_or_else(|| "mm".into()),
        specimen: lines[..header_at]
            .iter()
            .find_map(|l| SpecimenKind::of_preamble(l)),
        time_column: time_col.map(|i| columns[i].name.clone()),
        temperature_column: temperature_col.map(|i| columns[i].name.clone()),
        preamble: lines[..header_at]
            .iter()
            .take(PREAMBLE_KEPT)
            .map(|l| l.trim_end().to_string())
            .collect(),
        ..CurveSource::default()
    };
    let scale = match (header_unit, options.force_unit) {
        (Some(s), _) => {
            source.force_unit = format!("{} (header)", unit_name(s));
            s
        }
        (None, Some(u)) => {
            source.force_unit = format!("{} (caller)", unit_name(u.to_newton()));
            u.to_newton()
        }
        (None, None) => {
            // Specimens of these tests peak at 0.5–10 kN: a peak below 100 means kN.
            let peak = rows.force.iter().fold(0.0_f64, |m, f| m.max(f.abs()));
            let s = if peak > 0.0 && peak < 100.0 { 1e3 } else { 1.0 };
            source.force_unit = format!("{} (guessed from magnitude)", unit_name(s));
            source.warnings.push(format!(
                "the force unit is not stated; {} assumed from the peak of {peak}",
                unit_name(s)
            ));
            s
        }
    };
    rows.force.iter_mut().for_each(|f| *f *= scale);
    clean(rows, source)
}

fn unit_name(scale: f64) -> &'static str {
    if scale == 1.0 {
        "N"
    } else if scale == 1e3 {
        "kN"
    } else if scale < 10.0 {
        "lbf"
    } else {
        "kip"
    }
}
