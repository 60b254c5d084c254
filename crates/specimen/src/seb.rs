//! Single-edge notched beam in three-point bending, SE(B).
//!
//! Coordinates (m): x along the beam from its left end (0 to L), y up from the bottom face
//! (0 to depth). The notch rises from the bottom at x = L/2. Two fixed rollers under the
//! bottom face at L/2 ± span/2 and a loading nose on the top face at L/2 are rigid disks
//! resting on the particles they touch through unilateral contacts with their true gaps (frictionless at the
//! rollers, which roll; frictional at the nose, which holds the beam in x); the nose
//! moves down by the load-point deflection δ, whose conjugate load is P. CMOD is the x
//! opening of the bottom-face particles at the gauge points L/2 ± half distance.

use fracfit_dem::constraints::Component;
use fracfit_dem::contact::FrictionalContact;
use fracfit_dem::error::require_positive;
use fracfit_dem::{Assembly, Constraints};

use crate::build::{
    CrackLine, Growth, Model, Plan, WorkRule, bond_packing, check_resolution,
    fix_rotations_without_shear, gauge_pair, nearest, prepare,
};
use crate::disk::{RigidDisk, rest, rigid_contact};
use crate::packing::{Rect, fill_region_anchored};
use crate::scene::{Scene, SceneError, SebGeometry, mm};

/// Range and consistency checks, naming the field.
pub fn validate(g: &SebGeometry, radius_mm: f64, friction: f64) -> Result<(), SceneError> {
    // The rollers roll, so only the nose's friction holds the beam along its length.
    if friction.is_nan() || friction <= 0.0 {
        return Err(SceneError::field(
            "material.friction",
            "must be above 0 for the SE(B): the rollers roll, so with a frictionless nose \
             the beam is free to slide along its length (a rigid-body mode)",
        ));
    }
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

/// The radius the SE(B) is packed with (m): the scene's, adjusted by at most 1/(2n + 1) of
/// itself so that the ligament holds n + ½ particle levels. The lattice is anchored at the
/// notch tip and its levels lie R apart along the ligament, each standing for a slab R
/// thick; with a whole number of slabs above the tip the top face sits where the beam's
/// does, instead of up to R/2 off (a 2 % change of the peak at R = 1 mm). The DC(T), whose
/// ligament ends on the curved edge of the disk, keeps its radius.
pub fn fitted_radius_m(g: &SebGeometry, radius_mm: f64) -> f64 {
    let ligament = mm(g.depth_mm - g.notch_depth_mm);
    let r = mm(radius_mm);
    let levels = (ligament / r - 0.5).round().max(0.0);
    ligament / (levels + 0.5)
}

/// Builds the SE(B) model.
pub fn build(scene: &Scene, growth: Option<&Growth>, g: &SebGeometry) -> Result<Model, SceneError> {
    let radius = fitted_radius_m(g, scene.packing.radius_mm);
    let mut fitted = scene.clone();
    fitted.packing.radius_mm = 1e3 * radius;
    let scene = &fitted;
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
    // The lattice is anchored at the notch tip, so its levels (R apart across the depth)
    // need not meet the faces. Each level stands for a slab R thick; taking the levels whose
    // centre lies in [0, depth) puts each face within R/2 of its place and, when a level
    // falls on both faces, the depth exactly right.
    let tie = 1e-6 * radius;
    let inside = |x: f64, y: f64| {
        x >= radius && x <= length - radius && y > -tie && y < depth - tie && !crack.in_notch(x, y)
    };
    let bounds = Rect {
        x_min_m: 0.0,
        y_min_m: 0.0,
        x_max_m: length,
        y_max_m: depth,
    };
    let anchor = crack.anchor(arrangement, radius, crack.tip_m);
    let packed = fill_region_anchored(arrangement, radius, bounds, anchor, inside)?;
    let prepared = prepare(scene, (packed, &crack), bounds, t)?;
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
        let below = |_: f64, y: f64| y < y_bottom + radius;
        let (index, c) = rest(&mut particles, count, &disk, ([0.0, 1.0], true), below)?;
        elements.extend(c);
        supports.push(index);
    }
    let nose = RigidDisk {
        centre_m: [mid, y_top + radius + roller],
        radius_m: roller,
        contact,
    };
    let above = |_: f64, y: f64| y > y_top - radius;
    let (nose_index, c) = rest(&mut particles, count, &nose, ([0.0, -1.0], false), above)?;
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
        radius_m: radius,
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
