//! Forces of every bond and element at the current displacement. Each spring's force is
//! computed on its own (in parallel with rayon), then gathered onto the particles in the
//! springs' fixed order, so the sum does not depend on how the work was split.

use rayon::prelude::*;

use super::{Dofs, Dynamics};
use crate::element::ElementState;
use crate::kinematics::BondGeometry;

/// What the force stage produces.
#[derive(Debug, Clone)]
pub struct Forces {
    /// Resultant on each particle (N, N·m).
    pub force: Dofs,
    /// The elements' new states.
    pub states: Vec<ElementState>,
    /// Elastic energy stored in bonds, elements and contacts (J).
    pub strain_j: f64,
    /// The detected contacts' new law states, in the detector's order.
    pub touch_states: Vec<crate::contact::ContactState>,
}

/// One spring's contribution: particles, generalised force on them, energy.
type Contribution = (usize, usize, [f64; 6], f64);

fn on_particles(g: &BondGeometry, fn_n: f64, fs_n: f64) -> [f64; 6] {
    g.generalised_force(fn_n, fs_n).map(|v| -v)
}

/// Computes the forces at `d.u` from the committed element states.
pub fn compute(d: &Dynamics<'_>) -> Forces {
    let particles = &d.assembly.particles;
    let bonds: Vec<Contribution> = d
        .assembly
        .bonds
        .par_iter()
        .map(|b| {
            let Some(g) = BondGeometry::new(
                [particles.x_m[b.i], particles.y_m[b.i]],
                [particles.x_m[b.j], particles.y_m[b.j]],
                particles.radius_m[b.i],
                particles.radius_m[b.j],
            ) else {
                return (b.i, b.j, [0.0; 6], 0.0);
            };
            let rel = g.linear(&d.u.bond_vector(b.i, b.j));
            let (kn, ks) = (b.springs.kn_n_per_m, b.springs.ks_n_per_m);
            let (fn_n, fs_n) = (kn * rel.normal_m, ks * rel.shear_m);
            let stored = 0.5 * (fn_n * rel.normal_m + fs_n * rel.shear_m);
            (b.i, b.j, on_particles(&g, fn_n, fs_n), stored)
        })
        .collect();
    let elements: Vec<(Contribution, ElementState)> = d
        .elements
        .par_iter()
        .zip(d.states.par_iter())
        .map(|(e, s)| {
            let (r, next) = e.evaluate(&d.u.bond_vector(e.i, e.j), *s);
            let f = on_particles(&e.geometry, r.normal_n, r.shear_n);
            ((e.i, e.j, f, r.stored_j), next)
        })
        .collect();
    let touches: Vec<(Contribution, crate::contact::ContactState)> = match d.settings.contact {
        None => Vec::new(),
        Some(law) => d
            .detector
            .touches
            .par_iter()
            .map(|t| {
                let (pi, pj) = (
                    super::contacts::position(d, t.i),
                    super::contacts::position(d, t.j),
                );
                let Some(g) =
                    BondGeometry::new(pi, pj, particles.radius_m[t.i], particles.radius_m[t.j])
                else {
                    return ((t.i, t.j, [0.0; 6], 0.0), t.state);
                };
                // Current geometry: the gap is the centre distance minus the radii.
                let gap = g.length_m - g.radius_i_m - g.radius_j_m;
                let (r, next) = law.response(gap, t.shear_m, t.state);
                (
                    (
                        t.i,
                        t.j,
                        on_particles(&g, r.normal_n, r.shear_n),
                        r.stored_j,
                    ),
                    next,
                )
            })
            .collect(),
    };
    let n = particles.len();
    let mut force = Dofs::zeros(n);
    let mut strain_j = 0.0;
    let all = bonds
        .iter()
        .chain(elements.iter().map(|(c, _)| c))
        .chain(touches.iter().map(|(c, _)| c));
    for (i, j, f, stored) in all {
        force.x[*i] += f[0];
        force.y[*i] += f[1];
        force.theta[*i] += f[2];
        force.x[*j] += f[3];
        force.y[*j] += f[4];
        force.theta[*j] += f[5];
        strain_j += stored;
    }
    Forces {
        force,
        states: elements.into_iter().map(|(_, s)| s).collect(),
        strain_j,
        touch_states: touches.into_iter().map(|(_, s)| s).collect(),
    }
}
