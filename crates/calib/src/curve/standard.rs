//! The figures ASTM D7313 reports from a DC(T) record, from the curve itself: the fracture
//! energy Gf = W / (B·(W − a)), W the area under force against CMOD up to the point where
//! the force has fallen to [`D7313_END_FORCE_N`] after the peak (the standard's end of
//! test), B the thickness and W − a the ligament; the peak force and the CMOD at it.

use serde::{Deserialize, Serialize};

/// The force at which ASTM D7313 ends the test, after the peak (N): 0.1 kN.
pub const D7313_END_FORCE_N: f64 = 100.0;

/// ASTM D7313's figures of one curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct D7313Figures {
    /// Gf = W / (B·(W − a)) (J/m²).
    pub fracture_energy_j_m2: f64,
    /// W: the area under force against CMOD to the end (N·mm = mJ).
    pub work_n_mm: f64,
    /// Peak force (N).
    pub peak_force_n: f64,
    /// CMOD at the peak (mm).
    pub cmod_at_peak_mm: f64,
    /// The CMOD the area runs to (mm).
    pub end_cmod_mm: f64,
    /// Whether the force fell to 0.1 kN (else the area stops at the last point and Gf is a
    /// lower bound).
    pub reached_end_force: bool,
    /// The ligament W − a (mm).
    pub ligament_mm: f64,
    /// The thickness B (mm).
    pub thickness_mm: f64,
}

/// ASTM D7313's figures of `points` (`[cmod_mm, force_n]`, CMOD increasing from 0) on a
/// specimen of this ligament and thickness (mm); `None` for fewer than two points.
pub fn d7313(points: &[[f64; 2]], ligament_mm: f64, thickness_mm: f64) -> Option<D7313Figures> {
    if points.len() < 2 {
        return None;
    }
    let peak_at = points
        .iter()
        .enumerate()
        .max_by(|a, b| a.1[1].total_cmp(&b.1[1]))
        .map_or(0, |(i, _)| i);
    let end = (peak_at + 1..points.len()).find(|&i| points[i][1] <= D7313_END_FORCE_N);
    let mut work = 0.0;
    let last = end.unwrap_or(points.len() - 1);
    for w in points[..=last].windows(2) {
        work += 0.5 * (w[0][1] + w[1][1]) * (w[1][0] - w[0][0]);
    }
    // The crossing of 0.1 kN inside the last interval, not its far end.
    let end_cmod_mm = match end {
        Some(i) => {
            let ([c0, f0], [c1, f1]) = (points[i - 1], points[i]);
            let t = if f0 > f1 {
                (f0 - D7313_END_FORCE_N) / (f0 - f1)
            } else {
                1.0
            };
            let c = c0 + t * (c1 - c0);
            // Take back the part of the last trapezoid beyond the crossing.
            work -= 0.5 * (D7313_END_FORCE_N + f1) * (c1 - c);
            c
        }
        None => points[last][0],
    };
    Some(D7313Figures {
        fracture_energy_j_m2: 1e3 * work / (ligament_mm * thickness_mm),
        work_n_mm: work,
        peak_force_n: points[peak_at][1],
        cmod_at_peak_mm: points[peak_at][0],
        end_cmod_mm,
        reached_end_force: end.is_some(),
        ligament_mm,
        thickness_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::d7313;

    #[test]
    fn a_triangle_gives_its_area_over_the_ligament_area() {
        // 0 → 1000 N at 1 mm, back to 0 at 3 mm; the end at 100 N is at 2.8 mm.
        let points = [[0.0, 0.0], [1.0, 1000.0], [3.0, 0.0]];
        let f = d7313(&points, 82.5, 50.0).expect("figures");
        let area = 0.5 * 1.0 * 1000.0 + 0.5 * (1000.0 + 100.0) * 1.8;
        assert!((f.work_n_mm - area).abs() < 1e-9, "{}", f.work_n_mm);
        assert!((f.end_cmod_mm - 2.8).abs() < 1e-12);
        assert!((f.fracture_energy_j_m2 - 1e3 * area / (82.5 * 50.0)).abs() < 1e-9);
        assert!(f.reached_end_force);
    }
}
