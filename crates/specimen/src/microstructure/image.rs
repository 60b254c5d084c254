//! Microstructure from a picture of the specimen face: the picture is stretched onto the
//! specimen's bounding box (its aspect ratio must match within a tolerance), and each
//! particle takes the phase of the pixel under its centre, by grey-level thresholds or by the
//! nearest colour of a palette.

use fracfit_dem::Particles;

use super::{ImageSpec, Phase, PhaseMap, Thresholds};
use crate::error::SceneError;
use crate::packing::Rect;

const FIELD: &str = "microstructure.image.path";

/// Reads the picture and assigns a phase to every particle of `particles`.
pub fn assign(
    spec: &ImageSpec,
    particles: &Particles,
    bounds: Rect,
) -> Result<PhaseMap, SceneError> {
    let picture = ::image::open(&spec.path).map_err(|e| {
        SceneError::field(
            FIELD,
            format!("cannot read the picture `{}`: {e}", spec.path),
        )
    })?;
    let rgb = picture.to_rgb8();
    let (w, h) = rgb.dimensions();
    let radius_m = particles.radius_m.first().copied().unwrap_or(0.0);
    check_size(spec, (w, h), bounds, radius_m)?;
    let width_m = bounds.x_max_m - bounds.x_min_m;
    let height_m = bounds.y_max_m - bounds.y_min_m;
    let phase = (0..particles.len())
        .map(|k| {
            let u = (particles.x_m[k] - bounds.x_min_m) / width_m;
            let v = (bounds.y_max_m - particles.y_m[k]) / height_m;
            let px = ((u * f64::from(w)).floor().max(0.0) as u32).min(w - 1);
            let py = ((v * f64::from(h)).floor().max(0.0) as u32).min(h - 1);
            classify(spec, rgb.get_pixel(px, py).0)
        })
        .collect();
    Ok(PhaseMap {
        phase,
        aggregates: 0,
    })
}

/// The aspect ratio must match the box's, and a pixel must be no coarser than a particle.
fn check_size(
    spec: &ImageSpec,
    (w, h): (u32, u32),
    bounds: Rect,
    radius_m: f64,
) -> Result<(), SceneError> {
    let width_m = bounds.x_max_m - bounds.x_min_m;
    let height_m = bounds.y_max_m - bounds.y_min_m;
    if w == 0 || h == 0 {
        return Err(SceneError::field(FIELD, "the picture has no pixels"));
    }
    let aspect = f64::from(w) / f64::from(h);
    let wanted = width_m / height_m;
    if (aspect / wanted - 1.0).abs() > spec.aspect_tolerance {
        return Err(SceneError::field(
            FIELD,
            format!(
                "the picture is {w} × {h} px (aspect {aspect:.3}) but the specimen's box is \
                 {:.1} × {:.1} mm (aspect {wanted:.3}); crop it to the specimen or raise \
                 microstructure.image.aspect_tolerance",
                1e3 * width_m,
                1e3 * height_m
            ),
        ));
    }
    let needed = (width_m / (2.0 * radius_m)).ceil();
    if f64::from(w) < needed {
        return Err(SceneError::field(
            FIELD,
            format!(
                "the picture is {w} px across, coarser than the particles: give at least \
                 {needed} px for {:.1} mm at R = {:.3} mm",
                1e3 * width_m,
                1e3 * radius_m
            ),
        ));
    }
    Ok(())
}

/// Phase of one pixel.
pub fn classify(spec: &ImageSpec, rgb: [u8; 3]) -> Phase {
    if let Some(palette) = &spec.palette {
        let dist = |c: [u8; 3]| -> i32 {
            (0..3)
                .map(|k| (i32::from(c[k]) - i32::from(rgb[k])).pow(2))
                .sum()
        };
        return palette
            .iter()
            .min_by_key(|e| dist(e.rgb))
            .map_or(Phase::Mastic, |e| e.phase);
    }
    let t = spec.thresholds.unwrap_or_default();
    // ITU-R BT.601 luma.
    let grey = (0.299 * f64::from(rgb[0]) + 0.587 * f64::from(rgb[1]) + 0.114 * f64::from(rgb[2]))
        .round() as u8;
    by_grey(t, grey)
}

fn by_grey(t: Thresholds, grey: u8) -> Phase {
    if grey < t.void_below {
        Phase::Void
    } else if grey >= t.aggregate_from {
        Phase::Aggregate
    } else {
        Phase::Mastic
    }
}
