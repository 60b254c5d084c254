//! Nonlinear elements: cohesive bonds and unilateral frictional contacts, each between two
//! particles (a rigid body such as a pin or roller is a particle too).

use crate::cohesive::{CohesiveBond, CohesiveState};
use crate::contact::{ContactState, FrictionalContact, Response};
use crate::error::DemError;
use crate::kinematics::{BondGeometry, BondVector};
use crate::model::Particles;

/// The law of an element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ElementLaw {
    /// A cohesive bond that softens, fails and then acts as a contact.
    Cohesive(CohesiveBond),
    /// A unilateral frictional contact.
    Contact(FrictionalContact),
}

/// History of an element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ElementState {
    /// Of a cohesive bond.
    Cohesive(CohesiveState),
    /// Of a contact.
    Contact(ContactState),
}

/// A nonlinear element between particles `i` and `j`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Element {
    /// First particle.
    pub i: usize,
    /// Second particle.
    pub j: usize,
    /// Reference geometry (normal from i to j, lever arms).
    pub geometry: BondGeometry,
    /// The law.
    pub law: ElementLaw,
}

impl Element {
    /// An element between two particles, the lever arms being their radii.
    pub fn between(
        particles: &Particles,
        i: usize,
        j: usize,
        law: ElementLaw,
    ) -> Result<Self, DemError> {
        let n = particles.len();
        for k in [i, j] {
            if k >= n {
                return Err(DemError::ParticleIndex {
                    field: "elements".into(),
                    index: k,
                    count: n,
                });
            }
        }
        let geometry = BondGeometry::new(
            [particles.x_m[i], particles.y_m[i]],
            [particles.x_m[j], particles.y_m[j]],
            particles.radius_m[i],
            particles.radius_m[j],
        )
        .ok_or_else(|| DemError::invalid("elements", format!("particles {i} and {j} coincide")))?;
        Ok(Self {
            i,
            j,
            geometry,
            law,
        })
    }

    /// The state before any loading.
    pub fn initial_state(&self) -> ElementState {
        match self.law {
            ElementLaw::Cohesive(_) => ElementState::Cohesive(CohesiveState::default()),
            ElementLaw::Contact(_) => ElementState::Contact(ContactState::default()),
        }
    }

    /// Nominal (undamaged, closed) normal and shear stiffness (N/m).
    pub fn nominal_stiffness(&self) -> (f64, f64) {
        match self.law {
            ElementLaw::Cohesive(b) => (b.law.stiffness_n_per_m(), b.ks_n_per_m),
            ElementLaw::Contact(c) => (c.kn_n_per_m, c.ks_n_per_m),
        }
    }

    /// Response to the element's six DOFs `q` from the committed `state`.
    #[inline]
    pub fn evaluate(&self, q: &BondVector, state: ElementState) -> (Response, ElementState) {
        let rel = self.geometry.linear(q);
        self.evaluate_relative(rel.normal_m, rel.shear_m, state)
    }

    /// Response to normal and shear relative displacements (m) from the committed `state`.
    #[inline]
    pub fn evaluate_relative(
        &self,
        normal_m: f64,
        shear_m: f64,
        state: ElementState,
    ) -> (Response, ElementState) {
        // A state of the other kind is a programming error upstream; start it afresh.
        match self.law {
            ElementLaw::Cohesive(b) => {
                let s = match state {
                    ElementState::Cohesive(s) => s,
                    ElementState::Contact(_) => CohesiveState::default(),
                };
                let (r, n) = b.response(normal_m, shear_m, s);
                (r, ElementState::Cohesive(n))
            }
            ElementLaw::Contact(c) => {
                let s = match state {
                    ElementState::Contact(s) => s,
                    ElementState::Cohesive(_) => ContactState::default(),
                };
                let (r, n) = c.response(normal_m, shear_m, s);
                (r, ElementState::Contact(n))
            }
        }
    }

    /// Energy dissipated by damage (J).
    #[inline]
    pub fn dissipated_j(&self, state: &ElementState) -> f64 {
        match (self.law, state) {
            (ElementLaw::Cohesive(b), ElementState::Cohesive(s)) => b.dissipated_j(s),
            _ => 0.0,
        }
    }

    /// Energy dissipated by friction (J).
    #[inline]
    pub fn friction_j(state: &ElementState) -> f64 {
        match state {
            ElementState::Cohesive(s) => s.contact.friction_j,
            ElementState::Contact(s) => s.friction_j,
        }
    }

    /// True for a cohesive bond that has failed.
    pub fn is_failed(&self, state: &ElementState) -> bool {
        match (self.law, state) {
            (ElementLaw::Cohesive(b), ElementState::Cohesive(s)) => b.is_failed(s),
            _ => false,
        }
    }
}
