//! Micro ↔ macro check: a bonded strip pulled uniaxially across a straight line of cohesive
//! bonds, in both packings and both crack orientations. It must peak at the tensile strength
//! and dissipate Gf per unit crack area (the rule is in [`crate::fracture`]).
//!
//! The line of cohesive bonds plays the part of the ligament: the strip is pulled by its two
//! ends (one end held along the pull, the other tied to the load), opening-controlled by a
//! gauge across the line so the softening branch is followed.

use fracfit_dem::constraints::Component;
use fracfit_dem::quasi_static::{self, GaugeTerm, Settings};
use fracfit_dem::{Assembly, Constraints};

use crate::build::bonds::{BondRules, Plan, WorkRule, bond_packing, fracture_inputs, nearest};
use crate::build::support::gauge_pair;
use crate::model::CrackLine;
use crate::outcome::SimulateError;
use crate::packing::{Arrangement, LINE_SPACING, Lattice};
use crate::scene::{FractureRegion, Scene, SceneError};
use crate::validation::vertical_section_width;

/// Which way the crack runs relative to the packing's lines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrackOrientation {
    /// Along the lines: the pull is across them.
    AlongLines,
    /// Across the lines: the pull is along them.
    AcrossLines,
}

/// The outcome of one pulled strip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StripResult {
    /// Peak stress P/(width·t) over the input strength (–).
    pub strength_ratio: f64,
    /// Dissipated energy over (Gf·width·t) at the end (–).
    pub energy_ratio: f64,
    /// Energy balance error, largest over the steps (–).
    pub energy_balance_error: f64,
    /// Cohesive bonds on the line.
    pub cohesive_bonds: usize,
    /// Failed at the end.
    pub failed_bonds: usize,
}

/// Pulls a strip of `scene`'s material and packing radius (`scene.packing.arrangement` or
/// horizontal) with `extent` particle diameters along the lines and `lines` lines.
pub fn run_strip(
    scene: &Scene,
    orientation: CrackOrientation,
    extent: usize,
    lines: usize,
) -> Result<StripResult, SimulateError> {
    let arrangement = scene.packing.arrangement.unwrap_or(Arrangement::Horizontal);
    let radius = crate::scene::mm(scene.packing.radius_mm);
    let d = 2.0 * radius;
    let t = crate::scene::mm(scene.specimen.thickness_mm());
    let particles = Lattice::block(arrangement, d, extent as f64, lines).particles();
    let s = LINE_SPACING * d;
    // Along/across ↔ x/y, and the crack in along/across coordinates.
    let to_xy = |along: f64, across: f64| match arrangement {
        Arrangement::Horizontal => [along, across],
        Arrangement::Vertical => [across, along],
    };
    let along_axis = to_xy(1.0, 0.0);
    let across_axis = to_xy(0.0, 1.0);
    let (normal, offset, width) = match orientation {
        CrackOrientation::AlongLines => (
            across_axis,
            (0.5 * (lines as f64 - 1.0)).floor() * s + 0.5 * s,
            extent as f64 * d,
        ),
        CrackOrientation::AcrossLines => (
            along_axis,
            ((extent / 2) as f64 + 0.25) * d,
            vertical_section_width(lines, d),
        ),
    };
    let crack = CrackLine {
        normal,
        offset_m: offset,
        tip_m: f64::NEG_INFINITY,
        end_m: width,
        notch_width_m: 0.0,
    };
    let rule = fracture_inputs(scene, t)?;
    let plan = Plan {
        region: FractureRegion::Ligament,
        arrangement,
        work_rule: WorkRule::PerCrossing,
        growth: None,
    };
    let bonds = bond_packing(&particles, &crack, &BondRules::Homogeneous(rule), &plan)?;
    let pull = if normal[0] != 0.0 {
        Component::Ux
    } else {
        Component::Uy
    };
    let side = if normal[0] != 0.0 {
        Component::Uy
    } else {
        Component::Ux
    };
    let coord = |k: usize| normal[0] * particles.x_m[k] + normal[1] * particles.y_m[k];
    let n = particles.len();
    let lo = (0..n).map(coord).fold(f64::INFINITY, f64::min);
    let hi = (0..n).map(coord).fold(f64::NEG_INFINITY, f64::max);
    let mut constraints = Constraints::free(n);
    let group = constraints.new_group();
    let mut held = None;
    for k in 0..n {
        if coord(k) < lo + 0.6 * d {
            constraints.prescribe(k, pull, 0.0)?;
            held.get_or_insert(k);
        } else if coord(k) > hi - 0.6 * d {
            constraints.tie(k, pull, group)?;
        }
    }
    if let Some(k) = held {
        constraints.prescribe(k, side, 0.0)?;
    }
    let centre = 0.5 * width;
    let at = |sign: f64| {
        let p = [
            normal[0] * (offset + sign * 0.5 * s) + normal[1] * centre,
            normal[1] * (offset + sign * 0.5 * s) + normal[0] * centre,
        ];
        nearest(&particles, n, p, |x, y| {
            sign * (normal[0] * x + normal[1] * y - offset) > 0.0
        })
    };
    let (Some(above), Some(below)) = (at(1.0), at(-1.0)) else {
        return Err(SceneError::field("strip", "no particles either side of the crack").into());
    };
    let gauge: Vec<GaugeTerm> = gauge_pair(above, below, pull);
    let cohesive_bonds = bonds.cohesive.len();
    let assembly = Assembly {
        particles,
        bonds: bonds.elastic,
        thickness_m: t,
    };
    let peak_estimate_n = scene.material.strength_mpa * 1e6 * width * t;
    let settings = Settings {
        initial_step_m: 1e-7,
        min_step_m: 1e-12,
        max_step_m: 2e-5,
        max_cmod_m: 5e-3,
        stop_force_n: 1e-4 * peak_estimate_n,
        tolerance_n: 1e-5 * bonds.max_strength_n,
        max_iterations: 80,
        max_force_change: 0.02,
        max_curve_error: 0.0,
        max_steps: 20_000,
        iteration: scene.solver.iteration.into(),
    };
    let problem = quasi_static::Problem {
        assembly: &assembly,
        elements: &bonds.cohesive,
        constraints: &constraints,
        load_group: group,
        gauge: &gauge,
    };
    let run = quasi_static::run(&problem, &settings, &mut |_| {})?;
    let peak_n = run.records.iter().map(|r| r.force_n).fold(0.0, f64::max);
    let last = run.records.last().copied().unwrap_or_default();
    Ok(StripResult {
        strength_ratio: peak_n / peak_estimate_n,
        energy_ratio: last.dissipated_j / (scene.material.fracture_energy_j_m2 * width * t),
        energy_balance_error: run
            .records
            .iter()
            .map(|r| r.energy_balance_error())
            .fold(0.0, f64::max),
        cohesive_bonds,
        failed_bonds: last.failed_bonds,
    })
}
