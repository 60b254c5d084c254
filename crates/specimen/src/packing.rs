//! Triangular particle packings (seed Fig. 4) and neighbour bonding.
//!
//! Particles of diameter d sit on straight *lines* with spacing d along the line; neighbouring
//! lines are √3/2·d apart and shifted by d/2. In the **horizontal** arrangement the lines are
//! rows along x (bonds at 0°, ±60°); in the **vertical** one they are columns along y (bonds at
//! 90°, ±30°).

use std::collections::HashMap;

use fracfit_dem::error::require_positive;
use fracfit_dem::{Assembly, Bond, DemError, Particles, SpringStiffness};
use serde::{Deserialize, Serialize};

use crate::error::SceneError;

/// Spacing of neighbouring lines in diameters: √3/2.
pub const LINE_SPACING: f64 = 0.866_025_403_784_438_6;

/// Orientation of the triangular packing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Arrangement {
    /// Rows along x; bonds at 0°, ±60°.
    Horizontal,
    /// Columns along y; bonds at 90°, ±30°.
    Vertical,
}

impl Arrangement {
    /// Lower-case name, as in scene files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Arrangement::Horizontal => "horizontal",
            Arrangement::Vertical => "vertical",
        }
    }

    /// Both arrangements.
    pub const ALL: [Arrangement; 2] = [Arrangement::Horizontal, Arrangement::Vertical];

    /// Maps (position along the line, position across the lines) to (x, y).
    fn to_xy(self, along_m: f64, across_m: f64) -> (f64, f64) {
        match self {
            Arrangement::Horizontal => (along_m, across_m),
            Arrangement::Vertical => (across_m, along_m),
        }
    }

    fn along_across(self, x_m: f64, y_m: f64) -> (f64, f64) {
        match self {
            Arrangement::Horizontal => (x_m, y_m),
            Arrangement::Vertical => (y_m, x_m),
        }
    }
}

/// One line of particles: the first particle's position along the line (in diameters) and how
/// many particles follow at spacing d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSpec {
    /// Position of the first particle along the line, in diameters (0 or 0.5 for a regular
    /// lattice).
    pub first: f64,
    /// Number of particles on the line.
    pub count: usize,
}

/// An explicitly laid-out triangular lattice: line `k` lies at k·√3/2·d across.
#[derive(Debug, Clone, PartialEq)]
pub struct Lattice {
    /// Orientation.
    pub arrangement: Arrangement,
    /// Particle diameter d = 2R (m).
    pub diameter_m: f64,
    /// The lines, in order across the lattice.
    pub lines: Vec<LineSpec>,
}

impl Lattice {
    /// A block whose centres span exactly `extent` diameters along the lines, on `line_count`
    /// lines. For a whole-number extent, lines alternate `extent + 1` particles from 0 and
    /// `extent` from ½; for a half-integer extent, every line has `extent + ½` particles,
    /// alternately from 0 and ½. Either way 2·extent bonds cross between two lines, so the
    /// block carries load like a continuum strip `extent·d` wide.
    pub fn block(
        arrangement: Arrangement,
        diameter_m: f64,
        extent: f64,
        line_count: usize,
    ) -> Self {
        let twice = (2.0 * extent).round() as usize;
        let lines = (0..line_count)
            .map(|k| {
                let odd = k % 2 == 1;
                let first = if odd { 0.5 } else { 0.0 };
                let count = if twice.is_multiple_of(2) {
                    twice / 2 + usize::from(!odd)
                } else {
                    twice.div_ceil(2)
                };
                LineSpec { first, count }
            })
            .collect();
        Self {
            arrangement,
            diameter_m,
            lines,
        }
    }

    /// The particles (radius d/2), line by line.
    pub fn particles(&self) -> Particles {
        let d = self.diameter_m;
        let mut p = Particles::default();
        for (k, line) in self.lines.iter().enumerate() {
            for m in 0..line.count {
                let along = (line.first + m as f64) * d;
                let across = k as f64 * LINE_SPACING * d;
                let (x, y) = self.arrangement.to_xy(along, across);
                p.push(x, y, 0.5 * d);
            }
        }
        p
    }
}

/// An axis-aligned rectangle (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Lower x bound (m).
    pub x_min_m: f64,
    /// Lower y bound (m).
    pub y_min_m: f64,
    /// Upper x bound (m).
    pub x_max_m: f64,
    /// Upper y bound (m).
    pub y_max_m: f64,
}

/// Fills the region `inside(x, y)` within `bounds` with a triangular packing of radius
/// `radius_m`, anchored so that a particle centre sits at (`x_min + R`, `y_min + R`).
/// Particles whose centre lies inside are kept.
pub fn fill_region(
    arrangement: Arrangement,
    radius_m: f64,
    bounds: Rect,
    inside: impl Fn(f64, f64) -> bool,
) -> Result<Particles, DemError> {
    let anchor = [bounds.x_min_m + radius_m, bounds.y_min_m + radius_m];
    fill_region_anchored(arrangement, radius_m, bounds, anchor, inside)
}

/// As [`fill_region`], with a particle centre at `anchor` (x, y in m) and the lattice
/// extended from there in both directions over `bounds`.
pub fn fill_region_anchored(
    arrangement: Arrangement,
    radius_m: f64,
    bounds: Rect,
    anchor: [f64; 2],
    inside: impl Fn(f64, f64) -> bool,
) -> Result<Particles, DemError> {
    require_positive("packing.radius", radius_m)?;
    let w = bounds.x_max_m - bounds.x_min_m;
    let h = bounds.y_max_m - bounds.y_min_m;
    if !(w.is_finite() && h.is_finite()) || w <= 0.0 || h <= 0.0 {
        return Err(DemError::invalid(
            "packing.bounds",
            format!("the region must have a positive size, got {w} × {h} m"),
        ));
    }
    let d = 2.0 * radius_m;
    let s = LINE_SPACING * d;
    let (a0, c0) = arrangement.along_across(anchor[0], anchor[1]);
    let (lo_along, lo_across) = arrangement.along_across(bounds.x_min_m, bounds.y_min_m);
    let (hi_along, hi_across) = arrangement.along_across(bounds.x_max_m, bounds.y_max_m);
    let k_lo = ((lo_across - c0) / s).floor() as i64;
    let k_hi = ((hi_across - c0) / s).ceil() as i64;
    let m_lo = ((lo_along - a0) / d).floor() as i64 - 1;
    let m_hi = ((hi_along - a0) / d).ceil() as i64 + 1;
    let mut p = Particles::default();
    for k in k_lo..=k_hi {
        let across = c0 + k as f64 * s;
        let shift = if k.rem_euclid(2) == 1 { 0.5 * d } else { 0.0 };
        for m in m_lo..=m_hi {
            let along = a0 + shift + m as f64 * d;
            let (x, y) = arrangement.to_xy(along, across);
            let in_box = x >= bounds.x_min_m
                && x <= bounds.x_max_m
                && y >= bounds.y_min_m
                && y <= bounds.y_max_m;
            if in_box && inside(x, y) {
                p.push(x, y, radius_m);
            }
        }
    }
    Ok(p)
}

/// Pairs of particles whose centre distance equals the sum of their radii within a relative
/// `tolerance`: the initial contacts. Pairs come out sorted, i < j. A uniform cell grid keeps
/// this linear in the particle count.
pub fn touching_pairs(particles: &Particles, tolerance: f64) -> Vec<(usize, usize)> {
    let n = particles.len();
    if n == 0 {
        return Vec::new();
    }
    let r_max = particles.radius_m.iter().copied().fold(0.0, f64::max);
    let cell = 2.0 * r_max * (1.0 + tolerance) * 1.0001;
    let key = |k: usize| {
        (
            (particles.x_m[k] / cell).floor() as i64,
            (particles.y_m[k] / cell).floor() as i64,
        )
    };
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for k in 0..n {
        grid.entry(key(k)).or_default().push(k);
    }
    let mut out = Vec::new();
    for i in 0..n {
        let (cx, cy) = key(i);
        for gx in cx - 1..=cx + 1 {
            for gy in cy - 1..=cy + 1 {
                let Some(cands) = grid.get(&(gx, gy)) else {
                    continue;
                };
                for &j in cands {
                    if j <= i {
                        continue;
                    }
                    let dist = (particles.x_m[j] - particles.x_m[i])
                        .hypot(particles.y_m[j] - particles.y_m[i]);
                    let contact = particles.radius_m[i] + particles.radius_m[j];
                    if (dist - contact).abs() <= tolerance * contact {
                        out.push((i, j));
                    }
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// Relative tolerance on the contact distance used to bond a regular packing.
pub const CONTACT_TOLERANCE: f64 = 1e-6;

/// Bonds every touching pair with the same springs.
pub fn bonded_assembly(
    particles: Particles,
    springs: SpringStiffness,
    thickness_m: f64,
) -> Assembly {
    let bonds = touching_pairs(&particles, CONTACT_TOLERANCE)
        .into_iter()
        .map(|(i, j)| Bond { i, j, springs })
        .collect();
    Assembly {
        particles,
        bonds,
        thickness_m,
    }
}

/// The packing must resolve the notch (R ≤ its width) and put at least 10 particles across
/// the ligament; both specimens check this.
pub fn check_resolution(
    radius_mm: f64,
    notch_width_mm: f64,
    ligament_mm: f64,
) -> Result<(), SceneError> {
    if radius_mm > notch_width_mm {
        return Err(SceneError::field(
            "packing.radius_mm",
            format!(
                "{radius_mm} mm is larger than the notch width ({notch_width_mm} mm) allows: the \
                 notch would not be resolved; use R ≤ notch width"
            ),
        ));
    }
    if radius_mm > ligament_mm / 20.0 {
        return Err(SceneError::field(
            "packing.radius_mm",
            format!(
                "{radius_mm} mm leaves fewer than 10 particles across the {ligament_mm} mm ligament"
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interior_particles_have_six_neighbours_in_both_arrangements() {
        for arr in Arrangement::ALL {
            let lat = Lattice::block(arr, 1.0, 8.0, 9);
            let p = lat.particles();
            let pairs = touching_pairs(&p, CONTACT_TOLERANCE);
            let mut deg = vec![0usize; p.len()];
            for (i, j) in &pairs {
                deg[*i] += 1;
                deg[*j] += 1;
            }
            assert_eq!(deg.iter().copied().max(), Some(6), "{arr:?}");
            // Every bond is one diameter long and at a lattice angle.
            for (i, j) in pairs {
                let ang = (p.y_m[j] - p.y_m[i])
                    .atan2(p.x_m[j] - p.x_m[i])
                    .to_degrees();
                let base = if arr == Arrangement::Horizontal {
                    0.0
                } else {
                    30.0
                };
                let off = (ang - base).rem_euclid(60.0);
                assert!(off < 1e-9 || (60.0 - off) < 1e-9, "{arr:?} angle {ang}");
            }
        }
    }

    #[test]
    fn block_extent_matches_request() {
        for (extent, expected_first_line) in [(16.0, 17), (5.5, 6)] {
            let lat = Lattice::block(Arrangement::Horizontal, 1.0, extent, 3);
            assert_eq!(lat.lines[0].count, expected_first_line);
            let p = lat.particles();
            let span = p.x_m.iter().copied().fold(f64::MIN, f64::max)
                - p.x_m.iter().copied().fold(f64::MAX, f64::min);
            assert!((span - extent).abs() < 1e-12);
        }
    }

    #[test]
    fn fill_region_keeps_only_particles_inside_a_disk() {
        let r = 1e-3;
        let bounds = Rect {
            x_min_m: -0.05,
            y_min_m: -0.05,
            x_max_m: 0.05,
            y_max_m: 0.05,
        };
        for arr in Arrangement::ALL {
            let p = fill_region(arr, r, bounds, |x, y| x * x + y * y <= 0.05 * 0.05).unwrap();
            // Area per particle in a triangular packing: 2√3·R².
            let expected = std::f64::consts::PI * 0.05 * 0.05 / (2.0 * 3f64.sqrt() * r * r);
            let n = p.len() as f64;
            assert!(
                (n - expected).abs() / expected < 0.03,
                "{arr:?}: {n} vs {expected}"
            );
            assert!((0..p.len()).all(|k| p.x_m[k].hypot(p.y_m[k]) <= 0.05 + 1e-12));
        }
    }

    #[test]
    fn fill_region_rejects_bad_radius_naming_the_field() {
        let b = Rect {
            x_min_m: 0.0,
            y_min_m: 0.0,
            x_max_m: 1.0,
            y_max_m: 1.0,
        };
        for r in [-1.0, 0.0, f64::NAN] {
            let e = fill_region(Arrangement::Horizontal, r, b, |_, _| true).unwrap_err();
            assert!(e.to_string().contains("packing.radius"), "{e}");
        }
        let bad = Rect { x_max_m: -1.0, ..b };
        let e = fill_region(Arrangement::Vertical, 0.1, bad, |_, _| true).unwrap_err();
        assert!(e.to_string().contains("packing.bounds"), "{e}");
    }
}
