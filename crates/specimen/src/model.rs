//! A specimen ready to solve, and its crack line: what the builders make and the solvers,
//! crack statistics and pictures read.

use std::collections::BTreeMap;

use fracfit_dem::constraints::GroupId;
use fracfit_dem::element::Element;
use fracfit_dem::quasi_static::{self, GaugeTerm};
use fracfit_dem::{Assembly, Constraints, Particles, SpringStiffness};

use crate::microstructure::{BondPhase, Phase, PhaseCounts};
use crate::packing::{Arrangement, LINE_SPACING};

/// The straight crack path: the line where `normal`-coordinate = `offset_m`, notched from
/// `notch_from_m` to `tip_m` along it and ligament from `tip_m` to `end_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrackLine {
    /// Crack normal, an axis: [0, 1] (crack along x) or [1, 0] (crack along y).
    pub normal: [f64; 2],
    /// Position of the line along the normal (m).
    pub offset_m: f64,
    /// Notch tip, along the line (m).
    pub tip_m: f64,
    /// End of the ligament, along the line (m).
    pub end_m: f64,
    /// Notch width (m).
    pub notch_width_m: f64,
}

impl CrackLine {
    pub(crate) fn across(&self, x: f64, y: f64) -> f64 {
        self.normal[0] * x + self.normal[1] * y - self.offset_m
    }

    fn along(&self, x: f64, y: f64) -> f64 {
        self.normal[1] * x + self.normal[0] * y
    }

    /// True if (x, y) lies in the notch slot.
    pub fn in_notch(&self, x: f64, y: f64) -> bool {
        self.along(x, y) < self.tip_m && self.across(x, y).abs() < 0.5 * self.notch_width_m
    }

    /// True when particles `i` and `j` of `particles` touch across the notch, where they are
    /// never bonded.
    pub fn cuts(&self, particles: &Particles, i: usize, j: usize) -> bool {
        let (xi, yi) = (particles.x_m[i], particles.y_m[i]);
        let (xj, yj) = (particles.x_m[j], particles.y_m[j]);
        self.across(xi, yi) * self.across(xj, yj) < 0.0
            && self.along(0.5 * (xi + xj), 0.5 * (yi + yj)) < self.tip_m
    }

    /// Ligament length (m).
    pub fn ligament_m(&self) -> f64 {
        self.end_m - self.tip_m
    }

    /// A lattice anchor putting the crack line midway between particles: between two lines
    /// when the crack runs along them, between two particles of a line otherwise.
    pub fn anchor(&self, arrangement: Arrangement, radius_m: f64, along_m: f64) -> [f64; 2] {
        let d = 2.0 * radius_m;
        let crack_along_x = self.normal[1] != 0.0;
        let lines_along_x = arrangement == Arrangement::Horizontal;
        let shift = if crack_along_x == lines_along_x {
            0.5 * LINE_SPACING * d
        } else {
            0.25 * d
        };
        let c = self.offset_m + shift;
        if crack_along_x {
            [along_m, c]
        } else {
            [c, along_m]
        }
    }
}

/// A specimen ready to solve.
#[derive(Debug, Clone)]
pub struct Model {
    /// Particle radius the specimen was packed with (m): the scene's, or the SE(B)'s fitted
    /// radius ([`crate::seb::fitted_radius_m`]).
    pub radius_m: f64,
    /// Particles (the specimen's first, then the rigid bodies) and elastic bonds.
    pub assembly: Assembly,
    /// Cohesive bonds and rigid-body contacts.
    pub elements: Vec<Element>,
    /// Supports and ties.
    pub constraints: Constraints,
    /// Group of the load P.
    pub load_group: GroupId,
    /// CMOD gauge.
    pub gauge: Vec<GaugeTerm>,
    /// Specimen particles (rigid bodies excluded).
    pub particles: usize,
    /// Bonds (elastic and cohesive).
    pub bonds: usize,
    /// Cohesive bonds.
    pub cohesive_bonds: usize,
    /// The crack line.
    pub crack: CrackLine,
    /// Thickness (m).
    pub thickness_m: f64,
    /// Largest bond strength (N), the force scale of the tolerance.
    pub max_strength_n: f64,
    /// Packing used.
    pub arrangement: Arrangement,
    /// Elastic bonds that could fail (growing region), with springs and strength (N).
    pub watched: Vec<(usize, usize, SpringStiffness, f64)>,
    /// Phase of each specimen particle (empty for a homogeneous scene).
    pub particle_phase: Vec<Phase>,
    /// Phase of each cohesive element (the first `cohesive_bonds` elements).
    pub cohesive_phase: Vec<BondPhase>,
    /// Phase of each of the assembly's (elastic) bonds.
    pub bond_phase: Vec<BondPhase>,
    /// Bonds per phase.
    pub bond_counts: BTreeMap<BondPhase, usize>,
    /// Particle counts per phase (heterogeneous scenes).
    pub phase_counts: Option<PhaseCounts>,
}

impl Model {
    /// The quasi-static problem of this model, for the solvers.
    pub fn problem(&self) -> quasi_static::Problem<'_> {
        quasi_static::Problem {
            assembly: &self.assembly,
            elements: &self.elements,
            constraints: &self.constraints,
            load_group: self.load_group,
            gauge: &self.gauge,
        }
    }

    /// The bulk group of each assembly bond in a heterogeneous scene, in the order of
    /// [`crate::microstructure::Phases::named`] (empty for a homogeneous one: one group).
    pub fn bulk_groups(&self) -> std::sync::Arc<[u8]> {
        self.bond_phase
            .iter()
            .filter_map(|p| p.index().map(|i| i as u8))
            .collect()
    }
}
