//! `fracfit prony`: a Prony series from a lab's dynamic-modulus table.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use fracfit_dem::viscoelastic::fit::{DynamicPoint, dynamic_point, fit_dynamic};
use serde::Serialize;

/// Options of `fracfit prony`.
#[derive(Debug, Args)]
pub struct PronyArgs {
    /// CSV with a header row and the columns `frequency_hz`, `modulus_mpa` (|E*|) and
    /// `phase_deg`, one row per frequency (a master curve at its reference temperature).
    table: PathBuf,
    /// Relaxation times per decade (1–4).
    #[arg(long, default_value_t = 2)]
    per_decade: usize,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// One Maxwell arm, in the units a scene gives it.
#[derive(Debug, Serialize)]
struct Term {
    modulus_gpa: f64,
    tau_s: f64,
}

#[derive(Debug, Serialize)]
struct Report {
    equilibrium_modulus_gpa: f64,
    glassy_modulus_gpa: f64,
    terms: Vec<Term>,
    /// Largest |E*| error over the table's rows (% of the row's).
    max_modulus_error_pct: f64,
    /// Largest phase-angle error over the rows (degrees).
    max_phase_error_deg: f64,
    rows: usize,
}

/// The table's column `name` in `headers`, or an error naming it.
fn column(headers: &csv::StringRecord, name: &str) -> Result<usize> {
    headers
        .iter()
        .position(|h| h.trim() == name)
        .with_context(|| {
            format!(
                "{name}: no such column (the header needs frequency_hz, modulus_mpa, phase_deg)"
            )
        })
}

fn read_table(path: &PathBuf) -> Result<Vec<DynamicPoint>> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .with_context(|| format!("{}", path.display()))?;
    let headers = reader.headers()?.clone();
    let (f, m, p) = (
        column(&headers, "frequency_hz")?,
        column(&headers, "modulus_mpa")?,
        column(&headers, "phase_deg")?,
    );
    let mut rows = Vec::new();
    for (k, record) in reader.records().enumerate() {
        let record = record.with_context(|| format!("row {}", k + 1))?;
        let value = |c: usize, name: &str| -> Result<f64> {
            let text = record.get(c).unwrap_or("");
            let v: f64 = text
                .parse()
                .with_context(|| format!("row {}, {name}: {text:?} is not a number", k + 1))?;
            if !v.is_finite() {
                bail!("row {}, {name}: {text:?} is not finite", k + 1);
            }
            Ok(v)
        };
        rows.push(DynamicPoint {
            frequency_hz: value(f, "frequency_hz")?,
            modulus_pa: 1e6 * value(m, "modulus_mpa")?,
            phase_deg: value(p, "phase_deg")?,
        });
    }
    Ok(rows)
}

/// Fits and prints the series.
pub fn run(args: &PronyArgs) -> Result<()> {
    let table = read_table(&args.table)?;
    let prony = fit_dynamic(&table, args.per_decade)?;
    let (mut modulus, mut phase) = (0.0_f64, 0.0_f64);
    for row in &table {
        let fitted = dynamic_point(&prony, row.frequency_hz);
        modulus = modulus.max((fitted.modulus_pa / row.modulus_pa - 1.0).abs());
        phase = phase.max((fitted.phase_deg - row.phase_deg).abs());
    }
    let report = Report {
        equilibrium_modulus_gpa: 1e-9 * prony.equilibrium_pa,
        glassy_modulus_gpa: 1e-9 * prony.glassy_pa(),
        terms: prony
            .terms
            .iter()
            .map(|t| Term {
                modulus_gpa: 1e-9 * t.modulus_pa,
                tau_s: t.tau_s,
            })
            .collect(),
        max_modulus_error_pct: 100.0 * modulus,
        max_phase_error_deg: phase,
        rows: table.len(),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "Prony series of {} rows: E∞ {:.4} GPa, glassy {:.3} GPa; |E*| within {:.2} %, phase within {:.2}°",
        report.rows,
        report.equilibrium_modulus_gpa,
        report.glassy_modulus_gpa,
        report.max_modulus_error_pct,
        report.max_phase_error_deg
    );
    println!("{:>12}  {:>12}", "tau (s)", "E_i (GPa)");
    for t in &report.terms {
        println!("{:>12.4e}  {:>12.5}", t.tau_s, t.modulus_gpa);
    }
    Ok(())
}
