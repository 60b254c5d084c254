//! The SE(B) model: the beam, its notch, two rollers and the loading nose (geometry in
//! [`crate::seb`]).

use fracfit_dem::Constraints;
use fracfit_dem::constraints::Component;
use fracfit_dem::contact::FrictionalContact;

use super::bonds::{Growth, Plan, WorkRule, bond_packing, nearest, prepare};
use super::support::{Frame, finish, fix_rotations_without_shear, gauge_pair};
use crate::disk::{RigidDisk, rest, rigid_contact};
use crate::error::SceneError;
use crate::model::{CrackLine, Model};
use crate::packing::{Rect, fill_region_anchored};
use crate::scene::Scene;
use crate::seb::{SebGeometry, fitted_radius_m};
use crate::units::mm;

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
    let mut elements = std::mem::take(&mut bonds.cohesive);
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
