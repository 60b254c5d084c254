//! Reduced level (the levels are listed in ARCHITECTURE.md): everything but the nonlinear
//! elements is linear, so it is condensed once and only the elements are iterated.
//!
//! Let K0 be the stiffness with every element at its nominal (undamaged, closed) stiffness D0,
//! B the element gradients (δ = Bᵀu, two per element: normal and shear), e the load vector
//! and g the CMOD gauge. The element forces F(δ) deviate from nominal by G = F − D0·δ, so
//! equilibrium K_el·u + B·F = P·e reads K0·u = P·e − B·G, and with the condensed quantities
//!
//!   A = BᵀK0⁻¹B,  α = BᵀK0⁻¹e,  γ = BᵀK0⁻¹g,  c0 = gᵀK0⁻¹e,  β0 = eᵀK0⁻¹e
//!
//! the whole problem is, exactly,
//!
//!   δ = P·α − A·G(δ),   CMOD = P·c0 − γᵀG(δ),   Δ = P·β0 − αᵀG(δ),
//!
//! and the bulk's elastic energy is ½(P·Δ − δᵀG − δᵀD0δ). Only elements whose response
//! differs from nominal (softened, open or sliding) have G ≠ 0, so each iteration solves a
//! dense system on that active set alone. Condensing costs 2M + 1 solves with K0 (M elements);
//! the result depends on geometry, packing and elastic springs only, so a calibration that
//! changes strength or fracture energy reuses it.

mod condense;
mod iteration;
pub mod lazy;
mod monitor;
mod operator;
mod viscous;
mod woodbury;

pub use condense::{Condensed, Nominal, condense};
pub use lazy::{LazyLevel, LazyReport, LazySettings};
pub use monitor::Monitor;
pub use operator::Operator;
pub use viscous::{Condensations, ViscousReducedLevel};

use crate::element::{Element, ElementLaw, ElementState};
use crate::error::DemError;
use crate::quasi_static::iteration::StepFailure;
use crate::quasi_static::{Level, LevelInput, LevelOutput};
use iteration::{ActiveSet, HistoryOffset};

/// The reduced level: iterates the elements of a condensed problem.
#[derive(Debug)]
pub struct ReducedLevel<'a> {
    condensed: &'a Condensed,
    /// The condensed operator with the nominal springs of failed, open bonds taken out, so
    /// they leave the dense active-set system.
    released: Released,
    elements: &'a [Element],
    /// Condensed bonds to watch, if any.
    pub monitor: Option<Monitor>,
    iteration: ActiveSet,
}

/// Whether `elements` match the condensed operator `d0` (strengths and works may differ).
fn check_elements(d0: &[f64], elements: &[Element]) -> Result<(), DemError> {
    let matches = elements.len() * 2 == d0.len()
        && elements.iter().enumerate().all(|(m, e)| {
            let (kn, ks) = e.nominal_stiffness();
            // A rescaled operator (another E) matches to rounding.
            let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
            same(kn, d0[2 * m]) && same(ks, d0[2 * m + 1])
        });
    if matches {
        Ok(())
    } else {
        Err(DemError::invalid(
            "condensed",
            "the elements do not match the condensed operator: condense again",
        ))
    }
}

impl<'a> ReducedLevel<'a> {
    /// A level over `elements`, which must be the condensed problem's elements, in order, with
    /// the same nominal stiffness (strengths and works may differ).
    pub fn new(condensed: &'a Condensed, elements: &'a [Element]) -> Result<Self, DemError> {
        check_elements(&condensed.operator.d0, elements)?;
        Ok(Self {
            condensed,
            released: Released::new(elements.len()),
            elements,
            monitor: None,
            iteration: ActiveSet::default(),
        })
    }
}

impl Level for ReducedLevel<'_> {
    fn state_len(&self) -> usize {
        self.condensed.size()
    }

    fn unknowns(&self) -> usize {
        self.condensed.size()
    }

    fn set_stale(&mut self, stale: bool) {
        if stale {
            self.iteration.chord = None;
        }
    }

    fn committed(&mut self, out: &LevelOutput) {
        let newly = self.released.release(
            &self.condensed.operator,
            self.elements,
            (&out.z, &out.states),
            ReleaseOf::FailedAndOpen,
        );
        if !newly.is_empty() {
            self.iteration.chord = None;
        }
        if let Some(m) = self.monitor.as_mut() {
            let u = self
                .condensed
                .displacement(self.elements, &out.z, out.load_n, &out.states);
            m.update(&u);
        }
    }

    fn factorisations(&self) -> usize {
        self.iteration.factorisations
    }

    fn displacement(&self, _z: &[f64], _load_n: f64) -> Option<Vec<f64>> {
        None
    }

    fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure> {
        solve_released(
            (&mut self.iteration, self.elements),
            &self.condensed.operator,
            &mut self.released,
            None,
            input,
        )
    }
}

/// A condensed operator's copy with the nominal springs of released elements taken out
/// (rank-2 updates); made at the first release.
#[derive(Debug)]
struct Released {
    operator: Option<Operator>,
    /// Elements taken out.
    of: Vec<bool>,
}

impl Released {
    fn new(elements: usize) -> Self {
        Self {
            operator: None,
            of: vec![false; elements],
        }
    }

    /// The operator iterated: `base` with the released springs taken out.
    fn operator<'o>(&'o self, base: &'o Operator) -> &'o Operator {
        self.operator.as_ref().unwrap_or(base)
    }

    /// Releases what [`release_failed`] takes out at `step`; the elements released now.
    fn release(
        &mut self,
        base: &Operator,
        elements: &[Element],
        step: (&[f64], &[ElementState]),
        of: ReleaseOf,
    ) -> Vec<usize> {
        // The operator is copied from the condensed one only when a bond is first released.
        // Not at a mechanism's edge, as at a retry: a pin contact of the DC(T) at R = 1.1 mm
        // opened at the first step, its release left the pin all but free, and every later
        // step diverged (10¹¹ N) at every step size.
        let operator = &mut self.operator;
        release_failed(
            elements,
            step,
            &mut self.of,
            |vars| {
                let op = operator.get_or_insert_with(|| base.clone());
                woodbury::release_keeping(op, vars, MIN_KEPT_SHARE)
            },
            of,
        )
    }
}

/// One step on `base` with `released` taken out, and the history `offset` of a viscoelastic
/// bulk; a step left unconverged with pin contacts open retries once without them.
fn solve_released(
    (iteration, elements): (&mut ActiveSet, &[Element]),
    base: &Operator,
    released: &mut Released,
    offset: Option<&HistoryOffset>,
    input: LevelInput<'_>,
) -> Result<LevelOutput, StepFailure> {
    // The residual in force with the condensed springs (a released bond's too).
    let scale = &base.d0;
    let retry = LevelInput {
        z: input.z.clone(),
        control: input.control.clone(),
        ..input
    };
    let failure = match iteration.iterate(elements, (released.operator(base), offset), scale, input)
    {
        // Diverged or not, an iteration that pin contacts left open retries (below).
        Err(StepFailure::NotConverged {
            residual_n,
            element,
        }) => (residual_n, element),
        done => return done,
    };
    // Contacts left open by the failed iteration are taken out of the operator and the
    // step retried once: an open contact's variable is then no longer an ill-posed
    // compatibility condition (1 − A·d0 ≈ 0 for a pin held by its contacts alone), on
    // which the first step of the DC(T) at R = 0.7 mm stalled at 5 N of residual at
    // every step size.
    let newly = match iteration.unconverged.take() {
        Some((z, states)) => {
            released.release(base, elements, (&z, &states), ReleaseOf::OpenContacts)
        }
        None => Vec::new(),
    };
    if newly.is_empty() {
        return Err(StepFailure::NotConverged {
            residual_n: failure.0,
            element: failure.1,
        });
    }
    iteration.chord = None;
    iteration.iterate(elements, (released.operator(base), offset), scale, retry)
}

/// Share of the stiffness along an element's variables that the body must keep without it
/// for the element to be taken out (–): not at a mechanism's edge.
const MIN_KEPT_SHARE: f64 = 1e-3;

/// Which elements [`release_failed`] may take out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ReleaseOf {
    /// Failed bonds and open contacts (at a committed step).
    FailedAndOpen,
    /// Open contacts only (at an unconverged iterate, whose bond states are trial ones).
    OpenContacts,
}

/// Takes the nominal springs of failed bonds and contacts that stand open out of the iterated
/// operator by `release` (over `elements`, at variables and states `step`): they carry nothing, so they would only
/// grow the dense active-set system. One that closes again comes back as active, its spring
/// then wholly its deviation. Returns the elements released now.
fn release_failed(
    elements: &[Element],
    (z, states): (&[f64], &[ElementState]),
    released: &mut [bool],
    mut release: impl FnMut([usize; 2]) -> bool,
    of: ReleaseOf,
) -> Vec<usize> {
    let mut newly = Vec::new();
    for (k, (e, st)) in elements.iter().zip(states).enumerate() {
        // Failed bonds and open contacts; an intact bond at zero opening carries nothing
        // either, but it will.
        let open = match e.law {
            ElementLaw::Cohesive(_) => of == ReleaseOf::FailedAndOpen && e.is_failed(st),
            ElementLaw::Contact(_) => true,
        };
        if released[k] || !open {
            continue;
        }
        let (r, _) = e.evaluate_relative(z[2 * k], z[2 * k + 1], *st);
        if r.normal_n != 0.0 || r.shear_n != 0.0 {
            continue;
        }
        if release([2 * k, 2 * k + 1]) {
            released[k] = true;
            newly.push(k);
        }
    }
    newly
}
