//! Map between the global DOFs (3 per particle) and the unknowns of a constrained solve.
//!
//! A free DOF is an unknown of its own; a tied DOF is `factor` times its group's unknown; a
//! prescribed DOF is known. Both the linear and the quasi-static solvers use this one map.

use crate::constraints::{Constraints, Dof, GroupId};

/// Where a global DOF lives in the unknown vector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Slot {
    /// `factor` times unknown `index`.
    Unknown(usize, f64),
    /// A known value (m or rad).
    Known(f64),
}

/// The DOF map of one set of constraints.
#[derive(Debug, Clone, PartialEq)]
pub struct DofMap {
    slots: Vec<Slot>,
    group_slots: Vec<Option<usize>>,
    unknowns: usize,
}

impl DofMap {
    /// Numbers the unknowns in DOF order; a group gets its number at its first member.
    pub fn new(constraints: &Constraints) -> Self {
        let mut group_slots: Vec<Option<usize>> = vec![None; constraints.group_count()];
        let mut next = 0;
        let mut slots = Vec::with_capacity(constraints.dofs().len());
        for d in constraints.dofs() {
            let s = match *d {
                Dof::Free => {
                    next += 1;
                    Slot::Unknown(next - 1, 1.0)
                }
                Dof::Prescribed(v) => Slot::Known(v),
                Dof::Tied { group, factor } => {
                    let r = *group_slots[group].get_or_insert_with(|| {
                        next += 1;
                        next - 1
                    });
                    Slot::Unknown(r, factor)
                }
            };
            slots.push(s);
        }
        Self {
            slots,
            group_slots,
            unknowns: next,
        }
    }

    /// Number of unknowns.
    pub fn unknowns(&self) -> usize {
        self.unknowns
    }

    /// The slot of every global DOF.
    pub fn slots(&self) -> &[Slot] {
        &self.slots
    }

    /// The unknown of a tied group, if any DOF is tied to it.
    pub fn group_unknown(&self, group: GroupId) -> Option<usize> {
        self.group_slots.get(group.0).copied().flatten()
    }

    /// Global displacements from the unknowns.
    pub fn expand(&self, x: &[f64]) -> Vec<f64> {
        self.slots
            .iter()
            .map(|s| match *s {
                Slot::Unknown(r, f) => f * x[r],
                Slot::Known(v) => v,
            })
            .collect()
    }

    /// Generalised forces on the unknowns from global forces: Σ factor·f over each unknown's
    /// DOFs (virtual work).
    pub fn reduce(&self, global: &[f64]) -> Vec<f64> {
        let mut out = vec![0.0; self.unknowns];
        for (s, v) in self.slots.iter().zip(global) {
            if let Slot::Unknown(r, f) = *s {
                out[r] += f * v;
            }
        }
        out
    }
}
