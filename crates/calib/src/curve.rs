//! Measured force–CMOD curves as lab machines write them, and their cleaning.
//!
//! CSV: comma, semicolon or tab separated, decimal comma, preamble lines before the header,
//! headers such as `CMOD (mm)`, `Force (kN)`, `Load [N]`, `Time (s)`. JSON:
//! `{ "cmod_mm": [...], "force_n": [...] }` (or `force_kn`). Every error names where.

use fracfit_specimen::simulate::area;
use serde::{Deserialize, Serialize};

/// Fewest points a curve may have.
pub const MIN_POINTS: usize = 20;

/// Why a curve was refused: where (line and column, 1-based, when known) and what.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize)]
#[error("{}{reason}", location(*.line, .column.as_deref()))]
pub struct CurveError {
    /// Line of the file (1-based), if the error is on one.
    pub line: Option<usize>,
    /// Column (header name, or JSON field), if the error is in one.
    pub column: Option<String>,
    /// What is wrong.
    pub reason: String,
}

fn location(line: Option<usize>, column: Option<&str>) -> String {
    match (line, column) {
        (Some(l), Some(c)) => format!("line {l}, column '{c}': "),
        (Some(l), None) => format!("line {l}: "),
        (None, Some(c)) => format!("column '{c}': "),
        (None, None) => String::new(),
    }
}

impl CurveError {
    fn new(line: Option<usize>, column: Option<&str>, reason: impl Into<String>) -> Self {
        Self {
            line,
            column: column.map(str::to_string),
            reason: reason.into(),
        }
    }
}

/// Force unit of a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ForceUnit {
    /// newton
    #[serde(rename = "N")]
    Newton,
    /// kilonewton
    #[serde(rename = "kN")]
    Kilonewton,
}

impl ForceUnit {
    fn to_newton(self) -> f64 {
        match self {
            Self::Newton => 1.0,
            Self::Kilonewton => 1e3,
        }
    }

    /// Parses `N` or `kN` (any case).
    pub fn parse(text: &str) -> Option<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "n" => Some(Self::Newton),
            "kn" => Some(Self::Kilonewton),
            _ => None,
        }
    }
}

/// Which force column to use when a file has several (an envelope of replicates).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum ColumnChoice {
    /// The only force column, or the mean of a `min`/`max` pair.
    #[default]
    Auto,
    /// The mean of every force column.
    Mean,
    /// The column with this header (case-insensitive).
    Named(String),
}

impl ColumnChoice {
    /// `"mean"`, `"auto"`, or a column name.
    pub fn parse(text: &str) -> Self {
        match text.trim().to_ascii_lowercase().as_str() {
            "auto" | "" => Self::Auto,
            "mean" => Self::Mean,
            _ => Self::Named(text.trim().to_string()),
        }
    }
}

/// What the caller states about a file.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReadOptions {
    /// Force unit when the header does not say (the header wins if it does).
    pub force_unit: Option<ForceUnit>,
    /// Which force column.
    pub column: ColumnChoice,
}

/// What was found in the file and done to it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CurveSource {
    /// `"csv"` or `"json"`.
    pub format: String,
    /// Field separator found (`","`, `";"`, `"\t"`).
    pub delimiter: Option<String>,
    /// Whether numbers used a decimal comma.
    pub decimal_comma: bool,
    /// Lines before the header.
    pub preamble_lines: usize,
    /// CMOD column header.
    pub cmod_column: String,
    /// Force column headers used.
    pub force_columns: Vec<String>,
    /// Force unit used, and where it came from (`header`, `caller`, `guessed from magnitude`).
    pub force_unit: String,
    /// CMOD unit found in the header (`mm` when none).
    pub cmod_unit: String,
    /// Data rows read.
    pub rows: usize,
    /// Whether the force sign was flipped (recorded negative).
    pub sign_flipped: bool,
    /// Rows merged because they repeated a CMOD.
    pub duplicates_merged: usize,
    /// Whether rows were out of CMOD order.
    pub reordered: bool,
    /// Force already on the specimen at zero CMOD (seating load), N.
    pub seating_force_n: f64,
    /// CMOD added so the initial loading line passes through the origin, mm.
    pub cmod_shift_mm: f64,
    /// Things the caller should know.
    pub warnings: Vec<String>,
}

/// A cleaned measured curve: CMOD increasing from 0, force positive, in SI-stated units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeasuredCurve {
    /// CMOD of each point (mm).
    pub cmod_mm: Vec<f64>,
    /// Force of each point (N).
    pub force_n: Vec<f64>,
    /// What the reader found.
    pub source: CurveSource,
}

/// Summary numbers of a curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurveSummary {
    /// Points after cleaning.
    pub points: usize,
    /// Peak force (N).
    pub peak_force_n: f64,
    /// CMOD at the peak (mm).
    pub cmod_at_peak_mm: f64,
    /// Last CMOD (mm).
    pub final_cmod_mm: f64,
    /// Force at the last point (N).
    pub final_force_n: f64,
    /// Index where the post-peak tail starts (force below 30% of peak after the peak).
    pub tail_start: usize,
    /// ∫F dCMOD (N·mm = mJ).
    pub area_n_mm: f64,
}

impl MeasuredCurve {
    /// Reads CSV or JSON (JSON if the text starts with `{`).
    pub fn read(text: &str, options: &ReadOptions) -> Result<Self, CurveError> {
        let trimmed = text.trim_start_matches('\u{feff}').trim_start();
        if trimmed.starts_with('{') {
            read_json(trimmed)
        } else {
            read_csv(trimmed, options)
        }
    }

    /// Builds a curve from points (mm, N) and cleans it.
    pub fn from_points(cmod_mm: Vec<f64>, force_n: Vec<f64>) -> Result<Self, CurveError> {
        clean(
            Rows {
                lines: (1..=cmod_mm.len()).collect(),
                cmod: cmod_mm,
                force: force_n,
            },
            CurveSource {
                format: "points".into(),
                cmod_column: "cmod_mm".into(),
                force_columns: vec!["force_n".into()],
                force_unit: "N (caller)".into(),
                cmod_unit: "mm".into(),
                ..CurveSource::default()
            },
        )
    }

    /// Index of the peak force.
    pub fn peak_index(&self) -> usize {
        self.force_n
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |(i, _)| i)
    }

    /// Peak, final point, tail and area.
    pub fn summary(&self) -> CurveSummary {
        let k = self.peak_index();
        let peak = self.force_n[k];
        let n = self.cmod_mm.len();
        let tail_start = (k..n)
            .find(|&i| self.force_n[i] < 0.3 * peak)
            .unwrap_or(n - 1);
        CurveSummary {
            points: n,
            peak_force_n: peak,
            cmod_at_peak_mm: self.cmod_mm[k],
            final_cmod_mm: self.cmod_mm[n - 1],
            final_force_n: self.force_n[n - 1],
            tail_start,
            area_n_mm: area(
                self.cmod_mm
                    .iter()
                    .copied()
                    .zip(self.force_n.iter().copied()),
            ),
        }
    }

    /// The points as `[[cmod_mm, force_n], …]`.
    pub fn points(&self) -> Vec<[f64; 2]> {
        self.cmod_mm
            .iter()
            .zip(&self.force_n)
            .map(|(&c, &f)| [c, f])
            .collect()
    }
}

/// Raw rows before cleaning: the file line of each (for errors), CMOD (mm), force (N).
struct Rows {
    lines: Vec<usize>,
    cmod: Vec<f64>,
    force: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonCurve {
    cmod_mm: Vec<Option<f64>>,
    #[serde(default)]
    force_n: Option<Vec<Option<f64>>>,
    #[serde(default)]
    force_kn: Option<Vec<Option<f64>>>,
}

fn read_json(text: &str) -> Result<MeasuredCurve, CurveError> {
    let json: JsonCurve = serde_json::from_str(text)
        .map_err(|e| CurveError::new(Some(e.line()), None, format!("not a curve object: {e}")))?;
    let (name, force, scale) = match (json.force_n, json.force_kn) {
        (Some(f), None) => ("force_n", f, 1.0),
        (None, Some(f)) => ("force_kn", f, 1e3),
        _ => {
            return Err(CurveError::new(
                None,
                Some("force_n"),
                "give exactly one of force_n and force_kn",
            ));
        }
    };
    if force.len() != json.cmod_mm.len() {
        return Err(CurveError::new(
            None,
            Some(name),
            format!(
                "has {} values but cmod_mm has {}",
                force.len(),
                json.cmod_mm.len()
            ),
        ));
    }
    let finite = |field: &str, i: usize, v: Option<f64>| -> Result<f64, CurveError> {
        v.filter(|v| v.is_finite()).ok_or_else(|| {
            CurveError::new(
                None,
                Some(&format!("{field}[{i}]")),
                "is null or not finite",
            )
        })
    };
    let mut rows = Rows {
        lines: Vec::new(),
        cmod: Vec::new(),
        force: Vec::new(),
    };
    for (i, (c, f)) in json.cmod_mm.iter().zip(&force).enumerate() {
        rows.lines.push(i + 1);
        rows.cmod.push(finite("cmod_mm", i, *c)?);
        rows.force.push(finite(name, i, *f)? * scale);
    }
    clean(
        rows,
        CurveSource {
            format: "json".into(),
            cmod_column: "cmod_mm".into(),
            force_columns: vec![name.into()],
            force_unit: format!("{} (field name)", if scale == 1.0 { "N" } else { "kN" }),
            cmod_unit: "mm".into(),
            ..CurveSource::default()
        },
    )
}

/// One column of the header: its name and unit.
struct Column {
    name: String,
    unit: Option<String>,
}

fn parse_header(fields: &[&str]) -> Vec<Column> {
    fields
        .iter()
        .map(|f| {
            let name = f.trim().trim_matches('"').trim().to_string();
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

fn is_force(name: &str) -> bool {
    let n = name.to_ascii_lowercase();
    n.contains("force") || n.contains("load")
}

/// The header line: the first line naming a CMOD column and a force column.
fn find_header(lines: &[&str]) -> Option<(usize, char)> {
    lines.iter().enumerate().find_map(|(i, line)| {
        if line.trim_start().starts_with('#') {
            return None;
        }
        ['\t', ';', ','].into_iter().find_map(|d| {
            let fields: Vec<&str> = line.split(d).collect();
            (fields.len() >= 2
                && fields.iter().any(|f| is_cmod(f))
                && fields.iter().any(|f| is_force(f)))
            .then_some((i, d))
        })
    })
}

fn parse_number(cell: &str, decimal_comma: bool) -> Option<f64> {
    let t = cell.trim().trim_matches('"').trim();
    let owned;
    let t = if decimal_comma {
        owned = t.replace(',', ".");
        owned.as_str()
    } else {
        t
    };
    t.parse::<f64>().ok()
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

fn read_csv(text: &str, options: &ReadOptions) -> Result<MeasuredCurve, CurveError> {
    let lines: Vec<&str> = text.lines().collect();
    let (header_at, delimiter) = find_header(&lines).ok_or_else(|| {
        CurveError::new(
            None,
            None,
            "no header line naming a CMOD column ('CMOD', 'crack mouth', 'opening') and a \
             force column ('force', 'load')",
        )
    })?;
    let header_line = header_at + 1;
    let columns = parse_header(&lines[header_at].split(delimiter).collect::<Vec<_>>());
    let cmod_col = columns
        .iter()
        .position(|c| is_cmod(&c.name))
        .unwrap_or_default();
    let force_cols = choose_force_columns(&columns, &options.column, header_line)?;
    let cmod_name = columns[cmod_col].name.clone();
    let cmod_to_mm = cmod_scale(columns[cmod_col].unit.as_deref(), header_line, &cmod_name)?;
    let mut header_unit = None;
    for &i in &force_cols {
        let u = force_unit_of(columns[i].unit.as_deref(), header_line, &columns[i].name)?;
        header_unit = header_unit.or(u);
    }
    // A decimal comma is only possible when commas do not separate fields.
    let data: Vec<(usize, &str)> = lines
        .iter()
        .enumerate()
        .skip(header_at + 1)
        .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .map(|(i, l)| (i + 1, *l))
        .collect();
    let decimal_comma = delimiter != ','
        && data
            .iter()
            .take(50)
            .any(|(_, l)| l.split(delimiter).any(|f| f.contains(',')));
    let mut rows = Rows {
        lines: Vec::with_capacity(data.len()),
        cmod: Vec::with_capacity(data.len()),
        force: Vec::with_capacity(data.len()),
    };
    for (line, text) in data {
        let fields: Vec<&str> = text.split(delimiter).collect();
        let cell = |i: usize| -> Result<f64, CurveError> {
            let name = columns[i].name.as_str();
            let raw = fields.get(i).ok_or_else(|| {
                CurveError::new(
                    Some(line),
                    Some(name),
                    format!("missing: the row has {} fields", fields.len()),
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
        };
        let c = cell(cmod_col)? * cmod_to_mm;
        let mut sum = 0.0;
        for &i in &force_cols {
            sum += cell(i)?;
        }
        rows.lines.push(line);
        rows.cmod.push(c);
        rows.force.push(sum / force_cols.len() as f64);
    }
    let mut source = CurveSource {
        format: "csv".into(),
        delimiter: Some(delimiter.to_string()),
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

/// Sign, order, duplicates, seating load; then the checks that need a whole curve.
fn clean(mut rows: Rows, mut source: CurveSource) -> Result<MeasuredCurve, CurveError> {
    source.rows = rows.cmod.len();
    let column = source.force_columns.first().cloned();
    let last_line = rows.lines.last().copied();
    if rows.cmod.len() < MIN_POINTS {
        return Err(CurveError::new(
            last_line,
            None,
            format!(
                "only {} data points; at least {MIN_POINTS} are needed",
                rows.cmod.len()
            ),
        ));
    }
    let (lo, hi) = rows
        .force
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &f| (a.min(f), b.max(f)));
    if lo == 0.0 && hi == 0.0 {
        return Err(CurveError::new(
            None,
            column.as_deref(),
            "every force is zero",
        ));
    }
    if -lo > hi {
        rows.force.iter_mut().for_each(|f| *f = -*f);
        source.sign_flipped = true;
    }
    // Overall direction in file order: the last tenth against the first tenth.
    let n = rows.cmod.len();
    let tenth = (n / 10).max(1);
    let head: f64 = rows.cmod[..tenth].iter().sum::<f64>() / tenth as f64;
    let tail: f64 = rows.cmod[n - tenth..].iter().sum::<f64>() / tenth as f64;
    if tail <= head {
        return Err(CurveError::new(
            last_line,
            Some(&source.cmod_column),
            format!(
                "CMOD does not increase overall (mean {head:.4} mm over the first rows, \
                 {tail:.4} mm over the last)"
            ),
        ));
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| rows.cmod[a].total_cmp(&rows.cmod[b]));
    source.reordered = order.windows(2).any(|w| w[1] < w[0]);
    let (mut cmod, mut force, mut lines) = (Vec::new(), Vec::new(), Vec::new());
    let mut k = 0;
    while k < n {
        let c = rows.cmod[order[k]];
        let mut j = k;
        let mut sum = 0.0;
        while j < n && rows.cmod[order[j]] == c {
            sum += rows.force[order[j]];
            j += 1;
        }
        source.duplicates_merged += j - k - 1;
        cmod.push(c);
        force.push(sum / (j - k) as f64);
        lines.push(rows.lines[order[k]]);
        k = j;
    }
    let peak_at = force
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    let peak = force[peak_at];
    if peak_at + 1 >= force.len() || force[force.len() - 1] > 0.95 * peak {
        return Err(CurveError::new(
            lines.last().copied(),
            column.as_deref(),
            format!(
                "no peak: the force is still at {:.0}% of its largest value at the last point",
                100.0 * force[force.len() - 1] / peak
            ),
        ));
    }
    remove_seating(&mut cmod, &mut force, peak_at, &mut source);
    Ok(MeasuredCurve {
        cmod_mm: cmod,
        force_n: force,
        source,
    })
}

/// Seating load: the specimen carried force before the gauge was zeroed. The initial
/// loading line (10–50% of peak) is extended to zero force, and CMOD shifted so it passes
/// through the origin; the forces stay as measured.
fn remove_seating(cmod: &mut Vec<f64>, force: &mut Vec<f64>, peak_at: usize, s: &mut CurveSource) {
    let peak = force[peak_at];
    let first = force[0];
    if first <= 0.01 * peak {
        return;
    }
    let pick: Vec<usize> = (0..=peak_at)
        .filter(|&i| force[i] >= first.max(0.1 * peak) && force[i] <= 0.5 * peak)
        .collect();
    let shift = if pick.len() >= 2 {
        let (sx, sy) = pick
            .iter()
            .fold((0.0, 0.0), |(a, b), &i| (a + cmod[i], b + force[i]));
        let (mx, my) = (sx / pick.len() as f64, sy / pick.len() as f64);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for &i in &pick {
            sxy += (cmod[i] - mx) * (force[i] - my);
            sxx += (cmod[i] - mx) * (cmod[i] - mx);
        }
        let slope = sxy / sxx;
        if slope.is_finite() && slope > 0.0 {
            // CMOD where the loading line crosses zero force.
            mx - my / slope
        } else {
            cmod[0]
        }
    } else {
        cmod[0]
    };
    let shift = shift.min(cmod[0]);
    s.seating_force_n = first;
    s.cmod_shift_mm = -shift;
    cmod.iter_mut().for_each(|c| *c -= shift);
    if cmod[0] > 0.0 {
        cmod.insert(0, 0.0);
        force.insert(0, 0.0);
    }
}
