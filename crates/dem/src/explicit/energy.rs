//! Energy accounting per step: kinetic and strain at the same time t, damage, friction and
//! the work taken out by damping. Boundary work is added by whoever drives boundaries.

use super::Dynamics;

/// The energy account (J).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Energy {
    /// ½mv² + ½Iω² at the step's time (mean of the half-step velocities).
    pub kinetic_j: f64,
    /// Elastic energy in bonds and elements.
    pub strain_j: f64,
    /// Dissipated by bond softening.
    pub dissipated_j: f64,
    /// Dissipated by friction.
    pub friction_j: f64,
    /// Taken out by damping, summed over the steps.
    pub damping_j: f64,
}

impl Energy {
    /// Kinetic plus strain (J).
    pub fn mechanical_j(&self) -> f64 {
        self.kinetic_j + self.strain_j
    }

    /// Everything accounted for: mechanical, dissipated, friction, damping (J).
    pub fn total_j(&self) -> f64 {
        self.mechanical_j() + self.dissipated_j + self.friction_j + self.damping_j
    }

    /// Kinetic over strain energy (–): the quasi-static indicator.
    pub fn kinetic_to_strain(&self) -> f64 {
        if self.strain_j > 0.0 {
            self.kinetic_j / self.strain_j
        } else {
            0.0
        }
    }
}

/// Updates the account after a step from the force pass's totals.
pub fn account(
    d: &mut Dynamics<'_>,
    totals: super::forces::Totals,
    moved: super::integrate::Advanced,
) {
    let touching: f64 = d.detector.touches.iter().map(|t| t.state.friction_j).sum();
    d.energy = Energy {
        kinetic_j: moved.kinetic_j,
        strain_j: totals.strain_j,
        dissipated_j: totals.dissipated_j,
        friction_j: totals.friction_j + d.detector.dropped_friction_j + touching,
        damping_j: d.energy.damping_j + moved.damping_j,
    };
}
