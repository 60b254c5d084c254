//! Continuum ↔ spring constants for the triangular packings, eqs. (5)–(8) of the seed paper,
//! and bond strength from material strength.
//!
//! The formulas give the spring constants of the contact between two particles *per unit
//! thickness* (Pa = N/m per m). Multiplied by the thickness t they are the spring constants in
//! N/m. They hold for both triangular arrangements (the packing is isotropic in the linear
//! range). Check, T5 case 1: E = 56.8 GPa, ν = 0, t = 0.05 m gives Kn = E·t/√3 = 1.64e9 N/m.

use serde::{Deserialize, Serialize};

use crate::error::{DemError, require_non_negative, require_positive};

const SQRT_3: f64 = 1.732_050_807_568_877_2;

/// Two-dimensional idealisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Plane {
    /// Plane strain, eqs. (5)–(6): ν ≤ 1/4.
    #[default]
    Strain,
    /// Plane stress, eqs. (7)–(8): ν ≤ 1/3.
    Stress,
}

impl Plane {
    /// Largest Poisson's ratio the triangular packing represents (where Ks = 0).
    pub fn max_poisson_ratio(self) -> f64 {
        match self {
            Plane::Strain => 0.25,
            Plane::Stress => 1.0 / 3.0,
        }
    }

    /// Lower-case name, as in scene files.
    pub fn name(self) -> &'static str {
        match self {
            Plane::Strain => "strain",
            Plane::Stress => "stress",
        }
    }
}

/// Isotropic linear elastic constants of a continuum.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ElasticProperties {
    /// Young's modulus E (Pa).
    pub youngs_modulus_pa: f64,
    /// Poisson's ratio ν (dimensionless).
    pub poisson_ratio: f64,
}

/// Spring constants of one contact or bond.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SpringStiffness {
    /// Normal secant stiffness Kn (N/m).
    pub kn_n_per_m: f64,
    /// Shear tangent stiffness Ks (N/m).
    pub ks_n_per_m: f64,
}

/// Tolerance on the Poisson's ratio limit, so that ν = 1/3 typed as 0.333333333333 passes.
const NU_LIMIT_TOLERANCE: f64 = 1e-9;

impl ElasticProperties {
    /// Validates E > 0 and 0 ≤ ν ≤ the packing's limit for `plane`. Errors name the
    /// quantities (`youngs_modulus`, `poisson_ratio`); the caller knows whose they are.
    pub fn validate(&self, plane: Plane) -> Result<(), DemError> {
        require_positive("youngs_modulus", self.youngs_modulus_pa)?;
        let nu_field = "poisson_ratio";
        require_non_negative(nu_field, self.poisson_ratio)?;
        let limit = plane.max_poisson_ratio();
        if self.poisson_ratio > limit + NU_LIMIT_TOLERANCE {
            return Err(DemError::invalid(
                nu_field,
                format!(
                    "{} exceeds {limit:.4}, the largest Poisson's ratio a triangular packing \
                     represents in plane {} (where the shear spring Ks reaches 0)",
                    self.poisson_ratio,
                    plane.name()
                ),
            ));
        }
        Ok(())
    }

    /// Spring constants per unit thickness (Pa), eqs. (5)–(8).
    pub fn springs_per_thickness(&self, plane: Plane) -> Result<SpringStiffness, DemError> {
        self.validate(plane)?;
        let e = self.youngs_modulus_pa;
        let nu = self.poisson_ratio.min(plane.max_poisson_ratio());
        let (kn, ks) = match plane {
            // (5), (6)
            Plane::Strain => {
                let d = SQRT_3 * (1.0 + nu) * (1.0 - 2.0 * nu);
                (e / d, e * (1.0 - 4.0 * nu) / d)
            }
            // (7), (8)
            Plane::Stress => (
                e / (SQRT_3 * (1.0 - nu)),
                e * (1.0 - 3.0 * nu) / (SQRT_3 * (1.0 - nu * nu)),
            ),
        };
        Ok(SpringStiffness {
            kn_n_per_m: kn,
            ks_n_per_m: ks.max(0.0),
        })
    }

    /// Spring constants (N/m) of a contact in a specimen of thickness `thickness_m`.
    pub fn springs(&self, plane: Plane, thickness_m: f64) -> Result<SpringStiffness, DemError> {
        require_positive("thickness", thickness_m)?;
        let k = self.springs_per_thickness(plane)?;
        Ok(SpringStiffness {
            kn_n_per_m: k.kn_n_per_m * thickness_m,
            ks_n_per_m: k.ks_n_per_m * thickness_m,
        })
    }

    /// Inverse of eqs. (5)–(8): the continuum that springs per unit thickness (Pa) represent.
    pub fn from_springs_per_thickness(
        springs: SpringStiffness,
        plane: Plane,
    ) -> Result<Self, DemError> {
        let kn = require_positive("kn", springs.kn_n_per_m)?;
        let ks = require_non_negative("ks", springs.ks_n_per_m)?;
        if ks > kn {
            return Err(DemError::invalid(
                "ks",
                format!("{ks} exceeds kn = {kn}: it would need a negative Poisson's ratio"),
            ));
        }
        let (e, nu) = match plane {
            // ks/kn = 1 − 4ν, then (5) for E.
            Plane::Strain => {
                let nu = (1.0 - ks / kn) / 4.0;
                (SQRT_3 * kn * (1.0 + nu) * (1.0 - 2.0 * nu), nu)
            }
            // ks/kn = (1 − 3ν)/(1 + ν), then (7) for E.
            Plane::Stress => {
                let nu = (kn - ks) / (3.0 * kn + ks);
                (SQRT_3 * kn * (1.0 - nu), nu)
            }
        };
        Ok(Self {
            youngs_modulus_pa: e,
            poisson_ratio: nu,
        })
    }
}

/// Contact stiffness of two particles acting in series, eqs. (1)–(2): K = kA·kB/(kA + kB).
///
/// Each particle's own stiffness is twice the contact stiffness of its phase, so that a
/// contact between two particles of one phase gets exactly that phase's springs.
pub fn series(a: f64, b: f64) -> f64 {
    if a + b <= 0.0 { 0.0 } else { a * b / (a + b) }
}

/// Contact springs between particles of two phases, each given by its own contact springs.
pub fn contact_springs(a: SpringStiffness, b: SpringStiffness) -> SpringStiffness {
    SpringStiffness {
        kn_n_per_m: series(2.0 * a.kn_n_per_m, 2.0 * b.kn_n_per_m),
        ks_n_per_m: series(2.0 * a.ks_n_per_m, 2.0 * b.ks_n_per_m),
    }
}

/// Bond strength (N) from the material's tensile strength, as T5 implies:
/// S = σ·(2R)·t/√3, the force one bond of a row carries when the lattice is pulled along it.
pub fn bond_strength_n(strength_pa: f64, radius_m: f64, thickness_m: f64) -> Result<f64, DemError> {
    require_positive("strength", strength_pa)?;
    require_positive("radius", radius_m)?;
    require_positive("thickness", thickness_m)?;
    Ok(strength_pa * 2.0 * radius_m * thickness_m / SQRT_3)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn t5_case1_aggregate_normal_stiffness_is_e_t_over_sqrt3() {
        let p = ElasticProperties {
            youngs_modulus_pa: 56.8e9,
            poisson_ratio: 0.0,
        };
        let k = p.springs(Plane::Strain, 0.05).unwrap();
        assert!(rel(k.kn_n_per_m, 1.64e9) < 0.005, "{}", k.kn_n_per_m);
        assert!(rel(k.ks_n_per_m, 1.64e9) < 0.005);
    }

    #[test]
    fn inverse_round_trips_both_planes() {
        for plane in [Plane::Strain, Plane::Stress] {
            for nu in [0.0, 0.1, 0.2, plane.max_poisson_ratio()] {
                let p = ElasticProperties {
                    youngs_modulus_pa: 14.2e9,
                    poisson_ratio: nu,
                };
                let k = p.springs_per_thickness(plane).unwrap();
                let back = ElasticProperties::from_springs_per_thickness(k, plane).unwrap();
                assert!(rel(back.youngs_modulus_pa, 14.2e9) < 1e-12);
                assert!((back.poisson_ratio - nu).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn poisson_ratio_beyond_plane_strain_limit_names_the_field() {
        let p = ElasticProperties {
            youngs_modulus_pa: 14.2e9,
            poisson_ratio: 0.3,
        };
        let err = p.springs(Plane::Strain, 0.05).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("poisson_ratio"), "{msg}");
        assert!(msg.contains("0.2500"), "{msg}");
        // The same ν is valid in plane stress.
        assert!(p.springs(Plane::Stress, 0.05).is_ok());
    }

    #[test]
    fn invalid_inputs_each_name_their_field() {
        let cases: [(f64, f64, f64, &str); 6] = [
            (-1.0, 0.1, 0.05, "youngs_modulus"),
            (0.0, 0.1, 0.05, "youngs_modulus"),
            (f64::NAN, 0.1, 0.05, "youngs_modulus"),
            (1e9, -0.1, 0.05, "poisson_ratio"),
            (1e9, f64::NAN, 0.05, "poisson_ratio"),
            (1e9, 0.1, 0.0, "thickness"),
        ];
        for (e, nu, t, field) in cases {
            let p = ElasticProperties {
                youngs_modulus_pa: e,
                poisson_ratio: nu,
            };
            let err = p.springs(Plane::Stress, t).unwrap_err();
            match &err {
                DemError::InvalidParameter { field: f, .. } => assert_eq!(f, field),
                other => panic!("unexpected {other:?}"),
            }
        }
    }

    #[test]
    fn bond_strength_reproduces_t5() {
        for (sigma_mpa, seed_n) in [(6.59, 133.24), (2.31, 46.81), (2.11, 42.64)] {
            let s = bond_strength_n(sigma_mpa * 1e6, 0.35e-3, 0.05).unwrap();
            assert!(
                rel(s, seed_n) < 0.005,
                "{sigma_mpa} MPa → {s} N, seed {seed_n} N"
            );
        }
        assert!(bond_strength_n(2.0e6, -0.35e-3, 0.05).is_err());
    }

    #[test]
    fn series_of_equal_particles_gives_the_phase_springs() {
        let a = SpringStiffness {
            kn_n_per_m: 3.0,
            ks_n_per_m: 1.0,
        };
        let c = contact_springs(a, a);
        assert!((c.kn_n_per_m - 3.0).abs() < 1e-12);
        assert!((c.ks_n_per_m - 1.0).abs() < 1e-12);
    }
}
