//! Watching the condensed bonds of a growing region: the largest utilisation of each.

use crate::DOFS_PER_PARTICLE;
use crate::SpringStiffness;
use crate::kinematics::BondGeometry;

/// Bonds left out of the elements (condensed as elastic) whose utilisation is watched: the
/// largest effective force over strength, kn·δe/S, over the run.
#[derive(Debug, Clone)]
pub struct Monitor {
    /// Watched bonds: geometry, springs (N/m) and strength (N).
    pub bonds: Vec<(usize, usize, BondGeometry, SpringStiffness, f64)>,
    /// Largest utilisation of each so far.
    pub utilisation: Vec<f64>,
}

impl Monitor {
    /// Watches `bonds` (particle i, particle j, springs, strength S in N).
    pub fn new(
        particles: &crate::Particles,
        bonds: &[(usize, usize, SpringStiffness, f64)],
    ) -> Self {
        let bonds: Vec<_> = bonds
            .iter()
            .filter_map(|&(i, j, k, s)| {
                BondGeometry::new(
                    [particles.x_m[i], particles.y_m[i]],
                    [particles.x_m[j], particles.y_m[j]],
                    particles.radius_m[i],
                    particles.radius_m[j],
                )
                .map(|g| (i, j, g, k, s))
            })
            .collect();
        let utilisation = vec![0.0; bonds.len()];
        Self { bonds, utilisation }
    }

    pub(crate) fn update(&mut self, u: &[f64]) {
        for ((i, j, g, k, s), best) in self.bonds.iter().zip(self.utilisation.iter_mut()) {
            let (a, b) = (DOFS_PER_PARTICLE * i, DOFS_PER_PARTICLE * j);
            let q = [u[a], u[a + 1], u[a + 2], u[b], u[b + 1], u[b + 2]];
            let r = g.linear(&q);
            let t = r.normal_m.max(0.0);
            let de = (t * t + k.ks_n_per_m / k.kn_n_per_m * r.shear_m * r.shear_m).sqrt();
            *best = best.max(k.kn_n_per_m * de / s);
        }
    }
}
