//! The critical time step: for each particle, √(m/k) and √(I/k_θ) with k the sum of the normal
//! and shear stiffness of everything touching it (PFC's rule); the smallest over all particles.

use super::Dynamics;

/// Translational (N/m) and rotational (N·m/rad) stiffness on each particle.
pub fn particle_stiffness(d: &Dynamics<'_>) -> Vec<[f64; 2]> {
    let radius = &d.assembly.particles.radius_m;
    let mut k = vec![[0.0; 2]; d.mass_kg.len()];
    let mut add = |i: usize, j: usize, kn: f64, ks: f64| {
        for p in [i, j] {
            k[p][0] += kn + ks;
            k[p][1] += ks * radius[p] * radius[p];
        }
    };
    for b in &d.assembly.bonds {
        add(b.i, b.j, b.springs.kn_n_per_m, b.springs.ks_n_per_m);
    }
    for e in d.elements {
        let (kn, ks) = e.nominal_stiffness();
        add(e.i, e.j, kn, ks);
    }
    k
}

/// The critical step (s) before the safety factor.
pub fn critical(d: &Dynamics<'_>, stiffness: &[[f64; 2]]) -> f64 {
    stiffness
        .iter()
        .enumerate()
        .flat_map(|(p, k)| {
            [
                (k[0] > 0.0).then(|| (d.mass_kg[p] / k[0]).sqrt()),
                (k[1] > 0.0).then(|| (d.inertia_kg_m2[p] / k[1]).sqrt()),
            ]
        })
        .flatten()
        .fold(f64::INFINITY, f64::min)
}
