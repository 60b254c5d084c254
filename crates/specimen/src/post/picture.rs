//! The specimen drawn like the seed's Fig. 10: particles coloured by phase, each failed bond
//! as a short crack face across it (red in tension, blue in shear), the pins or rollers as
//! outlines. SVG (vector, exact) or PNG (raster, 8 px per mm by default).

use std::fmt::Write as _;
use std::path::Path;

use super::crack::CrackEvent;
use crate::microstructure::Phase;
use crate::model::Model;

/// What to draw.
#[derive(Debug, Clone, Copy)]
pub struct Picture<'a> {
    /// The model (undeformed configuration).
    pub model: &'a Model,
    /// The failures to draw.
    pub events: &'a [CrackEvent],
    /// Draw only failures up to this CMOD (mm).
    pub up_to_cmod_mm: f64,
    /// Caption.
    pub title: &'a str,
}

/// Why a picture could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// The file name has no `.svg` or `.png` extension.
    #[error("picture `{0}`: the file name must end in .svg or .png")]
    Format(String),
    /// Writing failed.
    #[error("picture `{path}`: {reason}")]
    Write {
        /// The path.
        path: String,
        /// What went wrong.
        reason: String,
    },
}

const AGGREGATE: [u8; 3] = [196, 178, 140];
const MASTIC: [u8; 3] = [70, 70, 78];
const HOMOGENEOUS: [u8; 3] = [150, 150, 150];
const TENSION: [u8; 3] = [220, 30, 30];
const SHEAR: [u8; 3] = [30, 90, 230];

fn colour(model: &Model, k: usize) -> [u8; 3] {
    match model.particle_phase.get(k) {
        Some(Phase::Aggregate) => AGGREGATE,
        Some(Phase::Mastic) => MASTIC,
        Some(Phase::Void) => [255, 255, 255],
        None => HOMOGENEOUS,
    }
}

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// Bounding box of all particles, rigid bodies included (m).
fn extent(model: &Model) -> ([f64; 2], [f64; 2]) {
    let p = &model.assembly.particles;
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for k in 0..p.len() {
        let r = p.radius_m[k];
        lo[0] = lo[0].min(p.x_m[k] - r);
        lo[1] = lo[1].min(p.y_m[k] - r);
        hi[0] = hi[0].max(p.x_m[k] + r);
        hi[1] = hi[1].max(p.y_m[k] + r);
    }
    (lo, hi)
}

/// A failed bond's crack face: the segment across the bond at its midpoint, one diameter long.
fn face(model: &Model, e: &CrackEvent) -> Option<([f64; 2], [f64; 2])> {
    let d = 2.0 * model.assembly.particles.radius_m.first()?;
    let m = [1e-3 * e.x_mm, 1e-3 * e.y_mm];
    let a = e.bond_angle_deg.to_radians();
    let (tx, ty) = (-a.sin() * 0.5 * d, a.cos() * 0.5 * d);
    Some(([m[0] - tx, m[1] - ty], [m[0] + tx, m[1] + ty]))
}

impl Picture<'_> {
    fn drawn(&self) -> impl Iterator<Item = &CrackEvent> {
        self.events
            .iter()
            .filter(move |e| e.cmod_mm <= self.up_to_cmod_mm * (1.0 + 1e-12))
    }

    /// The picture as SVG text (millimetres, y up).
    pub fn svg(&self) -> String {
        let model = self.model;
        let p = &model.assembly.particles;
        let (lo, hi) = extent(model);
        let (w, h) = (1e3 * (hi[0] - lo[0]), 1e3 * (hi[1] - lo[1]));
        let mut s = String::new();
        let _ = writeln!(
            s,
            "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"{:.3} {:.3} {w:.3} {:.3}\" \
             width=\"{:.0}mm\" height=\"{:.0}mm\">",
            1e3 * lo[0],
            -1e3 * hi[1],
            h + 8.0,
            w,
            h + 8.0
        );
        let _ = writeln!(s, "<g transform=\"scale(1,-1)\">");
        for k in 0..model.particles {
            let _ = writeln!(
                s,
                "<circle cx=\"{:.3}\" cy=\"{:.3}\" r=\"{:.3}\" fill=\"{}\"/>",
                1e3 * p.x_m[k],
                1e3 * p.y_m[k],
                1e3 * p.radius_m[k],
                hex(colour(model, k))
            );
        }
        for k in model.particles..p.len() {
            let _ = writeln!(
                s,
                "<circle cx=\"{:.3}\" cy=\"{:.3}\" r=\"{:.3}\" fill=\"none\" stroke=\"black\" \
                 stroke-width=\"0.4\"/>",
                1e3 * p.x_m[k],
                1e3 * p.y_m[k],
                1e3 * p.radius_m[k]
            );
        }
        for e in self.drawn() {
            if let Some((a, b)) = face(model, e) {
                let c = if e.mode == "shear" { SHEAR } else { TENSION };
                let _ = writeln!(
                    s,
                    "<line x1=\"{:.3}\" y1=\"{:.3}\" x2=\"{:.3}\" y2=\"{:.3}\" stroke=\"{}\" \
                     stroke-width=\"0.35\"/>",
                    1e3 * a[0],
                    1e3 * a[1],
                    1e3 * b[0],
                    1e3 * b[1],
                    hex(c)
                );
            }
        }
        let _ = writeln!(s, "</g>");
        let _ = writeln!(
            s,
            "<text x=\"{:.3}\" y=\"{:.3}\" font-size=\"4\" font-family=\"sans-serif\">{}</text>",
            1e3 * lo[0] + 1.0,
            -1e3 * lo[1] + 6.0,
            xml_escape(self.title)
        );
        s.push_str("</svg>\n");
        s
    }

    /// The picture as an RGB raster at `px_per_mm`.
    pub fn raster(&self, px_per_mm: f64) -> ::image::RgbImage {
        let model = self.model;
        let p = &model.assembly.particles;
        let (lo, hi) = extent(model);
        let scale = 1e3 * px_per_mm;
        let w = ((hi[0] - lo[0]) * scale).ceil() as u32 + 1;
        let h = ((hi[1] - lo[1]) * scale).ceil() as u32 + 1;
        let mut img = ::image::RgbImage::from_pixel(w, h, ::image::Rgb([255, 255, 255]));
        let to_px = |x: f64, y: f64| ((x - lo[0]) * scale, (hi[1] - y) * scale);
        for k in 0..model.particles {
            let (cx, cy) = to_px(p.x_m[k], p.y_m[k]);
            disk(&mut img, (cx, cy), p.radius_m[k] * scale, colour(model, k));
        }
        for k in model.particles..p.len() {
            let (cx, cy) = to_px(p.x_m[k], p.y_m[k]);
            ring(&mut img, (cx, cy), p.radius_m[k] * scale, [0, 0, 0]);
        }
        for e in self.drawn() {
            if let Some((a, b)) = face(model, e) {
                let c = if e.mode == "shear" { SHEAR } else { TENSION };
                line(&mut img, to_px(a[0], a[1]), to_px(b[0], b[1]), c);
            }
        }
        img
    }

    /// Writes SVG or PNG, by the extension of `path`.
    pub fn write(&self, path: &Path) -> Result<(), PictureError> {
        let name = path.display().to_string();
        let err = |reason: String| PictureError::Write {
            path: name.clone(),
            reason,
        };
        match path.extension().and_then(|e| e.to_str()) {
            Some("svg") => std::fs::write(path, self.svg()).map_err(|e| err(e.to_string())),
            Some("png") => self.raster(8.0).save(path).map_err(|e| err(e.to_string())),
            _ => Err(PictureError::Format(name)),
        }
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn put(img: &mut ::image::RgbImage, x: i64, y: i64, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, ::image::Rgb(c));
    }
}

fn disk(img: &mut ::image::RgbImage, (cx, cy): (f64, f64), r: f64, c: [u8; 3]) {
    let r = r.max(0.5);
    let (x0, x1) = ((cx - r).floor() as i64, (cx + r).ceil() as i64);
    let (y0, y1) = ((cy - r).floor() as i64, (cy + r).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (dx, dy) = (x as f64 + 0.5 - cx, y as f64 + 0.5 - cy);
            if dx * dx + dy * dy <= r * r {
                put(img, x, y, c);
            }
        }
    }
}

fn ring(img: &mut ::image::RgbImage, (cx, cy): (f64, f64), r: f64, c: [u8; 3]) {
    let n = (std::f64::consts::TAU * r).ceil().max(8.0) as usize * 2;
    for k in 0..n {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        put(img, (cx + r * a.cos()) as i64, (cy + r * a.sin()) as i64, c);
    }
}

fn line(img: &mut ::image::RgbImage, a: (f64, f64), b: (f64, f64), c: [u8; 3]) {
    let n = ((b.0 - a.0).hypot(b.1 - a.1).ceil() as usize).max(1) * 2;
    for k in 0..=n {
        let t = k as f64 / n as f64;
        let (x, y) = (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1));
        for (ox, oy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            put(img, x as i64 + ox, y as i64 + oy, c);
        }
    }
}
