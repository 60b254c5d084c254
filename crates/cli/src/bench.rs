//! `fracfit bench`: every solver level on the homogeneous DC(T) (and, without `--quick`, on
//! the `"everywhere"` region, the heterogeneous case 2 and the viscoelastic DC(T) against
//! its elastic twin, [`viscoelastic`]), speed against error; with
//! `--convergence`, both specimens over the particle radius instead ([`convergence`]).
//!
//! Errors are against the most faithful level that ran, and the table says which: the
//! explicit reference where it ran (at R = 1.0 mm, to a CMOD past the peak: the errors are
//! then over that range), else the full quasi-static level.

mod convergence;
mod fit_runs;
mod viscoelastic;

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{Summary, curve_difference_pct, simulate};
use serde::Serialize;

use crate::plot::{Point, scatter_svg};

/// Arguments of `bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Print the rows as a JSON array.
    #[arg(long)]
    pub json: bool,
    /// Only the coarse DC(T) (R = 1.0 mm); the seed scale (R = 0.35 mm) takes minutes.
    #[arg(long)]
    pub quick: bool,
    /// Write the speed-against-error plot (SVG).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Run the explicit reference at R = 1.0 mm to this CMOD (mm); default 0.5 without
    /// `--quick` (about 5 minutes), none with it; 0 skips it.
    #[arg(long, value_name = "MM")]
    pub explicit_cmod_mm: Option<f64>,
    /// Run only this group: `fit` (a calibration's forward runs with E fixed and E free, per
    /// softening law, at R = 0.35 mm, 1.0 with `--quick`), `ligament` (the homogeneous DC(T) levels), `everywhere` (its
    /// `"everywhere"` region at R = 1.0 mm), `heterogeneous` (case 2 at R = 0.7 mm) or
    /// `viscoelastic` (the viscoelastic DC(T) and its elastic twin, full and reduced, and
    /// case 2 with a viscoelastic mastic and interface against its elastic twin).
    #[arg(long, value_enum, value_name = "GROUP")]
    pub only: Option<crate::choices::Group>,
    /// Instead of the levels: both specimens' peak, CMOD at peak and initial slope at
    /// R = 1.0 … 0.35 mm (with `--quick`, 1.0 … 0.5 mm).
    #[arg(long, conflicts_with = "only")]
    pub convergence: bool,
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Solver level.
    pub level: String,
    /// Particle radius (mm).
    pub radius_mm: f64,
    /// Specimen particles.
    pub particles: usize,
    /// Bonds.
    pub bonds: usize,
    /// Unknowns the level iterates.
    pub dofs_iterated: usize,
    /// One-time setup (s).
    pub setup_s: f64,
    /// The curve (s).
    pub solve_s: f64,
    /// Peak force against the reference (%).
    pub peak_force_err_pct: f64,
    /// RMS of the force difference at the reference's CMODs, in % of its peak.
    pub curve_rms_err_pct: f64,
    /// ASTM fracture energy against the reference (%).
    pub gf_err_pct: f64,
    /// The level the errors are measured against.
    pub reference: String,
}

/// How a level's run is stepped.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Steps {
    /// The same fine steps for every level, so the errors measure the level and not its step
    /// control.
    Fine,
    /// The scene's own step control: what a user's run (and a calibration) takes.
    Scene,
}

/// The seed's homogeneous DC(T).
const HOMOGENEOUS: &str = include_str!("../../../examples/dct_homogeneous.json");
/// The seed's heterogeneous case 2 (aggregate, mastic, interface, voids).
const CASE2: &str = include_str!("../../../examples/dct_heterogeneous_case2.json");

fn run_level(
    radius_mm: f64,
    level: &str,
    steps: Steps,
    extra: &[String],
) -> anyhow::Result<Summary> {
    run_scene(HOMOGENEOUS, radius_mm, level, steps, extra)
}

fn run_scene(
    text: &str,
    radius_mm: f64,
    level: &str,
    steps: Steps,
    extra: &[String],
) -> anyhow::Result<Summary> {
    let mut set = vec![
        format!("packing.radius_mm={radius_mm}"),
        format!("solver.level={level}"),
    ];
    if steps == Steps::Fine {
        set.push("solver.max_step_mm=0.005".into());
    }
    set.extend_from_slice(extra);
    let scene = Scene::parse(text, &set)?;
    eprintln!("bench: R = {radius_mm} mm, {level} level, {set:?} …");
    Ok(simulate(&scene, &mut |_| {})?.summary)
}

fn pct(a: f64, reference: f64) -> f64 {
    100.0 * (a / reference - 1.0)
}

/// Levels run on one scene; the first is the reference of the others.
struct Group {
    radius_mm: f64,
    levels: Vec<(String, Summary)>,
    reference: String,
    up_to_mm: f64,
}

impl Group {
    fn rows(&self) -> Vec<Row> {
        let base = truncated(&self.levels[0].1.curve, self.up_to_mm);
        self.levels
            .iter()
            .map(|(name, s)| {
                let curve = truncated(&s.curve, self.up_to_mm);
                Row {
                    level: name.clone(),
                    radius_mm: self.radius_mm,
                    particles: s.particles,
                    bonds: s.bonds,
                    dofs_iterated: s.unknowns,
                    setup_s: s.setup_s,
                    solve_s: s.wall_s - s.setup_s,
                    peak_force_err_pct: pct(peak(&curve), peak(&base)),
                    curve_rms_err_pct: curve_difference_pct(&base, &curve).0,
                    gf_err_pct: pct(area(&curve), area(&base)),
                    reference: self.reference.clone(),
                }
            })
            .collect()
    }
}

/// The ligament levels at one radius, with the explicit reference first where it runs.
fn ligament_group(r: f64, explicit_mm: f64) -> anyhow::Result<Group> {
    let mut levels = vec![
        (
            "quasi-static full".to_string(),
            run_level(r, "full", Steps::Fine, &[])?,
        ),
        (
            "quasi-static reduced".to_string(),
            run_level(r, "reduced", Steps::Fine, &[])?,
        ),
        (
            "quasi-static reduced, own steps".to_string(),
            run_level(r, "reduced", Steps::Scene, &[])?,
        ),
    ];
    if r == 1.0 && explicit_mm > 0.0 {
        let extra = [
            format!("loading.max_cmod_mm={explicit_mm}"),
            "explicit.cmod_per_step_um=0.0015".to_string(),
        ];
        let explicit = run_level(r, "explicit", Steps::Fine, &extra)?;
        levels.insert(0, ("explicit".to_string(), explicit));
        return Ok(Group {
            radius_mm: r,
            levels,
            reference: format!("explicit (CMOD ≤ {explicit_mm} mm)"),
            up_to_mm: explicit_mm,
        });
    }
    Ok(Group {
        radius_mm: r,
        levels,
        reference: "quasi-static full".to_string(),
        up_to_mm: f64::INFINITY,
    })
}

/// The `"everywhere"` region at R = 1.0 mm: full at fine steps against reduced with a growing
/// region at the scene's own steps.
fn everywhere_group() -> anyhow::Result<Group> {
    let set = ["fracture_region=everywhere".to_string()];
    Ok(Group {
        radius_mm: 1.0,
        levels: vec![
            (
                "quasi-static full, everywhere".to_string(),
                run_level(1.0, "full", Steps::Fine, &set)?,
            ),
            // The scene's own steps: each growth round reruns the whole curve.
            (
                "quasi-static reduced, everywhere, own steps".to_string(),
                run_level(1.0, "reduced", Steps::Scene, &set)?,
            ),
            (
                "quasi-static full, everywhere, own steps".to_string(),
                run_level(1.0, "full", Steps::Scene, &set)?,
            ),
            (
                "quasi-static full, everywhere, own steps, Newton".to_string(),
                run_level(1.0, "full", Steps::Scene, &with_iteration(&set, "newton"))?,
            ),
        ],
        reference: "quasi-static full, everywhere".to_string(),
        up_to_mm: f64::INFINITY,
    })
}

/// Heterogeneous case 2 at R = 0.7 mm: the full level at fine steps (the reference) against
/// the full level at its own steps and the lazy level.
fn heterogeneous_group() -> anyhow::Result<Group> {
    let r = 0.7;
    Ok(Group {
        radius_mm: r,
        levels: vec![
            (
                "quasi-static full, case 2".to_string(),
                run_scene(CASE2, r, "full", Steps::Fine, &[])?,
            ),
            (
                "quasi-static full, case 2, own steps".to_string(),
                run_scene(CASE2, r, "full", Steps::Scene, &[])?,
            ),
            (
                "quasi-static lazy, case 2, own steps".to_string(),
                run_scene(CASE2, r, "lazy", Steps::Scene, &[])?,
            ),
            (
                "quasi-static full, case 2, own steps, Newton".to_string(),
                run_scene(
                    CASE2,
                    r,
                    "full",
                    Steps::Scene,
                    &with_iteration(&[], "newton"),
                )?,
            ),
            (
                "quasi-static full, case 2, own steps, auto".to_string(),
                run_scene(CASE2, r, "full", Steps::Scene, &with_iteration(&[], "auto"))?,
            ),
        ],
        reference: "quasi-static full, case 2".to_string(),
        up_to_mm: f64::INFINITY,
    })
}

/// `set` with the full level's iteration set.
fn with_iteration(set: &[String], iteration: &str) -> Vec<String> {
    let mut all = set.to_vec();
    all.push(format!("solver.iteration={iteration}"));
    all
}

/// Runs the benchmark.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    if args.convergence {
        let radii = &convergence::RADII_MM[..if args.quick { 6 } else { 9 }];
        let points = convergence::sweep(radii)?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&points)?);
        } else {
            convergence::print(&points);
        }
        return Ok(());
    }
    let radii: &[f64] = if args.quick { &[1.0] } else { &[1.0, 0.35] };
    let explicit_mm = args
        .explicit_cmod_mm
        .unwrap_or(if args.quick { 0.0 } else { 0.5 });
    if !(explicit_mm.is_finite() && explicit_mm >= 0.0) {
        anyhow::bail!("--explicit-cmod-mm: {explicit_mm} is not a CMOD ≥ 0 mm");
    }
    let only = args.only.map(crate::choices::Group::name);
    let wants = |g: &str| only.is_none_or(|o| o == g);
    if only == Some("fit") {
        let rows = fit_runs::sweep(if args.quick { 1.0 } else { 0.35 })?;
        if args.json {
            println!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            fit_runs::print(&rows);
        }
        return Ok(());
    }
    let mut groups = Vec::new();
    for &r in radii {
        if wants("ligament") {
            groups.push(ligament_group(r, explicit_mm)?);
        }
        // Like the other groups past the ligament one, not in a plain `--quick`.
        if wants("viscoelastic") && (!args.quick || only.is_some()) {
            groups.extend(viscoelastic::groups(r)?);
        }
        if r == 1.0 && (!args.quick || only.is_some()) {
            if wants("everywhere") {
                groups.push(everywhere_group()?);
            }
            if wants("heterogeneous") {
                groups.push(heterogeneous_group()?);
            }
        }
    }
    let rows: Vec<Row> = groups.iter().flat_map(Group::rows).collect();
    if let Some(path) = &args.plot {
        std::fs::write(path, scatter(&rows))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(());
    }
    print_table(&rows);
    print_ratios(&rows, explicit_mm);
    viscoelastic::print_ratios(&rows);
    Ok(())
}

fn print_table(rows: &[Row]) {
    println!(
        "{:<44} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}  reference",
        "level",
        "R mm",
        "particles",
        "bonds",
        "DOFs",
        "setup s",
        "solve s",
        "peak %",
        "RMS %pk",
        "Gf %"
    );
    for r in rows {
        println!(
            "{:<44} {:>6} {:>9} {:>9} {:>9} {:>9.2} {:>9.3} {:>9.4} {:>9.4} {:>9.4}  {}",
            r.level,
            r.radius_mm,
            r.particles,
            r.bonds,
            r.dofs_iterated,
            r.setup_s,
            r.solve_s,
            r.peak_force_err_pct,
            r.curve_rms_err_pct,
            r.gf_err_pct,
            r.reference
        );
    }
}

/// Speed ratios between rows of the same run.
fn print_ratios(rows: &[Row], explicit_mm: f64) {
    for r in [1.0, 0.35] {
        let find = |level: &str| {
            rows.iter()
                .find(|row| row.radius_mm == r && row.level == level)
        };
        let (Some(full), Some(reduced)) = (find("quasi-static full"), find("quasi-static reduced"))
        else {
            continue;
        };
        println!(
            "R = {r} mm: the reduced curve is {:.0}× faster than the full one ({:.0}× with its setup)",
            full.solve_s / reduced.solve_s.max(1e-9),
            full.solve_s / (reduced.solve_s + reduced.setup_s).max(1e-9)
        );
        if let Some(own) = find("quasi-static reduced, own steps") {
            println!(
                "R = {r} mm: with its own step control the reduced run takes {:.3} s after the \
                 condensation, {:.0}× faster than the full one at fine steps",
                own.solve_s,
                full.solve_s / own.solve_s.max(1e-9)
            );
        }
        if let Some(explicit) = find("explicit") {
            println!(
                "R = {r} mm: to CMOD {explicit_mm} mm the explicit run took {:.1} s, {:.0}× the \
                 reduced one's whole curve",
                explicit.solve_s,
                explicit.solve_s / reduced.solve_s.max(1e-9)
            );
        }
    }
    let find = |level: &str| rows.iter().find(|row| row.level == level);
    if let Some(fine) = find("quasi-static full, case 2") {
        for level in [
            "quasi-static full, case 2, own steps",
            "quasi-static lazy, case 2, own steps",
            "quasi-static full, case 2, own steps, Newton",
            "quasi-static full, case 2, own steps, auto",
        ] {
            if let Some(row) = find(level) {
                println!(
                    "case 2, R = 0.7 mm: {level} takes {:.1} s in all, {:.2}× the speed of the \
                     full level at fine steps",
                    row.solve_s + row.setup_s,
                    fine.solve_s / (row.solve_s + row.setup_s).max(1e-9)
                );
            }
        }
    }
    // Newton against the secant iteration, both at the scene's own steps, in the same run.
    for (what, secant) in [
        ("case 2, R = 0.7 mm", "quasi-static full, case 2, own steps"),
        (
            "everywhere, R = 1.0 mm",
            "quasi-static full, everywhere, own steps",
        ),
    ] {
        let newton = format!("{secant}, Newton");
        if let (Some(s), Some(n)) = (find(secant), find(&newton)) {
            println!(
                "{what}: Newton takes {:.1} s, the secant iteration {:.1} s: {:.2}× the speed",
                n.solve_s,
                s.solve_s,
                s.solve_s / n.solve_s.max(1e-9)
            );
        }
    }
}

/// The part of a curve up to CMOD `x_mm`.
fn truncated(curve: &[[f64; 2]], x_mm: f64) -> Vec<[f64; 2]> {
    curve.iter().copied().filter(|p| p[0] <= x_mm).collect()
}

fn peak(curve: &[[f64; 2]]) -> f64 {
    curve.iter().map(|p| p[1]).fold(0.0, f64::max)
}

fn area(curve: &[[f64; 2]]) -> f64 {
    fracfit_specimen::simulate::area(curve.iter().map(|p| (p[0], p[1])))
}

/// Solve time (log scale) against RMS curve error, one labelled point per row.
fn scatter(rows: &[Row]) -> String {
    let points: Vec<Point<'_>> = rows
        .iter()
        .map(|r| Point {
            x: r.solve_s,
            y: r.curve_rms_err_pct,
            label: format!(
                "{} R={} mm",
                r.level.trim_start_matches("quasi-static "),
                r.radius_mm
            ),
            colour: match r.level.as_str() {
                l if l.contains("reduced") => "#c0392b",
                "explicit" => "#27ae60",
                _ => "#2471a3",
            },
        })
        .collect();
    scatter_svg(
        "fracfit bench: solve time against curve error (reference: the table's)",
        ("solve time (s, log scale)", "RMS curve error (% of peak)"),
        &points,
    )
}
