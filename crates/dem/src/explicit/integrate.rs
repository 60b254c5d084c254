//! Damping and the central-difference update: v(t+½) = v(t−½) + (F + F_d)/m·Δt, then
//! u(t+1) = u(t) + v(t+½)·Δt. PFC's local damping F_d = −α·|F|·sign(v) removes a fixed
//! fraction of the force doing work; optional viscous damping adds −ζ·2√(k·m)·v.

use super::{Dofs, Dynamics};

/// What a step's update measured.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Advanced {
    /// Work the damping forces took out during the step (J, ≥ 0).
    pub damping_j: f64,
    /// Kinetic energy at the step's time t, from the mean of the half-step velocities (J): the
    /// strain energy is at t too, so their sum is conserved to O(Δt²) without damping.
    pub kinetic_j: f64,
}

/// Advances velocities and displacements by one step under `force`.
pub fn advance(d: &mut Dynamics<'_>, force: &Dofs) -> Advanced {
    let dt = d.last_dt_s;
    let alpha = d.settings.local_damping;
    let zeta = d.settings.viscous_ratio;
    let mut removed_j = 0.0;
    let mut kinetic_j = 0.0;
    for k in 0..d.mass_kg.len() {
        let [c_t, c_r] = d.critical_damping[k];
        let components = [
            (
                &mut d.v.x[k],
                &mut d.u.x[k],
                force.x[k],
                d.mass_kg[k],
                c_t,
                d.fixed[k][0],
            ),
            (
                &mut d.v.y[k],
                &mut d.u.y[k],
                force.y[k],
                d.mass_kg[k],
                c_t,
                d.fixed[k][1],
            ),
            (
                &mut d.v.theta[k],
                &mut d.u.theta[k],
                force.theta[k],
                d.inertia_kg_m2[k],
                c_r,
                d.fixed[k][2],
            ),
        ];
        for (v, u, f, m, c, fixed) in components {
            if !fixed {
                let viscous = -zeta * c * *v;
                let local = -alpha * f.abs() * v.signum() * f64::from(*v != 0.0);
                let damping = local + viscous;
                let v_new = *v + (f + damping) / m * dt;
                let mean = 0.5 * (*v + v_new);
                removed_j -= damping * mean * dt;
                kinetic_j += 0.5 * m * mean * mean;
                *v = v_new;
            }
            *u += *v * dt;
        }
    }
    Advanced {
        damping_j: removed_j,
        kinetic_j,
    }
}
