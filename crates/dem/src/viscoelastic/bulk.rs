//! A viscoelastic bulk over an assembly's bonds, stepped in time with its history carried as
//! a load.
//!
//! Every bond's springs (kn, ks) are its stiffness at the reference modulus E_ref; with ν
//! constant both scale with the Prony series alike, so a bond's normal force is
//! F(t) = (kn/E_ref)·s(t), s = E∞·δ + Σ hᵢ, each arm hᵢ advanced by the exact recursion for a
//! piecewise-linear opening δ ([`PronyState`], opening in place of strain). Over a step of
//! Δt that is F(t+Δt) = k_inc·δ(t+Δt) + F_hist with k_inc = kn·E_inc(Δt)/E_ref and
//! F_hist = (kn/E_ref)·(E∞·δ(t) + Σ hᵢe^(−Δt/τᵢ) − E_inc·δ(t)). So with a fixed Δt the
//! stiffness is constant (one factor, and the reduced level's condensation, serve every
//! step) and the history is a load: one pass over the bonds per step, O(bonds × terms).
//! The shear spring is treated the same way.

use std::sync::Arc;

use super::{Prony, PronyState, StepFactors};
use crate::constraints::{Constraints, Loads};
use crate::error::DemError;
use crate::kinematics::{BondGeometry, BondVector};
use crate::linear::{LinearSolution, bond_dofs, bond_geometries};
use crate::model::Assembly;

/// Why a bulk could not be made or stepped.
#[derive(Debug, thiserror::Error)]
pub enum BulkError {
    /// The reference modulus is not positive and finite.
    #[error("reference_modulus: {0} Pa is not > 0 and finite")]
    Reference(f64),
    /// The bonds' groups do not fit the assembly or the series.
    #[error("bond_groups: {0}")]
    Groups(String),
    /// The geometry or the linear solve.
    #[error(transparent)]
    Solve(#[from] DemError),
}

/// Bonds that follow one series: a homogeneous bulk's only group, or one phase's bonds.
#[derive(Debug, Clone, PartialEq)]
pub struct BulkGroup {
    /// The Prony series at the test temperature ([`Prony::elastic`] for a phase that does
    /// not relax).
    pub prony: Prony,
    /// The modulus the group's springs stand for (Pa).
    pub reference_pa: f64,
}

/// A viscoelastic bulk as the quasi-static driver runs it: each group's series (already
/// shifted to the test temperature) and the modulus its bonds' springs were built with,
/// the group of every bond, and the machine's CMOD rate, which turns each CMOD step into a
/// time step.
#[derive(Debug, Clone, PartialEq)]
pub struct BulkSpec {
    /// The groups; a homogeneous bulk has one.
    pub groups: Vec<BulkGroup>,
    /// Index in `groups` of each of the assembly's bonds; empty: every bond in the first.
    pub bond_groups: Arc<[u8]>,
    /// CMOD rate (m/s).
    pub cmod_rate_m_per_s: f64,
}

impl BulkSpec {
    /// Every bond following `prony`, its springs built at `reference_pa`.
    pub fn uniform(prony: Prony, reference_pa: f64, cmod_rate_m_per_s: f64) -> Self {
        Self {
            groups: vec![BulkGroup {
                prony,
                reference_pa,
            }],
            bond_groups: Arc::from(Vec::new()),
            cmod_rate_m_per_s,
        }
    }

    /// The bulk at rest over `assembly`'s bonds, the rate checked.
    pub(crate) fn bulk<'a>(&self, assembly: &'a Assembly) -> Result<Bulk<'a>, DemError> {
        crate::error::require_positive("cmod_rate", self.cmod_rate_m_per_s)?;
        Bulk::grouped(assembly, self.groups.clone(), Arc::clone(&self.bond_groups)).map_err(|e| {
            match e {
                BulkError::Solve(e) => e,
                BulkError::Groups(why) => DemError::invalid("bond_groups", why),
                other => DemError::invalid("reference_modulus", other.to_string()),
            }
        })
    }
}

/// The bonds' spring scales over one step: E_inc(Δt)/E_ref of each bond's group (–).
#[derive(Debug, Clone, PartialEq)]
pub struct SpringScale {
    groups: Vec<f64>,
    of_bond: Arc<[u8]>,
}

impl SpringScale {
    /// The scale of bond `bond`.
    #[inline]
    pub fn of_bond(&self, bond: usize) -> f64 {
        self.groups[group_index(&self.of_bond, bond)]
    }

    /// The one scale of every bond, if they share one.
    pub fn uniform(&self) -> Option<f64> {
        (self.of_bond.is_empty() || self.groups.len() == 1).then(|| self.groups[0])
    }

    /// The largest relative change of a group's scale from `other`'s (–; infinite when the
    /// groups differ).
    pub fn change_from(&self, other: &SpringScale) -> f64 {
        if self.groups.len() != other.groups.len() {
            return f64::INFINITY;
        }
        self.groups
            .iter()
            .zip(&other.groups)
            .map(|(a, b)| (a / b - 1.0).abs())
            .fold(0.0, f64::max)
    }
}

/// The group of bond `bond` in `of_bond` (the first when it is empty).
#[inline]
fn group_index(of_bond: &[u8], bond: usize) -> usize {
    of_bond.get(bond).map_or(0, |&g| g as usize)
}

/// A step's end as [`Bulk::trial`] sees it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BulkTrial {
    /// Energy stored in the springs and arms (J).
    pub stored_j: f64,
    /// Viscous energy dissipated so far (J).
    pub dissipated_j: f64,
    /// What the trapezoid ½(F₀ + F₁)·Δδ misses of the bonds' work over the step, their
    /// opening linear in time (J): the arms relax within the step, so the force is curved.
    pub work_defect_j: f64,
}

/// One bond's arms: normal and shear.
#[derive(Debug, Clone, PartialEq)]
struct Arms {
    normal: PronyState,
    shear: PronyState,
}

/// The bulk's state between steps.
#[derive(Debug, Clone)]
pub struct Bulk<'a> {
    assembly: &'a Assembly,
    geometries: Vec<BondGeometry>,
    groups: Vec<BulkGroup>,
    of_bond: Arc<[u8]>,
    arms: Vec<Arms>,
    /// Viscous energy dissipated so far (J).
    pub dissipated_j: f64,
}

/// What one step gives.
#[derive(Debug, Clone, PartialEq)]
pub struct BulkStep {
    /// The solve at the step's end (reactions include the history forces).
    pub solution: LinearSolution,
    /// Energy stored in the bonds' springs and arms at the step's end (J).
    pub stored_j: f64,
}

impl<'a> Bulk<'a> {
    /// A bulk at rest whose bonds' springs are their stiffness at `reference_pa`.
    pub fn new(assembly: &'a Assembly, prony: Prony, reference_pa: f64) -> Result<Self, BulkError> {
        let group = BulkGroup {
            prony,
            reference_pa,
        };
        Self::grouped(assembly, vec![group], Arc::from(Vec::new()))
    }

    /// A bulk at rest whose bond `k` follows `groups[of_bond[k]]` (every bond the first
    /// when `of_bond` is empty).
    pub fn grouped(
        assembly: &'a Assembly,
        groups: Vec<BulkGroup>,
        of_bond: Arc<[u8]>,
    ) -> Result<Self, BulkError> {
        if let Some(g) = groups
            .iter()
            .find(|g| !(g.reference_pa.is_finite() && g.reference_pa > 0.0))
        {
            return Err(BulkError::Reference(g.reference_pa));
        }
        if groups.is_empty() {
            return Err(BulkError::Groups("no group".into()));
        }
        if !of_bond.is_empty() && of_bond.len() != assembly.bonds.len() {
            return Err(BulkError::Groups(format!(
                "{} groups for {} bonds",
                of_bond.len(),
                assembly.bonds.len()
            )));
        }
        if let Some(&g) = of_bond.iter().find(|&&g| g as usize >= groups.len()) {
            return Err(BulkError::Groups(format!(
                "group {g} of {} groups",
                groups.len()
            )));
        }
        let geometries = bond_geometries(assembly)?;
        let rest: Vec<Arms> = groups
            .iter()
            .map(|g| Arms {
                normal: PronyState::new(&g.prony),
                shear: PronyState::new(&g.prony),
            })
            .collect();
        let arms = (0..geometries.len())
            .map(|k| rest[group_index(&of_bond, k)].clone())
            .collect();
        Ok(Self {
            assembly,
            arms,
            geometries,
            groups,
            of_bond,
            dissipated_j: 0.0,
        })
    }

    /// The index of bond `bond`'s group.
    fn group_index(&self, bond: usize) -> usize {
        group_index(&self.of_bond, bond)
    }

    /// The assembly with every spring at its incremental stiffness for a step of `dt_s`.
    pub fn incremental(&self, dt_s: f64) -> Assembly {
        let scale = self.scale(dt_s);
        let mut a = self.assembly.clone();
        for (k, b) in a.bonds.iter_mut().enumerate() {
            b.springs.kn_n_per_m *= scale.of_bond(k);
            b.springs.ks_n_per_m *= scale.of_bond(k);
        }
        a
    }

    /// The springs' scales over a step of `dt_s`: E_inc(Δt)/E_ref of each group (–).
    pub fn scale(&self, dt_s: f64) -> SpringScale {
        SpringScale {
            groups: self
                .groups
                .iter()
                .map(|g| g.prony.incremental_pa(dt_s) / g.reference_pa)
                .collect(),
            of_bond: Arc::clone(&self.of_bond),
        }
    }

    /// Each group's step factors over `dt_s`.
    fn step_factors(&self, dt_s: f64) -> Vec<StepFactors> {
        self.groups
            .iter()
            .map(|g| g.prony.step_factors(dt_s))
            .collect()
    }

    /// The history forces of a step of `dt_s` in global DOF order (N, N·m): what the bonds
    /// carry over the step beside k_inc·δ, F_hist = (k/E_ref)·(E∞·δ + Σ hᵢe^(−Δt/τᵢ) −
    /// E_inc·δ) at the step's start.
    pub fn history_forces(&self, dt_s: f64) -> Vec<f64> {
        let steps = self.step_factors(dt_s);
        let relaxed: Vec<f64> = self
            .groups
            .iter()
            .map(|g| g.prony.equilibrium_pa - g.prony.incremental_pa(dt_s))
            .collect();
        let mut f = vec![0.0; self.assembly.dof_count()];
        for (k, ((bond, g), arms)) in self
            .assembly
            .bonds
            .iter()
            .zip(&self.geometries)
            .zip(&self.arms)
            .enumerate()
        {
            let index = self.group_index(k);
            let (step, relaxed) = (&steps[index], relaxed[index]);
            let carried = |s: &PronyState| {
                let decayed: f64 = step.decays().zip(&s.arm_pa).map(|(d, h)| h * d).sum();
                relaxed * s.strain + decayed
            };
            let reference_pa = self.groups[index].reference_pa;
            let fb = g.generalised_force(
                bond.springs.kn_n_per_m / reference_pa * carried(&arms.normal),
                bond.springs.ks_n_per_m / reference_pa * carried(&arms.shear),
            );
            for (k, d) in bond_dofs(bond.i, bond.j).into_iter().enumerate() {
                f[d] += fb[k];
            }
        }
        f
    }

    /// Each bond's group index and (normal, shear) opening at global displacements `u`
    /// (m), each with its spring per pascal of modulus (N/m/Pa).
    fn openings<'s>(&'s self, u: &'s [f64]) -> impl Iterator<Item = (usize, [(f64, f64); 2])> + 's {
        self.assembly
            .bonds
            .iter()
            .zip(&self.geometries)
            .enumerate()
            .map(move |(k, (bond, g))| {
                let q: BondVector = std::array::from_fn(|n| u[bond_dofs(bond.i, bond.j)[n]]);
                let r = g.linear(&q);
                let index = self.group_index(k);
                let reference_pa = self.groups[index].reference_pa;
                (
                    index,
                    [
                        (r.normal_m, bond.springs.kn_n_per_m / reference_pa),
                        (r.shear_m, bond.springs.ks_n_per_m / reference_pa),
                    ],
                )
            })
    }

    /// Advances every arm over a step of `dt_s` to the global displacements `u` (each bond's
    /// opening linear over the step); the energy then stored (J). Books the viscous
    /// dissipation in [`Bulk::dissipated_j`].
    pub fn advance(&mut self, u: &[f64], dt_s: f64) -> f64 {
        let openings: Vec<_> = self.openings(u).collect();
        let steps = self.step_factors(dt_s);
        let mut stored_j = 0.0;
        for (arms, (index, pair)) in self.arms.iter_mut().zip(openings) {
            let (prony, step) = (&self.groups[index].prony, &steps[index]);
            for (state, (now, per_pa)) in [&mut arms.normal, &mut arms.shear].into_iter().zip(pair)
            {
                let before = state.dissipated_j_m3;
                state.advance_with(prony, step, now - state.strain);
                self.dissipated_j += per_pa * (state.dissipated_j_m3 - before);
                stored_j += per_pa * state.stored_j_m3(prony);
            }
        }
        stored_j
    }

    /// What [`Bulk::advance`] would give, without advancing.
    pub fn trial(&self, u: &[f64], dt_s: f64) -> BulkTrial {
        let mut out = BulkTrial {
            stored_j: 0.0,
            dissipated_j: self.dissipated_j,
            work_defect_j: 0.0,
        };
        let mut scratch: Vec<PronyState> = self
            .groups
            .iter()
            .map(|g| PronyState::new(&g.prony))
            .collect();
        let steps = self.step_factors(dt_s);
        for (arms, (index, pair)) in self.arms.iter().zip(self.openings(u)) {
            let (prony, step) = (&self.groups[index].prony, &steps[index]);
            let scratch = &mut scratch[index];
            for (state, (now, per_pa)) in [&arms.normal, &arms.shear].into_iter().zip(pair) {
                let d = now - state.strain;
                let mean_pa = state.mean_stress_with(prony, step, d);
                scratch.clone_from(state);
                scratch.advance_with(prony, step, d);
                let ends_pa = 0.5 * (state.stress_pa(prony) + scratch.stress_pa(prony));
                out.work_defect_j += per_pa * (mean_pa - ends_pa) * d;
                out.dissipated_j += per_pa * (scratch.dissipated_j_m3 - state.dissipated_j_m3);
                out.stored_j += per_pa * scratch.stored_j_m3(prony);
            }
        }
        out
    }

    /// One step of `dt_s` (0 for a jump) to the prescribed displacements of `constraints`,
    /// under external `loads`: solves K_inc·u = f − f_hist, then advances every arm with
    /// its bond's opening increment.
    pub fn step(
        &mut self,
        constraints: &Constraints,
        loads: &Loads,
        dt_s: f64,
    ) -> Result<BulkStep, BulkError> {
        let history = self.history_forces(dt_s);
        let mut total = loads.clone();
        for (l, h) in total.dof_n.iter_mut().zip(&history) {
            *l -= h;
        }
        let incremental = self.incremental(dt_s);
        // Its reactions are K_inc·u − (f − f_hist): the internal force with the history, less
        // the external load.
        let solution = crate::linear::solve(&incremental, constraints, &total)?;
        let stored_j = self.advance(&solution.displacement, dt_s);
        Ok(BulkStep { solution, stored_j })
    }
}
