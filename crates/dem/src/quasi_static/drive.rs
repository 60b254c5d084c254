//! The CMOD-controlled driver: prediction, step control, commit, energy account and stop,
//! over any [`Level`]; [`run`] drives the full level.

use super::iteration::StepFailure;
use super::path_following::{self, Control};
use super::{Failure, FullLevel, Problem, Progress, Record, Run, Settings, StopReason};
use crate::element::{Element, ElementState};
use crate::error::DemError;

/// Where a step ended.
#[derive(Debug, Clone, Copy)]
struct Point {
    cmod_m: f64,
    load_point_m: f64,
}

/// State carried between steps.
struct Track {
    x: Vec<f64>,
    load_n: f64,
    dx: Vec<f64>,
    dp: f64,
    last_step_m: f64,
    /// Slope of the last accepted step (N/m), none before the first.
    slope: Option<f64>,
    states: Vec<ElementState>,
    /// The states the last accepted step started from.
    before: Vec<ElementState>,
}

/// Runs the CMOD-controlled quasi-static analysis on the full system.
pub fn run(
    problem: &Problem<'_>,
    settings: &Settings,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Run, DemError> {
    settings.validate()?;
    let mut level = FullLevel::new(problem)?;
    drive(&mut level, problem.elements, settings, progress)
}

/// One way of solving a CMOD step: the full system, or a condensed one.
pub trait Level {
    /// Length of the state vector z the driver extrapolates between steps.
    fn state_len(&self) -> usize;
    /// Unknowns of the level, as reported.
    fn unknowns(&self) -> usize;
    /// Solves one step.
    fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure>;
    /// Asks for a fresh iteration matrix before the next iteration.
    fn set_stale(&mut self, stale: bool);
    /// Factorisations made so far.
    fn factorisations(&self) -> usize;
    /// Hears every accepted step (a level that watches something updates it here).
    fn committed(&mut self, _out: &LevelOutput) {}
    /// Global displacements for state z, if the level can give them.
    fn displacement(&self, z: &[f64], load_n: f64) -> Option<Vec<f64>>;
    /// Σ δn over elements `bonds` at state z (m): what [`Control::Opening`] holds.
    fn opening_m(&self, z: &[f64], bonds: &[usize]) -> f64;
    /// Iterations a step may take and still let the next step grow and keep the factor. A
    /// Newton level converges in a few; the secant iteration converges linearly, in about
    /// ten, and counting it as struggling kept its steps at the first step's size.
    fn easy_iterations(&self) -> usize {
        6
    }
}

/// Largest force residual as a share of the load (–). Below `tolerance_n / RELATIVE_TOLERANCE`
/// of load the absolute tolerance alone would accept an iterate whose residual is a sizeable
/// share of the load: a DC(T) whose first step was cut to 0.3 N then ended 2 % out of
/// balance with a tolerance of 0.02 N.
pub const RELATIVE_TOLERANCE: f64 = 1e-3;

/// The force residual a step at load `load_n` must reach: the absolute tolerance, or
/// [`RELATIVE_TOLERANCE`] of the load where that is smaller (never below a millionth of the
/// absolute tolerance, which rounding can reach).
pub fn residual_tolerance_n(tolerance_n: f64, load_n: f64) -> f64 {
    (RELATIVE_TOLERANCE * load_n.abs()).clamp(1e-6 * tolerance_n, tolerance_n)
}

/// What a level's step needs.
#[derive(Debug)]
pub struct LevelInput<'s> {
    /// What the step holds fixed, and its target.
    pub control: Control,
    /// Predicted state.
    pub z: Vec<f64>,
    /// Predicted load (N).
    pub load_n: f64,
    /// Committed element states.
    pub committed: &'s [ElementState],
    /// Force residual tolerance (N).
    pub tolerance_n: f64,
    /// Iteration limit.
    pub max_iterations: usize,
}

/// A converged step of a level.
#[derive(Debug, Clone)]
pub struct LevelOutput {
    /// State.
    pub z: Vec<f64>,
    /// CMOD (m).
    pub cmod_m: f64,
    /// Load (N).
    pub load_n: f64,
    /// Element states to commit.
    pub states: Vec<ElementState>,
    /// Elastic energy (J).
    pub stored_j: f64,
    /// Load-point displacement (m).
    pub load_point_m: f64,
    /// Iterations used.
    pub iterations: usize,
}

/// How the steps are controlled.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// CMOD control.
    Cmod,
    /// Local arc length, since CMOD control failed past `held_m`; back to CMOD control with
    /// steps of `cmod_step_m` once the CMOD passes `held_m` again.
    Following { held_m: f64, cmod_step_m: f64 },
}

/// CMOD step cuts in a row before a step goes over to path following (a factor of 256).
const CUTS_BEFORE_FOLLOWING: usize = 8;

/// Largest growth of the relative energy imbalance in one damaging step before it is retaken
/// smaller (–). At 2·10⁻³ a brittle DC(T) (10 MPa, 20 J/m²) took its small snap-backs as CMOD
/// steps, each 10⁻³ out, and ended 1.1 % out of balance.
const MAX_STEP_IMBALANCE: f64 = 5e-4;

/// Goes over to path following from the committed state, if any bond softens there: the
/// mode (CMOD control failed past `held_m`) and the first step of the summed opening.
fn start_following(
    elements: &[Element],
    track: &mut Track,
    settings: &Settings,
    held_m: f64,
) -> Option<(Mode, f64)> {
    let bonds = path_following::followed_bonds(elements, &track.before, &track.states);
    if bonds.is_empty() {
        return None;
    }
    let mode = Mode::Following {
        held_m,
        cmod_step_m: track.last_step_m,
    };
    track.forget_direction();
    let first = path_following::first_opening_step_m(elements, &bonds).max(settings.min_step_m);
    Some((mode, first))
}

impl Track {
    /// Drops the predictor's direction (after a change of control, whose steps have other
    /// units): the next step starts from the last converged state.
    fn forget_direction(&mut self) {
        self.dx.iter_mut().for_each(|d| *d = 0.0);
        self.dp = 0.0;
        self.slope = None;
    }
}

/// Drives a level through the CMOD steps: prediction, step control, energy, stopping. Where
/// CMOD control cannot converge after its step cuts, the steps follow the softening bonds'
/// opening (a local arc length, [`path_following`]) until the CMOD passes the point again.
pub fn drive(
    level: &mut dyn Level,
    elements: &[Element],
    settings: &Settings,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Run, DemError> {
    settings.validate()?;
    let n = level.state_len();
    let mut track = Track {
        x: vec![0.0; n],
        load_n: 0.0,
        dx: vec![0.0; n],
        dp: 0.0,
        last_step_m: settings.initial_step_m,
        slope: None,
        states: elements.iter().map(Element::initial_state).collect(),
        before: elements.iter().map(Element::initial_state).collect(),
    };
    let mut records = vec![Record::default()];
    let mut h = settings.initial_step_m;
    let mut total_iterations = 0;
    let mut peak_n: f64 = 0.0;
    let mut failures = Vec::new();
    let mut mode = Mode::Cmod;
    let mut cuts = 0;
    let mut followed_steps = 0;
    let stop = loop {
        let last = records[records.len() - 1];
        if last.cmod_m >= settings.max_cmod_m * (1.0 - 1e-12) {
            break StopReason::MaxCmod;
        }
        if records.len() > settings.max_steps {
            break StopReason::MaxSteps;
        }
        let (control, step) = match mode {
            Mode::Cmod => {
                let step = h.min(settings.max_cmod_m - last.cmod_m);
                let target_m = last.cmod_m + step;
                (Control::Cmod { target_m }, step)
            }
            Mode::Following { cmod_step_m, .. } => {
                let bonds = path_following::followed_bonds(elements, &track.before, &track.states);
                if bonds.is_empty() {
                    // Nothing softens any more: the rest is CMOD control's again.
                    mode = Mode::Cmod;
                    h = cmod_step_m;
                    track.forget_direction();
                    continue;
                }
                let target_m = level.opening_m(&track.x, &bonds) + h;
                (Control::Opening { bonds, target_m }, h)
            }
        };
        let ratio = step / track.last_step_m;
        let input = LevelInput {
            control,
            z: track
                .x
                .iter()
                .zip(&track.dx)
                .map(|(x, d)| x + ratio * d)
                .collect(),
            load_n: track.load_n + ratio * track.dp,
            committed: &track.states,
            tolerance_n: settings.tolerance_n,
            max_iterations: settings.max_iterations,
        };
        let out = match level.solve_step(input) {
            Ok(out) => out,
            Err(StepFailure::Error(e)) => return Err(e),
            Err(StepFailure::NotConverged {
                residual_n,
                element,
            }) => {
                h *= 0.5;
                cuts += 1;
                level.set_stale(true);
                let cutting_long = h < settings.min_step_m || cuts >= CUTS_BEFORE_FOLLOWING;
                if mode == Mode::Cmod
                    && cutting_long
                    && let Some((m, first)) =
                        start_following(elements, &mut track, settings, last.cmod_m)
                {
                    (mode, h, cuts) = (m, first, 0);
                    continue;
                }
                if h < settings.min_step_m {
                    return Err(DemError::NoConvergence {
                        step: records.len(),
                        cmod_mm: 1e3 * (last.cmod_m + if mode == Mode::Cmod { step } else { 0.0 }),
                        residual_n,
                        following: mode != Mode::Cmod,
                        element,
                    });
                }
                continue;
            }
        };
        let cmod_m = match mode {
            Mode::Cmod => last.cmod_m + step,
            Mode::Following { .. } => out.cmod_m,
        };
        // A sudden drop of force (a brittle burst of bond failures) is retaken in smaller
        // steps, so the curve and the work integral follow it.
        let drop_n = track.load_n - out.load_n;
        if drop_n > 2.0 * settings.max_force_change * peak_n && step > 4.0 * settings.min_step_m {
            h = 0.5 * step;
            continue;
        }
        total_iterations += out.iterations;
        // A step that needed many iterations refactors before the next one.
        let easy = level.easy_iterations();
        level.set_stale(out.iterations > easy);
        // With no force on it the load body has lost contact and its position means nothing.
        let load_point_m = if out.load_n > 0.0 {
            out.load_point_m
        } else {
            last.load_point_m
        };
        let at = Point {
            cmod_m,
            load_point_m,
        };
        let record = commit(elements, &out, &last, at);
        // A step whose work and energies disagree jumped over a softening path (the last hinge
        // bonds failing at once with no force left; or, before the peak, a weak material
        // passing its elastic limit within the first step, whose chord then missed 14 % of
        // the work): retake it smaller.
        // Under CMOD control it may also have jumped at one CMOD from one branch to another (a
        // snap-back taken as a step): cut it, and follow the path where cuts do not help.
        let damaged = out.load_n < peak_n || record.dissipated_j > last.dissipated_j;
        let imbalance_grew = damaged
            && record.energy_balance_error() > last.energy_balance_error() + MAX_STEP_IMBALANCE;
        if imbalance_grew {
            h = 0.5 * step;
            cuts += 1;
            if mode == Mode::Cmod
                && cuts >= CUTS_BEFORE_FOLLOWING
                && let Some((m, first)) =
                    start_following(elements, &mut track, settings, last.cmod_m)
            {
                (mode, h, cuts) = (m, first, 0);
                continue;
            }
            if step > 4.0 * settings.min_step_m {
                continue;
            }
        }
        cuts = 0;
        level.committed(&out);
        collect_failures(
            elements,
            (&track.states, &out.states),
            &record,
            &mut failures,
            records.len(),
        );
        if let Some(dof) = out.z.iter().position(|v| !v.is_finite()) {
            return Err(DemError::NonFinite { dof });
        }
        track.dx = out.z.iter().zip(&track.x).map(|(a, b)| a - b).collect();
        track.dp = out.load_n - track.load_n;
        let slope = track.dp / step;
        let curvature = track
            .slope
            .map(|s| (slope - s).abs() / (0.5 * (step + track.last_step_m)));
        track.slope = Some(slope);
        track.x = out.z;
        track.load_n = out.load_n;
        track.last_step_m = step;
        track.before = std::mem::replace(&mut track.states, out.states);
        peak_n = peak_n.max(record.force_n);
        h = next_step(
            settings,
            step,
            (out.iterations, easy),
            track.dp.abs(),
            peak_n,
        );
        match mode {
            Mode::Cmod => {
                if let Some(k) = curvature.filter(|k| *k > 0.0 && settings.max_curve_error > 0.0) {
                    // A parabola of curvature κ lies κh²/8 off its chord over a step h.
                    let curved = (8.0 * settings.max_curve_error * peak_n / k).sqrt();
                    h = h.min(curved.max(0.25 * step)).max(settings.min_step_m);
                }
            }
            Mode::Following {
                held_m,
                cmod_step_m,
            } => {
                followed_steps += 1;
                // The slope in opening is not one in CMOD.
                track.slope = None;
                if cmod_m > held_m && cmod_m > last.cmod_m {
                    mode = Mode::Cmod;
                    h = cmod_step_m;
                    track.forget_direction();
                }
            }
        }
        records.push(record);
        let past_peak = peak_n > settings.stop_force_n && record.force_n < peak_n;
        let fraction = if past_peak {
            let f = (peak_n - record.force_n) / (peak_n - settings.stop_force_n);
            f.max(record.cmod_m / settings.max_cmod_m)
        } else {
            record.cmod_m / settings.max_cmod_m
        };
        progress(&Progress {
            step: records.len() - 1,
            fraction: fraction.clamp(0.0, 1.0),
            record,
        });
        if past_peak && record.force_n < settings.stop_force_n {
            break StopReason::StopForce;
        }
    };
    let (_, snap_backs) = path_following::machine_records(&records);
    Ok(Run {
        records,
        iterations: total_iterations,
        factorisations: level.factorisations(),
        stop,
        displacement: level
            .displacement(&track.x, track.load_n)
            .unwrap_or_default(),
        states: track.states,
        unknowns: level.unknowns(),
        failures,
        snap_backs,
        followed_steps,
    })
}

/// Appends the elements that failed between the committed states `before` and `after`.
fn collect_failures(
    elements: &[Element],
    (before, after): (&[ElementState], &[ElementState]),
    record: &Record,
    out: &mut Vec<Failure>,
    step: usize,
) {
    for (k, (e, (b, a))) in elements.iter().zip(before.iter().zip(after)).enumerate() {
        if e.is_failed(a) && !e.is_failed(b) {
            let shear_share = match a {
                ElementState::Cohesive(s) => s.shear_share_at_failure,
                ElementState::Contact(_) => 0.0,
            };
            out.push(Failure {
                element: k,
                step,
                cmod_m: record.cmod_m,
                force_n: record.force_n,
                shear_share,
            });
        }
    }
}

fn commit(elements: &[Element], out: &LevelOutput, last: &Record, at: Point) -> Record {
    let Point {
        cmod_m,
        load_point_m,
    } = at;
    let states = &out.states;
    let mut dissipated_j = 0.0;
    let mut friction_j = 0.0;
    let mut failed_bonds = 0;
    for (e, s) in elements.iter().zip(states) {
        dissipated_j += e.dissipated_j(s);
        friction_j += Element::friction_j(s);
        failed_bonds += usize::from(e.is_failed(s));
    }
    let work = 0.5 * (last.force_n + out.load_n) * (load_point_m - last.load_point_m);
    Record {
        cmod_m,
        force_n: out.load_n,
        load_point_m,
        external_work_j: last.external_work_j + work,
        stored_j: out.stored_j,
        dissipated_j,
        friction_j,
        failed_bonds,
        iterations: out.iterations,
    }
}

/// The next CMOD step after one of `iterations`, where `easy` iterations count as easy.
fn next_step(
    settings: &Settings,
    step: f64,
    (iterations, easy): (usize, usize),
    dp: f64,
    peak_n: f64,
) -> f64 {
    let mut factor: f64 = if iterations <= easy {
        1.5
    } else if iterations <= easy + 9 {
        1.0
    } else {
        0.6
    };
    let allowed = settings.max_force_change * peak_n;
    if dp > 0.0 && allowed > 0.0 {
        factor = factor.min(allowed / dp);
    }
    (step * factor.clamp(0.25, 2.0)).clamp(settings.min_step_m, settings.max_step_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_residual_tolerance_is_the_absolute_one_or_a_share_of_a_small_load() {
        assert_eq!(residual_tolerance_n(0.02, 1000.0), 0.02);
        assert_eq!(residual_tolerance_n(0.02, -1000.0), 0.02);
        assert!((residual_tolerance_n(0.02, 0.33) - 0.33e-3).abs() < 1e-15);
        assert_eq!(residual_tolerance_n(0.02, 0.0), 0.02e-6);
    }
}
