//! Single-edge notched beam in three-point bending, SE(B).
//!
//! Coordinates (m): x along the beam from its left end (0 to L), y up from the bottom face
//! (0 to depth). The notch rises from the bottom at x = L/2. Two fixed rollers under the
//! bottom face at L/2 ± span/2 and a loading nose on the top face at L/2 are rigid disks
//! seated on the particles they touch through unilateral contacts (frictionless at the
//! rollers, which roll; frictional at the nose, which holds the beam in x); the nose
//! moves down by the load-point deflection δ, whose conjugate load is P. CMOD is the x
//! opening of the bottom-face particles at the gauge points L/2 ± half distance.

use fracfit_dem::constraints::Component;
use fracfit_dem::contact::FrictionalContact;
use fracfit_dem::error::require_positive;
use fracfit_dem::{Assembly, Constraints};

use crate::build::{
    CrackLine, Growth, Model, Plan, RigidDisk, WorkRule, bond_packing, check_resolution,
    fix_rotations_without_shear, gauge_pair, nearest, prepare, rigid_contact, seat,
};
use crate::packing::{Rect, fill_region_anchored};
use crate::scene::{Scene, SceneError, SebGeometry, mm};

/// Range and consistency checks, naming the field.
pub fn validate(g: &SebGeometry, radius_mm: f64) -> Result<(), SceneError> {
    let fields = [
        ("specimen.length_mm", g.length_mm),
        ("specimen.span_mm", g.span_mm),
        ("specimen.depth_mm", g.depth_mm),
        ("specimen.thickness_mm", g.thickness_mm),
        ("specimen.notch_depth_mm", g.notch_depth_mm),
        ("specimen.notch_width_mm", g.notch_width_mm),
        ("specimen.roller_radius_mm", g.roller_radius_mm),
    ];
    for (field, v) in fields {
        require_positive(field, v)?;
    }
    if g.span_mm >= g.length_mm {
        return Err(SceneError::field(
            "specimen.span_mm",
            format!("must be shorter than the beam ({} mm)", g.length_mm),
        ));
    }
    if g.notch_depth_mm >= g.depth_mm {
        return Err(SceneError::field(
            "specimen.notch_depth_mm",
            format!("must be less than the depth ({} mm)", g.depth_mm),
        ));
    }
    if let Some(h) = g.cmod_gauge_half_distance_mm
        && !(h.is_finite() && h > 0.0 && h < 0.5 * g.span_mm)
    {
        return Err(SceneError::field(
            "specimen.cmod_gauge_half_distance_mm",
            format!("must lie in (0, span/2), got {h}"),
        ));
    }
    check_resolution(radius_mm, g.notch_width_mm, g.depth_mm - g.notch_depth_mm)
}

/// Builds the SE(B) model.
pub fn build(scene: &Scene, growth: Option<&Growth>, g: &SebGeometry) -> Result<Model, SceneError> {
    let radius = mm(scene.packing.radius_mm);
    let t = mm(g.thickness_mm);
    let arrangement = scene.arrangement();
    let (length, depth) = (mm(g.length_mm), mm(g.depth_mm));
    let mid = 0.5 * length;
    let crack = CrackLine {
        normal: [1.0, 0.0],
        offset_m: mid,
        tip_m: mm(g.notch_depth_mm),
        end_m: depth,
        notch_width_m: mm(g.notch_width_mm),
    };
    let inside = |x: f64, y: f64| {
        x >= radius
            && x <= length - radius
            && y >= radius
            && y <= depth - radius
            && !crack.in_notch(x, y)
    };
    let bounds = Rect {
        x_min_m: 0.0,
        y_min_m: 0.0,
        x_max_m: length,
        y_max_m: depth,
    };
    let anchor = crack.anchor(arrangement, radius, radius);
    let packed = fill_region_anchored(arrangement, radius, bounds, anchor, inside)?;
    let prepared = prepare(scene, packed, bounds, t)?;
    let mut particles = prepared.particles;
    let springs = prepared.rules.reference().springs;
    let plan = Plan {
        region: scene.fracture_region,
        arrangement,
        work_rule: WorkRule::ShareLigament,
        growth,
    };
    let bonds = bond_packing(&particles, &crack, &prepared.rules, &plan)?;
    let count = particles.len();
    let half = g
        .cmod_gauge_half_distance_mm
        .map_or(0.5 * crack.notch_width_m, mm);
    let y_bottom = (0..count)
        .map(|k| particles.y_m[k])
        .fold(f64::INFINITY, f64::min);
    let y_top = (0..count)
        .map(|k| particles.y_m[k])
        .fold(f64::NEG_INFINITY, f64::max);
    let gauge_at = |sign: f64| {
        nearest(&particles, count, [mid + sign * half, y_bottom], |x, _| {
            sign * (x - mid) > 0.0
        })
    };
    let (Some(right), Some(left)) = (gauge_at(1.0), gauge_at(-1.0)) else {
        return Err(SceneError::field(
            "specimen",
            "no particle at the gauge points",
        ));
    };
    let contact = rigid_contact(springs, scene.material.friction);
    let roller = mm(g.roller_radius_mm);
    let mut elements = bonds.cohesive;
    let cohesive_bonds = elements.len();
    let half_span = mm(0.5 * g.span_mm);
    let mut supports = Vec::new();
    // Supports roll: frictionless, so they do not hold the beam's ends together (a fixed,
    // frictional pair would add arch action and raise the peak several-fold).
    let rolling = FrictionalContact {
        friction: 0.0,
        ..contact
    };
    for x in [mid - half_span, mid + half_span] {
        let disk = RigidDisk {
            centre_m: [x, y_bottom - radius - roller],
            radius_m: roller,
            contact: rolling,
        };
        let (index, c) = seat(&mut particles, count, &disk, radius, |_, y| {
            y < y_bottom + radius
        })?;
        elements.extend(c);
        supports.push(index);
    }
    let nose = RigidDisk {
        centre_m: [mid, y_top + radius + roller],
        radius_m: roller,
        contact,
    };
    let (nose_index, c) = seat(&mut particles, count, &nose, radius, |_, y| {
        y > y_top - radius
    })?;
    elements.extend(c);
    let mut constraints = Constraints::free(particles.len());
    let load_group = constraints.new_group();
    for s in supports {
        constraints.clamp(s)?;
    }
    constraints.prescribe(nose_index, Component::Ux, 0.0)?;
    constraints.prescribe(nose_index, Component::Theta, 0.0)?;
    constraints.tie_scaled(nose_index, Component::Uy, load_group, -1.0)?;
    fix_rotations_without_shear(&mut constraints, &prepared.rules, count)?;
    let gauge = gauge_pair(right, left, Component::Ux);
    let bonds_total = bonds.elastic.len() + cohesive_bonds;
    Ok(Model {
        assembly: Assembly {
            particles,
            bonds: bonds.elastic,
            thickness_m: t,
        },
        elements,
        constraints,
        load_group,
        gauge,
        particles: count,
        bonds: bonds_total,
        cohesive_bonds,
        crack,
        thickness_m: t,
        max_strength_n: bonds.max_strength_n,
        arrangement,
        watched: bonds.watched,
        particle_phase: prepared.rules.into_phases(),
        cohesive_phase: bonds.cohesive_phase,
        bond_counts: bonds.counts,
        phase_counts: prepared.counts,
    })
}
