//! Bond failures as events, and the statistics of the crack they make.
//!
//! - The **main crack** is the cluster of failed bonds (midpoints within 3 d of each other,
//!   d the particle diameter, so that a bridging ligament does not split it) that holds the failure nearest the notch tip; failed bonds
//!   outside it are **microcracks**.
//! - Its **path** runs through bins of width d along the crack line: in each bin the failed
//!   bonds split into strands wherever they lie more than 2 d apart across the line, and the
//!   path follows the strand nearest the previous bin's. The **length** is that polyline's;
//!   the **tortuosity** is the length over the straight distance it covers (1 for a straight
//!   crack); a **branch** starts in each bin that holds more strands than the bin before.

use std::collections::BTreeMap;

use fracfit_dem::quasi_static::Failure;
use serde::Serialize;

use crate::microstructure::BondPhase;
use crate::microstructure::generate::Grid;
use crate::model::Model;
use crate::packing::Rect;

/// One bond failure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CrackEvent {
    /// Step of the run.
    pub step: usize,
    /// CMOD when it failed (mm).
    pub cmod_mm: f64,
    /// Force when it failed (N).
    pub force_n: f64,
    /// Bond midpoint (mm).
    pub x_mm: f64,
    /// Bond midpoint (mm).
    pub y_mm: f64,
    /// Direction of the bond (degrees from x).
    pub bond_angle_deg: f64,
    /// Phase of the bond.
    pub phase: BondPhase,
    /// `"tension"` when opening dominated the effective opening at failure, else `"shear"`.
    pub mode: &'static str,
    /// Sliding share of the effective opening at failure (0–1).
    pub shear_share: f64,
    /// Part of the main crack (else a microcrack).
    pub main_crack: bool,
}

/// Crack statistics at the end of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct CrackSummary {
    /// Failed bonds per phase.
    pub failed_by_phase: BTreeMap<String, usize>,
    /// Failed in tension mode.
    pub failed_tension: usize,
    /// Failed in shear mode.
    pub failed_shear: usize,
    /// Failed bonds in the main crack.
    pub main_crack_bonds: usize,
    /// Failed bonds away from the main crack.
    pub microcracks: usize,
    /// Length of the main crack's path (mm).
    pub main_crack_length_mm: f64,
    /// Straight distance the main crack covers along the crack line (mm).
    pub main_crack_extent_mm: f64,
    /// Path length over extent (1 for a straight crack).
    pub tortuosity: f64,
    /// Branches of the main crack.
    pub branches: usize,
}

/// Events and statistics of the failures of a run of `model`.
pub fn analyse(model: &Model, failures: &[Failure]) -> (Vec<CrackEvent>, CrackSummary) {
    let p = &model.assembly.particles;
    let d = 2.0 * p.radius_m.first().copied().unwrap_or(1e-3);
    let mids: Vec<[f64; 2]> = failures
        .iter()
        .map(|f| {
            let e = &model.elements[f.element];
            [
                0.5 * (p.x_m[e.i] + p.x_m[e.j]),
                0.5 * (p.y_m[e.i] + p.y_m[e.j]),
            ]
        })
        .collect();
    let crack = &model.crack;
    let along = |m: &[f64; 2]| crack.normal[1] * m[0] + crack.normal[0] * m[1];
    let across = |m: &[f64; 2]| crack.normal[0] * m[0] + crack.normal[1] * m[1] - crack.offset_m;
    let main = main_cluster(&mids, d, |m| (along(m) - crack.tip_m).hypot(across(m)));
    let mut summary = CrackSummary::default();
    let mut events = Vec::with_capacity(failures.len());
    for ((f, m), &in_main) in failures.iter().zip(&mids).zip(&main) {
        let e = &model.elements[f.element];
        let bond_angle_deg = (p.y_m[e.j] - p.y_m[e.i])
            .atan2(p.x_m[e.j] - p.x_m[e.i])
            .to_degrees();
        let phase = model
            .cohesive_phase
            .get(f.element)
            .copied()
            .unwrap_or(BondPhase::Homogeneous);
        let mode = if f.shear_share > 0.5 {
            "shear"
        } else {
            "tension"
        };
        *summary
            .failed_by_phase
            .entry(phase.name().to_string())
            .or_default() += 1;
        match mode {
            "shear" => summary.failed_shear += 1,
            _ => summary.failed_tension += 1,
        }
        events.push(CrackEvent {
            step: f.step,
            cmod_mm: 1e3 * f.cmod_m,
            force_n: f.force_n,
            x_mm: 1e3 * m[0],
            y_mm: 1e3 * m[1],
            bond_angle_deg,
            phase,
            mode,
            shear_share: f.shear_share,
            main_crack: in_main,
        });
    }
    let path: Vec<(f64, f64)> = mids
        .iter()
        .zip(&main)
        .filter(|(_, m)| **m)
        .map(|(x, _)| (along(x), across(x)))
        .collect();
    summary.main_crack_bonds = path.len();
    summary.microcracks = failures.len() - path.len();
    let shape = path_shape(&path, d);
    summary.main_crack_length_mm = 1e3 * shape.length_m;
    summary.main_crack_extent_mm = 1e3 * shape.extent_m;
    summary.tortuosity = if shape.extent_m > 0.0 {
        shape.length_m / shape.extent_m
    } else {
        0.0
    };
    summary.branches = shape.branches;
    (events, summary)
}

/// Marks the failures in the cluster that holds the one with the least `distance`.
fn main_cluster(mids: &[[f64; 2]], d: f64, distance: impl Fn(&[f64; 2]) -> f64) -> Vec<bool> {
    let n = mids.len();
    let Some(seed) = (0..n).min_by(|&a, &b| distance(&mids[a]).total_cmp(&distance(&mids[b])))
    else {
        return Vec::new();
    };
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for m in mids {
        for a in 0..2 {
            lo[a] = lo[a].min(m[a]);
            hi[a] = hi[a].max(m[a]);
        }
    }
    let points = fracfit_dem::Particles {
        x_m: mids.iter().map(|m| m[0]).collect(),
        y_m: mids.iter().map(|m| m[1]).collect(),
        radius_m: vec![0.0; n],
    };
    let reach = 3.0 * d;
    let bounds = Rect {
        x_min_m: lo[0],
        y_min_m: lo[1],
        x_max_m: hi[0],
        y_max_m: hi[1],
    };
    let grid = Grid::new(&points, bounds, reach);
    let mut in_main = vec![false; n];
    in_main[seed] = true;
    let mut stack = vec![seed];
    let mut near = Vec::new();
    while let Some(k) = stack.pop() {
        let m = mids[k];
        grid.query(
            [m[0] - reach, m[1] - reach],
            [m[0] + reach, m[1] + reach],
            &mut near,
        );
        for &j in &near {
            if !in_main[j] && (mids[j][0] - m[0]).hypot(mids[j][1] - m[1]) <= reach {
                in_main[j] = true;
                stack.push(j);
            }
        }
    }
    in_main
}

#[derive(Debug, Default)]
struct Shape {
    length_m: f64,
    extent_m: f64,
    branches: usize,
}

/// Path length, extent and branches of points (along, across) binned by `d` along the line.
fn path_shape(points: &[(f64, f64)], d: f64) -> Shape {
    let mut bins: BTreeMap<i64, Vec<f64>> = BTreeMap::new();
    for &(s, c) in points {
        bins.entry((s / d).floor() as i64).or_default().push(c);
    }
    let mut shape = Shape::default();
    let mut last: Option<(f64, f64, usize)> = None;
    let mut first_s = None;
    for (&bin, cs) in &mut bins {
        cs.sort_by(f64::total_cmp);
        let mut strands: Vec<(f64, usize)> = Vec::new();
        let mut prev = f64::NEG_INFINITY;
        for &c in cs.iter() {
            match strands.last_mut() {
                Some((sum, count)) if c - prev <= 2.0 * d => {
                    *sum += c;
                    *count += 1;
                }
                _ => strands.push((c, 1)),
            }
            prev = c;
        }
        let centres: Vec<f64> = strands.iter().map(|(s, n)| s / *n as f64).collect();
        let s = (bin as f64 + 0.5) * d;
        first_s.get_or_insert(s);
        let c = match last {
            Some((_, lc, _)) => centres
                .iter()
                .copied()
                .min_by(|a, b| (a - lc).abs().total_cmp(&(b - lc).abs()))
                .unwrap_or(lc),
            None => centres[0],
        };
        if let Some((ls, lc, lstrands)) = last {
            shape.length_m += (s - ls).hypot(c - lc);
            shape.branches += centres.len().saturating_sub(lstrands);
        }
        last = Some((s, c, centres.len()));
    }
    if let (Some(a), Some((b, _, _))) = (first_s, last) {
        shape.extent_m = b - a;
    }
    shape
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_crack_has_tortuosity_one_and_no_branches() {
        let pts: Vec<(f64, f64)> = (0..50).map(|k| (k as f64 * 1e-3, 0.0)).collect();
        let s = path_shape(&pts, 1e-3);
        assert!((s.length_m / s.extent_m - 1.0).abs() < 1e-12);
        assert_eq!(s.branches, 0);
    }

    #[test]
    fn a_zigzag_crack_is_longer_than_its_extent_and_a_fork_is_a_branch() {
        let zig: Vec<(f64, f64)> = (0..50)
            .map(|k| (k as f64 * 1e-3, if k % 2 == 0 { 0.0 } else { 1e-3 }))
            .collect();
        let s = path_shape(&zig, 1e-3);
        assert!(s.length_m / s.extent_m > 1.3, "{s:?}");
        let mut fork: Vec<(f64, f64)> = (0..20).map(|k| (k as f64 * 1e-3, 0.0)).collect();
        fork.extend((20..40).flat_map(|k| [(k as f64 * 1e-3, 0.0), (k as f64 * 1e-3, 6e-3)]));
        assert_eq!(path_shape(&fork, 1e-3).branches, 1);
    }
}
