//! Supports and kinematic ties: fixed, prescribed and tied degrees of freedom.
//!
//! A tied group makes several DOFs move together, one unknown for all of them (a master DOF).
//! The seed's "boundaries constrain the arrangement to remain rectangular" is a tie on each
//! loaded edge.

use crate::DOFS_PER_PARTICLE;
use crate::error::DemError;

/// One of a particle's three degrees of freedom.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Component {
    /// Displacement along x (m).
    Ux = 0,
    /// Displacement along y (m).
    Uy = 1,
    /// Rotation (rad).
    Theta = 2,
}

/// What a degree of freedom is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dof {
    /// An unknown of its own.
    Free,
    /// A known value (m or rad); 0 for a support.
    Prescribed(f64),
    /// Equals `factor` times the unknown of tied group `group` (factor 1: moves with it).
    Tied {
        /// The group.
        group: usize,
        /// Multiplier on the group's displacement.
        factor: f64,
    },
}

/// Index of a tied group.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct GroupId(pub usize);

/// Constraints on every DOF of an assembly.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraints {
    dofs: Vec<Dof>,
    groups: usize,
}

impl Constraints {
    /// All DOFs free.
    pub fn free(particle_count: usize) -> Self {
        Self {
            dofs: vec![Dof::Free; DOFS_PER_PARTICLE * particle_count],
            groups: 0,
        }
    }

    /// The DOFs in global order (particle-major).
    pub fn dofs(&self) -> &[Dof] {
        &self.dofs
    }

    /// Number of tied groups.
    pub fn group_count(&self) -> usize {
        self.groups
    }

    fn index(&self, particle: usize, c: Component) -> Result<usize, DemError> {
        let k = DOFS_PER_PARTICLE * particle + c as usize;
        if k >= self.dofs.len() {
            return Err(DemError::ParticleIndex {
                field: "constraints".into(),
                index: particle,
                count: self.dofs.len() / DOFS_PER_PARTICLE,
            });
        }
        Ok(k)
    }

    /// Prescribes a DOF (m or rad).
    pub fn prescribe(&mut self, particle: usize, c: Component, value: f64) -> Result<(), DemError> {
        if !value.is_finite() {
            return Err(DemError::invalid(
                "constraints.prescribed",
                format!("value for particle {particle} must be finite, got {value}"),
            ));
        }
        let k = self.index(particle, c)?;
        self.dofs[k] = Dof::Prescribed(value);
        Ok(())
    }

    /// Fixes all three DOFs of a particle at zero (a clamp).
    pub fn clamp(&mut self, particle: usize) -> Result<(), DemError> {
        for c in [Component::Ux, Component::Uy, Component::Theta] {
            self.prescribe(particle, c, 0.0)?;
        }
        Ok(())
    }

    /// A new, empty tied group.
    pub fn new_group(&mut self) -> GroupId {
        self.groups += 1;
        GroupId(self.groups - 1)
    }

    /// Ties a DOF into `group`: it moves with the group.
    pub fn tie(&mut self, particle: usize, c: Component, group: GroupId) -> Result<(), DemError> {
        self.tie_scaled(particle, c, group, 1.0)
    }

    /// Ties a DOF to `factor` times the group's displacement: an affine edge, where a particle
    /// set back from the edge line moves in proportion to its distance from the support.
    pub fn tie_scaled(
        &mut self,
        particle: usize,
        c: Component,
        group: GroupId,
        factor: f64,
    ) -> Result<(), DemError> {
        if !factor.is_finite() {
            return Err(DemError::invalid(
                "constraints.tie.factor",
                format!("must be finite, got {factor}"),
            ));
        }
        if group.0 >= self.groups {
            return Err(DemError::invalid(
                "constraints.group",
                format!("group {} does not exist", group.0),
            ));
        }
        let k = self.index(particle, c)?;
        self.dofs[k] = Dof::Tied {
            group: group.0,
            factor,
        };
        Ok(())
    }
}

/// External loads: on single DOFs (N or N·m) and on tied groups (N).
#[derive(Debug, Clone, PartialEq)]
pub struct Loads {
    /// Per-DOF loads in global order.
    pub dof_n: Vec<f64>,
    /// Per-group loads.
    pub group_n: Vec<f64>,
}

impl Loads {
    /// No loads for an assembly of `particle_count` particles and `groups` tied groups.
    pub fn none(particle_count: usize, groups: usize) -> Self {
        Self {
            dof_n: vec![0.0; DOFS_PER_PARTICLE * particle_count],
            group_n: vec![0.0; groups],
        }
    }

    /// Adds a load on one DOF.
    pub fn add(&mut self, particle: usize, c: Component, value: f64) {
        let k = DOFS_PER_PARTICLE * particle + c as usize;
        if let Some(slot) = self.dof_n.get_mut(k) {
            *slot += value;
        }
    }

    /// Adds a load on a tied group.
    pub fn add_group(&mut self, group: GroupId, value_n: f64) {
        if let Some(slot) = self.group_n.get_mut(group.0) {
            *slot += value_n;
        }
    }
}
