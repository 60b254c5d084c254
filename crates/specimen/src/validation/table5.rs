//! Table 5 of the seed: contact properties of the heterogeneous models from the phases' E, ν and
//! strength, by eqs. (5)–(8) and S = σ·2R·t/√3 (R = 0.35 mm, t = 50 mm).
//!
//! The mastic and interface rows of cases 2 and 3 do not follow from the formulas (T5 has
//! Kn = 0.52 GN/m where eq. (5) gives 0.457, and a shear stiffness of 0.0021 where eq. (6) gives
//! 0.091); those rows are reported with `matches_seed = false` and the seed's values beside ours.

use fracfit_dem::elastic::bond_strength_n;
use fracfit_dem::{DemError, ElasticProperties, Plane};
use serde::Serialize;

/// Radius used in the seed's heterogeneous models (m).
pub const SEED_RADIUS_M: f64 = 0.35e-3;
/// Specimen thickness (m).
pub const SEED_THICKNESS_M: f64 = 0.05;
/// Relative tolerance for "matches": T5 prints two to three significant figures.
pub const MATCH_TOLERANCE: f64 = 0.01;

/// One row of Table 5.
#[derive(Debug, Clone, Serialize)]
pub struct Table5Row {
    /// Case 1, 2 or 3.
    pub case: u8,
    /// "aggregate", "mastic" or "interface".
    pub phase: &'static str,
    /// "strain" or "stress".
    pub plane: &'static str,
    /// Young's modulus (GPa).
    pub youngs_modulus_gpa: f64,
    /// Poisson's ratio.
    pub poisson_ratio: f64,
    /// Strength (MPa).
    pub strength_mpa: f64,
    /// Normal contact stiffness from the formulas (N/m).
    pub kn_n_per_m: f64,
    /// Shear contact stiffness from the formulas (N/m).
    pub ks_n_per_m: f64,
    /// Bond strength S (N).
    pub bond_strength_n: f64,
    /// T5's normal stiffness (N/m; T5 prints GN/m as "GPa").
    pub seed_kn_n_per_m: f64,
    /// T5's shear stiffness (N/m).
    pub seed_ks_n_per_m: f64,
    /// T5's bond strength (N).
    pub seed_bond_strength_n: f64,
    /// Whether all three agree with T5 within [`MATCH_TOLERANCE`].
    pub matches_seed: bool,
}

struct SeedRow {
    case: u8,
    phase: &'static str,
    nu: f64,
    e_gpa: f64,
    sigma_mpa: f64,
    kn_gn: f64,
    ks_gn: f64,
    s_n: f64,
}

const fn row(
    case: u8,
    phase: &'static str,
    nu: f64,
    e_gpa: f64,
    (sigma_mpa, kn_gn, ks_gn, s_n): (f64, f64, f64, f64),
) -> SeedRow {
    SeedRow {
        case,
        phase,
        nu,
        e_gpa,
        sigma_mpa,
        kn_gn,
        ks_gn,
        s_n,
    }
}

const SEED: [SeedRow; 9] = [
    row(1, "aggregate", 0.0, 56.8, (6.59, 1.64, 1.64, 133.24)),
    row(1, "mastic", 0.0, 11.4, (2.31, 0.33, 0.33, 46.81)),
    row(1, "interface", 0.0, 11.4, (2.11, 0.33, 0.33, 42.64)),
    row(2, "aggregate", 0.15, 56.8, (6.59, 2.04, 0.81, 133.24)),
    row(2, "mastic", 0.20, 11.4, (2.31, 0.52, 0.0021, 46.81)),
    row(2, "interface", 0.20, 11.4, (2.11, 0.52, 0.0021, 42.64)),
    row(3, "aggregate", 0.15, 56.8, (6.59, 1.93, 0.92, 133.24)),
    row(3, "mastic", 0.20, 11.4, (2.31, 0.49, 0.0037, 46.81)),
    row(3, "interface", 0.20, 11.4, (2.11, 0.49, 0.0037, 42.64)),
];

fn close(ours: f64, seed: f64) -> bool {
    (ours - seed).abs() <= MATCH_TOLERANCE * seed.abs()
}

/// All nine rows of Table 5.
pub fn table5_rows() -> Result<Vec<Table5Row>, DemError> {
    SEED.iter()
        .map(|s| {
            // Cases 1–2 are plane strain, case 3 plane stress.
            let plane = if s.case == 3 {
                Plane::Stress
            } else {
                Plane::Strain
            };
            let props = ElasticProperties {
                youngs_modulus_pa: s.e_gpa * 1e9,
                poisson_ratio: s.nu,
            };
            let k = props.springs(plane, SEED_THICKNESS_M)?;
            let strength = bond_strength_n(s.sigma_mpa * 1e6, SEED_RADIUS_M, SEED_THICKNESS_M)?;
            let (seed_kn, seed_ks) = (s.kn_gn * 1e9, s.ks_gn * 1e9);
            Ok(Table5Row {
                case: s.case,
                phase: s.phase,
                plane: plane.name(),
                youngs_modulus_gpa: s.e_gpa,
                poisson_ratio: s.nu,
                strength_mpa: s.sigma_mpa,
                kn_n_per_m: k.kn_n_per_m,
                ks_n_per_m: k.ks_n_per_m,
                bond_strength_n: strength,
                seed_kn_n_per_m: seed_kn,
                seed_ks_n_per_m: seed_ks,
                seed_bond_strength_n: s.s_n,
                matches_seed: close(k.kn_n_per_m, seed_kn)
                    && close(k.ks_n_per_m, seed_ks)
                    && close(strength, s.s_n),
            })
        })
        .collect()
}
