//! The DC(T) model: the disk, its notch and the two loading pins (geometry in [`crate::dct`]).

use fracfit_dem::Constraints;
use fracfit_dem::constraints::Component;

use super::bonds::{Growth, Plan, WorkRule, bond_packing, nearest, prepare};
use super::support::{Frame, finish, fix_rotations_without_shear, gauge_pair};
use crate::dct::DctGeometry;
use crate::disk::{RigidDisk, rigid_contact, seat};
use crate::error::SceneError;
use crate::model::{CrackLine, Model};
use crate::packing::{Rect, fill_region_anchored};
use crate::scene::Scene;
use crate::units::mm;

/// Builds the DC(T) model.
pub fn build(scene: &Scene, growth: Option<&Growth>, g: &DctGeometry) -> Result<Model, SceneError> {
    let radius = mm(scene.packing.radius_mm);
    let t = mm(g.thickness_mm);
    let arrangement = scene.arrangement();
    let big_r = mm(0.5 * g.diameter_mm);
    let centre_x = mm(g.load_line_to_back_mm) - big_r;
    let face_x = -mm(g.load_line_to_face_mm);
    let hole_r = mm(0.5 * g.hole_diameter_mm);
    let hole_y = mm(g.hole_offset_mm);
    let crack = CrackLine {
        normal: [0.0, 1.0],
        offset_m: 0.0,
        tip_m: mm(g.notch_length_mm),
        end_m: mm(g.load_line_to_back_mm),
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
    let mut prepared = prepare(scene, (packed, &crack), bounds, t)?;
    let mut particles = std::mem::take(&mut prepared.particles);
    let springs = prepared.rules.reference().springs;
    let plan = Plan {
        region: scene.fracture_region,
        arrangement,
        work_rule: WorkRule::ShareLigament,
        growth,
    };
    let mut bonds = bond_packing(&particles, &crack, &prepared.rules, &plan)?;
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
    let mut elements = std::mem::take(&mut bonds.cohesive);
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
    Ok(finish(
        Frame {
            radius_m: radius,
            particles,
            thickness_m: t,
            elements,
            constraints,
            load_group,
            gauge,
            count,
            cohesive_bonds,
            crack,
            arrangement,
        },
        prepared,
        bonds,
    ))
}
