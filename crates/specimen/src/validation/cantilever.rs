//! Cantilever in plane stress, seed Tables 3–4, against the slender-beam deflection (11) and a
//! shear-corrected (Timoshenko) deflection.
//!
//! The beam stands along y. The particles of its lowest half-diameter band are clamped (ux, uy
//! and θ fixed): one row in the horizontal arrangement, the two staggered bottom levels in the
//! vertical one. The top-most particles (one level, like a loading wall touching them) are
//! tied in ux and carry the tip load P; their common ux is the tip deflection. Tying particles
//! at two heights would fix the tip's slope and make the beam a guided one. L is the distance between the mean heights of the clamped
//! and the loaded particles; W is the section width (see the module docs of `validation`).
//!
//! Seed's particle size (refinement 1): d = 1e-3. Horizontal: W = 0.0055 (rows of 6, staggered),
//! L = 40 row spacings = 0.03464. Vertical: 7 columns, L ≈ 0.0345.

use fracfit_dem::constraints::{Component, Loads};
use fracfit_dem::linear::solve;
use fracfit_dem::{Constraints, DemError, ElasticProperties, Plane, SpringStiffness};
use serde::Serialize;

use super::{centre_bounds, select, vertical_column_count, vertical_section_width};
use crate::packing::{Arrangement, Lattice, bonded_assembly};

/// Tip load P (units).
pub const TIP_LOAD: f64 = 1e-4;
/// Seed's particle diameter (units).
pub const SEED_DIAMETER: f64 = 1e-3;
/// Timoshenko shear coefficient of a rectangular section.
pub const SHEAR_COEFFICIENT: f64 = 5.0 / 6.0;

/// The three spring pairs of Tables 3–4.
pub const CANTILEVER_SPRINGS: [(f64, f64); 3] = [(5.0, 5.0), (5.0, 2.5), (5.0, 0.005)];

/// One row of Tables 3–4 as we compute it.
#[derive(Debug, Clone, Serialize)]
pub struct CantileverRow {
    /// "horizontal" or "vertical".
    pub arrangement: &'static str,
    /// The seed's particle size divided by this.
    pub refinement: usize,
    /// Normal contact stiffness (units).
    pub kn: f64,
    /// Shear contact stiffness (units).
    pub ks: f64,
    /// Particle diameter (units).
    pub diameter: f64,
    /// Particles in the beam.
    pub particles: usize,
    /// Clamped particles.
    pub clamped: usize,
    /// Loaded (tip) particles.
    pub loaded: usize,
    /// Section width W (units).
    pub width: f64,
    /// Beam length L between clamp and load (units).
    pub length: f64,
    /// E from eqs. (7)–(8) inverted.
    pub e_theory: f64,
    /// ν from eqs. (7)–(8) inverted.
    pub nu_theory: f64,
    /// DEM tip deflection (units).
    pub tip_displacement_dem: f64,
    /// Slender beam, eq. (11): PL³/(3EI).
    pub tip_displacement_slender: f64,
    /// Timoshenko: PL³/(3EI) + PL/(κGA), κ = 5/6.
    pub tip_displacement_timoshenko: f64,
    /// The seed's PFC-2D deflection (refinement 1 only).
    pub seed_dem: Option<f64>,
    /// The seed's theoretical deflection (refinement 1 only; Table 4's first two are printed
    /// 10× too large in the seed).
    pub seed_theory: Option<f64>,
}

fn seed_values(arrangement: Arrangement, ks: f64) -> (f64, f64) {
    let k = CANTILEVER_SPRINGS
        .iter()
        .position(|s| s.1 == ks)
        .unwrap_or(0);
    match arrangement {
        Arrangement::Horizontal => [
            (1.100e-2, 1.054e-2),
            (1.270e-2, 1.230e-2),
            (1.584e-2, 1.580e-2),
        ][k],
        Arrangement::Vertical => [
            (9.248e-3, 8.238e-2),
            (1.046e-2, 9.611e-2),
            (1.258e-2, 1.235e-2),
        ][k],
    }
}

/// The beam's lattice and its section width at `refinement`.
pub fn cantilever_lattice(arrangement: Arrangement, refinement: usize) -> (Lattice, f64) {
    let r = refinement as f64;
    let d = SEED_DIAMETER / r;
    match arrangement {
        Arrangement::Horizontal => {
            let lattice = Lattice::block(arrangement, d, 5.5 * r, 40 * refinement + 1);
            (lattice, 5.5 * r * d)
        }
        Arrangement::Vertical => {
            let cols = vertical_column_count(0.00563, d);
            // Columns of M + 1 and M particles; L = (M − ½)·d between the band centres.
            let m = (0.0345 / d + 0.5).round();
            (
                Lattice::block(arrangement, d, m, cols),
                vertical_section_width(cols, d),
            )
        }
    }
}

/// Runs one cantilever case.
pub fn run_cantilever(
    arrangement: Arrangement,
    refinement: usize,
    springs: SpringStiffness,
) -> Result<CantileverRow, DemError> {
    let (lattice, width) = cantilever_lattice(arrangement, refinement);
    let d = lattice.diameter_m;
    let asm = bonded_assembly(lattice.particles(), springs, 1.0);
    let p = &asm.particles;
    let (_, _, y0, y1) = centre_bounds(p);
    let clamped = select(p, |_, y| y < y0 + 0.75 * d);
    // Only the top-most level: tying ux at two heights would fix the tip slope.
    let loaded = select(p, |_, y| y > y1 - 0.25 * d);
    let mean_y = |ids: &[usize]| ids.iter().map(|&k| p.y_m[k]).sum::<f64>() / ids.len() as f64;
    let length = mean_y(&loaded) - mean_y(&clamped);

    let mut c = Constraints::free(p.len());
    let tip = c.new_group();
    for &k in &clamped {
        c.clamp(k)?;
    }
    for &k in &loaded {
        c.tie(k, Component::Ux, tip)?;
    }
    let mut loads = Loads::none(p.len(), c.group_count());
    loads.add_group(tip, TIP_LOAD);
    let sol = solve(&asm, &c, &loads)?;

    let th = ElasticProperties::from_springs_per_thickness(springs, Plane::Stress)?;
    let (e, nu) = (th.youngs_modulus_pa, th.poisson_ratio);
    let thickness = asm.thickness_m;
    let inertia = thickness * width.powi(3) / 12.0;
    let slender = TIP_LOAD * length.powi(3) / (3.0 * e * inertia);
    let shear_modulus = e / (2.0 * (1.0 + nu));
    let shear = TIP_LOAD * length / (SHEAR_COEFFICIENT * shear_modulus * width * thickness);
    let seed = (refinement == 1).then(|| seed_values(arrangement, springs.ks_n_per_m));
    Ok(CantileverRow {
        arrangement: arrangement.name(),
        refinement,
        kn: springs.kn_n_per_m,
        ks: springs.ks_n_per_m,
        diameter: d,
        particles: p.len(),
        clamped: clamped.len(),
        loaded: loaded.len(),
        width,
        length,
        e_theory: e,
        nu_theory: nu,
        tip_displacement_dem: sol.group_displacement[tip.0],
        tip_displacement_slender: slender,
        tip_displacement_timoshenko: slender + shear,
        seed_dem: seed.map(|s| s.0),
        seed_theory: seed.map(|s| s.1),
    })
}

/// All rows: both arrangements, refinements 1, 2, 4, three spring pairs.
pub fn cantilever_rows() -> Result<Vec<CantileverRow>, DemError> {
    let mut rows = Vec::new();
    for arr in Arrangement::ALL {
        for refinement in [1, 2, 4] {
            for (kn, ks) in CANTILEVER_SPRINGS {
                let springs = SpringStiffness {
                    kn_n_per_m: kn,
                    ks_n_per_m: ks,
                };
                rows.push(run_cantilever(arr, refinement, springs)?);
            }
        }
    }
    Ok(rows)
}
