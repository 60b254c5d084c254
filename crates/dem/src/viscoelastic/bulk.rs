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

use super::{Prony, PronyState};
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
    /// The geometry or the linear solve.
    #[error(transparent)]
    Solve(#[from] DemError),
}

/// A viscoelastic bulk as the quasi-static driver runs it: the series (already shifted to
/// the test temperature), the modulus the bonds' springs were built with, and the machine's
/// CMOD rate, which turns each CMOD step into a time step.
#[derive(Debug, Clone, PartialEq)]
pub struct BulkSpec {
    /// The Prony series at the test temperature.
    pub prony: Prony,
    /// The modulus the bonds' springs stand for (Pa).
    pub reference_pa: f64,
    /// CMOD rate (m/s).
    pub cmod_rate_m_per_s: f64,
}

impl BulkSpec {
    /// The bulk at rest over `assembly`'s bonds, the rate checked.
    pub(crate) fn bulk<'a>(&self, assembly: &'a Assembly) -> Result<Bulk<'a>, DemError> {
        crate::error::require_positive("cmod_rate", self.cmod_rate_m_per_s)?;
        Bulk::new(assembly, self.prony.clone(), self.reference_pa).map_err(|e| match e {
            BulkError::Solve(e) => e,
            other => DemError::invalid("reference_modulus", other.to_string()),
        })
    }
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
    prony: Prony,
    reference_pa: f64,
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
        if !(reference_pa.is_finite() && reference_pa > 0.0) {
            return Err(BulkError::Reference(reference_pa));
        }
        let geometries = bond_geometries(assembly)?;
        let rest = Arms {
            normal: PronyState::new(&prony),
            shear: PronyState::new(&prony),
        };
        Ok(Self {
            assembly,
            arms: vec![rest; geometries.len()],
            geometries,
            prony,
            reference_pa,
            dissipated_j: 0.0,
        })
    }

    /// The assembly with every spring at its incremental stiffness for a step of `dt_s`.
    pub fn incremental(&self, dt_s: f64) -> Assembly {
        let scale = self.prony.incremental_pa(dt_s) / self.reference_pa;
        let mut a = self.assembly.clone();
        for b in &mut a.bonds {
            b.springs.kn_n_per_m *= scale;
            b.springs.ks_n_per_m *= scale;
        }
        a
    }

    /// The springs' scale over a step of `dt_s`: E_inc(Δt)/E_ref (–).
    pub fn scale(&self, dt_s: f64) -> f64 {
        self.prony.incremental_pa(dt_s) / self.reference_pa
    }

    /// The history forces of a step of `dt_s` in global DOF order (N, N·m): what the bonds
    /// carry over the step beside k_inc·δ, F_hist = (k/E_ref)·(E∞·δ + Σ hᵢe^(−Δt/τᵢ) −
    /// E_inc·δ) at the step's start.
    pub fn history_forces(&self, dt_s: f64) -> Vec<f64> {
        let e_inc = self.prony.incremental_pa(dt_s);
        let step = self.prony.step_factors(dt_s);
        let carried = |s: &PronyState| {
            let decayed: f64 = step.decays().zip(&s.arm_pa).map(|(d, h)| h * d).sum();
            (self.prony.equilibrium_pa - e_inc) * s.strain + decayed
        };
        let mut f = vec![0.0; self.assembly.dof_count()];
        for ((bond, g), arms) in self
            .assembly
            .bonds
            .iter()
            .zip(&self.geometries)
            .zip(&self.arms)
        {
            let per_pa_n = bond.springs.kn_n_per_m / self.reference_pa;
            let per_pa_s = bond.springs.ks_n_per_m / self.reference_pa;
            let fb = g.generalised_force(
                per_pa_n * carried(&arms.normal),
                per_pa_s * carried(&arms.shear),
            );
            for (k, d) in bond_dofs(bond.i, bond.j).into_iter().enumerate() {
                f[d] += fb[k];
            }
        }
        f
    }

    /// Each bond's (normal, shear) opening at global displacements `u` (m), each with its
    /// spring per pascal of modulus (N/m/Pa).
    fn openings<'s>(&'s self, u: &'s [f64]) -> impl Iterator<Item = [(f64, f64); 2]> + 's {
        self.assembly
            .bonds
            .iter()
            .zip(&self.geometries)
            .map(move |(bond, g)| {
                let q: BondVector = std::array::from_fn(|k| u[bond_dofs(bond.i, bond.j)[k]]);
                let r = g.linear(&q);
                [
                    (r.normal_m, bond.springs.kn_n_per_m / self.reference_pa),
                    (r.shear_m, bond.springs.ks_n_per_m / self.reference_pa),
                ]
            })
    }

    /// Advances every arm over a step of `dt_s` to the global displacements `u` (each bond's
    /// opening linear over the step); the energy then stored (J). Books the viscous
    /// dissipation in [`Bulk::dissipated_j`].
    pub fn advance(&mut self, u: &[f64], dt_s: f64) -> f64 {
        let openings: Vec<_> = self.openings(u).collect();
        let step = self.prony.step_factors(dt_s);
        let mut stored_j = 0.0;
        for (arms, pair) in self.arms.iter_mut().zip(openings) {
            for (state, (now, per_pa)) in [&mut arms.normal, &mut arms.shear].into_iter().zip(pair)
            {
                let before = state.dissipated_j_m3;
                state.advance_with(&self.prony, &step, now - state.strain);
                self.dissipated_j += per_pa * (state.dissipated_j_m3 - before);
                stored_j += per_pa * state.stored_j_m3(&self.prony);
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
        let mut scratch = PronyState::new(&self.prony);
        let step = self.prony.step_factors(dt_s);
        for (arms, pair) in self.arms.iter().zip(self.openings(u)) {
            for (state, (now, per_pa)) in [&arms.normal, &arms.shear].into_iter().zip(pair) {
                let d = now - state.strain;
                let mean_pa = state.mean_stress_with(&self.prony, &step, d);
                scratch.clone_from(state);
                scratch.advance_with(&self.prony, &step, d);
                let ends_pa = 0.5 * (state.stress_pa(&self.prony) + scratch.stress_pa(&self.prony));
                out.work_defect_j += per_pa * (mean_pa - ends_pa) * d;
                out.dissipated_j += per_pa * (scratch.dissipated_j_m3 - state.dissipated_j_m3);
                out.stored_j += per_pa * scratch.stored_j_m3(&self.prony);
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
