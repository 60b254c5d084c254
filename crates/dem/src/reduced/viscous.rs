//! The reduced level with a viscoelastic bulk ([`crate::viscoelastic::bulk`]).
//!
//! Over a time step Δt every elastic bond's springs are at E_inc(Δt)/E_ref of their
//! reference stiffness, so K0 = s(Δt)·K_bonds + B·D0·Bᵀ (the elements stay elastic) is
//! constant for a given Δt and the condensation holds: one per Δt, kept for the run (a
//! rung). The arms' history is a load f_h on every bulk bond; it enters the condensed
//! relations as h = K0⁻¹f_h read by the element variables, the gauge and the load point
//! ([`HistoryOffset`]), constant over the step. Per step that costs one pass over the bonds
//! for f_h (O(bonds × arms)), one sparse solve for h, and one more at convergence for the
//! displacements that advance the arms and give the bulk's energy.
//!
//! Where Δt changes: the step control grows, shrinks and cuts the CMOD step. This level
//! keeps its steps on a ladder, the largest step over a power of 2, taking the rung
//! nearest to what the step control asks ([`Level::admissible_step_m`]): a cut halves the
//! step onto the next rung, and a run condenses a handful of times. The last step to the
//! largest CMOD, taken as asked, may add one rung.

use std::sync::Arc;

use crate::element::{Element, ElementState};
use crate::error::DemError;
use crate::quasi_static::iteration::StepFailure;
use crate::quasi_static::{Level, LevelInput, LevelOutput, Problem, time_step_s};
use crate::viscoelastic::bulk::{Bulk, BulkSpec};

use super::condense::{Condensed, condense_with_bulk_scale, sparse_dot};
use super::iteration::{ActiveSet, HistoryOffset};
use super::operator::{Operator, axpy};
use super::{ReleaseOf, Released, check_elements, solve_released};

/// Two time steps within this share of each other are one rung (–): the ladder's steps are
/// computed, not stored, so they agree to rounding.
const SAME_STEP: f64 = 1e-6;

/// One time step's condensation, and the springs this run has released from it.
#[derive(Debug)]
struct Rung {
    dt_s: f64,
    condensed: Arc<Condensed>,
    released: Released,
}

/// Condensations of one scene and bulk by time step (s), which a run can take from an
/// earlier one: they depend on the bulk's series, the rate, the geometry and the moduli,
/// not on the cohesive bonds' strength, energy or softening.
pub type Condensations = Vec<(f64, Arc<Condensed>)>;

/// The last solve: its time step and global displacements, what its commit advances the
/// arms to.
#[derive(Debug)]
struct Solved {
    dt_s: f64,
    displacement_m: Vec<f64>,
}

/// The reduced level over a viscoelastic bulk.
#[derive(Debug)]
pub struct ViscousReducedLevel<'a> {
    problem: Problem<'a>,
    bulk: Bulk<'a>,
    rate_m_per_s: f64,
    /// The largest step, the top of the ladder (m).
    largest_step_m: f64,
    /// CMOD of the last committed step (m).
    cmod_m: f64,
    rungs: Vec<Rung>,
    /// Rungs condensed by this run (the others came from [`Self::with_condensations`]).
    made: usize,
    /// The rung the chord in `iteration` was made on.
    current: Option<usize>,
    iteration: ActiveSet,
    /// The last committed element variables and states, which a new rung's releases
    /// catch up with.
    committed: Option<(Vec<f64>, Vec<ElementState>)>,
    solved: Option<Solved>,
    /// Time spent condensing (s).
    condensing_s: f64,
}

impl<'a> ViscousReducedLevel<'a> {
    /// The level for `problem` with its bonds viscoelastic as `spec` says, its CMOD steps
    /// `largest_step_m` over a power of 2. Condenses at the first step of each Δt.
    pub fn new(
        problem: &Problem<'a>,
        spec: &BulkSpec,
        largest_step_m: f64,
    ) -> Result<Self, DemError> {
        crate::error::require_positive("max_step", largest_step_m)?;
        Ok(Self {
            problem: *problem,
            bulk: spec.bulk(problem.assembly)?,
            rate_m_per_s: spec.cmod_rate_m_per_s,
            largest_step_m,
            cmod_m: 0.0,
            rungs: Vec::new(),
            made: 0,
            current: None,
            iteration: ActiveSet::default(),
            committed: None,
            solved: None,
            condensing_s: 0.0,
        })
    }

    /// The level starting with `known` condensations of this problem and bulk (an earlier
    /// run's [`Self::condensations`]): a calibration that varies only the cohesive bonds
    /// condenses once.
    pub fn with_condensations(mut self, known: &Condensations) -> Self {
        self.rungs = known
            .iter()
            .map(|(dt_s, condensed)| Rung {
                dt_s: *dt_s,
                condensed: Arc::clone(condensed),
                released: Released::new(self.problem.elements.len()),
            })
            .collect();
        self
    }

    /// Every condensation this level holds, by time step, to seed a later run with.
    pub fn condensations(&self) -> Condensations {
        self.rungs
            .iter()
            .map(|r| (r.dt_s, Arc::clone(&r.condensed)))
            .collect()
    }

    /// Condensations made by this run, one per new time step.
    pub fn condensations_made(&self) -> usize {
        self.made
    }

    /// Time spent condensing so far (s).
    pub fn condensing_s(&self) -> f64 {
        self.condensing_s
    }

    /// The rung of `dt_s`, condensed now if it is new, its releases caught up with the last
    /// committed step.
    fn rung(&mut self, dt_s: f64) -> Result<usize, DemError> {
        let found = self
            .rungs
            .iter()
            .position(|r| (r.dt_s / dt_s - 1.0).abs() <= SAME_STEP);
        let index = match found {
            Some(i) => i,
            None => {
                let scale = self.bulk.scale(dt_s);
                let started = std::time::Instant::now();
                let condensed = condense_with_bulk_scale(&self.problem, Some(scale))?;
                self.condensing_s += started.elapsed().as_secs_f64();
                check_elements(&condensed.operator.d0, self.problem.elements)?;
                self.made += 1;
                self.rungs.push(Rung {
                    dt_s,
                    condensed: Arc::new(condensed),
                    released: Released::new(self.problem.elements.len()),
                });
                self.rungs.len() - 1
            }
        };
        if self.current != Some(index) {
            // Another operator: the chord was made on the last one.
            self.iteration.chord = None;
            self.current = Some(index);
        }
        if let Some((z, states)) = &self.committed {
            let rung = &mut self.rungs[index];
            let newly = rung.released.release(
                &rung.condensed.operator,
                self.problem.elements,
                (z, states),
                ReleaseOf::FailedAndOpen,
            );
            if !newly.is_empty() {
                self.iteration.chord = None;
            }
        }
        Ok(index)
    }
}

/// h = K0⁻¹f_h of a rung read by the element variables, the gauge and the load point, on
/// the operator iterated; h itself, in unknown space. With springs D_R released the
/// operator is K0'⁻¹'s, and K0'⁻¹ = K0⁻¹ + K0'⁻¹·B_R·D_R·B_Rᵀ·K0⁻¹ gives its reading as
/// K0⁻¹'s plus the released operator's columns on R times D_R·B_Rᵀh: no further solve.
fn history_offset(
    condensed: &Condensed,
    iterated: &Operator,
    history_n: &[f64],
) -> (HistoryOffset, Vec<f64>) {
    let nominal = &condensed.nominal;
    let h = nominal.solve_global(history_n);
    let mut offset = HistoryOffset {
        delta_m: nominal.grads.iter().map(|g| sparse_dot(g, &h)).collect(),
        cmod_m: nominal.gauge.value(&h) - nominal.gauge.offset_m,
        load_point_m: h[nominal.load],
    };
    let base = &condensed.operator;
    let released: Vec<(usize, f64)> = (0..base.size)
        .filter(|&j| iterated.d0[j] != base.d0[j])
        .map(|j| (j, base.d0[j] * offset.delta_m[j]))
        .collect();
    for &(j, w) in &released {
        axpy(&mut offset.delta_m, w, iterated.column(j));
        offset.cmod_m += w * iterated.gamma[j];
        offset.load_point_m += w * iterated.alpha[j];
    }
    (offset, h)
}

/// Global displacements of a converged step: K0⁻¹(P·e − B·G) less h.
fn displacement_m(
    condensed: &Condensed,
    elements: &[Element],
    out: &LevelOutput,
    h: &[f64],
) -> Vec<f64> {
    let all: Vec<usize> = (0..elements.len()).collect();
    let mut x = condensed
        .nominal
        .displacement((elements, &all), &out.z, out.load_n, &out.states);
    x.iter_mut().zip(h).for_each(|(x, h)| *x -= h);
    condensed.nominal.map.expand(&x)
}

impl Level for ViscousReducedLevel<'_> {
    fn state_len(&self) -> usize {
        2 * self.problem.elements.len()
    }

    fn unknowns(&self) -> usize {
        2 * self.problem.elements.len()
    }

    fn set_stale(&mut self, stale: bool) {
        if stale {
            self.iteration.chord = None;
        }
    }

    fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure> {
        let asked_s = time_step_s(&input.control, self.cmod_m, self.rate_m_per_s)?;
        let index = self.rung(asked_s).map_err(StepFailure::Error)?;
        let elements = self.problem.elements;
        let rung = &mut self.rungs[index];
        let dt_s = rung.dt_s;
        let (offset, h) = history_offset(
            &rung.condensed,
            rung.released.operator(&rung.condensed.operator),
            &self.bulk.history_forces(dt_s),
        );
        let mut out = solve_released(
            (&mut self.iteration, elements),
            &rung.condensed.operator,
            &mut rung.released,
            Some(&offset),
            input,
        )?;
        let u = displacement_m(&rung.condensed, elements, &out, &h);
        let trial = self.bulk.trial(&u, dt_s);
        out.stored_j += trial.stored_j;
        out.viscous_j = trial.dissipated_j;
        out.work_defect_j = trial.work_defect_j;
        self.solved = Some(Solved {
            dt_s,
            displacement_m: u,
        });
        Ok(out)
    }

    fn committed(&mut self, out: &LevelOutput) {
        if let Some(s) = self.solved.take() {
            self.bulk.advance(&s.displacement_m, s.dt_s);
            self.cmod_m += s.dt_s * self.rate_m_per_s;
        }
        if let Some(rung) = self.current.and_then(|i| self.rungs.get_mut(i)) {
            let newly = rung.released.release(
                &rung.condensed.operator,
                self.problem.elements,
                (&out.z, &out.states),
                ReleaseOf::FailedAndOpen,
            );
            if !newly.is_empty() {
                self.iteration.chord = None;
            }
        }
        self.committed = Some((out.z.clone(), out.states.clone()));
    }

    fn factorisations(&self) -> usize {
        self.iteration.factorisations
    }

    fn displacement(&self, _z: &[f64], _load_n: f64) -> Option<Vec<f64>> {
        None
    }

    fn follows_paths(&self) -> bool {
        false
    }

    fn admissible_step_m(&self, step_m: f64) -> f64 {
        ladder_step_m(self.largest_step_m, step_m)
    }
}

/// The rung of the ladder `largest_step_m / 2^k` nearest to `step_m` on a log scale, the
/// largest step at most. Nearest, not the one below: a rounded-down ladder would never let
/// the step grow by the step control's 1.5.
fn ladder_step_m(largest_step_m: f64, step_m: f64) -> f64 {
    let below = (largest_step_m / step_m).log2().round().max(0.0);
    largest_step_m * (-below).exp2()
}

#[cfg(test)]
mod tests {
    use super::ladder_step_m;

    #[test]
    fn ladder_takes_the_nearest_rung_and_never_exceeds_the_largest_step() {
        let largest_m = 1e-5;
        assert_eq!(ladder_step_m(largest_m, largest_m), largest_m);
        assert_eq!(ladder_step_m(largest_m, 3.0 * largest_m), largest_m);
        // The midpoint on a log scale is 2^-0.5 ≈ 0.707 of a rung: 0.75 rounds up, 0.6 down.
        assert_eq!(ladder_step_m(largest_m, 0.75 * largest_m), largest_m);
        assert_eq!(ladder_step_m(largest_m, 0.6 * largest_m), largest_m / 2.0);
        assert_eq!(ladder_step_m(largest_m, 0.26 * largest_m), largest_m / 4.0);
    }

    #[test]
    fn ladder_steps_are_exact_rungs_so_a_cut_lands_on_the_next_one() {
        let largest_m = 2.5e-5;
        let mut step_m = largest_m;
        for k in 1..12 {
            step_m = ladder_step_m(largest_m, step_m / 2.0);
            assert_eq!(step_m, largest_m / f64::from(1u32 << k));
        }
        // Growing by the step control's 1.5 from a rung moves up one rung (1.5 > √2).
        let grown_m = ladder_step_m(largest_m, 1.5 * largest_m / 8.0);
        assert_eq!(grown_m, largest_m / 4.0);
    }
}
