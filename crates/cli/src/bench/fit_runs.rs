//! `fracfit bench --only fit`: what a forward run of a calibration costs at the seed's scale
//! (R = 0.35 mm; 1.0 mm with `--quick`), with E fixed (strength varies) and with E varying
//! (the condensed operator rescaled), for each softening law, on the bundled lab export. The
//! first run condenses and is reported apart; the ratio E-free over E-fixed is from the same
//! run of the bench.

use std::collections::BTreeMap;
use std::time::Instant;

use fracfit_calib::curve::{MeasuredCurve, ReadOptions};
use fracfit_calib::params::{Param, Space};
use fracfit_calib::{Forward, SceneForward};
use fracfit_specimen::Scene;
use serde::Serialize;

/// (strength MPa, E GPa) with E fixed, then with E varying.
const FIXED_E: [(f64, f64); 3] = [(3.3, 14.2), (3.2, 14.2), (3.4, 14.2)];
const FREE_E: [(f64, f64); 3] = [(3.3, 16.0), (3.3, 18.0), (3.3, 20.0)];

/// One law's timings.
#[derive(Debug, Serialize)]
pub struct FitRuns {
    /// Softening law.
    pub law: String,
    /// Packing radius (mm).
    pub radius_mm: f64,
    /// The first run, which condenses (s).
    pub first_s: f64,
    /// Mean of the runs with E fixed (s).
    pub fixed_e_s: f64,
    /// Mean of the runs at other E (s).
    pub free_e_s: f64,
    /// `free_e_s / fixed_e_s`.
    pub ratio: f64,
    /// The last run's level.
    pub solver: String,
    /// Condensations over all the runs (1: never again after the first).
    pub condensations: usize,
}

fn mean_s(forward: &SceneForward, space: &Space, points: &[(f64, f64)]) -> anyhow::Result<f64> {
    let mut total = 0.0;
    for &(s, e) in points {
        let t = Instant::now();
        forward
            .curve(space, &space.unbounded(&[s, e]))
            .map_err(|why| anyhow::anyhow!("{s} MPa, {e} GPa: {why}"))?;
        total += t.elapsed().as_secs_f64();
    }
    Ok(total / points.len() as f64)
}

/// Times every law at `radius_mm`.
pub fn sweep(radius_mm: f64) -> anyhow::Result<Vec<FitRuns>> {
    let record = include_str!("../../../../examples/dct_lab_export.tsv");
    let curve = MeasuredCurve::read(record, &ReadOptions::default())?;
    let text = include_str!("../../../../examples/dct_homogeneous.json");
    let mut out = Vec::new();
    for law in ["linear", "bilinear", "exponential"] {
        let set = vec![
            format!("packing.radius_mm={radius_mm}"),
            format!("material.softening=\"{law}\""),
        ];
        let scene = Scene::parse(text, &set)?;
        let forward = SceneForward::for_curves(&scene, std::slice::from_ref(&curve));
        let params = [Param::Strength, Param::YoungsModulus];
        let space = Space::new(&scene, &params, &BTreeMap::new())?;
        let t = Instant::now();
        forward
            .curve(&space, &space.unbounded(&[3.56, 14.2]))
            .map_err(|why| anyhow::anyhow!("{law}: {why}"))?;
        let first_s = t.elapsed().as_secs_f64();
        let fixed_e_s = mean_s(&forward, &space, &FIXED_E)?;
        let free_e_s = mean_s(&forward, &space, &FREE_E)?;
        let info = forward.last_run();
        out.push(FitRuns {
            law: law.into(),
            radius_mm,
            first_s,
            fixed_e_s,
            free_e_s,
            ratio: free_e_s / fixed_e_s,
            solver: info.as_ref().map_or_else(String::new, |i| i.solver.clone()),
            condensations: info.map_or(0, |i| i.condensations),
        });
    }
    Ok(out)
}

/// The table.
pub fn print(rows: &[FitRuns]) {
    println!(
        "{:<12} {:>6} {:>9} {:>12} {:>11} {:>14}  level (condensations)",
        "law", "R mm", "first s", "E fixed s", "E free s", "free / fixed"
    );
    for r in rows {
        println!(
            "{:<12} {:>6} {:>9.2} {:>12.2} {:>11.2} {:>14.2}  {} ({})",
            r.law,
            r.radius_mm,
            r.first_s,
            r.fixed_e_s,
            r.free_e_s,
            r.ratio,
            r.solver,
            r.condensations
        );
    }
}
