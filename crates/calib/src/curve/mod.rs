//! Measured force–CMOD curves as lab machines write them, and their cleaning.
//!
//! CSV: comma, semicolon or tab separated, decimal comma, preamble lines before the header,
//! headers such as `CMOD (mm)`, `Force (kN)`, `Load [N]`, `Time (s)`. JSON:
//! `{ "cmod_mm": [...], "force_n": [...] }` (or `force_kn`). Every error names where.

mod clean;
mod delimited;
mod json;
mod reduce;
mod specimen;
mod standard;

pub use clean::loading_line;
pub use reduce::{Filter, MAX_KEPT_POINTS};
pub use specimen::SpecimenKind;
pub use standard::{D7313_END_FORCE_N, D7313Figures, d7313};

use fracfit_specimen::simulate::area;
use serde::{Deserialize, Serialize};

/// Fewest points a curve may have, and fewest before its peak in a lab file (CSV or JSON).
pub const MIN_POINTS: usize = 20;

/// Preamble lines kept with a curve.
pub const PREAMBLE_KEPT: usize = 40;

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
    /// The ripple filter and thinning of dense records ([`Filter`]).
    #[serde(default)]
    pub filter: Filter,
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
    /// Time column header, when the file has one (checked to run forward).
    #[serde(default)]
    pub time_column: Option<String>,
    /// Temperature column header, when the file has one.
    #[serde(default)]
    pub temperature_column: Option<String>,
    /// Test temperature (°C): the mean of the temperature column over the rows kept.
    #[serde(default)]
    pub temperature_c: Option<f64>,
    /// The preamble's lines as written (at most [`PREAMBLE_KEPT`]).
    #[serde(default)]
    pub preamble: Vec<String>,
    /// Leading rows of a pre-load hold (CMOD standing still before the ramp), merged into one.
    #[serde(default)]
    pub hold_rows: usize,
    /// How long that hold lasted (s), when the file has a time column.
    #[serde(default)]
    pub hold_s: Option<f64>,
    /// Points of a seating toe (below the loading line's start, before it) replaced by the
    /// loading line.
    #[serde(default)]
    pub toe_points_removed: usize,
    /// Rows over which the ripple filter averaged each kept point (1: no filter).
    #[serde(default)]
    pub filter_rows: usize,
    /// The specimen the file says it was measured on (a JSON `specimen`, a preamble line
    /// such as `Specimen type: DC(T)`), or the uploader stated; `None` when nobody said.
    #[serde(default)]
    pub specimen: Option<SpecimenKind>,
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
            json::read_json(trimmed, options.filter)
        } else {
            delimited::read_csv(trimmed, options)
        }
    }

    /// Builds a curve from points (mm, N) and cleans it.
    pub fn from_points(cmod_mm: Vec<f64>, force_n: Vec<f64>) -> Result<Self, CurveError> {
        clean::clean(
            Rows {
                lines: (1..=cmod_mm.len()).collect(),
                cmod: cmod_mm,
                force: force_n,
                ..Rows::default()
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
        peak_at(&self.force_n)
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

/// Index of the largest force (0 for none): the one search the reader, its cleaning and
/// its filter share.
pub(crate) fn peak_at(force: &[f64]) -> usize {
    force
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}

/// Raw rows before cleaning: the file line of each (for errors), CMOD (mm), force (N), and
/// time (s) and temperature (°C) where the file has them.
#[derive(Default)]
struct Rows {
    lines: Vec<usize>,
    cmod: Vec<f64>,
    force: Vec<f64>,
    time: Option<Vec<f64>>,
    temperature: Option<Vec<f64>>,
    filter: Filter,
}
