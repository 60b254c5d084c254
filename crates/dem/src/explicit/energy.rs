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

/// Updates the account after a step.
pub fn account(d: &mut Dynamics<'_>, strain_j: f64, moved: super::integrate::Advanced) {
    let (mut dissipated, mut friction) = (0.0, 0.0);
    for (e, s) in d.elements.iter().zip(&d.states) {
        dissipated += e.dissipated_j(s);
        friction += crate::element::Element::friction_j(s);
    }
    friction += d.detector.dropped_friction_j;
    friction += d
        .detector
        .touches
        .iter()
        .map(|t| t.state.friction_j)
        .sum::<f64>();
    d.energy = Energy {
        kinetic_j: moved.kinetic_j,
        strain_j,
        dissipated_j: dissipated,
        friction_j: friction,
        damping_j: d.energy.damping_j + moved.damping_j,
    };
}
