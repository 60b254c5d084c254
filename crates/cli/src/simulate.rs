//! `fracfit simulate SCENE.json`: a forward run of a DC(T) or SE(B) scene.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use fracfit_dem::quasi_static::Progress;
use fracfit_specimen::Scene;
use fracfit_specimen::post::picture::Picture;
use fracfit_specimen::simulate::{SimulateError, Simulation, Summary, simulate};

use crate::choices::Level;
use crate::plot::{Series, svg};

/// Arguments of `simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scene file (JSON); every field, unit and default is in docs/scenes.md. Also taken as
    /// `--scene`, as `calibrate` takes it.
    #[arg(value_name = "SCENE", required_unless_present = "scene_flag")]
    pub scene: Option<PathBuf>,
    /// The scene file, as a flag.
    #[arg(long = "scene", value_name = "SCENE", conflicts_with = "scene")]
    pub scene_flag: Option<PathBuf>,
    /// Override a field, e.g. `--set packing.radius_mm=1.0` (repeatable).
    #[arg(long = "set", value_name = "DOTTED.PATH=VALUE")]
    pub set: Vec<String>,
    /// The DEM solver level (the scene's own, `auto` unless it says otherwise, when absent);
    /// the same as `--set solver.level=…`.
    #[arg(long, value_enum, value_name = "LEVEL")]
    pub solver: Option<Level>,
    /// Print the whole summary as JSON on stdout (with the curves).
    #[arg(long)]
    pub json: bool,
    /// Write the force–CMOD curve as CSV (`cmod_mm,force_n`).
    #[arg(long, value_name = "FILE.csv")]
    pub curve_out: Option<PathBuf>,
    /// Draw force against CMOD and against load-point displacement as SVG.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<PathBuf>,
    /// Write every bond failure (CMOD, force, position, phase, mode) and the crack
    /// statistics as JSON.
    #[arg(long, value_name = "FILE.json")]
    pub crack_out: Option<PathBuf>,
    /// Draw the phases and the failed bonds at the end (PNG or SVG, by the extension).
    #[arg(long, value_name = "FILE.png|svg")]
    pub picture: Option<PathBuf>,
    /// Also draw the picture at these CMODs (mm), as FILE-cmod0.500mm.png etc.
    #[arg(
        long,
        value_name = "MM,MM,…",
        value_delimiter = ',',
        requires = "picture"
    )]
    pub picture_at_cmod_mm: Vec<f64>,
    /// No progress on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// Reads and parses a scene file with overrides.
pub fn load_scene(path: &PathBuf, set: &[String]) -> anyhow::Result<Scene> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the scene file {}", path.display()))?;
    let mut scene = Scene::parse(&text, set)?;
    for d in &scene.deprecations {
        eprintln!("warning: {}: {d}", path.display());
    }
    // A picture's path is relative to the scene file.
    if let Some(image) = scene.microstructure.as_mut().and_then(|m| m.image.as_mut()) {
        let p = PathBuf::from(&image.path);
        if p.is_relative()
            && let Some(dir) = path.parent()
        {
            image.path = dir.join(p).display().to_string();
        }
    }
    Ok(scene)
}

/// Runs the command.
pub fn run(args: &SimulateArgs) -> anyhow::Result<()> {
    let mut set = args.set.clone();
    if let Some(level) = args.solver {
        let name = serde_json::to_string(&level.scene_level())?;
        set.push(format!("solver.level={name}"));
    }
    let path = args
        .scene
        .as_ref()
        .or(args.scene_flag.as_ref())
        .ok_or_else(|| anyhow::anyhow!("a scene file is needed: fracfit simulate SCENE.json"))?;
    let scene = load_scene(path, &set)?;
    let mut last_shown = -1.0;
    let mut shown_at = Instant::now();
    let quiet = args.quiet;
    // On a terminal one line updates every second; in a log, a line every 10 s or 10 %.
    let terminal = std::io::stderr().is_terminal();
    let (every_s, every_fraction, end) = if terminal {
        (1.0, 0.01, "\r")
    } else {
        (10.0, 0.1, "\n")
    };
    let mut progress = |p: &Progress| {
        let due = p.fraction >= last_shown + every_fraction
            || shown_at.elapsed().as_secs_f64() >= every_s;
        if quiet || !due {
            return;
        }
        last_shown = p.fraction;
        shown_at = Instant::now();
        let line = format!(
            "simulate: {:5.1}% (of max CMOD, or of the way from peak to stop force)  step {:5}  \
             CMOD {:7.4} mm  force {:8.1} N",
            100.0 * p.fraction,
            p.step,
            1e3 * p.record.cmod_m,
            p.record.force_n
        );
        if terminal {
            eprint!("{end}{line}   ");
        } else {
            eprint!("{line}{end}");
        }
        let _ = std::io::stderr().flush();
    };
    // A run that failed after converged steps still writes what it computed, then fails.
    let (sim, error) = match simulate(&scene, &mut progress) {
        Ok(sim) => (sim, None),
        Err(SimulateError::Incomplete { error, partial }) => (*partial.0, Some(error)),
        Err(e) => return Err(e.into()),
    };
    if !quiet && terminal {
        eprintln!();
    }
    if let Some(path) = &args.curve_out {
        write_curve(path, &sim.summary)?;
    }
    if let Some(path) = &args.plot {
        write_plot(path, &sim.summary)?;
    }
    if let Some(path) = &args.crack_out {
        let doc = serde_json::json!({
            "crack": sim.summary.crack,
            "events": sim.crack_events,
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc)?)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = &args.picture {
        write_pictures(path, &args.picture_at_cmod_mm, &sim)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&sim.summary)?);
    } else {
        print_table(&sim.summary);
    }
    match error {
        None => Ok(()),
        Some(e) => Err(anyhow::anyhow!(
            "solver: {e}; the outputs above are the run to its last converged step (CMOD {:.4} \
             mm)",
            sim.summary.final_cmod_mm
        )),
    }
}

fn write_pictures(path: &Path, at_cmod_mm: &[f64], sim: &Simulation) -> anyhow::Result<()> {
    let s = &sim.summary;
    let mut shots = vec![(path.to_path_buf(), s.final_cmod_mm)];
    for &c in at_cmod_mm {
        if !(c.is_finite() && c >= 0.0) {
            anyhow::bail!("--picture-at-cmod-mm: {c} is not a CMOD ≥ 0 mm");
        }
        let stem = path
            .file_stem()
            .and_then(|x| x.to_str())
            .unwrap_or("picture");
        let ext = path.extension().and_then(|x| x.to_str()).unwrap_or("png");
        shots.push((path.with_file_name(format!("{stem}-cmod{c:.3}mm.{ext}")), c));
    }
    for (file, cmod_mm) in shots {
        let failed = sim
            .crack_events
            .iter()
            .filter(|e| e.cmod_mm <= cmod_mm)
            .count();
        let title = format!(
            "{} {} — CMOD {cmod_mm:.3} mm, {failed} failed bonds (red tension, blue shear)",
            s.specimen.to_uppercase(),
            if s.phases.is_some() {
                "heterogeneous"
            } else {
                "homogeneous"
            },
        );
        Picture {
            model: &sim.model,
            events: &sim.crack_events,
            up_to_cmod_mm: cmod_mm,
            title: &title,
        }
        .write(&file)?;
    }
    Ok(())
}

fn write_curve(path: &PathBuf, s: &Summary) -> anyhow::Result<()> {
    let mut out = String::from("cmod_mm,force_n\n");
    for [c, f] in &s.curve {
        out.push_str(&format!("{c:.6},{f:.4}\n"));
    }
    std::fs::write(path, out).with_context(|| format!("cannot write {}", path.display()))
}

fn write_plot(path: &PathBuf, s: &Summary) -> anyhow::Result<()> {
    // A viscoelastic bulk's curve depends on the test's temperature and rate: the title
    // says them.
    let test = s.viscoelastic.as_ref().map_or_else(String::new, |v| {
        let temperature = v.temperature_c.map_or_else(
            || "reference temperature".to_string(),
            |t| format!("{t} °C"),
        );
        format!(", {temperature}, {} mm/s", v.cmod_rate_mm_per_s)
    });
    let title = format!(
        "{} — peak {:.2} kN at CMOD {:.3} mm, R = {} mm{test}",
        s.specimen.to_uppercase(),
        s.peak_force_n / 1e3,
        s.cmod_at_peak_mm,
        s.radius_mm
    );
    let mut series = vec![
        Series {
            name: "force–CMOD (as a CMOD-controlled machine records it)",
            points: &s.curve,
            colour: "#c0392b",
        },
        Series {
            name: "force–load point",
            points: &s.curve_load_point,
            colour: "#2471a3",
        },
    ];
    if !s.traced_curve.is_empty() {
        series.push(Series {
            name: "force–CMOD, traced path (through the snap-backs)",
            points: &s.traced_curve,
            colour: "#7d8c8d",
        });
    }
    std::fs::write(
        path,
        svg(&title, "CMOD or load-point displacement (mm)", &series),
    )
    .with_context(|| format!("cannot write {}", path.display()))
}

fn print_table(s: &Summary) {
    let rows = [
        ("specimen", s.specimen.clone()),
        ("solver", s.solver.clone()),
        ("fracture region", s.fracture_region.clone()),
        (
            "packing",
            format!("{}, R = {} mm", s.arrangement, s.radius_mm),
        ),
        ("particles", s.particles.to_string()),
        (
            "bonds (cohesive)",
            format!("{} ({})", s.bonds, s.cohesive_bonds),
        ),
        (
            "bonds by phase",
            s.bonds_by_phase
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", "),
        ),
        (
            "particles by phase",
            s.phases.map_or("homogeneous".into(), |p| {
                format!(
                    "aggregate {}, mastic {}, void {} (+{} detached), {} aggregates",
                    p.aggregate_particles,
                    p.mastic_particles,
                    p.void_particles,
                    p.detached_particles,
                    p.aggregates
                )
            }),
        ),
        ("failed bonds", s.failed_bonds.to_string()),
        (
            "failed by phase",
            s.crack
                .failed_by_phase
                .iter()
                .map(|(k, v)| format!("{k} {v}"))
                .collect::<Vec<_>>()
                .join(", "),
        ),
        (
            "main crack",
            format!(
                "{} bonds, {:.1} mm over {:.1} mm, tortuosity {:.3}, {} branches",
                s.crack.main_crack_bonds,
                s.crack.main_crack_length_mm,
                s.crack.main_crack_extent_mm,
                s.crack.tortuosity,
                s.crack.branches
            ),
        ),
        (
            "microcracks / tension / shear",
            format!(
                "{} / {} / {}",
                s.crack.microcracks, s.crack.failed_tension, s.crack.failed_shear
            ),
        ),
        (
            "bulk",
            s.viscoelastic.map_or("elastic".into(), |v| {
                format!(
                    "viscoelastic at {} and {} mm/s (a_T {:.3e}; E {:.3}–{:.3} GPa, {:.3} GPa at the peak's time; viscous dissipation {:.4} J)",
                    v.temperature_c
                        .map_or("the reference temperature".into(), |t| format!("{t} °C")),
                    v.cmod_rate_mm_per_s,
                    v.shift_factor,
                    v.equilibrium_modulus_gpa,
                    v.glassy_modulus_gpa,
                    v.modulus_at_peak_time_gpa,
                    s.energy.viscous_j.unwrap_or(0.0)
                )
            }),
        ),
        ("peak force", format!("{:.1} N", s.peak_force_n)),
        ("CMOD at peak", format!("{:.4} mm", s.cmod_at_peak_mm)),
        (
            "final CMOD",
            format!("{:.4} mm ({:.1} N)", s.final_cmod_mm, s.final_force_n),
        ),
        (
            "Gf, ASTM (area P–CMOD)",
            format!("{:.1} J/m²", s.fracture_energy_astm_j_m2),
        ),
        (
            "work of fracture (P–load point)",
            format!("{:.1} J/m²", s.work_of_fracture_j_m2),
        ),
        (
            "input Gf",
            format!("{:.1} J/m²", s.input_fracture_energy_j_m2),
        ),
        (
            "energy balance error (max)",
            format!("{:.3} %", 100.0 * s.energy_balance_error),
        ),
        (
            "steps / iterations / factorisations",
            format!("{} / {} / {}", s.steps, s.iterations, s.factorisations),
        ),
        (
            "path following",
            format!(
                "{} steps, {} snap-backs{}",
                s.followed_steps,
                s.snap_backs.len(),
                s.snap_backs
                    .iter()
                    .map(|j| j.force_before_n - j.force_after_n)
                    .reduce(f64::max)
                    .map_or(String::new(), |d| format!(" (largest drop {d:.1} N)"))
            ),
        ),
        ("stopped", s.stop_reason.clone()),
        ("setup (condensation)", format!("{:.2} s", s.setup_s)),
        ("wall time", format!("{:.2} s", s.wall_s)),
    ];
    for (k, v) in rows {
        println!("{k:<34} {v}");
    }
    if let Some(x) = &s.explicit {
        let rows = [
            (
                "time steps × dt",
                format!(
                    "{} × {:.3e} s (density scale {})",
                    x.time_steps, x.dt_s, x.density_scale
                ),
            ),
            (
                "kinetic / strain, max (pre-peak)",
                format!(
                    "{} ({})",
                    percent_or_dash(x.kinetic_to_strain_max),
                    percent_or_dash(x.kinetic_to_strain_max_pre_peak)
                ),
            ),
            ("damping work at the end", format!("{:.4} J", x.damping_j)),
        ];
        for (k, v) in rows {
            println!("{k:<34} {v}");
        }
    }
}

/// A ratio as a percentage, or "not measured (run too short)".
fn percent_or_dash(ratio: Option<f64>) -> String {
    ratio.map_or_else(
        || "not measured (run too short)".to_string(),
        |r| format!("{:.4} %", 100.0 * r),
    )
}
