//! Twin experiments: a "measured" curve simulated from known values, with optional noise.

use fracfit_specimen::Scene;
use fracfit_specimen::simulate::simulate;

use crate::CalibError;
use crate::curve::MeasuredCurve;
use crate::halton::Rng;

/// How a twin curve is made.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinOptions {
    /// Gaussian noise on each force, as a fraction of that force (–): larger near the peak
    /// than in the tail, as lab noise from a load cell's relative accuracy is.
    pub relative_noise: f64,
    /// Noise seed.
    pub seed: u64,
    /// Largest CMOD step of the simulation (mm): sets how many points the curve has.
    pub max_step_mm: f64,
}

/// Simulates `scene` (its values are the truth) and adds noise.
pub fn twin_curve(scene: &Scene, options: &TwinOptions) -> Result<MeasuredCurve, CalibError> {
    let mut s = scene.clone();
    s.solver.max_step_mm = s.solver.max_step_mm.min(options.max_step_mm);
    let sim = simulate(&s, &mut |_| {}).map_err(|e| CalibError::Forward(e.to_string()))?;
    noisy(&sim.summary.curve, options.relative_noise, options.seed)
}

/// A curve with relative Gaussian noise on force, cleaned like a measured one.
pub fn noisy(curve: &[[f64; 2]], relative: f64, seed: u64) -> Result<MeasuredCurve, CalibError> {
    let mut rng = Rng::new(seed);
    let cmod = curve.iter().map(|p| p[0]).collect();
    let force = curve
        .iter()
        .map(|p| p[1] * (1.0 + relative * rng.normal()))
        .collect();
    Ok(MeasuredCurve::from_points(cmod, force)?)
}
