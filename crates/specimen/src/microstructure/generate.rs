//! Generated microstructures: random polygonal aggregates placed on the particle lattice by a
//! gradation, coarsest first (random sequential addition), each kept a least mastic gap from
//! the others; then air voids cut from the mastic as small clusters. Everything is drawn
//! from one seeded generator, so a seed repeats bit for bit.

use fracfit_dem::Particles;

use super::{GeneratedSpec, Phase, PhaseMap};
use crate::packing::Rect;
use crate::rng::Rng;

/// Consecutive failed placements after which a size class is given up.
const MAX_FAILURES: usize = 300;

/// A uniform grid of particle indices, for queries over a box.
#[derive(Debug)]
pub struct Grid {
    cell_m: f64,
    x0_m: f64,
    y0_m: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<usize>>,
}

impl Grid {
    /// Bins the particles into cells of `cell_m`.
    pub fn new(particles: &Particles, bounds: Rect, cell_m: f64) -> Self {
        let nx = (((bounds.x_max_m - bounds.x_min_m) / cell_m).ceil() as usize).max(1) + 1;
        let ny = (((bounds.y_max_m - bounds.y_min_m) / cell_m).ceil() as usize).max(1) + 1;
        let mut grid = Self {
            cell_m,
            x0_m: bounds.x_min_m,
            y0_m: bounds.y_min_m,
            nx,
            ny,
            cells: vec![Vec::new(); nx * ny],
        };
        for k in 0..particles.len() {
            let (cx, cy) = grid.cell(particles.x_m[k], particles.y_m[k]);
            grid.cells[cy * nx + cx].push(k);
        }
        grid
    }

    fn cell(&self, x: f64, y: f64) -> (usize, usize) {
        let cx = ((x - self.x0_m) / self.cell_m).floor().max(0.0) as usize;
        let cy = ((y - self.y0_m) / self.cell_m).floor().max(0.0) as usize;
        (cx.min(self.nx - 1), cy.min(self.ny - 1))
    }

    /// Particles in the cells overlapping the box [x0, x1] × [y0, y1].
    pub fn query(&self, lo: [f64; 2], hi: [f64; 2], out: &mut Vec<usize>) {
        out.clear();
        let (ax, ay) = self.cell(lo[0], lo[1]);
        let (bx, by) = self.cell(hi[0], hi[1]);
        for cy in ay..=by {
            for cx in ax..=bx {
                out.extend_from_slice(&self.cells[cy * self.nx + cx]);
            }
        }
    }
}

/// A closed polygon (m).
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    /// Vertices, counter-clockwise.
    pub vertices: Vec<[f64; 2]>,
}

impl Polygon {
    /// A random star-shaped stone of about `size_m` across at `centre`: 5–9 vertices at
    /// jittered angles and radii 0.35–0.5 of the size.
    pub fn stone(rng: &mut Rng, centre: [f64; 2], size_m: f64) -> Self {
        let n = 5 + rng.below(5);
        let step = std::f64::consts::TAU / n as f64;
        let turn = rng.range(0.0, std::f64::consts::TAU);
        let vertices = (0..n)
            .map(|k| {
                let angle = turn + step * (k as f64 + rng.range(-0.3, 0.3));
                let r = size_m * rng.range(0.35, 0.5);
                [centre[0] + r * angle.cos(), centre[1] + r * angle.sin()]
            })
            .collect();
        Self { vertices }
    }

    /// Bounding box, grown by `margin_m`.
    pub fn bounds(&self, margin_m: f64) -> ([f64; 2], [f64; 2]) {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for v in &self.vertices {
            for a in 0..2 {
                lo[a] = lo[a].min(v[a] - margin_m);
                hi[a] = hi[a].max(v[a] + margin_m);
            }
        }
        (lo, hi)
    }

    /// Even–odd point-in-polygon test.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let n = self.vertices.len();
        let mut inside = false;
        for k in 0..n {
            let a = self.vertices[k];
            let b = self.vertices[(k + 1) % n];
            if (a[1] > p[1]) != (b[1] > p[1]) {
                let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
                if p[0] < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Distance from `p` to the polygon's boundary (m).
    pub fn edge_distance(&self, p: [f64; 2]) -> f64 {
        let n = self.vertices.len();
        (0..n)
            .map(|k| segment_distance(p, self.vertices[k], self.vertices[(k + 1) % n]))
            .fold(f64::INFINITY, f64::min)
    }
}

fn segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
}

/// One size class of the gradation: stones between two sieves and the share of the
/// aggregate area they take.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SizeClass {
    lower_m: f64,
    upper_m: f64,
    share: f64,
}

/// Size classes coarser than the smallest aggregate, coarsest first, shares summing to 1.
fn size_classes(spec: &GeneratedSpec) -> Vec<SizeClass> {
    let smallest_m = 1e-3 * spec.smallest_aggregate_mm;
    let mut classes: Vec<SizeClass> = spec
        .gradation
        .windows(2)
        .filter(|w| 1e-3 * w[1].sieve_mm >= smallest_m * (1.0 - 1e-9))
        .map(|w| SizeClass {
            lower_m: 1e-3 * w[1].sieve_mm,
            upper_m: 1e-3 * w[0].sieve_mm,
            share: w[0].passing_pct - w[1].passing_pct,
        })
        .filter(|c| c.share > 0.0)
        .collect();
    let total: f64 = classes.iter().map(|c| c.share).sum();
    for c in &mut classes {
        c.share /= total;
    }
    classes
}

/// Where aggregates have been placed.
struct Placement<'a> {
    particles: &'a Particles,
    grid: Grid,
    phase: Vec<Phase>,
    /// Mastic particles within the least gap of an aggregate: no other stone may take them.
    blocked: Vec<bool>,
    gap_m: f64,
    scratch: Vec<usize>,
    members: Vec<usize>,
}

impl Placement<'_> {
    fn point(&self, k: usize) -> [f64; 2] {
        [self.particles.x_m[k], self.particles.y_m[k]]
    }

    /// Places the stone if every particle inside it is free; returns how many it took.
    fn try_place(&mut self, stone: &Polygon) -> usize {
        let (lo, hi) = stone.bounds(0.0);
        self.grid.query(lo, hi, &mut self.scratch);
        self.members.clear();
        for &k in &self.scratch {
            if stone.contains(self.point(k)) {
                if self.phase[k] != Phase::Mastic || self.blocked[k] {
                    return 0;
                }
                self.members.push(k);
            }
        }
        for &k in &self.members {
            self.phase[k] = Phase::Aggregate;
        }
        let (lo, hi) = stone.bounds(self.gap_m);
        self.grid.query(lo, hi, &mut self.scratch);
        for &k in &self.scratch {
            let p = self.point(k);
            if self.phase[k] == Phase::Mastic
                && !stone.contains(p)
                && stone.edge_distance(p) <= self.gap_m
            {
                self.blocked[k] = true;
            }
        }
        self.members.len()
    }
}

/// Assigns aggregate, mastic and void to the particles filling `bounds`.
pub fn assign(spec: &GeneratedSpec, particles: &Particles, bounds: Rect) -> PhaseMap {
    let n = particles.len();
    let radius_m = particles.radius_m.first().copied().unwrap_or(0.0);
    let mut rng = Rng::new(spec.seed);
    let mut place = Placement {
        particles,
        grid: Grid::new(particles, bounds, 2.0 * radius_m.max(1e-6)),
        phase: vec![Phase::Mastic; n],
        blocked: vec![false; n],
        gap_m: 1e-3 * spec.min_gap_mm,
        scratch: Vec::new(),
        members: Vec::new(),
    };
    let target = spec.aggregate_area_fraction * n as f64;
    let mut aggregates = 0;
    for class in size_classes(spec) {
        let class_target = class.share * target;
        let mut class_taken = 0usize;
        let mut failures = 0;
        while (class_taken as f64) < class_target && failures < MAX_FAILURES {
            let centre = [
                rng.range(bounds.x_min_m, bounds.x_max_m),
                rng.range(bounds.y_min_m, bounds.y_max_m),
            ];
            let size = rng.range(class.lower_m, class.upper_m);
            let stone = Polygon::stone(&mut rng, centre, size);
            match place.try_place(&stone) {
                0 => failures += 1,
                m => {
                    failures = 0;
                    class_taken += m;
                    aggregates += 1;
                }
            }
        }
    }
    let mut phase = place.phase;
    cut_voids(spec, particles, &place.grid, &mut rng, &mut phase);
    PhaseMap { phase, aggregates }
}

/// Removes mastic particles in clusters of `void_cluster_mm` until `air_voids` of the
/// particles are void.
fn cut_voids(
    spec: &GeneratedSpec,
    particles: &Particles,
    grid: &Grid,
    rng: &mut Rng,
    phase: &mut [Phase],
) {
    let n = particles.len();
    let target = (spec.air_voids * n as f64).round() as usize;
    let half_m = 0.5e-3 * spec.void_cluster_mm;
    let mut removed = 0;
    let mut scratch = Vec::new();
    let mut attempts = 0;
    while removed < target && attempts < 100 * target.max(1) {
        attempts += 1;
        let k = rng.below(n);
        if phase[k] != Phase::Mastic {
            continue;
        }
        let (x, y) = (particles.x_m[k], particles.y_m[k]);
        grid.query(
            [x - half_m, y - half_m],
            [x + half_m, y + half_m],
            &mut scratch,
        );
        for &j in &scratch {
            let near = (particles.x_m[j] - x).hypot(particles.y_m[j] - y) <= half_m;
            if near && phase[j] == Phase::Mastic && removed < target {
                phase[j] = Phase::Void;
                removed += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_contains_its_centre_and_not_a_far_point() {
        let sq = Polygon {
            vertices: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        };
        assert!(sq.contains([0.5, 0.5]));
        assert!(!sq.contains([1.5, 0.5]));
        assert!((sq.edge_distance([1.5, 0.5]) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn the_default_gradation_has_five_coarse_classes_summing_to_one() {
        let classes = size_classes(&GeneratedSpec::default());
        assert_eq!(classes.len(), 5);
        let total: f64 = classes.iter().map(|c| c.share).sum();
        assert!((total - 1.0).abs() < 1e-12);
        assert!(classes[0].upper_m > classes[4].upper_m);
    }
}
