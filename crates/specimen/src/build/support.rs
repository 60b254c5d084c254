//! What both builders do last: rotations that nothing resists, the CMOD gauge, and the
//! model assembled from its parts.

use fracfit_dem::constraints::{Component, GroupId};
use fracfit_dem::element::Element;
use fracfit_dem::quasi_static::GaugeTerm;
use fracfit_dem::{Assembly, Constraints, DemError, Particles};

use super::bonds::{BondRules, Bonds, Prepared};
use crate::model::{CrackLine, Model};
use crate::packing::Arrangement;

/// With ν at the packing's limit there is no shear spring, so particle rotations carry
/// nothing and are fixed to keep the matrix regular.
pub fn fix_rotations_without_shear(
    constraints: &mut Constraints,
    rules: &BondRules,
    count: usize,
) -> Result<(), DemError> {
    if rules.shearless() {
        for k in 0..count {
            constraints.prescribe(k, Component::Theta, 0.0)?;
        }
    }
    Ok(())
}

/// CMOD = u(a) − u(b) along `component`.
pub fn gauge_pair(a: usize, b: usize, component: Component) -> Vec<GaugeTerm> {
    vec![
        GaugeTerm {
            particle: a,
            component,
            coefficient: 1.0,
        },
        GaugeTerm {
            particle: b,
            component,
            coefficient: -1.0,
        },
    ]
}

/// What a specimen's builder made besides its bonds: the particles (the rigid bodies last),
/// the elements, supports, load and gauge.
#[derive(Debug)]
pub struct Frame {
    /// Radius packed with (m).
    pub radius_m: f64,
    /// Every particle, the specimen's first.
    pub particles: Particles,
    /// Thickness (m).
    pub thickness_m: f64,
    /// Cohesive bonds, then the rigid bodies' contacts.
    pub elements: Vec<Element>,
    /// Supports and ties.
    pub constraints: Constraints,
    /// Group of the load P.
    pub load_group: GroupId,
    /// CMOD gauge.
    pub gauge: Vec<GaugeTerm>,
    /// Specimen particles.
    pub count: usize,
    /// Cohesive bonds among the elements.
    pub cohesive_bonds: usize,
    /// The crack line.
    pub crack: CrackLine,
    /// Packing used.
    pub arrangement: Arrangement,
}

/// The model of a specimen from its frame, its prepared packing and its bonds.
pub fn finish(frame: Frame, prepared: Prepared, bonds: Bonds) -> Model {
    let bonds_total = bonds.elastic.len() + frame.cohesive_bonds;
    Model {
        radius_m: frame.radius_m,
        assembly: Assembly {
            particles: frame.particles,
            bonds: bonds.elastic,
            thickness_m: frame.thickness_m,
        },
        elements: frame.elements,
        constraints: frame.constraints,
        load_group: frame.load_group,
        gauge: frame.gauge,
        particles: frame.count,
        bonds: bonds_total,
        cohesive_bonds: frame.cohesive_bonds,
        crack: frame.crack,
        thickness_m: frame.thickness_m,
        max_strength_n: bonds.max_strength_n,
        arrangement: frame.arrangement,
        watched: bonds.watched,
        particle_phase: prepared.rules.into_phases(),
        cohesive_phase: bonds.cohesive_phase,
        bond_phase: bonds.elastic_phase,
        bond_counts: bonds.counts,
        phase_counts: prepared.counts,
    }
}
