//! Disk-shaped compact tension, DC(T), ASTM D7313.
//!
//! Coordinates (m): x along the notch axis from the load line (x = 0) towards the back edge
//! (x = W), y across it. The flat face is at x = −(load line to face), the disk centre at
//! x = W − D/2, the holes at (0, ±offset). The notch runs from the face to x = a.
//!
//! Loading: a rigid pin in each hole, seated on the hole's first layer of particles through
//! unilateral frictional contacts, free to rotate (so the arms rotate about the pins as with
//! a clevis), its x held and its y tied to the pin opening Δ: the top pin moves +Δ/2, the
//! bottom −Δ/2, so the load P conjugate to Δ is the pin force. CMOD is the y opening of the
//! two particles at the notch mouth on the flat face.

use fracfit_dem::constraints::Component;
use fracfit_dem::error::require_positive;
use fracfit_dem::{Assembly, Constraints};

use crate::build::{
    CrackLine, Growth, Model, Plan, WorkRule, bond_packing, check_resolution,
    fix_rotations_without_shear, gauge_pair, nearest, prepare,
};
use crate::disk::{RigidDisk, rigid_contact, seat};
use crate::packing::{Rect, fill_region_anchored};
use crate::scene::{DctGeometry, Scene, SceneError, mm};

/// Range and consistency checks of the geometry, naming the field.
pub fn validate(g: &DctGeometry, radius_mm: f64) -> Result<(), SceneError> {
    let fields = [
        ("specimen.diameter_mm", g.diameter_mm),
        ("specimen.thickness_mm", g.thickness_mm),
        ("specimen.w_mm", g.w_mm),
        ("specimen.notch_length_mm", g.notch_length_mm),
        ("specimen.load_line_to_face_mm", g.load_line_to_face_mm),
        ("specimen.hole_diameter_mm", g.hole_diameter_mm),
        ("specimen.hole_offset_mm", g.hole_offset_mm),
        ("specimen.notch_width_mm", g.notch_width_mm),
    ];
    for (field, v) in fields {
        require_positive(field, v)?;
    }
    let r = 0.5 * g.diameter_mm;
    if g.w_mm >= g.diameter_mm || g.w_mm <= r {
        return Err(SceneError::field(
            "specimen.w_mm",
            format!(
                "must lie between D/2 = {r} mm and D = {} mm, got {}",
                g.diameter_mm, g.w_mm
            ),
        ));
    }
    if g.notch_length_mm >= g.w_mm {
        return Err(SceneError::field(
            "specimen.notch_length_mm",
            format!(
                "the notch tip must lie before the back edge (W = {} mm)",
                g.w_mm
            ),
        ));
    }
    let centre = g.w_mm - r;
    if g.load_line_to_face_mm + centre >= r {
        return Err(SceneError::field(
            "specimen.load_line_to_face_mm",
            "puts the flat face outside the disk",
        ));
    }
    let hole_r = 0.5 * g.hole_diameter_mm;
    if g.hole_offset_mm - hole_r <= 0.5 * g.notch_width_mm {
        return Err(SceneError::field(
            "specimen.hole_offset_mm",
            "the holes would cut into the notch",
        ));
    }
    if (centre).hypot(g.hole_offset_mm) + hole_r >= r || g.load_line_to_face_mm <= hole_r {
        return Err(SceneError::field(
            "specimen.hole_diameter_mm",
            "the holes must lie inside the specimen",
        ));
    }
    check_resolution(radius_mm, g.notch_width_mm, g.w_mm - g.notch_length_mm)
}

/// Builds the DC(T) model.
pub fn build(scene: &Scene, growth: Option<&Growth>, g: &DctGeometry) -> Result<Model, SceneError> {
    let radius = mm(scene.packing.radius_mm);
    let t = mm(g.thickness_mm);
    let arrangement = scene.arrangement();
    let big_r = mm(0.5 * g.diameter_mm);
    let centre_x = mm(g.w_mm) - big_r;
    let face_x = -mm(g.load_line_to_face_mm);
    let hole_r = mm(0.5 * g.hole_diameter_mm);
    let hole_y = mm(g.hole_offset_mm);
    let crack = CrackLine {
        normal: [0.0, 1.0],
        offset_m: 0.0,
        tip_m: mm(g.notch_length_mm),
        end_m: mm(g.w_mm),
        notch_width_m: mm(g.notch_width_mm),
    };
    let inside = |x: f64, y: f64| {
        (x - centre_x).hypot(y) <= big_r - radius
            && x >= face_x + radius
            && x.hypot(y - hole_y) >= hole_r + radius
            && x.hypot(y + hole_y) >= hole_r + radius
            && !crack.in_notch(x, y)
    };
    let bounds = Rect {
        x_min_m: face_x,
        y_min_m: -big_r,
        x_max_m: centre_x + big_r,
        y_max_m: big_r,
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
    let gauge_at = |sign: f64| {
        nearest(
            &particles,
            count,
            [face_x, sign * 0.5 * crack.notch_width_m],
            |_, y| sign * y > 0.0,
        )
    };
    let (Some(top_gauge), Some(bottom_gauge)) = (gauge_at(1.0), gauge_at(-1.0)) else {
        return Err(SceneError::field(
            "specimen",
            "no particle at the notch mouth for the CMOD gauge",
        ));
    };
    let contact = rigid_contact(springs, scene.material.friction);
    let mut elements = bonds.cohesive;
    let cohesive_bonds = elements.len();
    let mut pins = Vec::new();
    for sign in [1.0, -1.0] {
        let disk = RigidDisk {
            centre_m: [0.0, sign * hole_y],
            radius_m: hole_r,
            contact,
        };
        // Only the half of the rim the pin pulls on: the other half would open at once.
        let (index, contacts) = seat(&mut particles, count, &disk, radius, |_, y| {
            sign * (y - sign * hole_y) > 0.0
        })?;
        elements.extend(contacts);
        pins.push((index, sign));
    }
    let mut constraints = Constraints::free(particles.len());
    let load_group = constraints.new_group();
    let pin_rotates = contact.friction > 0.0 && contact.ks_n_per_m > 0.0;
    for &(pin, sign) in &pins {
        constraints.prescribe(pin, Component::Ux, 0.0)?;
        constraints.tie_scaled(pin, Component::Uy, load_group, 0.5 * sign)?;
        if !pin_rotates {
            constraints.prescribe(pin, Component::Theta, 0.0)?;
        }
    }
    fix_rotations_without_shear(&mut constraints, &prepared.rules, count)?;
    let gauge = gauge_pair(top_gauge, bottom_gauge, Component::Uy);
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
