//! A forward run of a scene: build the specimen, solve it quasi-statically under CMOD control,
//! and summarise the curve, the fracture energies and the energy balance.

use std::time::Instant;

use fracfit_dem::DemError;
use fracfit_dem::quasi_static::{self, Progress, Record, RunError, Settings, StopReason};
use fracfit_dem::reduced;
use fracfit_dem::viscoelastic::bulk::BulkSpec;

use crate::build::Growth;
pub use crate::build::{build, build_with};
pub use crate::condensation::CondensationCache;
use crate::model::Model;
pub use crate::outcome::{PartialSimulation, SimulateError, Simulation};
use crate::post::crack;
pub use crate::summary::{
    EnergySummary, LazySummary, SnapBackSummary, Summary, ViscoelasticSummary,
};

use crate::scene::{Scene, SceneError, SolverLevel, mm};
/// Progress after each step (re-exported for callers that do not depend on `dem`).
pub use fracfit_dem::quasi_static::Progress as StepProgress;

/// The lazy level: K0 factored once (cached), elements iterated as they load.
fn solve_lazy(
    scene: &Scene,
    cache: &mut CondensationCache,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Solved, SimulateError> {
    let model = build(scene)?;
    let settings = settings(scene, &model);
    let t = Instant::now();
    let nominal = cache.get_or_factor(scene, &model)?;
    let setup_s = t.elapsed().as_secs_f64();
    let mut level = reduced::LazyLevel::new(&nominal, &model.elements, scene.solver.lazy())?;
    let run = quasi_static::drive(&mut level, &model.elements, &settings, progress)?;
    let report = level.report;
    Ok(Solved {
        model,
        run,
        setup_s,
        rounds: 1,
        max_utilisation_outside: Some(report.max_utilisation_outside),
        explicit: None,
        lazy: Some(report),
        error: None,
    })
}

/// The full level.
fn solve_full(scene: &Scene, progress: &mut dyn FnMut(&Progress)) -> Result<Solved, SimulateError> {
    let model = build(scene)?;
    let settings = settings(scene, &model);
    let run = match scene.bulk()?.map(|b| on_bonds(b, &model)) {
        Some(bulk) => quasi_static::run_viscoelastic(&model.problem(), &settings, &bulk, progress),
        None => quasi_static::run(&model.problem(), &settings, progress),
    };
    match run {
        Ok(run) => Ok(Solved::once(model, run, None)),
        // A run that failed before its first step has nothing to keep.
        Err(RunError {
            error,
            partial: Some(run),
        }) if run.records.len() > 1 => Ok(Solved {
            error: Some(error),
            ..Solved::once(model, *run, None)
        }),
        Err(e) => Err(e.into()),
    }
}

/// A finished run with what the level reports about itself.
struct Solved {
    model: Model,
    run: quasi_static::Run,
    setup_s: f64,
    rounds: usize,
    max_utilisation_outside: Option<f64>,
    explicit: Option<crate::explicit::ExplicitInfo>,
    lazy: Option<reduced::LazyReport>,
    /// The error a run stopped on after converged steps (`run` holds them).
    error: Option<DemError>,
}

impl Solved {
    /// One run with no setup and no growth.
    fn once(
        model: Model,
        run: quasi_static::Run,
        explicit: Option<crate::explicit::ExplicitInfo>,
    ) -> Self {
        Self {
            model,
            run,
            setup_s: 0.0,
            rounds: 1,
            max_utilisation_outside: None,
            explicit,
            lazy: None,
            error: None,
        }
    }
}

/// The explicit level; its progress is reported as the quasi-static levels' is.
fn solve_explicit(
    scene: &Scene,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Solved, SimulateError> {
    let model = build(scene)?;
    let mut step = 0;
    let mut report = |p: &fracfit_dem::explicit::servo::ServoProgress| {
        step += 1;
        progress(&Progress {
            step,
            fraction: p.fraction,
            record: crate::explicit::record(&p.record),
        });
    };
    let (run, info) = crate::explicit::run(scene, &model, &mut report)?;
    Ok(Solved::once(model, run, Some(info)))
}

/// The first CMOD increments the reduced level tries, as multiples of the scene's, when its
/// first step does not converge: the step where the pin contacts settle. At the seed's
/// scale the first step of 0.002 mm stalled at a residual of 2.5·10⁻³ N (E 20 GPa, linear)
/// or 11 N (16 GPa, exponential) at every cut, where 0.005 or 0.0005 mm converged; the
/// full level it fell back to took 85 s instead of 0.6. The first step's residual falls in
/// proportion to it there, which the driver reports after two cuts
/// ([`DemError::ScaleFreeFirstStep`]) rather than cutting down to the smallest step.
pub const FIRST_STEP_RETRIES: [f64; 2] = [2.5, 0.25];

/// One reduced run over `condensed`, its first step retried at [`FIRST_STEP_RETRIES`] where
/// it does not converge; with `everywhere`, the monitor of the bonds outside.
fn drive_reduced(
    condensed: &reduced::Condensed,
    model: &Model,
    everywhere: bool,
    settings: &quasi_static::Settings,
    progress: &mut dyn FnMut(&Progress),
) -> Result<(quasi_static::Run, Option<reduced::Monitor>), SimulateError> {
    let mut tried = *settings;
    let mut retries = FIRST_STEP_RETRIES.iter();
    loop {
        let mut level = reduced::ReducedLevel::new(condensed, &model.elements)?;
        if everywhere {
            level.monitor = Some(reduced::Monitor::new(
                &model.assembly.particles,
                &model.watched,
            ));
        }
        match quasi_static::drive(&mut level, &model.elements, &tried, progress) {
            Ok(run) => return Ok((run, level.monitor.take())),
            Err(e) => match (&e.error, retries.next()) {
                (
                    DemError::NoConvergence { step: 1, .. } | DemError::ScaleFreeFirstStep { .. },
                    Some(m),
                ) => {
                    tried.initial_step_m = m * settings.initial_step_m;
                }
                _ => return Err(e.into()),
            },
        }
    }
}

/// Reduced runs, growing the cohesive region wherever a condensed bond passes the
/// threshold, until none does (or the round limit, which is reported).
fn solve_reduced(
    scene: &Scene,
    cache: &mut CondensationCache,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Solved, SimulateError> {
    if let Some(bulk) = scene.bulk()? {
        return solve_reduced_viscous(scene, bulk, cache, progress);
    }
    let everywhere = scene.fracture_region == crate::scene::FractureRegion::Everywhere;
    let mut growth = Growth {
        half_width_m: mm(scene.solver.band_mm),
        extra: Default::default(),
    };
    let mut setup_s = 0.0;
    for round in 1..=scene.solver.max_growth_rounds.max(1) {
        let model = build_with(scene, everywhere.then_some(&growth))?;
        let settings = settings(scene, &model);
        let t = Instant::now();
        let condensed = cache.get_or_condense(scene, &growth, &model)?;
        setup_s += t.elapsed().as_secs_f64();
        let (run, monitor) = drive_reduced(&condensed, &model, everywhere, &settings, progress)?;
        let Some(monitor) = monitor else {
            return Ok(Solved {
                model,
                run,
                setup_s,
                rounds: round,
                max_utilisation_outside: None,
                explicit: None,
                lazy: None,
                error: None,
            });
        };
        let worst = monitor.utilisation.iter().copied().fold(0.0, f64::max);
        let over: Vec<(usize, usize)> = monitor
            .bonds
            .iter()
            .zip(&monitor.utilisation)
            .filter(|(_, u)| **u > scene.solver.growth_threshold)
            .map(|(b, _)| (b.0, b.1))
            .collect();
        if over.is_empty() || round == scene.solver.max_growth_rounds {
            return Ok(Solved {
                model,
                run,
                setup_s,
                rounds: round,
                max_utilisation_outside: Some(worst),
                explicit: None,
                lazy: None,
                error: None,
            });
        }
        // Grow by the bonds over the threshold and every watched bond touching them.
        let touched: std::collections::BTreeSet<usize> =
            over.iter().flat_map(|&(i, j)| [i, j]).collect();
        for b in &monitor.bonds {
            if touched.contains(&b.0) || touched.contains(&b.1) {
                growth.extra.insert((b.0, b.1));
            }
        }
    }
    Err(SceneError::field("solver.max_growth_rounds", "must be at least 1").into())
}

/// The reduced level over a viscoelastic bulk: condensed once per time step, the cache's
/// condensations of this scene and bulk reused (a scene's bulk never has a fracture region
/// to grow).
fn solve_reduced_viscous(
    scene: &Scene,
    bulk: BulkSpec,
    cache: &mut CondensationCache,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Solved, SimulateError> {
    let model = build(scene)?;
    let settings = settings(scene, &model);
    let bulk = on_bonds(bulk, &model);
    let key = CondensationCache::viscous_key(scene, &bulk);
    let mut level =
        reduced::ViscousReducedLevel::new(&model.problem(), &bulk, settings.max_step_m)?
            .with_condensations(&cache.viscous(&key));
    let run = quasi_static::drive(&mut level, &model.elements, &settings, progress);
    cache.keep_run(key, level.condensations(), level.condensations_made());
    let run = run?;
    Ok(Solved {
        setup_s: level.condensing_s(),
        ..Solved::once(model, run, None)
    })
}

/// A scene's viscoelastic bulk with the groups of `model`'s bonds.
fn on_bonds(bulk: BulkSpec, model: &Model) -> BulkSpec {
    BulkSpec {
        bond_groups: model.bulk_groups(),
        ..bulk
    }
}

/// Solver settings from the scene (SI).
pub fn settings(scene: &Scene, model: &Model) -> Settings {
    let s = &scene.solver;
    Settings {
        initial_step_m: mm(s.initial_step_mm),
        min_step_m: mm(s.min_step_mm),
        max_step_m: mm(s.max_step_mm),
        max_cmod_m: mm(scene.loading.max_cmod_mm),
        stop_force_n: scene.loading.stop_force_n,
        tolerance_n: s.tolerance_of_strength * model.max_strength_n,
        max_iterations: s.max_iterations,
        max_force_change: s.max_force_change_of_peak,
        max_curve_error: s.max_curve_error_of_peak,
        max_steps: s.max_steps,
        iteration: s.iteration.into(),
    }
}

/// How far curve `b` lies from curve `a` (both `[[cmod_mm, force_n], …]`): the RMS and the
/// largest difference of `b`, interpolated at `a`'s CMODs, in % of `a`'s peak.
pub fn curve_difference_pct(a: &[[f64; 2]], b: &[[f64; 2]]) -> (f64, f64) {
    let peak = a.iter().map(|p| p[1]).fold(0.0, f64::max);
    let mut sq = 0.0;
    let mut worst: f64 = 0.0;
    let mut count = 0usize;
    for p in a {
        let Some(k) = b.iter().position(|q| q[0] >= p[0]) else {
            continue;
        };
        let y = if k == 0 {
            b[0][1]
        } else {
            let (q0, q1) = (b[k - 1], b[k]);
            q0[1] + (q1[1] - q0[1]) * (p[0] - q0[0]) / (q1[0] - q0[0])
        };
        let d = 100.0 * (y - p[1]) / peak;
        sq += d * d;
        worst = worst.max(d.abs());
        count += 1;
    }
    ((sq / count.max(1) as f64).sqrt(), worst)
}

/// Trapezoidal ∫y dx over (x, y) pairs.
pub fn area(points: impl Iterator<Item = (f64, f64)>) -> f64 {
    let mut total = 0.0;
    let mut last: Option<(f64, f64)> = None;
    for (x, y) in points {
        if let Some((x0, y0)) = last {
            total += 0.5 * (y + y0) * (x - x0);
        }
        last = Some((x, y));
    }
    total
}

/// A viscoelastic scene's test conditions, with its modulus at the time to a peak at
/// `peak_cmod_m`.
fn viscoelastic_summary(
    scene: &Scene,
    peak_cmod_m: f64,
) -> Result<Option<ViscoelasticSummary>, SceneError> {
    let Some((v, field)) = scene.matrix_viscoelastic() else {
        return Ok(None);
    };
    let rate = scene.loading.cmod_rate_mm_per_s;
    let prony = v.prony(&field)?;
    let shift_factor = v.shift_factor(&field, scene.loading.temperature_c)?;
    let at_test = prony.shifted(shift_factor);
    Ok(Some(ViscoelasticSummary {
        temperature_c: scene.loading.temperature_c,
        cmod_rate_mm_per_s: rate,
        shift_factor,
        glassy_modulus_gpa: 1e-9 * prony.glassy_pa(),
        equilibrium_modulus_gpa: 1e-9 * prony.equilibrium_pa,
        modulus_at_peak_time_gpa: 1e-9 * at_test.relaxation_pa(1e3 * peak_cmod_m / rate),
    }))
}

/// Largest energy imbalance of a quasi-static run that `"auto"` accepts from the reduced
/// level before it runs the full one (–).
pub const MAX_BALANCE_ERROR: f64 = 0.01;

/// Largest relative imbalance over the steps of a run (–).
fn max_balance_error(records: &[Record]) -> f64 {
    records
        .iter()
        .map(Record::energy_balance_error)
        .fold(0.0, f64::max)
}

/// The full level and its iteration; under `"auto"`, where it turned to Newton and how many
/// steps Newton then gave back to the secant iteration.
fn full_solver(scene: &Scene, switches: &quasi_static::Switches) -> String {
    let iteration = match scene.solver.iteration {
        crate::scene::SolverIteration::Secant => "secant".to_string(),
        crate::scene::SolverIteration::Newton => "Newton".to_string(),
        crate::scene::SolverIteration::Auto => match switches.newton_from_m {
            None => "auto: secant throughout".to_string(),
            Some(at_m) => format!(
                "auto: secant, Newton from CMOD {:.4} mm ({} steps retried by the secant \
                 iteration)",
                1e3 * at_m,
                switches.secant_retries_at_m.len()
            ),
        },
    };
    format!("quasi-static full, {iteration}")
}

/// Runs a scene; `progress` hears after every step.
pub fn simulate(
    scene: &Scene,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Simulation, SimulateError> {
    simulate_cached(scene, &mut CondensationCache::default(), progress)
}

/// Runs a scene, reusing (and filling) a cache of condensed operators.
pub fn simulate_cached(
    scene: &Scene,
    cache: &mut CondensationCache,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Simulation, SimulateError> {
    // One figure over the whole simulation: a retried first step, a growth round or a
    // fallback to the full level starts its run again, and what was shown must not fall.
    let mut shown = 0.0_f64;
    let progress = &mut |p: &Progress| {
        shown = shown.max(p.fraction);
        progress(&Progress {
            fraction: shown,
            ..*p
        });
    };
    let start = Instant::now();
    let level = scene.level();
    let mut fallback: Option<String> = None;
    let Solved {
        model,
        run,
        setup_s,
        rounds,
        max_utilisation_outside,
        explicit,
        lazy,
        error,
    } = match level {
        SolverLevel::Reduced => match solve_reduced(scene, cache, progress) {
            // "auto" falls back to the full level where the reduced iteration fails (seen
            // with sliding pin contacts at ν = 0.1) or ends out of balance (an SE(B) whose
            // nose slips at μ = 0.05 ended 2.3 % out); asked for by name, the result stands.
            Err(SimulateError::Solver(
                DemError::NoConvergence { .. } | DemError::ScaleFreeFirstStep { .. },
            )) if scene.solver.level == SolverLevel::Auto => {
                fallback = Some("the reduced level did not converge".into());
                solve_full(scene, progress)?
            }
            Ok(solved)
                if scene.solver.level == SolverLevel::Auto
                    && max_balance_error(&solved.run.records) > MAX_BALANCE_ERROR =>
            {
                fallback = Some(format!(
                    "the reduced level ended {:.2} % out of balance",
                    100.0 * max_balance_error(&solved.run.records)
                ));
                solve_full(scene, progress)?
            }
            other => other?,
        },
        SolverLevel::Lazy => solve_lazy(scene, cache, progress)?,
        SolverLevel::Explicit => solve_explicit(scene, progress)?,
        _ => solve_full(scene, progress)?,
    };
    let records = run.records;
    let (crack_events, crack) = crack::analyse(&model, &run.failures);
    let ligament_area_m2 = model.crack.ligament_m() * model.thickness_m;
    let peak = crate::peak::peak(&records);
    let last = records.last().copied().unwrap_or_default();
    // The machine's curve: what a lab under CMOD control records (jumps at snap-backs); the
    // traced path itself where the run found none.
    let machine = if run.snap_backs.is_empty() {
        records.clone()
    } else {
        quasi_static::path_following::machine_records(&records).0
    };
    let astm = area(machine.iter().map(|r| (r.cmod_m, r.force_n))) / ligament_area_m2;
    let summary = Summary {
        specimen: scene.specimen.name().into(),
        solver: match (level, fallback) {
            (_, Some(why)) => format!("{} ({why})", full_solver(scene, &run.switches)),
            (SolverLevel::Reduced, None) => "quasi-static reduced".into(),
            (SolverLevel::Lazy, None) => "quasi-static lazy".into(),
            (SolverLevel::Explicit, _) => "explicit".into(),
            _ => full_solver(scene, &run.switches),
        },
        setup_s,
        growth_rounds: rounds,
        max_utilisation_outside,
        lazy: lazy.map(LazySummary::from),
        viscoelastic: viscoelastic_summary(scene, peak.cmod_m)?,
        fracture_region: scene.fracture_region.name().into(),
        arrangement: model.arrangement.name().into(),
        radius_mm: 1e3 * model.radius_m,
        particles: model.particles,
        bonds: model.bonds,
        cohesive_bonds: model.cohesive_bonds,
        bonds_by_phase: model
            .bond_counts
            .iter()
            .map(|(p, n)| (p.name().to_string(), *n))
            .collect(),
        phases: model.phase_counts,
        crack,
        failed_bonds: last.failed_bonds,
        unknowns: run.unknowns,
        peak_force_n: peak.force_n,
        cmod_at_peak_mm: 1e3 * peak.cmod_m,
        final_cmod_mm: 1e3 * last.cmod_m,
        final_force_n: last.force_n,
        fracture_energy_astm_j_m2: astm,
        work_of_fracture_j_m2: last.external_work_j / ligament_area_m2,
        input_fracture_energy_j_m2: scene
            .microstructure
            .as_ref()
            .map_or(scene.material.fracture_energy_j_m2, |m| {
                m.phases.mastic.fracture_energy_j_m2
            }),
        energy_balance_error: explicit
            .map_or_else(|| max_balance_error(&records), |x| x.energy_balance_error),
        time_steps: explicit.map(|x| x.time_steps),
        dt_s: explicit.map(|x| x.dt_s),
        kinetic_to_strain_max: explicit.and_then(|x| x.kinetic_to_strain_max),
        explicit,
        energy: EnergySummary {
            external_work_j: last.external_work_j,
            stored_j: last.stored_j,
            dissipated_j: last.dissipated_j,
            friction_j: last.friction_j,
            viscous_j: scene.matrix_viscoelastic().map(|_| last.viscous_j),
        },
        ligament_mm: 1e3 * model.crack.ligament_m(),
        steps: records.len() - 1,
        iterations: run.iterations,
        factorisations: run.factorisations,
        stop_reason: match run.stop {
            StopReason::StopForce => "force fell below the stop force".into(),
            StopReason::MaxCmod => "reached the maximum CMOD".into(),
            StopReason::MaxSteps => "reached the step limit".into(),
            StopReason::Error => "stopped on a solver error after its last converged step".into(),
        },
        error: error.as_ref().map(ToString::to_string),
        test_duration_s: 1e3 * last.cmod_m / scene.loading.cmod_rate_mm_per_s,
        wall_s: start.elapsed().as_secs_f64(),
        curve: machine
            .iter()
            .map(|r| [1e3 * r.cmod_m, r.force_n])
            .collect(),
        curve_load_point: machine
            .iter()
            .map(|r| [1e3 * r.load_point_m, r.force_n])
            .collect(),
        followed_steps: run.followed_steps,
        traced_curve: if run.snap_backs.is_empty() {
            Vec::new()
        } else {
            records
                .iter()
                .map(|r| [1e3 * r.cmod_m, r.force_n])
                .collect()
        },
        snap_backs: run.snap_backs.into_iter().map(Into::into).collect(),
    };
    let simulation = Simulation {
        summary,
        records,
        crack_events,
        model,
    };
    match error {
        None => Ok(simulation),
        Some(error) => Err(SimulateError::Incomplete {
            error,
            partial: PartialSimulation(Box::new(simulation)),
        }),
    }
}
