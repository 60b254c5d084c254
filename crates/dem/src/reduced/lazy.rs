//! The reduced level with lazy activation, for scenes whose crack path is not known in
//! advance (every bond cohesive: `"everywhere"`, heterogeneous microstructures).
//!
//! Every element starts condensed at its nominal stiffness, in K0, except the contacts, which
//! are iterated from the start. An element is exactly linear while its utilisation, effective
//! opening over elastic limit (kn·δe/S), stays below 1, so the problem condensed onto the
//! iterated set alone is exact as long as every element outside it stays below 1. After each
//! step the full displacement is recovered (one solve with K0) and every element outside the
//! set is checked:
//!
//! - one past `watch` joins the set for the next steps: its columns of A are made by two
//!   solves with K0 and appended to the operator (Woodbury's identity accounts for the bonds
//!   already released), with no refactoring;
//! - one past `activation` also makes the step be redone with it inside.
//!
//! So the largest utilisation outside the set at the end of any accepted step stays below
//! `activation` (< 1), and the cost of a step is set by the elements that really load, not by
//! the size of the specimen: the dense active-set system holds only the softening, failed
//! and contact elements.

use std::time::Instant;

use crate::element::{Element, ElementLaw, ElementState};
use crate::error::DemError;
use crate::quasi_static::iteration::StepFailure;
use crate::quasi_static::path_following::Followed;
use crate::quasi_static::{Control, Level, LevelInput, LevelOutput};

use super::condense::{Nominal, sparse_dot};
use super::iteration::ActiveSet;
use super::operator::Operator;
use super::woodbury;

/// When elements join the iterated set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LazySettings {
    /// An element outside the set whose utilisation passes this at the end of a step joins
    /// the set for the next steps (–).
    pub watch: f64,
    /// A step at whose end an element outside the set passes this is redone with it inside
    /// (–, below 1, where the element stops being linear).
    pub activation: f64,
    /// Most element variables (two per element) in the set: its operator takes 8·n² bytes.
    pub max_variables: usize,
}

impl Default for LazySettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl LazySettings {
    /// The defaults.
    pub const DEFAULT: Self = Self {
        watch: 0.7,
        activation: 0.95,
        max_variables: 16_000,
    };

    /// Checks the settings, naming the field.
    pub fn validate(&self) -> Result<(), DemError> {
        let fraction = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 && v < 1.0 {
                Ok(())
            } else {
                Err(DemError::invalid(
                    field,
                    format!("must be a fraction in (0, 1), got {v}"),
                ))
            }
        };
        fraction("lazy_watch", self.watch)?;
        fraction("lazy_activation", self.activation)?;
        if self.watch > self.activation {
            return Err(DemError::invalid(
                "lazy_watch",
                format!(
                    "{} must not exceed lazy_activation ({})",
                    self.watch, self.activation
                ),
            ));
        }
        if self.max_variables < 2 {
            return Err(DemError::invalid(
                "lazy_max_variables",
                "must be at least 2",
            ));
        }
        Ok(())
    }
}

/// What the lazy level did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LazyReport {
    /// Largest utilisation of any element outside the iterated set at the end of an
    /// accepted step (below `activation`).
    pub max_utilisation_outside: f64,
    /// Elements in the iterated set at the end (contacts included).
    pub iterated_elements: usize,
    /// Steps redone because an element outside passed `activation`.
    pub redone_steps: usize,
    /// Solves with K0 to make the columns of elements joining the set.
    pub column_solves: usize,
    /// Wall time spent making those columns (s).
    pub activation_s: f64,
}

/// The lazy level over all the elements of a problem whose K0 is `nominal`.
#[derive(Debug)]
pub struct LazyLevel<'a> {
    nominal: &'a Nominal,
    elements: &'a [Element],
    settings: LazySettings,
    /// Elements iterated, in the order they joined.
    set: Vec<usize>,
    /// Position of each element in `set` (`OUTSIDE` if not in it).
    position: Vec<usize>,
    /// The iterated elements, in `set` order.
    sub: Vec<Element>,
    /// The operator over `set`, with released springs taken out.
    op: Operator,
    /// Nominal stiffness, α and γ of the set's variables (before any release).
    d0: Vec<f64>,
    alpha0: Vec<f64>,
    gamma0: Vec<f64>,
    /// Released elements (by position) and their variables.
    released: Vec<bool>,
    released_vars: Vec<usize>,
    iteration: ActiveSet,
    /// Worst outside utilisation and displacement of the last solved step, until committed.
    pending: (f64, Vec<f64>),
    /// Unknowns at the last committed step.
    last_u: Vec<f64>,
    /// What it did so far.
    pub report: LazyReport,
}

const OUTSIDE: usize = usize::MAX;

/// The state of every element at a solved step, and what the check outside the set found.
struct Scan {
    z: Vec<f64>,
    states: Vec<ElementState>,
    worst_outside: f64,
    join: Vec<usize>,
}

impl<'a> LazyLevel<'a> {
    /// A level over `elements`, which must be the elements `nominal` was made for, in order,
    /// with the same nominal stiffness (strengths and works may differ).
    pub fn new(
        nominal: &'a Nominal,
        elements: &'a [Element],
        settings: LazySettings,
    ) -> Result<Self, DemError> {
        settings.validate()?;
        let same = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs());
        let matches = elements.len() == nominal.element_count()
            && elements.iter().enumerate().all(|(m, e)| {
                let (kn, ks) = e.nominal_stiffness();
                same(kn, nominal.d0[2 * m]) && same(ks, nominal.d0[2 * m + 1])
            });
        if !matches {
            return Err(DemError::invalid(
                "condensed",
                "the elements do not match the nominal factor: factor again",
            ));
        }
        let mut level = Self {
            nominal,
            elements,
            settings,
            set: Vec::new(),
            position: vec![OUTSIDE; elements.len()],
            sub: Vec::new(),
            op: nominal.operator(&[]),
            d0: Vec::new(),
            alpha0: Vec::new(),
            gamma0: Vec::new(),
            released: Vec::new(),
            released_vars: Vec::new(),
            iteration: ActiveSet::default(),
            pending: (0.0, Vec::new()),
            last_u: vec![0.0; nominal.unknowns()],
            report: LazyReport::default(),
        };
        let contacts: Vec<usize> = (0..elements.len())
            .filter(|&k| matches!(elements[k].law, ElementLaw::Contact(_)))
            .collect();
        level.activate(&contacts).map_err(|e| match e {
            StepFailure::Error(e) => e,
            StepFailure::NotConverged { .. } => DemError::invalid("elements", "cannot condense"),
        })?;
        Ok(level)
    }

    /// Adds elements `new` to the iterated set.
    fn activate(&mut self, new: &[usize]) -> Result<(), StepFailure> {
        if new.is_empty() {
            return Ok(());
        }
        let variables = 2 * (self.set.len() + new.len());
        if variables > self.settings.max_variables {
            return Err(StepFailure::Error(DemError::ActiveSetLimit {
                variables,
                limit: self.settings.max_variables,
            }));
        }
        let t = Instant::now();
        let vars =
            |ks: &[usize]| -> Vec<usize> { ks.iter().flat_map(|&k| [2 * k, 2 * k + 1]).collect() };
        let cols = self.nominal.columns(&vars(&self.set), &vars(new));
        woodbury::extend(
            &mut self.op,
            &self.released_vars,
            (&self.d0, &self.alpha0, &self.gamma0),
            &cols,
        );
        self.d0.extend(cols.d0);
        self.alpha0.extend(cols.alpha);
        self.gamma0.extend(cols.gamma);
        for &k in new {
            self.position[k] = self.set.len();
            self.set.push(k);
            self.sub.push(self.elements[k]);
            self.released.push(false);
        }
        self.iteration.chord = None;
        self.report.column_solves += 2 * new.len();
        self.report.activation_s += t.elapsed().as_secs_f64();
        self.report.iterated_elements = self.set.len();
        Ok(())
    }

    /// Every element's variables and state at the recovered unknowns `u`, the set's from the
    /// iteration `out`; and the utilisation of the elements outside the set.
    fn scan(&self, u: &[f64], out: &LevelOutput, committed: &[ElementState]) -> Scan {
        let m = self.elements.len();
        let mut scan = Scan {
            z: vec![0.0; 2 * m],
            states: Vec::with_capacity(m),
            worst_outside: 0.0,
            join: Vec::new(),
        };
        let grads = &self.nominal.grads;
        for (k, e) in self.elements.iter().enumerate() {
            let q = self.position[k];
            if q != OUTSIDE {
                scan.z[2 * k] = out.z[2 * q];
                scan.z[2 * k + 1] = out.z[2 * q + 1];
                scan.states.push(out.states[q]);
                continue;
            }
            let dn = sparse_dot(&grads[2 * k], u);
            let ds = sparse_dot(&grads[2 * k + 1], u);
            scan.z[2 * k] = dn;
            scan.z[2 * k + 1] = ds;
            let utilisation = match e.law {
                ElementLaw::Cohesive(b) => b.effective_opening_m(dn, ds) / b.law.elastic_limit_m(),
                // Contacts are iterated from the start; one outside would not be linear.
                ElementLaw::Contact(_) => f64::INFINITY,
            };
            scan.worst_outside = scan.worst_outside.max(utilisation);
            if utilisation > self.settings.watch {
                scan.join.push(k);
            }
            scan.states
                .push(e.evaluate_relative(dn, ds, committed[k]).1);
        }
        scan
    }
}

impl Level for LazyLevel<'_> {
    fn state_len(&self) -> usize {
        2 * self.elements.len()
    }

    fn unknowns(&self) -> usize {
        self.op.size
    }

    fn set_stale(&mut self, stale: bool) {
        if stale {
            self.iteration.chord = None;
        }
    }

    fn solve_step(&mut self, input: LevelInput<'_>) -> Result<LevelOutput, StepFailure> {
        let mut iterations = 0;
        if let Control::Dissipation { followed, .. } = &input.control {
            let outside: Vec<usize> = followed
                .bonds
                .iter()
                .copied()
                .filter(|&k| self.position.get(k) == Some(&OUTSIDE))
                .collect();
            self.activate(&outside)?;
        }
        loop {
            let committed: Vec<ElementState> =
                self.set.iter().map(|&k| input.committed[k]).collect();
            let z: Vec<f64> = self
                .set
                .iter()
                .flat_map(|&k| [input.z[2 * k], input.z[2 * k + 1]])
                .collect();
            let control = match &input.control {
                cmod @ Control::Cmod { .. } => cmod.clone(),
                Control::Dissipation { followed, target_j } => {
                    let mut sub: Vec<(usize, f64)> = followed
                        .bonds
                        .iter()
                        .zip(&followed.rates_n)
                        .filter_map(|(&k, &w)| self.position.get(k).map(|&q| (q, w)))
                        .collect();
                    sub.sort_unstable_by_key(|&(q, _)| q);
                    let (bonds, rates_n) = sub.into_iter().unzip();
                    Control::Dissipation {
                        followed: Followed { bonds, rates_n },
                        target_j: *target_j,
                    }
                }
            };
            let sub_input = LevelInput {
                control,
                z,
                load_n: input.load_n,
                committed: &committed,
                tolerance_n: input.tolerance_n,
                max_iterations: input.max_iterations,
            };
            let out = self
                .iteration
                .iterate(&self.sub, (&self.op, None), &self.d0, sub_input)
                .map_err(|e| match e {
                    // Name the element by its index in the whole problem.
                    StepFailure::NotConverged {
                        residual_n,
                        element,
                    } => StepFailure::NotConverged {
                        residual_n,
                        element: element.and_then(|q| self.set.get(q).copied()),
                    },
                    other => other,
                })?;
            iterations += out.iterations;
            let u = self.nominal.displacement(
                (self.elements, &self.set),
                &out.z,
                out.load_n,
                &committed,
            );
            let scan = self.scan(&u, &out, input.committed);
            self.activate(&scan.join)?;
            if scan.worst_outside > self.settings.activation {
                self.report.redone_steps += 1;
                continue;
            }
            self.pending = (scan.worst_outside, u);
            return Ok(LevelOutput {
                z: scan.z,
                cmod_m: out.cmod_m,
                load_n: out.load_n,
                states: scan.states,
                stored_j: out.stored_j,
                viscous_j: 0.0,
                work_defect_j: 0.0,
                load_point_m: out.load_point_m,
                iterations,
                residuals_n: out.residuals_n,
            });
        }
    }

    fn committed(&mut self, out: &LevelOutput) {
        let (worst, u) = std::mem::take(&mut self.pending);
        self.report.max_utilisation_outside = self.report.max_utilisation_outside.max(worst);
        self.last_u = u;
        let z: Vec<f64> = self
            .set
            .iter()
            .flat_map(|&k| [out.z[2 * k], out.z[2 * k + 1]])
            .collect();
        let states: Vec<ElementState> = self.set.iter().map(|&k| out.states[k]).collect();
        let op = &mut self.op;
        let newly = super::release_failed(
            &self.sub,
            (&z, &states),
            &mut self.released,
            |vars| woodbury::release(op, vars),
            super::ReleaseOf::FailedAndOpen,
        );
        if !newly.is_empty() {
            self.iteration.chord = None;
            self.released_vars
                .extend(newly.iter().flat_map(|&q| [2 * q, 2 * q + 1]));
        }
    }

    fn factorisations(&self) -> usize {
        self.iteration.factorisations
    }

    fn displacement(&self, _z: &[f64], _load_n: f64) -> Option<Vec<f64>> {
        Some(self.nominal.map.expand(&self.last_u))
    }
}
