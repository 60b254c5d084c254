//! Particles and bonds: the assembly.
//!
//! Particles are stored as a struct of arrays (positions and radii in separate vectors) so the
//! hot loops of the solvers stream through memory.

use crate::elastic::SpringStiffness;
use crate::error::{DemError, require_non_negative, require_positive};

/// Disk particles in their reference configuration.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Particles {
    /// Centre x coordinate (m).
    pub x_m: Vec<f64>,
    /// Centre y coordinate (m).
    pub y_m: Vec<f64>,
    /// Radius (m).
    pub radius_m: Vec<f64>,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.x_m.len()
    }

    /// True when there are no particles.
    pub fn is_empty(&self) -> bool {
        self.x_m.is_empty()
    }

    /// Adds a particle and returns its index.
    pub fn push(&mut self, x_m: f64, y_m: f64, radius_m: f64) -> usize {
        self.x_m.push(x_m);
        self.y_m.push(y_m);
        self.radius_m.push(radius_m);
        self.x_m.len() - 1
    }
}

/// A bond (or linear contact) between particles `i` and `j`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bond {
    /// First particle.
    pub i: usize,
    /// Second particle.
    pub j: usize,
    /// Contact springs (N/m).
    pub springs: SpringStiffness,
}

/// Particles, the bonds between them and the out-of-plane thickness.
#[derive(Debug, Clone, PartialEq)]
pub struct Assembly {
    /// The particles.
    pub particles: Particles,
    /// The bonds.
    pub bonds: Vec<Bond>,
    /// Out-of-plane thickness t (m).
    pub thickness_m: f64,
}

impl Assembly {
    /// Checks radii, thickness, bond indices and spring constants.
    pub fn validate(&self) -> Result<(), DemError> {
        require_positive("thickness", self.thickness_m)?;
        let n = self.particles.len();
        let p = &self.particles;
        if p.y_m.len() != n || p.radius_m.len() != n {
            return Err(DemError::invalid(
                "particles",
                "x, y and radius arrays differ in length",
            ));
        }
        for k in 0..n {
            require_positive(&format!("particles[{k}].radius"), p.radius_m[k])?;
            if !p.x_m[k].is_finite() || !p.y_m[k].is_finite() {
                return Err(DemError::invalid(
                    format!("particles[{k}].position"),
                    "must be finite",
                ));
            }
        }
        for (b, bond) in self.bonds.iter().enumerate() {
            for idx in [bond.i, bond.j] {
                if idx >= n {
                    return Err(DemError::ParticleIndex {
                        field: format!("bonds[{b}]"),
                        index: idx,
                        count: n,
                    });
                }
            }
            if bond.i == bond.j {
                return Err(DemError::invalid(
                    format!("bonds[{b}]"),
                    "joins a particle to itself",
                ));
            }
            require_non_negative(&format!("bonds[{b}].kn"), bond.springs.kn_n_per_m)?;
            require_non_negative(&format!("bonds[{b}].ks"), bond.springs.ks_n_per_m)?;
        }
        Ok(())
    }

    /// Number of degrees of freedom (3 per particle).
    pub fn dof_count(&self) -> usize {
        crate::DOFS_PER_PARTICLE * self.particles.len()
    }
}
