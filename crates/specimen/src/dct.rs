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

use fracfit_dem::error::require_positive;
use serde::{Deserialize, Serialize};

use crate::error::SceneError;
use crate::packing::check_resolution;

/// ASTM D7313 DC(T) geometry (mm). The defaults are the standard's, in this one place.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DctGeometry {
    /// Disk diameter D.
    pub diameter_mm: f64,
    /// Thickness B.
    pub thickness_mm: f64,
    /// W: load line to the back edge.
    pub load_line_to_back_mm: f64,
    /// a: load line to the notch tip.
    pub notch_length_mm: f64,
    /// Load line to the flat face, where the CMOD gauge sits.
    pub load_line_to_face_mm: f64,
    /// Loading hole diameter (the pins fill it).
    pub hole_diameter_mm: f64,
    /// Hole centres either side of the notch axis.
    pub hole_offset_mm: f64,
    /// Notch width.
    pub notch_width_mm: f64,
}

impl Default for DctGeometry {
    fn default() -> Self {
        Self {
            diameter_mm: 150.0,
            thickness_mm: 50.0,
            load_line_to_back_mm: 110.0,
            notch_length_mm: 27.5,
            load_line_to_face_mm: 35.0,
            hole_diameter_mm: 25.0,
            hole_offset_mm: 25.0,
            notch_width_mm: 1.5,
        }
    }
}

/// Range and consistency checks of the geometry, naming the field.
pub fn validate(g: &DctGeometry, radius_mm: f64) -> Result<(), SceneError> {
    let fields = [
        ("specimen.diameter_mm", g.diameter_mm),
        ("specimen.thickness_mm", g.thickness_mm),
        ("specimen.load_line_to_back_mm", g.load_line_to_back_mm),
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
    if g.load_line_to_back_mm >= g.diameter_mm || g.load_line_to_back_mm <= r {
        return Err(SceneError::field(
            "specimen.load_line_to_back_mm",
            format!(
                "must lie between D/2 = {r} mm and D = {} mm, got {}",
                g.diameter_mm, g.load_line_to_back_mm
            ),
        ));
    }
    if g.notch_length_mm >= g.load_line_to_back_mm {
        return Err(SceneError::field(
            "specimen.notch_length_mm",
            format!(
                "the notch tip must lie before the back edge (W = {} mm)",
                g.load_line_to_back_mm
            ),
        ));
    }
    let centre = g.load_line_to_back_mm - r;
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
    check_resolution(
        radius_mm,
        g.notch_width_mm,
        g.load_line_to_back_mm - g.notch_length_mm,
    )
}
