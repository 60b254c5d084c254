//! `fracfit calibrate --scene SCENE --data CURVE [--data CURVE …]`: fit strength and
//! fracture energy (and on request E and the softening shape) to a measured force–CMOD
//! curve, or jointly to replicate specimens' curves with each one's own fit beside; with
//! several `--scene`s, to one curve per scene (specimens of one material).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use clap::Args;
use fracfit_calib::calibrate::Stage;
use fracfit_calib::calibrate::time_budget;
use fracfit_calib::defaults;
use fracfit_calib::joint::{FitModel, specimen_mismatch};
use fracfit_calib::replicates::ReplicateReport;
use fracfit_calib::report::{SpecimenFit, StandardFigures};
use fracfit_calib::select::{AutoFit, Selection, plan_fit};
use fracfit_calib::uncertainty::{Identifiability, combination};
use fracfit_calib::{
    Calibration, ColumnChoice, Control, FitOptions, MeasuredCurve, Param, Progress, ProgressSink,
    ReadOptions, Space, calibrate,
};

use crate::choices::{FilterArg, ForceUnitArg, Optimizer};
use crate::plot::{Series, svg};
use crate::simulate::load_scene;

/// Arguments of `calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Scene file (JSON): specimen, packing, material (the first one's values are the initial
    /// guess). Repeat it for specimens of one material (a DC(T) and an SE(B)): the fitted
    /// parameters are shared, and the n-th `--data` was measured on the n-th scene. The first
    /// may also be given without the flag, as `simulate` takes it.
    #[arg(
        long = "scene",
        value_name = "SCENE",
        required_unless_present = "scene_first"
    )]
    pub scene: Vec<PathBuf>,
    /// The scene as a positional argument (before any `--scene`).
    #[arg(value_name = "SCENE", hide = true)]
    pub scene_first: Option<PathBuf>,
    /// Measured curve: CSV as lab machines write it, or JSON `{cmod_mm, force_n}`. Repeat
    /// it for replicate specimens of one scene: one joint fit, and each curve's own.
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Override a field of every scene, e.g. `--set packing.radius_mm=1.0` (repeatable).
    #[arg(long = "set", value_name = "DOTTED.PATH=VALUE")]
    pub set: Vec<String>,
    /// `auto`: E from the record's initial slope and the softening law (linear, bilinear,
    /// exponential) chosen by BIC, each candidate fitting strength, fracture energy and E. Or
    /// the parameters to fit: strength, fracture_energy, youngs_modulus, softening_shape; with
    /// a viscoelastic bulk relaxation_time_scale; in a heterogeneous scene also a phase's own,
    /// as phase.quantity (mastic.strength, …).
    #[arg(long, default_value = defaults::FIT)]
    pub fit: String,
    /// With several `--scene`s: parameters (of `--fit`) free in each scene, one value per
    /// scene (`strength_mpa@0`, `strength_mpa@1`, …); the others are shared.
    #[arg(long, value_name = "PARAMS", default_value = "")]
    pub per_scene: String,
    /// The optimiser: Levenberg–Marquardt or the Nelder–Mead simplex.
    #[arg(long, value_enum, default_value = defaults::OPTIMIZER)]
    pub optimizer: Optimizer,
    /// Deprecated name of `--optimizer` (`--solver` is the DEM's level in `simulate`).
    #[arg(long, value_enum, hide = true, conflicts_with = "optimizer")]
    pub solver: Option<Optimizer>,
    /// Most forward runs.
    #[arg(long, default_value_t = defaults::MAX_EVALUATIONS)]
    pub max_evals: usize,
    /// Wall-time budget (s).
    #[arg(long)]
    pub time_budget_s: Option<f64>,
    /// Starts (the initial guess, then a Halton design).
    #[arg(long, default_value_t = defaults::STARTS)]
    pub starts: usize,
    /// Seed of the start design.
    #[arg(long, default_value_t = defaults::SEED)]
    pub seed: u64,
    /// Microstructure realisations per forward run (a generated microstructure's seed, seed
    /// + 1, …, run in parallel): the mean curve is fitted and the result gives their band.
    #[arg(long, default_value_t = defaults::REALISATIONS)]
    pub realisations: usize,
    /// Force column when the file has several: a name, or `mean` (default: the only one, or
    /// the mean of a min/max pair).
    #[arg(long, default_value = "auto")]
    pub column: String,
    /// Force unit when the header does not state it.
    #[arg(long, value_enum, ignore_case = true)]
    pub force_unit: Option<ForceUnitArg>,
    /// `auto`: a pre-load hold merged, a dense record's ripple averaged and the record
    /// thinned to at most 2000 points; `none`: every row as read.
    #[arg(long, value_enum, default_value = "auto")]
    pub filter: FilterArg,
    /// Compared curve points.
    #[arg(long, default_value_t = defaults::POINTS)]
    pub points: usize,
    /// Weight of an extra peak-force residual (0: none).
    #[arg(long, default_value_t = 0.0)]
    pub peak_weight: f64,
    /// Weight of an extra Gf (area) residual (0: none).
    #[arg(long, default_value_t = 0.0)]
    pub gf_weight: f64,
    /// Print the result as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Draw the measured and fitted curves (SVG).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// No progress lines on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// Reads a measured curve file.
pub fn load_curve(path: &PathBuf, options: &ReadOptions) -> anyhow::Result<MeasuredCurve> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the curve file {}", path.display()))?;
    MeasuredCurve::read(&text, options).with_context(|| format!("{}", path.display()))
}

/// Runs the command.
pub fn run(args: &CalibrateArgs) -> anyhow::Result<()> {
    let paths: Vec<&PathBuf> = args.scene_first.iter().chain(&args.scene).collect();
    let scenes = paths
        .iter()
        .map(|path| Ok((path.display().to_string(), load_scene(path, &args.set)?)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let curve_scene = curve_scenes(paths.len(), args.data.len())?;
    let scene = &scenes[0].1;
    let options = ReadOptions {
        force_unit: args.force_unit.map(Into::into),
        column: ColumnChoice::parse(&args.column),
        filter: args.filter.into(),
    };
    let optimizer = match args.solver {
        Some(o) => {
            eprintln!("warning: --solver is deprecated for the optimiser: use --optimizer");
            o
        }
        None => args.optimizer,
    };
    let measured = args
        .data
        .iter()
        .map(|path| load_curve(path, &options))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let refs: Vec<&fracfit_specimen::Scene> = scenes.iter().map(|(_, s)| s).collect();
    let plan = plan_fit(&args.fit, scene, refs.len())?;
    let own = match args.per_scene.trim() {
        "" => Vec::new(),
        list => Param::parse_field(list, "--per-scene")?,
    };
    let space = Space::new(scene, &plan.params, &Default::default())?.per_scene(
        &own,
        &refs,
        &Default::default(),
    )?;
    let config = FitOptions {
        optimizer: optimizer.method().name(),
        max_evals: args.max_evals,
        starts: args.starts,
        seed: args.seed,
        time_budget_s: args.time_budget_s,
        points: args.points,
        peak_weight: args.peak_weight,
        gf_weight: args.gf_weight,
    }
    .config()?;
    if !args.quiet {
        for (path, curve) in args.data.iter().zip(&measured) {
            describe(path, curve);
        }
    }
    if let Some((k, why)) = specimen_mismatch(&measured, &curve_scene, &scenes) {
        anyhow::bail!("--data {}: {why}", args.data[k].display());
    }
    let quiet = args.quiet;
    let sink: ProgressSink = Arc::new(move |p: &Progress| {
        if !quiet {
            eprintln!("{}", progress_line(p));
        }
    });
    let (mut result, model) = if plan.auto {
        let control = Control::new(config.max_evaluations, time_budget(config.time_budget_s)?);
        AutoFit {
            scene,
            scene_name: &scenes[0].0,
            realisations: args.realisations,
            measured: &measured,
            config,
        }
        .run(&control, sink)?
    } else {
        let model = FitModel::new(&scenes, &curve_scene, args.realisations, &measured, &space)?;
        let result = calibrate(model.forward(), space, &measured, config, sink)?;
        (result, model)
    };
    result.warnings.extend(plan.note);
    result.add_run(&measured[0], model.last_run());
    if let Some(r) = result.replicates.as_mut() {
        for (fit, path) in r.curves.iter_mut().zip(&args.data) {
            fit.label = path.display().to_string();
        }
    }
    if let Some(path) = &args.plot {
        std::fs::write(path, plot(&result))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        print_table(&result);
    }
    Ok(())
}

/// Which scene measured each of `data` curves: with one scene, all (replicates); with several,
/// the n-th curve the n-th scene's.
fn curve_scenes(scenes: usize, data: usize) -> anyhow::Result<Vec<usize>> {
    match scenes {
        1 => Ok(vec![0; data]),
        n if n == data => Ok((0..n).collect()),
        n => anyhow::bail!(
            "--data: {data} curve files for {n} --scene files; with several scenes give one \
             --data per --scene, in the same order (replicates need a single --scene)"
        ),
    }
}

fn describe(path: &std::path::Path, measured: &MeasuredCurve) {
    let summary = measured.summary();
    eprintln!(
        "calibrate: {}: {} points, peak {:.1} N at {:.4} mm, final CMOD {:.3} mm; force unit {}",
        path.display(),
        summary.points,
        summary.peak_force_n,
        summary.cmod_at_peak_mm,
        summary.final_cmod_mm,
        measured.source.force_unit
    );
    for w in &measured.source.warnings {
        eprintln!("calibrate: warning: {w}");
    }
}

fn progress_line(p: &Progress) -> String {
    let values: Vec<String> = p
        .best_parameters
        .iter()
        .map(|(k, v)| format!("{k} {v:.4}"))
        .collect();
    let fit = p
        .replicate
        .map_or_else(|| "joint".to_string(), |k| format!("curve {}", k + 1));
    let fit = match &p.candidate {
        Some(c) => format!("[{c}] {fit}"),
        None => fit,
    };
    if p.stage == Stage::Profile {
        return format!(
            "calibrate: {fit} profile of {}: {} profile runs  ({} fit runs)  {:.1} s",
            p.profiled.as_deref().unwrap_or("?"),
            p.iteration,
            p.evaluations,
            p.elapsed_s
        );
    }
    format!(
        "calibrate: {fit} start {} iteration {:3}  runs {:3}  best Σr² {:.3e}  {}  {:.1} s",
        p.start + 1,
        p.iteration,
        p.evaluations,
        p.best_cost,
        values.join("  "),
        p.elapsed_s
    )
}

/// Measured curves in greys and muted hues, so the fitted curve's red stands out.
const MEASURED_COLOURS: [&str; 6] = [
    "#7f8c8d", "#2980b9", "#27ae60", "#8e44ad", "#d35400", "#16a085",
];

fn plot(r: &Calibration) -> String {
    let title = format!(
        "calibration — RMS {:.2}% of peak, {} runs, {:.1} s",
        r.rms_error_pct_of_peak, r.evaluations, r.wall_s
    );
    if let Some(specimens) = &r.specimens {
        return plot_specimens(&title, specimens);
    }
    let measured: Vec<(String, &[[f64; 2]])> = match &r.replicates {
        Some(rep) => rep
            .curves
            .iter()
            .map(|c| {
                (
                    format!("measured: {}", c.label),
                    c.curve_measured.as_slice(),
                )
            })
            .collect(),
        None => vec![("measured".to_string(), r.curve_measured.as_slice())],
    };
    let mut series: Vec<Series> = measured
        .iter()
        .enumerate()
        .map(|(k, (name, points))| Series {
            name,
            points,
            colour: MEASURED_COLOURS[k % MEASURED_COLOURS.len()],
        })
        .collect();
    let fitted = if r.replicates.is_some() {
        "joint fit"
    } else {
        "fitted"
    };
    series.push(Series {
        name: fitted,
        points: &r.curve_fit,
        colour: "#c0392b",
    });
    // The realisations' 95 % band as its two edges.
    let edges: Vec<Vec<[f64; 2]>> = r.realisations.as_ref().map_or_else(Vec::new, |b| {
        [2, 3]
            .iter()
            .map(|&k| b.curve.iter().map(|p| [p[0], p[k]]).collect())
            .collect()
    });
    for (edge, name) in edges.iter().zip(["band, lower 95 %", "band, upper 95 %"]) {
        series.push(Series {
            name,
            points: edge,
            colour: "#e59866",
        });
    }
    svg(&title, "CMOD (mm)", &series)
}

/// Each scene's measured curves and its fitted curve, a hue per scene (the fit darker).
fn plot_specimens(title: &str, specimens: &[SpecimenFit]) -> String {
    const FITTED: [&str; 6] = [
        "#c0392b", "#1a5276", "#186a3b", "#5b2c6f", "#873600", "#0e6251",
    ];
    let names: Vec<(Vec<String>, String)> = specimens
        .iter()
        .map(|s| {
            let measured = s
                .curves
                .iter()
                .map(|k| format!("measured {} on {}", k + 1, s.scene))
                .collect();
            (measured, format!("fit: {}", s.scene))
        })
        .collect();
    let mut series = Vec::new();
    for (k, (s, (measured, fit))) in specimens.iter().zip(&names).enumerate() {
        for (points, name) in s.curves_measured.iter().zip(measured) {
            series.push(Series {
                name,
                points,
                colour: MEASURED_COLOURS[(k + 1) % MEASURED_COLOURS.len()],
            });
        }
        series.push(Series {
            name: fit,
            points: &s.curve_fit,
            colour: FITTED[k % FITTED.len()],
        });
    }
    svg(title, "CMOD (mm)", &series)
}

fn print_table(r: &Calibration) {
    println!(
        "{:<30} {:>12} {:>12} {:>12} {:>22}",
        "parameter", "value", "± std error", "(JᵀJ)", "bounds"
    );
    for (k, p) in &r.parameters {
        let se = |x: Option<f64>| x.map_or("—".to_string(), |x| format!("{x:.4}"));
        println!(
            "{k:<30} {:>12.4} {:>12} {:>12} {:>22}",
            p.value,
            se(p.std_error),
            se(p.std_error_jtj),
            format!("({:.3}, {:.3})", p.lower, p.upper)
        );
    }
    if r.correlation.matrix.len() > 1 {
        println!("correlation ({}):", r.correlation.parameters.join(", "));
        for row in &r.correlation.matrix {
            let cells: Vec<String> = row.iter().map(|c| format!("{c:7.3}")).collect();
            println!("  {}", cells.join(" "));
        }
    }
    let rows = [
        (
            "RMS error",
            format!("{:.3} % of peak", r.rms_error_pct_of_peak),
        ),
        (
            "peak force error",
            format!("{:+.3} %", r.peak_force_error_pct),
        ),
        ("Gf (area) error", format!("{:+.3} %", r.gf_error_pct)),
        (
            "forward runs (failed)",
            format!("{} ({})", r.evaluations, r.failed_evaluations),
        ),
        ("wall time", format!("{:.2} s", r.wall_s)),
        ("converged", format!("{} ({})", r.converged, r.termination)),
    ];
    for (k, v) in rows {
        println!("{k:<30} {v}");
    }
    if let Some(b) = &r.realisations {
        let peaks: Vec<String> = b.peak_force_n.iter().map(|p| format!("{p:.0}")).collect();
        println!(
            "{:<30} {} (seeds {:?}), peak forces {} N; the fit is to their mean, --plot draws the 95 % band",
            "microstructure realisations",
            b.realisations,
            b.seeds,
            peaks.join(", ")
        );
    }
    if let Some(run) = &r.run {
        let levels: Vec<String> = run
            .runs_by_level
            .iter()
            .map(|(level, n)| format!("{n} × {level}"))
            .collect();
        println!(
            "{:<30} {} particles; runs: {}; condensed {}×, rescaled for E {}×",
            "forward model",
            run.particles,
            levels.join(", "),
            run.condensations,
            run.rescaled
        );
    }
    if let Some(m) = &r.modulus {
        println!("{:<30} {}", "modulus", m.note);
    }
    if let Some(sel) = &r.selection {
        print_selection(sel);
    }
    if let Some(st) = &r.standard {
        print_standard(st);
    }
    if let Some(id) = &r.identifiability {
        print_identifiability(id);
    }
    if let Some(rep) = &r.replicates {
        print_replicates(rep);
    }
    for s in r.specimens.iter().flatten() {
        let curves: Vec<String> = s.curves.iter().map(|k| (k + 1).to_string()).collect();
        println!(
            "{:<30} curve {}  RMS {:.3} % of peak  peak {:+.3} %",
            format!("scene {}", s.scene),
            curves.join(", "),
            s.rms_error_pct_of_peak,
            s.peak_force_error_pct
        );
    }
    for w in &r.warnings {
        println!("warning: {w}");
    }
}

fn print_selection(sel: &Selection) {
    println!(
        "softening law by {} (n = {}, σ² = {:.3e}; the record's scatter {:.3e}):",
        sel.criterion, sel.points, sel.noise_variance, sel.data_scatter_variance
    );
    println!(
        "  {:<12} {:>3} {:>10} {:>12} {:>10} {:>6} {:>8}",
        "law", "k", "RMS %", "BIC", "ΔBIC", "runs", "wall s"
    );
    for c in &sel.candidates {
        let mark = if c.law == sel.chosen {
            "  ← chosen"
        } else {
            ""
        };
        match &c.error {
            Some(e) => println!("  {:<12} failed: {e}", c.law),
            None => println!(
                "  {:<12} {:>3} {:>10.3} {:>12.1} {:>10.1} {:>6} {:>8.1}{mark}",
                c.law,
                c.free_parameters,
                c.rms_error_pct_of_peak,
                c.criterion,
                c.delta,
                c.evaluations,
                c.wall_s
            ),
        }
    }
}

fn print_standard(st: &StandardFigures) {
    let temperature = st
        .temperature_c
        .map_or_else(|| "not in the record".to_string(), |t| format!("{t:.1} °C"));
    println!("{} figures (test temperature {temperature}):", st.standard);
    println!(
        "  {:<10} {:>12} {:>14} {:>14} {:>12}",
        "", "Gf (J/m²)", "peak (N)", "CMOD peak (mm)", "to CMOD (mm)"
    );
    for (name, f) in [("measured", &st.measured), ("fitted", &st.fitted)] {
        let end = if f.reached_end_force {
            format!("{:.3}", f.end_cmod_mm)
        } else {
            format!(
                "{:.3} (force above 0.1 kN: Gf a lower bound)",
                f.end_cmod_mm
            )
        };
        println!(
            "  {name:<10} {:>12.1} {:>14.1} {:>14.4} {:>12}",
            f.fracture_energy_j_m2, f.peak_force_n, f.cmod_at_peak_mm, end
        );
    }
}

fn print_identifiability(id: &Identifiability) {
    println!("information (scaled Fisher, on the logs; largest eigenvalue first):");
    for ((l, v), e) in id
        .eigenvalues
        .iter()
        .zip(&id.eigenvectors)
        .zip(&id.relative_std_error)
    {
        println!("  λ {l:10.3e}  ±{:6.2} %  {}", 100.0 * e, combination(v));
    }
    if let Some(p) = &id.profile {
        println!("profile-likelihood intervals (Δχ² = 1; {} runs):", p.runs);
        for (key, interval) in &p.interval {
            let text = match (interval, p.relative_std_error[key]) {
                (Some([lo, hi]), Some(w)) => format!("{lo:.4} – {hi:.4} (±{:.2} %)", 100.0 * w),
                _ => "not bounded within the parameter's bounds".to_string(),
            };
            let basin = p.second_basin[key].as_ref().map_or(String::new(), |b| {
                format!("  second basin at {:.4} (Δχ² {:.1})", b.value, b.dchi2)
            });
            println!("  {key:<30} {text}{basin}");
        }
    }
    println!(
        "identifiable: {}",
        if id.identifiable {
            "yes"
        } else {
            "no (see the warnings)"
        }
    );
}

fn print_replicates(rep: &ReplicateReport) {
    println!("replicates (each curve's own fit; RMS in % of that curve's peak):");
    for c in &rep.curves {
        let values: Vec<String> = c
            .parameters
            .iter()
            .map(|(k, v)| format!("{k} {v:.4}"))
            .collect();
        println!(
            "  {:<28} {}  own RMS {:.3} %  joint RMS {:.3} %{}",
            c.label,
            values.join("  "),
            c.rms_error_pct_of_peak,
            c.joint_rms_error_pct_of_peak,
            if c.outlier {
                format!("  OUTLIER ({})", c.outlier_reasons.join("; "))
            } else {
                String::new()
            }
        );
    }
    println!("between-specimen spread of the own fits:");
    for (k, s) in &rep.spread {
        println!(
            "  {k:<28} mean {:.4}  std dev {:.4}  CV {:.2} %  range {:.4}–{:.4}",
            s.mean, s.std_dev, s.cv_pct, s.min, s.max
        );
    }
    println!("outlier rule: {}", rep.outlier_rule);
}
