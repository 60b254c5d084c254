//! New contacts found automatically: a uniform cell grid filled by counting sort finds the
//! pairs within a margin of touching, rebuilt only when some particle has moved more than
//! half the margin since the last build. Pairs already linked by a bond or element are
//! skipped (a failed bond already acts as a contact). A found pair uses the same frictional
//! contact law as the quasi-static solver, on the current geometry: the normal gap is the
//! centre distance minus the radii, and the shear displacement accumulates each step.

use std::collections::HashSet;

use super::Dynamics;
use crate::contact::ContactState;

/// A pair near contact, with its shear history.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    /// First particle (i < j).
    pub i: usize,
    /// Second particle.
    pub j: usize,
    /// Shear displacement accumulated while near (m).
    pub shear_m: f64,
    /// The law's state (slip, friction work).
    pub state: ContactState,
}

/// The detector's memory between steps.
#[derive(Debug, Clone, Default)]
pub struct Detector {
    /// Pairs linked by a bond or element (never detected).
    pub linked: HashSet<(usize, usize)>,
    /// Positions at the last rebuild.
    pub built_at: Vec<[f64; 2]>,
    /// Pairs near contact.
    pub touches: Vec<Touch>,
    /// Grid rebuilds so far.
    pub rebuilds: usize,
    /// Friction work of pairs that have since separated and been dropped (J).
    pub dropped_friction_j: f64,
}

/// Current centre of particle `k`.
pub fn position(d: &Dynamics<'_>, k: usize) -> [f64; 2] {
    let p = &d.assembly.particles;
    [p.x_m[k] + d.u.x[k], p.y_m[k] + d.u.y[k]]
}

/// Search margin (m): half the smallest radius.
pub fn margin_m(d: &Dynamics<'_>) -> f64 {
    0.5 * d
        .assembly
        .particles
        .radius_m
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// Rebuilds the near pairs if any particle moved more than half the margin.
pub fn refresh(d: &mut Dynamics<'_>) {
    if d.settings.contact.is_none() {
        return;
    }
    let margin = margin_m(d);
    let n = d.mass_kg.len();
    let moved = d.detector.built_at.len() != n
        || (0..n).any(|k| {
            let p = position(d, k);
            let q = d.detector.built_at[k];
            (p[0] - q[0]).hypot(p[1] - q[1]) > 0.5 * margin
        });
    if !moved {
        return;
    }
    let positions: Vec<[f64; 2]> = (0..n).map(|k| position(d, k)).collect();
    let pairs = near_pairs(&positions, &d.assembly.particles.radius_m, 2.0 * margin);
    let old: std::collections::HashMap<(usize, usize), Touch> = d
        .detector
        .touches
        .iter()
        .map(|t| ((t.i, t.j), *t))
        .collect();
    let kept: HashSet<(usize, usize)> = pairs.iter().copied().collect();
    d.detector.dropped_friction_j += old
        .iter()
        .filter(|(k, _)| !kept.contains(k))
        .map(|(_, t)| t.state.friction_j)
        .sum::<f64>();
    d.detector.touches = pairs
        .into_iter()
        .filter(|p| !d.detector.linked.contains(p))
        .map(|(i, j)| {
            old.get(&(i, j)).copied().unwrap_or(Touch {
                i,
                j,
                shear_m: 0.0,
                state: ContactState::default(),
            })
        })
        .collect();
    d.detector.built_at = positions;
    d.detector.rebuilds += 1;
}

/// Pairs (i < j, sorted) whose gap is below `margin_m`, by a cell grid and counting sort.
pub fn near_pairs(positions: &[[f64; 2]], radius_m: &[f64], margin_m: f64) -> Vec<(usize, usize)> {
    let n = positions.len();
    if n == 0 {
        return Vec::new();
    }
    let r_max = radius_m.iter().copied().fold(0.0, f64::max);
    let cell = 2.0 * r_max + margin_m;
    let (x0, y0) = positions
        .iter()
        .fold((f64::MAX, f64::MAX), |(a, b), p| (a.min(p[0]), b.min(p[1])));
    let (x1, y1) = positions
        .iter()
        .fold((f64::MIN, f64::MIN), |(a, b), p| (a.max(p[0]), b.max(p[1])));
    let nx = (((x1 - x0) / cell) as usize + 1).max(1);
    let ny = (((y1 - y0) / cell) as usize + 1).max(1);
    let cell_of = |p: &[f64; 2]| {
        let cx = (((p[0] - x0) / cell) as usize).min(nx - 1);
        let cy = (((p[1] - y0) / cell) as usize).min(ny - 1);
        (cx, cy)
    };
    // Counting sort of particles by cell.
    let mut start = vec![0usize; nx * ny + 1];
    for p in positions {
        let (cx, cy) = cell_of(p);
        start[cy * nx + cx + 1] += 1;
    }
    for c in 0..nx * ny {
        start[c + 1] += start[c];
    }
    let mut fill = start.clone();
    let mut sorted = vec![0usize; n];
    for (k, p) in positions.iter().enumerate() {
        let (cx, cy) = cell_of(p);
        let c = cy * nx + cx;
        sorted[fill[c]] = k;
        fill[c] += 1;
    }
    let mut pairs = Vec::new();
    for (i, p) in positions.iter().enumerate() {
        let (cx, cy) = cell_of(p);
        for gy in cy.saturating_sub(1)..=(cy + 1).min(ny - 1) {
            for gx in cx.saturating_sub(1)..=(cx + 1).min(nx - 1) {
                let c = gy * nx + gx;
                for &j in &sorted[start[c]..start[c + 1]] {
                    if j <= i {
                        continue;
                    }
                    let q = positions[j];
                    let gap = (q[0] - p[0]).hypot(q[1] - p[1]) - radius_m[i] - radius_m[j];
                    if gap < margin_m {
                        pairs.push((i, j));
                    }
                }
            }
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Adds the shear displacement of the step just taken to every near pair:
/// Δs = t·(Δuⱼ − Δuᵢ) − Rᵢ·Δθᵢ − Rⱼ·Δθⱼ, with Δ = v·Δt.
pub fn accumulate_shear(d: &mut Dynamics<'_>) {
    let dt = d.last_dt_s;
    let r = &d.assembly.particles.radius_m;
    let mut touches = std::mem::take(&mut d.detector.touches);
    for t in &mut touches {
        let (pi, pj) = (position(d, t.i), position(d, t.j));
        let (dx, dy) = (pj[0] - pi[0], pj[1] - pi[1]);
        let len = dx.hypot(dy);
        if len <= 0.0 {
            continue;
        }
        let (tx, ty) = (-dy / len, dx / len);
        let dvx = d.v.x[t.j] - d.v.x[t.i];
        let dvy = d.v.y[t.j] - d.v.y[t.i];
        let spin = r[t.i] * d.v.theta[t.i] + r[t.j] * d.v.theta[t.j];
        t.shear_m += (tx * dvx + ty * dvy - spin) * dt;
    }
    d.detector.touches = touches;
}
