//! Times the forward runs of a calibration: the first (it condenses), then runs at other
//! strengths (E fixed) and at other E (the operator rescaled), for each softening law, and
//! says which level each run used.
//!
//! `cargo run --release -p fracfit-calib --example forward_runs [R_MM [LAW …]]`; the
//! environment's `PAIRS="3.3,14.2;3.3,20"` sets the (strength MPa, E GPa) points and
//! `SET='solver.level="reduced"'` adds scene overrides (`;`-separated); `RECORD=dct_lab_export.tsv`
//! reads another of `examples/`' records (default `dct_synthetic_lab.tsv`).

use std::collections::BTreeMap;
use std::time::Instant;

use fracfit_calib::curve::{MeasuredCurve, ReadOptions};
use fracfit_calib::params::{Param, Space};
use fracfit_calib::{Forward, SceneForward};
use fracfit_specimen::Scene;

type Failure = Box<dyn std::error::Error>;

fn pairs() -> Result<Vec<(f64, f64)>, Failure> {
    let Ok(text) = std::env::var("PAIRS") else {
        return Ok(vec![
            (3.56, 14.2),
            (3.3, 14.2),
            (3.2, 14.2),
            (3.3, 16.0),
            (3.3, 18.0),
            (3.3, 20.0),
        ]);
    };
    text.split(';')
        .map(|p| {
            let (s, e) = p.split_once(',').ok_or("PAIRS: strength,E;…")?;
            Ok((s.trim().parse()?, e.trim().parse()?))
        })
        .collect()
}

fn main() -> Result<(), Failure> {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    let mut args = std::env::args().skip(1);
    let radius = args.next().unwrap_or_else(|| "0.35".into());
    let mut laws: Vec<String> = args.collect();
    if laws.is_empty() {
        laws = ["linear", "bilinear", "exponential"]
            .map(String::from)
            .to_vec();
    }
    let record = std::fs::read_to_string(format!(
        "{root}/examples/{}",
        std::env::var("RECORD").unwrap_or_else(|_| "dct_synthetic_lab.tsv".into())
    ))?;
    let curve = MeasuredCurve::read(&record, &ReadOptions::default())?;
    let text = std::fs::read_to_string(format!("{root}/examples/dct_homogeneous.json"))?;
    let points = pairs()?;
    for law in &laws {
        let mut set = vec![
            format!("packing.radius_mm={radius}"),
            format!("material.softening=\"{law}\""),
        ];
        if let Ok(extra) = std::env::var("SET") {
            set.extend(extra.split(';').map(str::to_string));
        }
        let scene = Scene::parse(&text, &set)?;
        let forward = SceneForward::for_curves(&scene, std::slice::from_ref(&curve));
        let params = [Param::Strength, Param::YoungsModulus];
        let space = Space::new(&scene, &params, &BTreeMap::new())?;
        println!("{law}, R = {radius} mm:");
        for &(s, e) in &points {
            let t = Instant::now();
            let run = forward.curve(&space, &space.unbounded(&[s, e]));
            let wall_s = t.elapsed().as_secs_f64();
            match (run, forward.last_run()) {
                (Ok(c), Some(i)) => println!(
                    "  {s} MPa, {e} GPa: {wall_s:.2} s, {} points, {} (condensed {}×)",
                    c.len(),
                    i.solver,
                    i.condensations
                ),
                (Ok(_), None) => println!("  {s} MPa, {e} GPa: {wall_s:.2} s"),
                (Err(why), _) => println!("  {s} MPa, {e} GPa: failed after {wall_s:.2} s: {why}"),
            }
        }
    }
    Ok(())
}
