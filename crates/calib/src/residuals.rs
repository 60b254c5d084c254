//! Residuals: simulated minus measured force at chosen measured points, over the peak.
//!
//! Evenly spaced points would lie mostly in the long post-peak tail, and a fit would give up
//! the peak to follow it; so the points are split by stage — rising branch, the drop after the
//! peak, the tail — and each stage gets a fixed share.

use serde::{Deserialize, Serialize};

use fracfit_specimen::simulate::area;

use crate::curve::MeasuredCurve;

/// How the residual vector is formed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResidualOptions {
    /// Number of curve points compared (–).
    pub points: usize,
    /// Shares of the points on the rising branch, the drop to 30% of peak, and the tail (–).
    pub shares: [f64; 3],
    /// Weight of an extra residual on the peak force, relative error (–); 0 leaves it out.
    pub peak_weight: f64,
    /// Weight of an extra residual on ∫F dCMOD (Gf), relative error (–); 0 leaves it out.
    pub gf_weight: f64,
}

impl Default for ResidualOptions {
    fn default() -> Self {
        Self {
            points: crate::defaults::POINTS,
            shares: [0.35, 0.35, 0.30],
            peak_weight: 0.0,
            gf_weight: 0.0,
        }
    }
}

/// The measured side of the residuals, fixed for a calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Residuals {
    /// CMOD of each compared point (mm): measured points, not interpolated, so their noise
    /// stays independent.
    pub cmod_mm: Vec<f64>,
    /// Measured force there (N).
    pub force_n: Vec<f64>,
    /// Measured peak force (N).
    pub peak_force_n: f64,
    /// Measured ∫F dCMOD up to the last point (N·mm).
    pub area_n_mm: f64,
    /// Last measured CMOD (mm): the simulation stops here.
    pub final_cmod_mm: f64,
    /// Options used.
    pub options: ResidualOptions,
}

impl Residuals {
    /// Chooses the compared points of a measured curve.
    pub fn new(curve: &MeasuredCurve, options: ResidualOptions) -> Self {
        let s = curve.summary();
        let c = &curve.cmod_mm;
        let ends = [
            (c[0], s.cmod_at_peak_mm),
            (s.cmod_at_peak_mm, c[s.tail_start]),
            (c[s.tail_start], s.final_cmod_mm),
        ];
        let total: f64 = options.shares.iter().sum();
        let mut chosen: Vec<usize> = Vec::with_capacity(options.points + 1);
        for (k, &(a, b)) in ends.iter().enumerate() {
            let n = ((options.points as f64 * options.shares[k] / total).round() as usize).max(1);
            for m in 0..n {
                let target = a + (b - a) * (m as f64 + 0.5) / n as f64;
                chosen.push(nearest(c, target));
            }
        }
        chosen.push(curve.peak_index());
        chosen.sort_unstable();
        chosen.dedup();
        Self {
            cmod_mm: chosen.iter().map(|&i| c[i]).collect(),
            force_n: chosen.iter().map(|&i| curve.force_n[i]).collect(),
            peak_force_n: s.peak_force_n,
            area_n_mm: s.area_n_mm,
            final_cmod_mm: s.final_cmod_mm,
            options,
        }
    }

    /// Length of the residual vector.
    pub fn len(&self) -> usize {
        self.cmod_mm.len()
            + usize::from(self.options.peak_weight > 0.0)
            + usize::from(self.options.gf_weight > 0.0)
    }

    /// Whether there is nothing to compare (never, for a curve that loaded).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The residual vector of a simulated curve `[[cmod_mm, force_n], …]` (–).
    pub fn evaluate(&self, simulated: &[[f64; 2]]) -> Vec<f64> {
        let mut r: Vec<f64> = self
            .cmod_mm
            .iter()
            .zip(&self.force_n)
            .map(|(&c, &f)| (interpolate(simulated, c) - f) / self.peak_force_n)
            .collect();
        if self.options.peak_weight > 0.0 {
            let peak = simulated.iter().map(|p| p[1]).fold(0.0, f64::max);
            r.push(self.options.peak_weight * (peak - self.peak_force_n) / self.peak_force_n);
        }
        if self.options.gf_weight > 0.0 {
            r.push(self.options.gf_weight * (self.area_of(simulated) / self.area_n_mm - 1.0));
        }
        r
    }

    /// ∫F dCMOD of a simulated curve up to the last measured CMOD (N·mm).
    pub fn area_of(&self, simulated: &[[f64; 2]]) -> f64 {
        let end = [
            self.final_cmod_mm,
            interpolate(simulated, self.final_cmod_mm),
        ];
        let before = simulated.iter().take_while(|p| p[0] < self.final_cmod_mm);
        area(before.chain(std::iter::once(&end)).map(|p| (p[0], p[1])))
    }
}

/// The measured side of a fit to one or more curves: replicate specimens of one scene, or
/// specimens of several scenes of one material. Each curve's residuals come in turn, against
/// the simulated curve of its own scene, so every curve weighs by its points, each over its
/// own peak.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Targets {
    /// One per measured curve, in the order given.
    pub curves: Vec<Residuals>,
    /// For each curve, which simulated curve (scene) it is compared with.
    pub scenes: Vec<usize>,
}

impl Targets {
    /// The targets of `curves` (at least one; the caller checks), all of one scene.
    pub fn new(curves: &[MeasuredCurve], options: ResidualOptions) -> Self {
        Self::of_scenes(curves, &vec![0; curves.len()], options)
    }

    /// The targets of `curves`, curve `k` compared with the simulated curve `scenes[k]`.
    pub fn of_scenes(curves: &[MeasuredCurve], scenes: &[usize], options: ResidualOptions) -> Self {
        Self {
            curves: curves.iter().map(|c| Residuals::new(c, options)).collect(),
            scenes: scenes.to_vec(),
        }
    }

    /// Length of the residual vector.
    pub fn len(&self) -> usize {
        self.curves.iter().map(Residuals::len).sum()
    }

    /// Whether there is nothing to compare.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Where each curve's residuals sit in the vector.
    pub fn ranges(&self) -> Vec<std::ops::Range<usize>> {
        let mut start = 0;
        self.curves
            .iter()
            .map(|c| {
                let r = start..start + c.len();
                start = r.end;
                r
            })
            .collect()
    }

    /// The residual vector of the simulated curves, one per scene (–). A scene without a
    /// simulated curve scores every point as missing force (the curve is taken as zero).
    pub fn evaluate(&self, simulated: &[Vec<[f64; 2]>]) -> Vec<f64> {
        self.curves
            .iter()
            .zip(&self.scenes)
            .flat_map(|(c, &s)| c.evaluate(simulated.get(s).map_or(&[][..], Vec::as_slice)))
            .collect()
    }

    /// The last measured CMOD of the curves of scene `scene` (mm): its run goes to here.
    pub fn final_cmod_mm(&self, scene: usize) -> f64 {
        self.of_scene(scene)
            .map(|c| c.final_cmod_mm)
            .fold(0.0, f64::max)
    }

    /// The curves compared with scene `scene`.
    pub fn of_scene(&self, scene: usize) -> impl Iterator<Item = &Residuals> {
        self.curves
            .iter()
            .zip(&self.scenes)
            .filter(move |(_, s)| **s == scene)
            .map(|(c, _)| c)
    }

    /// How many scenes the curves are compared with.
    pub fn scene_count(&self) -> usize {
        self.scenes.iter().max().map_or(0, |m| m + 1)
    }
}

fn nearest(sorted: &[f64], target: f64) -> usize {
    let k = sorted.partition_point(|&c| c < target);
    if k == 0 {
        0
    } else if k == sorted.len() || target - sorted[k - 1] <= sorted[k] - target {
        k - 1
    } else {
        k
    }
}

/// Force of a curve `[[cmod, force], …]` (CMOD increasing) at `cmod`, linear between points;
/// past the end the last force holds (the run stopped at its stop force or CMOD).
pub fn interpolate(curve: &[[f64; 2]], cmod: f64) -> f64 {
    let k = curve.partition_point(|p| p[0] < cmod);
    match k {
        // Before the first point the curve rises from the origin.
        0 => curve.first().map_or(0.0, |p| {
            if p[0] > 0.0 {
                p[1] * (cmod / p[0]).max(0.0)
            } else {
                p[1]
            }
        }),
        k if k == curve.len() => curve[k - 1][1],
        k => {
            let (a, b) = (curve[k - 1], curve[k]);
            if b[0] > a[0] {
                a[1] + (b[1] - a[1]) * (cmod - a[0]) / (b[0] - a[0])
            } else {
                b[1]
            }
        }
    }
}
