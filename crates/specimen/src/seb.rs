//! Single-edge notched beam in three-point bending, SE(B).
//!
//! Coordinates (m): x along the beam from its left end (0 to L), y up from the bottom face
//! (0 to depth). The notch rises from the bottom at x = L/2. Two fixed rollers under the
//! bottom face at L/2 ± span/2 and a loading nose on the top face at L/2 are rigid disks
//! resting on the particles they touch through unilateral contacts with their true gaps (frictionless at the
//! rollers, which roll; frictional at the nose, which holds the beam in x); the nose
//! moves down by the load-point deflection δ, whose conjugate load is P. CMOD is the x
//! opening of the bottom-face particles at the gauge points L/2 ± half distance.

use fracfit_dem::error::require_positive;
use serde::{Deserialize, Serialize};

use crate::error::SceneError;
use crate::packing::check_resolution;
use crate::units::mm;

/// SE(B) three-point bending beam geometry (mm). Length, span, depth and notch depth have
/// no default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SebGeometry {
    /// Beam length.
    pub length_mm: f64,
    /// Support span.
    pub span_mm: f64,
    /// Beam depth.
    pub depth_mm: f64,
    /// Thickness.
    #[serde(default = "default_thickness_mm")]
    pub thickness_mm: f64,
    /// Notch depth from the bottom face.
    pub notch_depth_mm: f64,
    /// Notch width.
    #[serde(default = "default_notch_width_mm")]
    pub notch_width_mm: f64,
    /// CMOD gauge points at ± this from the notch axis; default: the notch mouth edges.
    #[serde(default)]
    pub cmod_gauge_half_distance_mm: Option<f64>,
    /// Radius of the support rollers and the loading nose.
    #[serde(default = "default_roller_radius_mm")]
    pub roller_radius_mm: f64,
}

fn default_thickness_mm() -> f64 {
    50.0
}
fn default_notch_width_mm() -> f64 {
    1.5
}
fn default_roller_radius_mm() -> f64 {
    5.0
}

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
