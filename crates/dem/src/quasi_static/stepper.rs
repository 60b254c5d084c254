//! The driver's state between steps ([`Stepper`]): the committed track, the records, the
//! step size and whether CMOD control or path following holds the step; each stage of a
//! step (its control, a cut, the checks that retake it, its commit) is one method.

use super::level::{Level, LevelInput, LevelOutput};
use super::path_following::{self, Control};
use super::{Failure, Progress, Record, Run, Settings, StopReason};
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

/// How the steps are controlled.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    /// CMOD control.
    Cmod,
    /// Dissipation control, since CMOD control failed past `held_m`; back to CMOD control
    /// with steps of `cmod_step_m` once the CMOD passes `held_m` again. Its steps (J) keep
    /// to the CMOD steps' bounds scaled by `first_j` over the initial CMOD step.
    Following {
        held_m: f64,
        cmod_step_m: f64,
        first_j: f64,
    },
}

/// CMOD step cuts in a row before a step goes over to path following (a factor of 256).
const CUTS_BEFORE_FOLLOWING: usize = 8;

/// How closely two failed first steps' residuals per unit step must agree for the step to
/// count as scale-free (–). At the seed's scale they agreed to 10⁻¹⁰ (linear softening) and
/// 10⁻⁵ (exponential) over 14 cuts.
const SCALE_FREE_AGREEMENT: f64 = 1e-3;

/// Largest growth of the relative energy imbalance in one damaging step before it is retaken
/// smaller (–). At 2·10⁻³ a brittle DC(T) (10 MPa, 20 J/m²) took its small snap-backs as CMOD
/// steps, each 10⁻³ out, and ended 1.1 % out of balance.
const MAX_STEP_IMBALANCE: f64 = 5e-4;

/// Goes over to path following from the committed state, if any bond softens there: the
/// mode (CMOD control failed past `held_m`) and the first step of dissipation (J).
fn start_following(elements: &[Element], track: &mut Track, held_m: f64) -> Option<(Mode, f64)> {
    let followed = path_following::followed(elements, &track.before, &track.states);
    let first_j = path_following::first_dissipation_step_j(elements, &followed);
    if followed.is_empty() || first_j.is_nan() || first_j <= 0.0 {
        return None;
    }
    let mode = Mode::Following {
        held_m,
        cmod_step_m: track.last_step_m,
        first_j,
    };
    track.forget_direction();
    Some((mode, first_j))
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

/// The driver between steps: the committed track, the records, the step size and control.
pub(super) struct Stepper<'a> {
    elements: &'a [Element],
    settings: &'a Settings,
    track: Track,
    records: Vec<Record>,
    /// The next step (m of CMOD, or J of dissipation when following).
    h: f64,
    total_iterations: usize,
    peak_n: f64,
    failures: Vec<Failure>,
    mode: Mode,
    /// Step cuts in a row.
    cuts: usize,
    followed_steps: usize,
    /// Whether the level lets a step hold the dissipation ([`Level::follows_paths`]).
    pub(super) following_allowed: bool,
    residuals_n: Vec<Vec<f64>>,
    /// The last failed first step: its size and residual (N).
    first_failure: Option<(f64, f64)>,
    /// The largest progress figure reported so far (–).
    shown_fraction: f64,
}

impl<'a> Stepper<'a> {
    pub(super) fn new(n: usize, elements: &'a [Element], settings: &'a Settings) -> Self {
        Self {
            elements,
            settings,
            track: Track {
                x: vec![0.0; n],
                load_n: 0.0,
                dx: vec![0.0; n],
                dp: 0.0,
                last_step_m: settings.initial_step_m,
                slope: None,
                states: elements.iter().map(Element::initial_state).collect(),
                before: elements.iter().map(Element::initial_state).collect(),
            },
            records: vec![Record::default()],
            h: settings.initial_step_m,
            total_iterations: 0,
            peak_n: 0.0,
            failures: Vec::new(),
            mode: Mode::Cmod,
            cuts: 0,
            followed_steps: 0,
            following_allowed: true,
            residuals_n: Vec::new(),
            first_failure: None,
            shown_fraction: 0.0,
        }
    }

    /// The smallest and largest step of the current control (m of CMOD, or J).
    fn step_bounds(&self) -> (f64, f64) {
        let s = self.settings;
        match self.mode {
            Mode::Cmod => (s.min_step_m, s.max_step_m),
            Mode::Following { first_j, .. } => {
                let per_m = first_j / s.initial_step_m;
                (s.min_step_m * per_m, s.max_step_m * per_m)
            }
        }
    }

    fn last(&self) -> Record {
        self.records[self.records.len() - 1]
    }

    /// The stop of a run that reached its CMOD or its step cap.
    pub(super) fn limit_reached(&self) -> Option<StopReason> {
        if self.last().cmod_m >= self.settings.max_cmod_m * (1.0 - 1e-12) {
            Some(StopReason::MaxCmod)
        } else if self.records.len() > self.settings.max_steps {
            Some(StopReason::MaxSteps)
        } else {
            None
        }
    }

    /// What the next step holds and its size; `None` when path following found nothing
    /// softening and handed back to CMOD control (try again).
    pub(super) fn control(&mut self, level: &dyn Level) -> Option<(Control, f64)> {
        let last = self.last();
        match self.mode {
            Mode::Cmod => {
                let remaining_m = self.settings.max_cmod_m - last.cmod_m;
                let step = if self.h >= remaining_m {
                    remaining_m
                } else {
                    level.admissible_step_m(self.h).min(remaining_m)
                };
                let target_m = last.cmod_m + step;
                Some((Control::Cmod { target_m }, step))
            }
            Mode::Following { cmod_step_m, .. } => {
                let t = &self.track;
                let followed = path_following::followed(self.elements, &t.before, &t.states);
                if followed.is_empty() {
                    // Nothing softens any more: the rest is CMOD control's again.
                    self.mode = Mode::Cmod;
                    self.h = cmod_step_m;
                    self.track.forget_direction();
                    return None;
                }
                let target_j = level.dissipation_j(&self.track.x, &followed) + self.h;
                Some((Control::Dissipation { followed, target_j }, self.h))
            }
        }
    }

    /// The step's input: the state and load extrapolated along the last step.
    pub(super) fn input(&self, control: Control, step: f64) -> LevelInput<'_> {
        let t = &self.track;
        let ratio = step / t.last_step_m;
        LevelInput {
            control,
            z: t.x.iter().zip(&t.dx).map(|(x, d)| x + ratio * d).collect(),
            load_n: t.load_n + ratio * t.dp,
            committed: &t.states,
            tolerance_n: self.settings.tolerance_n,
            max_iterations: self.settings.max_iterations,
        }
    }

    /// Goes over to path following after a long run of cuts under CMOD control, if a bond
    /// softens; whether it did.
    fn try_following(&mut self, cutting_long: bool) -> bool {
        if self.mode != Mode::Cmod || !cutting_long || !self.following_allowed {
            return false;
        }
        let held_m = self.last().cmod_m;
        match start_following(self.elements, &mut self.track, held_m) {
            Some((mode, first)) => {
                (self.mode, self.h, self.cuts) = (mode, first, 0);
                true
            }
            None => false,
        }
    }

    /// A step that did not converge: half the step, path following after enough cuts, or
    /// the typed error once the step is below the smallest.
    pub(super) fn cut(
        &mut self,
        level: &mut dyn Level,
        step: f64,
        residual_n: f64,
        element: Option<usize>,
    ) -> Result<(), DemError> {
        self.h *= 0.5;
        self.cuts += 1;
        level.set_stale(true);
        if self.scale_free_first_step(step, residual_n) {
            return Err(DemError::ScaleFreeFirstStep {
                cmod_mm: 1e3 * step,
                residual_n,
            });
        }
        let min_step = self.step_bounds().0;
        let cutting_long = self.h < min_step || self.cuts >= CUTS_BEFORE_FOLLOWING;
        if self.try_following(cutting_long) {
            return Ok(());
        }
        if self.h < self.step_bounds().0 {
            let cmod = self.last().cmod_m;
            let cmod_m = if self.mode == Mode::Cmod {
                cmod + step
            } else {
                cmod
            };
            return Err(DemError::NoConvergence {
                step: self.records.len(),
                cmod_mm: 1e3 * cmod_m,
                residual_n,
                following: self.mode != Mode::Cmod,
                element,
            });
        }
        Ok(())
    }

    /// Whether the first step failed at `step` as it did at its last size, residual per unit
    /// step alike: the seed's DC(T) at R = 0.35 mm cut its first step 14 times, each try
    /// 60 iterations, before the caller's retry at another first increment converged.
    fn scale_free_first_step(&mut self, step: f64, residual_n: f64) -> bool {
        if self.records.len() > 1 || self.mode != Mode::Cmod || !residual_n.is_finite() {
            return false;
        }
        let per_m = residual_n / step;
        let before = self.first_failure.replace((step, residual_n));
        before.is_some_and(|(s, r)| {
            let was = r / s;
            (per_m - was).abs() <= SCALE_FREE_AGREEMENT * was.abs() && step < s
        })
    }

    /// Takes a converged step, or retakes it smaller (a burst of failures, an energy account
    /// that jumped); the stop when the force has fallen to the stop force.
    pub(super) fn try_accept(
        &mut self,
        level: &mut dyn Level,
        mut out: LevelOutput,
        step: f64,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<Option<StopReason>, DemError> {
        let last = self.last();
        let cmod_m = match self.mode {
            Mode::Cmod => last.cmod_m + step,
            Mode::Following { .. } => out.cmod_m,
        };
        // A sudden drop of force (a brittle burst of bond failures) is retaken in smaller
        // steps, so the curve and the work integral follow it.
        let drop_n = self.track.load_n - out.load_n;
        let settings = self.settings;
        if drop_n > 2.0 * settings.max_force_change * self.peak_n
            && step > 4.0 * self.step_bounds().0
        {
            self.h = 0.5 * step;
            return Ok(None);
        }
        self.total_iterations += out.iterations;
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
        let record = commit(self.elements, &out, &last, at);
        if self.retaken_for_imbalance(&record, step) {
            return Ok(None);
        }
        self.cuts = 0;
        level.committed(&out);
        collect_failures(
            self.elements,
            (&self.track.states, &out.states),
            &record,
            &mut self.failures,
            self.records.len(),
        );
        if let Some(dof) = out.z.iter().position(|v| !v.is_finite()) {
            return Err(DemError::NonFinite { dof });
        }
        self.residuals_n.push(std::mem::take(&mut out.residuals_n));
        self.advance(out, step, easy, cmod_m);
        Ok(self.report(record, progress))
    }

    /// Whether a damaging step whose work and energies disagree is retaken smaller. It jumped
    /// over a softening path (the last hinge bonds failing at once with no force left; or,
    /// before the peak, a weak material passing its elastic limit within the first step,
    /// whose chord then missed 14 % of the work); under CMOD control it may also have jumped
    /// at one CMOD from one branch to another (a snap-back taken as a step): cut it, and
    /// follow the path where cuts do not help.
    fn retaken_for_imbalance(&mut self, record: &Record, step: f64) -> bool {
        let last = self.last();
        let damaged = record.force_n < self.peak_n || record.dissipated_j > last.dissipated_j;
        let grew = damaged
            && record.energy_balance_error() > last.energy_balance_error() + MAX_STEP_IMBALANCE;
        if !grew {
            return false;
        }
        self.h = 0.5 * step;
        self.cuts += 1;
        self.try_following(self.cuts >= CUTS_BEFORE_FOLLOWING) || step > 4.0 * self.step_bounds().0
    }

    /// Commits an accepted step to the track and sizes the next one (and hands path
    /// following back to CMOD control past the point where CMOD control failed).
    fn advance(&mut self, out: LevelOutput, step: f64, easy: usize, cmod_m: f64) {
        let last_cmod_m = self.last().cmod_m;
        let t = &mut self.track;
        t.dx = out.z.iter().zip(&t.x).map(|(a, b)| a - b).collect();
        t.dp = out.load_n - t.load_n;
        let slope = t.dp / step;
        let curvature = t
            .slope
            .map(|s| (slope - s).abs() / (0.5 * (step + t.last_step_m)));
        t.slope = Some(slope);
        t.x = out.z;
        t.load_n = out.load_n;
        t.last_step_m = step;
        t.before = std::mem::replace(&mut t.states, out.states);
        let dp = t.dp.abs();
        self.peak_n = self.peak_n.max(out.load_n);
        let settings = self.settings;
        let bounds = self.step_bounds();
        self.h = next_step(
            settings,
            step,
            (out.iterations, easy),
            (dp, self.peak_n),
            bounds,
        );
        match self.mode {
            Mode::Cmod => {
                if let Some(k) = curvature.filter(|k| *k > 0.0 && settings.max_curve_error > 0.0) {
                    // A parabola of curvature κ lies κh²/8 off its chord over a step h.
                    let curved = (8.0 * settings.max_curve_error * self.peak_n / k).sqrt();
                    self.h = self.h.min(curved.max(0.25 * step)).max(settings.min_step_m);
                }
            }
            Mode::Following {
                held_m,
                cmod_step_m,
                ..
            } => {
                self.followed_steps += 1;
                // The slope in opening is not one in CMOD.
                self.track.slope = None;
                if cmod_m > held_m && cmod_m > last_cmod_m {
                    self.mode = Mode::Cmod;
                    self.h = cmod_step_m;
                    self.track.forget_direction();
                }
            }
        }
    }

    /// Records an accepted step and says how far the run is; the stop at the stop force.
    fn report(
        &mut self,
        record: Record,
        progress: &mut dyn FnMut(&Progress),
    ) -> Option<StopReason> {
        self.records.push(record);
        let settings = self.settings;
        let past_peak = self.peak_n > settings.stop_force_n && record.force_n < self.peak_n;
        let fraction = if past_peak {
            let f = (self.peak_n - record.force_n) / (self.peak_n - settings.stop_force_n);
            f.max(record.cmod_m / settings.max_cmod_m)
        } else {
            record.cmod_m / settings.max_cmod_m
        };
        // Never lower than a figure already shown: the share of the way from the peak to the
        // stop force falls when the force climbs back after a snap-back ("89.9 %" then
        // "87.7 %").
        self.shown_fraction = fraction.clamp(0.0, 1.0).max(self.shown_fraction);
        progress(&Progress {
            step: self.records.len() - 1,
            fraction: self.shown_fraction,
            record,
        });
        (past_peak && record.force_n < settings.stop_force_n).then_some(StopReason::StopForce)
    }

    pub(super) fn finish(self, level: &dyn Level, stop: StopReason) -> Run {
        let (_, snap_backs) = path_following::machine_records(&self.records);
        Run {
            displacement: level
                .displacement(&self.track.x, self.track.load_n)
                .unwrap_or_default(),
            records: self.records,
            iterations: self.total_iterations,
            factorisations: level.factorisations(),
            stop,
            states: self.track.states,
            unknowns: level.unknowns(),
            failures: self.failures,
            snap_backs,
            followed_steps: self.followed_steps,
            residuals_n: self.residuals_n,
            switches: level.switches(),
        }
    }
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
    let work =
        0.5 * (last.force_n + out.load_n) * (load_point_m - last.load_point_m) + out.work_defect_j;
    Record {
        cmod_m,
        force_n: out.load_n,
        load_point_m,
        external_work_j: last.external_work_j + work,
        stored_j: out.stored_j,
        dissipated_j,
        friction_j,
        viscous_j: out.viscous_j,
        failed_bonds,
        iterations: out.iterations,
    }
}

/// The next step after one of `iterations`, where `easy` iterations count as easy, within
/// `(min, max)`.
fn next_step(
    settings: &Settings,
    step: f64,
    (iterations, easy): (usize, usize),
    (dp, peak_n): (f64, f64),
    (min, max): (f64, f64),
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
    (step * factor.clamp(0.25, 2.0)).clamp(min, max)
}
