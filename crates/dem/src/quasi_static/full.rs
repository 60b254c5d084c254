//! The full level: the secant iteration or Newton's on every particle's DOFs.

use super::iteration::{FactorCache, GaugeVector, StepFailure, StepInput, StepOutput, solve_step};
use super::newton::{self, TangentMatrix};
use super::path_following::Followed;
use super::system::BulkLoad;
use super::system::System;
use super::{
    Control, Iteration, Level, LevelInput, LevelOutput, Problem, Switches, load_and_gauge,
    opening_gauge,
};
use crate::error::DemError;
use crate::viscoelastic::bulk::{Bulk, BulkSpec, SpringScale};

/// The full system: every particle's DOFs.
#[derive(Debug)]
pub struct FullLevel<'a> {
    system: System<'a>,
    load_unknown: usize,
    gauge: GaugeVector,
    cache: FactorCache,
    viscous: Option<Viscous<'a>>,
    /// How a step is iterated.
    pub iteration: Iteration,
    /// Newton's tangent pattern, made at its first step.
    tangent: Option<TangentMatrix>,
    /// Where `"auto"` changed iteration.
    pub switches: Switches,
}

/// One step by Newton, its tangent pattern made at the first.
fn newton_step(
    system: &System<'_>,
    tangent: &mut Option<TangentMatrix>,
    load_unknown: usize,
    gauge: &GaugeVector,
    input: StepInput<'_>,
) -> Result<StepOutput, StepFailure> {
    let tangent = tangent.get_or_insert_with(|| TangentMatrix::new(system, load_unknown));
    newton::solve_step(system, tangent, gauge, input)
}

/// A viscoelastic bulk over the assembly's bonds, stepped in time by the CMOD steps.
#[derive(Debug)]
struct Viscous<'a> {
    bulk: Bulk<'a>,
    rate_m_per_s: f64,
    /// CMOD of the last committed step (m).
    cmod_m: f64,
    /// Time step of the last solve (s), the one its commit advances the arms by.
    dt_s: f64,
    /// The springs' scales the factor in the cache was made at (none before the first).
    factored_scale: Option<SpringScale>,
}

/// Largest change of the bulk's spring scale a factor serves before a step refactors (–):
/// the secant iteration converges on the true forces with an older matrix, and refactoring
/// at every new Δt cost 188 factorisations where the elastic run makes 15 (DC(T), R 1.5 mm).
const REFACTOR_SCALE_CHANGE: f64 = 0.1;

impl<'a> FullLevel<'a> {
    /// Prepares the full system of a problem.
    pub fn new(problem: &Problem<'a>) -> Result<Self, DemError> {
        // Sequential factorisations: at these sizes threads cost more than they give, and the
        // service runs one scene per worker thread.
        faer::set_global_parallelism(faer::Par::Seq);
        let system = System::new(problem.assembly, problem.elements, problem.constraints)?;
        let (load_unknown, gauge) = load_and_gauge(&system, problem)?;
        Ok(Self {
            system,
            load_unknown,
            gauge,
            cache: FactorCache::default(),
            viscous: None,
            iteration: Iteration::Secant,
            tangent: None,
            switches: Switches::default(),
        })
    }

    /// The full system with its bonds viscoelastic ([`crate::viscoelastic::bulk`]): each CMOD
    /// step is a time step Δt = ΔCMOD / rate, the bonds' springs are at their incremental
    /// stiffness for that Δt (refactored once it moves 10 % from the
    /// factor's) and the arms' history is a load.
    pub fn viscoelastic(problem: &Problem<'a>, spec: &BulkSpec) -> Result<Self, DemError> {
        let bulk = spec.bulk(problem.assembly)?;
        let mut level = Self::new(problem)?;
        level.viscous = Some(Viscous {
            bulk,
            rate_m_per_s: spec.cmod_rate_m_per_s,
            cmod_m: 0.0,
            dt_s: 0.0,
            factored_scale: None,
        });
        Ok(level)
    }

    /// Sets the bulk's springs and history for a step to `target_m`; the time step (s).
    fn prepare_bulk(&mut self, control: &Control) -> Result<Option<f64>, StepFailure> {
        let Some(v) = &mut self.viscous else {
            return Ok(None);
        };
        let dt_s = time_step_s(control, v.cmod_m, v.rate_m_per_s)?;
        let scale = v.bulk.scale(dt_s);
        let change = v
            .factored_scale
            .as_ref()
            .map_or(f64::INFINITY, |f| scale.change_from(f));
        if change > REFACTOR_SCALE_CHANGE {
            // The incremental stiffness has moved far from the factor's.
            self.cache.stale = true;
        }
        v.dt_s = dt_s;
        self.system.bulk = Some(BulkLoad {
            scale,
            history_n: v.bulk.history_forces(dt_s),
        });
        Ok(Some(dt_s))
    }
}

impl FullLevel<'_> {
    /// Whether a step starts with Newton: always, never, or under `"auto"` once the secant
    /// iteration has failed a step.
    fn newton_first(&self) -> bool {
        match self.iteration {
            Iteration::Secant => false,
            Iteration::Newton => true,
            Iteration::Auto => self.switches.newton_from_m.is_some(),
        }
    }
}

impl Level for FullLevel<'_> {
    fn state_len(&self) -> usize {
        self.system.map().unknowns()
    }

    fn unknowns(&self) -> usize {
        self.system.map().unknowns()
    }

    fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure> {
        let dt_s = self.prepare_bulk(&input.control)?;
        let following;
        let gauge = match &input.control {
            Control::Cmod { .. } => &self.gauge,
            Control::Dissipation { followed, .. } => {
                following = opening_gauge(&self.system, &followed.bonds, &followed.rates_n)
                    .map_err(StepFailure::Error)?;
                &following
            }
        };
        let step = || StepInput {
            target_m: input.control.target(),
            x: input.z.clone(),
            load_n: input.load_n,
            committed: input.committed,
            tolerance_n: input.tolerance_n,
            max_iterations: input.max_iterations,
        };
        let newton_first = self.newton_first();
        // One try by Newton or by the secant iteration (a retry by the secant refactors).
        let mut attempt = |newton: bool, retry: bool| {
            if newton {
                return newton_step(
                    &self.system,
                    &mut self.tangent,
                    self.load_unknown,
                    gauge,
                    step(),
                );
            }
            self.cache.stale |= retry;
            secant(
                &self.system,
                self.load_unknown,
                gauge,
                step(),
                &mut self.cache,
                &mut self.viscous,
            )
        };
        let out = match (self.iteration, attempt(newton_first, false)) {
            (Iteration::Auto, Err(StepFailure::NotConverged { .. })) => {
                let cmod_m = self.gauge.value(&input.z);
                if newton_first {
                    self.switches.secant_retries_at_m.push(cmod_m);
                } else {
                    self.switches.newton_from_m = Some(cmod_m);
                }
                attempt(!newton_first, newton_first)
            }
            (_, first) => first,
        }?;
        let (bulk_j, viscous_j, work_defect_j) = match (&self.viscous, dt_s) {
            (Some(v), Some(dt_s)) => {
                let t = v.bulk.trial(&self.system.map().expand(&out.x), dt_s);
                (t.stored_j, t.dissipated_j, t.work_defect_j)
            }
            _ => (0.0, 0.0, 0.0),
        };
        Ok(LevelOutput {
            cmod_m: self.gauge.value(&out.x),
            load_point_m: out.x[self.load_unknown],
            z: out.x,
            load_n: out.load_n,
            stored_j: out.eval.stored_j + bulk_j,
            viscous_j,
            work_defect_j,
            states: out.eval.states,
            iterations: out.iterations,
            residuals_n: out.residuals_n,
        })
    }

    fn set_stale(&mut self, stale: bool) {
        self.cache.stale = stale;
    }

    fn committed(&mut self, out: &LevelOutput) {
        if let Some(v) = &mut self.viscous {
            v.bulk.advance(&self.system.map().expand(&out.z), v.dt_s);
            v.cmod_m += v.dt_s * v.rate_m_per_s;
        }
    }

    fn follows_paths(&self) -> bool {
        self.viscous.is_none()
    }

    fn factorisations(&self) -> usize {
        self.cache.factorisations + self.tangent.as_ref().map_or(0, |t| t.factorisations)
    }

    fn switches(&self) -> Switches {
        self.switches.clone()
    }

    fn displacement(&self, z: &[f64], _load_n: f64) -> Option<Vec<f64>> {
        Some(self.system.map().expand(z))
    }

    fn easy_iterations(&self) -> usize {
        if self.newton_first() {
            NEWTON_EASY_ITERATIONS
        } else {
            SECANT_EASY_ITERATIONS
        }
    }

    fn dissipation_j(&self, z: &[f64], followed: &Followed) -> f64 {
        let u = self.system.map().expand(z);
        let at = |p: usize, c: usize| u[crate::DOFS_PER_PARTICLE * p + c];
        followed.dissipation_j(|k| {
            self.system.elements.get(k).map_or(0.0, |e| {
                let g = e.geometry;
                g.nx * (at(e.j, 0) - at(e.i, 0)) + g.ny * (at(e.j, 1) - at(e.i, 1))
            })
        })
    }
}

/// The time step of a CMOD step under `control` from `from_cmod_m` at `rate_m_per_s` (s).
pub(crate) fn time_step_s(
    control: &Control,
    from_cmod_m: f64,
    rate_m_per_s: f64,
) -> Result<f64, StepFailure> {
    let Control::Cmod { target_m } = control else {
        return Err(StepFailure::Error(DemError::invalid(
            "control",
            "a viscoelastic bulk steps under CMOD control only",
        )));
    };
    let dt_s = (target_m - from_cmod_m) / rate_m_per_s;
    if dt_s.is_nan() || dt_s <= 0.0 {
        return Err(StepFailure::Error(DemError::invalid(
            "control",
            format!("the CMOD step to {target_m} m is no step forward in time"),
        )));
    }
    Ok(dt_s)
}

/// [`Level::easy_iterations`] of the full level's secant iteration.
const SECANT_EASY_ITERATIONS: usize = 20;

/// [`Level::easy_iterations`] under Newton: a quadratically converging step that needs more
/// than a handful of iterations is a hard one.
const NEWTON_EASY_ITERATIONS: usize = 6;

/// One step by the secant iteration; a viscoelastic bulk notes the spring scale a new factor
/// was made at.
fn secant(
    system: &System<'_>,
    load_unknown: usize,
    gauge: &GaugeVector,
    step: StepInput<'_>,
    cache: &mut FactorCache,
    viscous: &mut Option<Viscous<'_>>,
) -> Result<StepOutput, StepFailure> {
    let factorisations = cache.factorisations;
    let out = solve_step(system, load_unknown, gauge, step, cache);
    if let (Some(v), Some(b)) = (viscous, &system.bulk)
        && cache.factorisations > factorisations
    {
        v.factored_scale = Some(b.scale.clone());
    }
    out
}
