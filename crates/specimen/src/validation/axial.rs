//! Uniform axial compression in plane strain, seed Tables 1–2, eqs. (9)–(10).
//!
//! Boundary conditions (seed Fig. 5), all keeping the block rectangular: the bottom edge on
//! rollers (uy = 0), the left edge on rollers (ux = 0), the top edge tied in uy and loaded with
//! the total force σ·W·t, the right edge tied in ux and free of load. The edges of a
//! triangular packing zig-zag: the particles set back by half a diameter from an edge line are
//! kept on the straight edge of the deforming rectangle by a scaled tie,
//! u = (a − a₀)/(a₁ − a₀)·u_edge, so that uniform strain satisfies every constraint.

use fracfit_dem::constraints::{Component, GroupId, Loads};
use fracfit_dem::linear::solve;
use fracfit_dem::{Constraints, DemError, ElasticProperties, Plane, SpringStiffness};
use serde::Serialize;

use super::{centre_bounds, select, vertical_column_count, vertical_section_width};
use crate::packing::{Arrangement, Lattice, bonded_assembly};

/// Applied vertical stress (compressive), seed: 0.001 units.
pub const AXIAL_STRESS: f64 = 0.001;

/// One row of Tables 1–2 as we compute it.
#[derive(Debug, Clone, Serialize)]
pub struct AxialRow {
    /// "horizontal" or "vertical".
    pub arrangement: &'static str,
    /// 1 for the seed's size, 4 for a block 4× larger each way.
    pub scale: usize,
    /// Normal contact stiffness (units).
    pub kn: f64,
    /// Shear contact stiffness (units).
    pub ks: f64,
    /// Particles in the block.
    pub particles: usize,
    /// Bonds in the block.
    pub bonds: usize,
    /// Section width W used for the stress and for ε_x (units).
    pub width: f64,
    /// Height H between the loaded and supported edges (units).
    pub height: f64,
    /// Lateral displacement of the right edge δx (units).
    pub delta_x: f64,
    /// Vertical displacement of the top edge δy (units, negative in compression).
    pub delta_y: f64,
    /// E from eq. (9).
    pub e_dem: f64,
    /// ν from eq. (10).
    pub nu_dem: f64,
    /// E from eqs. (5)–(6) inverted.
    pub e_theory: f64,
    /// ν from eqs. (5)–(6) inverted.
    pub nu_theory: f64,
    /// The seed's PFC-2D E (scale 1 only).
    pub e_seed: Option<f64>,
    /// The seed's PFC-2D ν (scale 1 only).
    pub nu_seed: Option<f64>,
}

/// The three spring pairs of Tables 1–2.
pub const AXIAL_SPRINGS: [(f64, f64); 3] = [(1.0, 1.0), (1.0, 0.5), (1.0, 0.001)];

fn seed_value(arrangement: Arrangement, ks: f64) -> (f64, f64) {
    let k = AXIAL_SPRINGS.iter().position(|s| s.1 == ks).unwrap_or(0);
    match arrangement {
        Arrangement::Horizontal => [(1.703, 0.046), (1.465, 0.137), (1.101, 0.253)][k],
        Arrangement::Vertical => [(1.722, 0.009), (1.479, 0.123), (1.129, 0.246)][k],
    }
}

/// The block of the seed (scale 1), unit diameter: horizontal W = 16, H = 17.32 (21 rows of
/// 17 and 16); vertical W = 15.29 (18 columns), H = 17 (columns of 18 and 17).
pub fn axial_lattice(arrangement: Arrangement, scale: usize) -> Lattice {
    let s = scale as f64;
    match arrangement {
        Arrangement::Horizontal => Lattice::block(arrangement, 1.0, 16.0 * s, 20 * scale + 1),
        Arrangement::Vertical => {
            let cols = vertical_column_count(15.29 * s, 1.0);
            Lattice::block(arrangement, 1.0, 17.0 * s, cols)
        }
    }
}

/// Runs one axial compression case.
pub fn run_axial(
    arrangement: Arrangement,
    scale: usize,
    springs: SpringStiffness,
) -> Result<AxialRow, DemError> {
    let lattice = axial_lattice(arrangement, scale);
    let cols = lattice.lines.len();
    let asm = bonded_assembly(lattice.particles(), springs, 1.0);
    let p = &asm.particles;
    let (x0, x1, y0, y1) = centre_bounds(p);
    let width = match arrangement {
        Arrangement::Horizontal => x1 - x0,
        Arrangement::Vertical => vertical_section_width(cols, 1.0),
    };
    let height = y1 - y0;

    let mut c = Constraints::free(p.len());
    let top = c.new_group();
    let right = c.new_group();
    let band = 0.75;
    for k in select(p, |_, y| y < y0 + band) {
        affine_edge(&mut c, k, Component::Uy, top, (p.y_m[k] - y0) / height)?;
    }
    for k in select(p, |_, y| y > y1 - band) {
        affine_edge(&mut c, k, Component::Uy, top, (p.y_m[k] - y0) / height)?;
    }
    for k in select(p, |x, _| x < x0 + band) {
        affine_edge(&mut c, k, Component::Ux, right, (p.x_m[k] - x0) / (x1 - x0))?;
    }
    for k in select(p, |x, _| x > x1 - band) {
        affine_edge(&mut c, k, Component::Ux, right, (p.x_m[k] - x0) / (x1 - x0))?;
    }
    let mut loads = Loads::none(p.len(), c.group_count());
    loads.add_group(top, -AXIAL_STRESS * width * asm.thickness_m);
    let sol = solve(&asm, &c, &loads)?;
    let delta_y = sol.group_displacement[top.0];
    let delta_x = sol.group_displacement[right.0];

    // (10): ν = −(H/W)/(δy/δx − H/W), written as r/(r − 1) with r = ε_x/ε_y so that δx = 0
    // (ν = 0) needs no division by zero.
    let r = (delta_x / width) / (delta_y / height);
    let nu_dem = r / (r - 1.0);
    // (9)
    let e_dem = AXIAL_STRESS * (1.0 - nu_dem * nu_dem) * height / delta_y.abs();
    let theory = ElasticProperties::from_springs_per_thickness(springs, Plane::Strain)?;
    let seed = (scale == 1).then(|| seed_value(arrangement, springs.ks_n_per_m));
    Ok(AxialRow {
        arrangement: arrangement.name(),
        scale,
        kn: springs.kn_n_per_m,
        ks: springs.ks_n_per_m,
        particles: p.len(),
        bonds: asm.bonds.len(),
        width,
        height,
        delta_x,
        delta_y,
        e_dem,
        nu_dem,
        e_theory: theory.youngs_modulus_pa,
        nu_theory: theory.poisson_ratio,
        e_seed: seed.map(|s| s.0),
        nu_seed: seed.map(|s| s.1),
    })
}

/// Puts an edge-band DOF on the straight edge of the deforming rectangle: zero on the
/// supported edge, `fraction` of the loaded edge's displacement elsewhere.
fn affine_edge(
    c: &mut Constraints,
    particle: usize,
    comp: Component,
    group: GroupId,
    fraction: f64,
) -> Result<(), DemError> {
    if fraction.abs() < 1e-12 {
        c.prescribe(particle, comp, 0.0)
    } else {
        c.tie_scaled(particle, comp, group, fraction)
    }
}

/// All rows: both arrangements, scales 1 and 4, three spring pairs.
pub fn axial_rows() -> Result<Vec<AxialRow>, DemError> {
    let mut rows = Vec::new();
    for scale in [1, 4] {
        for arr in Arrangement::ALL {
            for (kn, ks) in AXIAL_SPRINGS {
                let springs = SpringStiffness {
                    kn_n_per_m: kn,
                    ks_n_per_m: ks,
                };
                rows.push(run_axial(arr, scale, springs)?);
            }
        }
    }
    Ok(rows)
}
