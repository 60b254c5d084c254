//! Unilateral frictional contact (slip model): a linear normal spring in compression only,
//! a shear spring capped by Coulomb friction μ·|Fn|. Used between a particle and a rigid body
//! (pins, rollers) and across the faces of a failed bond.

use serde::{Deserialize, Serialize};

use crate::error::{DemError, require_non_negative, require_positive};

/// Parameters of a contact.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrictionalContact {
    /// Normal stiffness (N/m).
    pub kn_n_per_m: f64,
    /// Shear stiffness while sticking (N/m).
    pub ks_n_per_m: f64,
    /// Coulomb friction coefficient μ (–).
    pub friction: f64,
    /// Initial gap (m): the contact closes when the normal relative displacement reaches −gap.
    pub gap_m: f64,
}

/// History of a contact: the shear displacement taken up by slip (m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactState {
    /// Accumulated slip (m); tracks the shear displacement while the contact is open.
    pub slip_m: f64,
    /// Energy dissipated by friction so far (J).
    pub friction_j: f64,
    /// Normal force at this state (N, ≤ 0 in compression), for the next step's friction work.
    pub normal_n: f64,
}

/// ∂(normal force, shear force)/∂(normal, shear relative displacement) (N/m): row 0 the
/// normal force, row 1 the shear force.
pub type Tangent = [[f64; 2]; 2];

/// Forces of an element at a trial displacement, the stiffness to iterate with, and energies.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Response {
    /// Normal force (N, positive in tension).
    pub normal_n: f64,
    /// Shear force (N).
    pub shear_n: f64,
    /// Normal stiffness for the iteration matrix (N/m), ≥ 0.
    pub normal_stiffness_n_per_m: f64,
    /// Shear stiffness for the iteration matrix (N/m), ≥ 0.
    pub shear_stiffness_n_per_m: f64,
    /// Elastic energy stored (J).
    pub stored_j: f64,
    /// Consistent tangent at this trial from the committed state (N/m), for Newton: the
    /// derivative of the forces above along the branch the trial is on (one-sided at a kink,
    /// the branch of the larger displacement). Not symmetric where a contact slips.
    pub tangent: Tangent,
}

impl FrictionalContact {
    /// Checks the parameters; `prefix` names the input.
    pub fn validate(&self, prefix: &str) -> Result<(), DemError> {
        require_positive(&format!("{prefix}.kn"), self.kn_n_per_m)?;
        require_non_negative(&format!("{prefix}.ks"), self.ks_n_per_m)?;
        require_non_negative(&format!("{prefix}.friction"), self.friction)?;
        require_non_negative(&format!("{prefix}.gap"), self.gap_m)?;
        Ok(())
    }

    /// Response at normal and shear relative displacements (m), and the state it would leave.
    pub fn response(
        &self,
        normal_m: f64,
        shear_m: f64,
        state: ContactState,
    ) -> (Response, ContactState) {
        let closure = normal_m + self.gap_m;
        if closure > 0.0 {
            // Open: no force; slip follows the shear so that re-contact starts stuck.
            let next = ContactState {
                slip_m: shear_m,
                normal_n: 0.0,
                ..state
            };
            return (Response::default(), next);
        }
        let normal_n = self.kn_n_per_m * closure;
        let limit_n = self.friction * normal_n.abs();
        let trial_n = self.ks_n_per_m * (shear_m - state.slip_m);
        let mut next = ContactState { normal_n, ..state };
        let mut tangent = [[self.kn_n_per_m, 0.0], [0.0, self.ks_n_per_m]];
        let (shear_n, shear_k) = if trial_n.abs() <= limit_n || self.ks_n_per_m == 0.0 {
            (trial_n, self.ks_n_per_m)
        } else {
            // Sliding: Fs = −μ·kn·closure·sign(trial), so it follows the normal closure only.
            tangent[1] = [-self.friction * self.kn_n_per_m * trial_n.signum(), 0.0];
            let s = limit_n.copysign(trial_n);
            let slip = shear_m - s / self.ks_n_per_m;
            // The friction force over the slip by the trapezoidal rule, as the external work
            // is integrated: the end-of-step force alone counted the first step's work twice
            // (a DC(T) with μ = 0.93 pins was 1.2 % out of balance at its first step).
            let mean_limit_n = 0.5 * (limit_n + self.friction * state.normal_n.abs());
            next.friction_j += mean_limit_n * (slip - state.slip_m).abs();
            next.slip_m = slip;
            (s, 0.0)
        };
        let stored_j = 0.5 * normal_n * closure
            + if self.ks_n_per_m > 0.0 {
                0.5 * shear_n * shear_n / self.ks_n_per_m
            } else {
                0.0
            };
        let r = Response {
            normal_n,
            shear_n,
            normal_stiffness_n_per_m: self.kn_n_per_m,
            shear_stiffness_n_per_m: shear_k,
            stored_j,
            tangent,
        };
        (r, next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const C: FrictionalContact = FrictionalContact {
        kn_n_per_m: 1e6,
        ks_n_per_m: 5e5,
        friction: 0.5,
        gap_m: 1e-6,
    };

    #[test]
    fn open_contact_carries_nothing() {
        let (r, s) = C.response(0.0, 3e-6, ContactState::default());
        assert_eq!(r, Response::default());
        assert_eq!(s.slip_m, 3e-6);
    }

    #[test]
    fn closed_contact_sticks_then_slides_at_the_friction_limit() {
        let (r, s) = C.response(-3e-6, 1e-7, ContactState::default());
        assert!((r.normal_n + 2.0).abs() < 1e-12);
        assert!((r.shear_n - 0.05).abs() < 1e-12);
        assert_eq!(s.friction_j, 0.0);
        let (r, s) = C.response(-3e-6, 1e-5, ContactState::default());
        assert!((r.shear_n - 1.0).abs() < 1e-12, "capped at μ·|Fn| = 1 N");
        assert!((s.slip_m - (1e-5 - 1.0 / 5e5)).abs() < 1e-15);
        // From no force to 1 N over the slip: half of 1 N × slip (trapezoidal).
        assert!((s.friction_j - 0.5 * s.slip_m).abs() < 1e-15);
        assert_eq!(r.shear_stiffness_n_per_m, 0.0);
        // Slipping on at the same 1 N: the whole of it.
        let (_, t) = C.response(-3e-6, 2e-5, s);
        let more = t.slip_m - s.slip_m;
        assert!((t.friction_j - s.friction_j - 1.0 * more).abs() < 1e-15);
    }
}
