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
    // With contact detection on, every particle may touch something: count one contact's
    // springs on each, so a free particle's step is bounded by the contact it will make.
    if let Some(c) = d.settings.contact {
        for (p, kp) in k.iter_mut().enumerate() {
            kp[0] += c.kn_n_per_m + c.ks_n_per_m;
            kp[1] += c.ks_n_per_m * radius[p] * radius[p];
        }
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

/// The step to take now: the critical one, or less when the fastest particle would travel
/// more than `max_travel` of the smallest radius.
pub fn limited(d: &Dynamics<'_>) -> f64 {
    let v_max =
        d.v.x
            .iter()
            .zip(&d.v.y)
            .map(|(a, b)| a * a + b * b)
            .fold(0.0, f64::max)
            .sqrt();
    if v_max > 0.0 {
        d.dt_s.min(d.settings.max_travel * d.min_radius_m / v_max)
    } else {
        d.dt_s
    }
}
