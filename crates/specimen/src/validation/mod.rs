//! The seed paper's validation scenes, Tables 1–5.
//!
//! The seed's scenes are dimensionless ("units"): they are run here with metres, newtons and a
//! thickness of 1 m, so a spring constant per unit thickness equals the spring constant.
//! [`strip`] is the micro ↔ macro check of the fracture rule (a pulled strip, SI, real units).
//!
//! **Section width of a lattice block.** A continuum strip of width W carries σ·W; a lattice
//! block carries the sum of its crossing bonds. In the horizontal arrangement with centres
//! spanning W along the rows, 2·W/d equal bonds cross every row gap, exactly the strip's share,
//! so W is the centre extent. In the vertical arrangement N columns at spacing s = √3/2·d are
//! crossed by N column bonds and N − 1 diagonals that carry half as much in uniform strain, so
//! W = (N − 1/3)·s. With N = 18 that is the seed's W = 15.29.

pub mod axial;
pub mod cantilever;
pub mod strip;
pub mod table5;

use fracfit_dem::Particles;

use crate::packing::LINE_SPACING;

pub use axial::{AxialRow, axial_rows, run_axial};
pub use cantilever::{CantileverRow, cantilever_rows, run_cantilever};
pub use table5::{Table5Row, table5_rows};

/// Section width of `count` columns of the vertical arrangement, see the module docs.
pub fn vertical_section_width(count: usize, diameter_m: f64) -> f64 {
    (count as f64 - 1.0 / 3.0) * LINE_SPACING * diameter_m
}

/// Number of vertical columns whose section width is nearest to `width_m`.
pub fn vertical_column_count(width_m: f64, diameter_m: f64) -> usize {
    (width_m / (LINE_SPACING * diameter_m) + 1.0 / 3.0).round() as usize
}

/// Indices of particles satisfying `pred(x, y)`.
pub(crate) fn select(p: &Particles, pred: impl Fn(f64, f64) -> bool) -> Vec<usize> {
    (0..p.len()).filter(|&k| pred(p.x_m[k], p.y_m[k])).collect()
}

/// Bounds of the particle centres: (x_min, x_max, y_min, y_max).
pub(crate) fn centre_bounds(p: &Particles) -> (f64, f64, f64, f64) {
    let fold = |v: &[f64]| {
        v.iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)))
    };
    let (x0, x1) = fold(&p.x_m);
    let (y0, y1) = fold(&p.y_m);
    (x0, x1, y0, y1)
}

/// Relative error |a − b| / |b|.
pub fn relative_error(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}
