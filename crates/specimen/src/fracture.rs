//! Micro ↔ macro: the strength S and work to failure W of each cohesive bond, so that the
//! bonded packing has the tensile strength σt and fracture energy Gf it was given, for a
//! crack of known orientation (normal m: y for the DC(T), x for the SE(B)).
//!
//! **Strength.** Under a uniaxial stress σ along m, the triangular packing deforms affinely
//! (every particle is a centre of symmetry, so a uniform strain with no rotation is in
//! equilibrium). Plane strain: ε_mm = (1 − ν²)σ/E, ε_tt = −ν(1 + ν)σ/E; plane stress:
//! ε_mm = σ/E, ε_tt = −νσ/E. A bond of length d = 2R whose direction n makes the angle α
//! with m has normal and shear relative displacements
//!
//!   δn = d·(ε_mm cos²α + ε_tt sin²α),   δs = d·(ε_mm − ε_tt)·sin α cos α,
//!
//! and its effective force is kn·δe with δe = √(⟨δn⟩₊² + (ks/kn)·δs²) (see
//! `fracfit_dem::cohesive`). Setting S_b = kn·δe(σt) makes every bond that crosses the crack
//! reach its strength exactly when the macroscopic stress reaches σt. (With one S for all
//! bonds and a normal-only rule, bonds at 60° to a pull fail only at 4/3·σt.)
//! For ν = 0 and the bonds along m this is S = σt·d·t/√3, the seed's T5 rule.
//!
//! **Energy.** A straight crack along the lines of the packing crosses 2/d bonds per unit
//! length; one across the lines crosses 4/(√3·d). For the crack to separate, every bond it
//! crosses fails and dissipates its W, so with n_b crossings per unit length and thickness t,
//! Gf·t = n_b·W, i.e. W = Gf·t/n_b.
//!
//! **Region.** In the `"ligament"` region only the bonds crossing the ligament line are
//! cohesive and each takes S_b of its own direction. In `"everywhere"` every bond is
//! cohesive with the largest S_b of the three lattice directions, so that no bond is weaker
//! than the rule asks whatever path the crack takes; in the default packing (the one whose
//! crossing bonds all make the same angle with m) this is exact for the nominal crack.

use fracfit_dem::bond_law::{CohesiveLaw, CohesiveParameters, Softening};
use fracfit_dem::cohesive::CohesiveBond;
use fracfit_dem::{DemError, ElasticProperties, Plane, SpringStiffness};

use crate::packing::{Arrangement, LINE_SPACING};

/// Macroscopic inputs of the rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FractureInputs {
    /// E and ν.
    pub elastic: ElasticProperties,
    /// Plane strain or stress.
    pub plane: Plane,
    /// Tensile strength σt (Pa).
    pub strength_pa: f64,
    /// Fracture energy Gf (J/m²).
    pub fracture_energy_j_m2: f64,
    /// Softening shape.
    pub softening: Softening,
    /// Friction of failed bonds (–).
    pub friction: f64,
    /// Particle radius R (m).
    pub radius_m: f64,
    /// Thickness t (m).
    pub thickness_m: f64,
    /// Bond springs (N/m).
    pub springs: SpringStiffness,
}

/// Strains (ε_mm, ε_tt) under a uniaxial stress σ along m.
pub fn uniaxial_strains(elastic: ElasticProperties, plane: Plane, stress_pa: f64) -> (f64, f64) {
    let (e, nu) = (elastic.youngs_modulus_pa, elastic.poisson_ratio);
    match plane {
        Plane::Strain => (
            (1.0 - nu * nu) * stress_pa / e,
            -nu * (1.0 + nu) * stress_pa / e,
        ),
        Plane::Stress => (stress_pa / e, -nu * stress_pa / e),
    }
}

impl FractureInputs {
    /// S_b (N) of a bond whose direction makes the angle with cosine `cos_alpha` with m.
    pub fn bond_strength_n(&self, cos_alpha: f64) -> f64 {
        let (emm, ett) = uniaxial_strains(self.elastic, self.plane, self.strength_pa);
        let c2 = cos_alpha * cos_alpha;
        let s2 = (1.0 - c2).max(0.0);
        let d = 2.0 * self.radius_m;
        let dn = d * (emm * c2 + ett * s2);
        let ds = d * (emm - ett) * (s2 * c2).sqrt();
        let (kn, ks) = (self.springs.kn_n_per_m, self.springs.ks_n_per_m);
        kn * (dn.max(0.0).powi(2) + ks / kn * ds * ds).sqrt()
    }

    /// The largest S_b over the three bond directions of `arrangement`, for crack normal m.
    pub fn max_bond_strength_n(&self, arrangement: Arrangement, normal: [f64; 2]) -> f64 {
        lattice_directions(arrangement)
            .iter()
            .map(|n| self.bond_strength_n(n[0] * normal[0] + n[1] * normal[1]))
            .fold(0.0, f64::max)
    }

    /// W (J) per bond for a crack with normal m in `arrangement`: Gf·t/n_b.
    pub fn work_to_failure_j(&self, arrangement: Arrangement, normal: [f64; 2]) -> f64 {
        self.fracture_energy_j_m2 * self.thickness_m
            / crossings_per_length(arrangement, normal, 2.0 * self.radius_m)
    }

    /// A cohesive bond of strength `strength_n` and work `work_j`.
    pub fn bond(&self, strength_n: f64, work_j: f64) -> Result<CohesiveBond, DemError> {
        let law = CohesiveLaw::new(CohesiveParameters {
            stiffness_n_per_m: self.springs.kn_n_per_m,
            strength_n,
            work_to_failure_j: work_j,
            softening: self.softening,
        })?;
        Ok(CohesiveBond {
            law,
            ks_n_per_m: self.springs.ks_n_per_m,
            friction: self.friction,
        })
    }
}

/// Unit bond directions of a packing (one of each ± pair).
pub fn lattice_directions(arrangement: Arrangement) -> [[f64; 2]; 3] {
    let h = 0.5;
    let r = LINE_SPACING;
    match arrangement {
        Arrangement::Horizontal => [[1.0, 0.0], [h, r], [-h, r]],
        Arrangement::Vertical => [[0.0, 1.0], [r, h], [r, -h]],
    }
}

/// Bonds crossed per unit length by a straight crack with normal m (axis-aligned): 2/d along
/// the lines, 4/(√3·d) across them.
pub fn crossings_per_length(arrangement: Arrangement, normal: [f64; 2], diameter_m: f64) -> f64 {
    let lines_along_x = arrangement == Arrangement::Horizontal;
    let crack_along_x = normal[1].abs() > normal[0].abs();
    if lines_along_x == crack_along_x {
        2.0 / diameter_m
    } else {
        2.0 / (LINE_SPACING * diameter_m)
    }
}
