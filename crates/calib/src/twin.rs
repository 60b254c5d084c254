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

/// How [`lab_record`] writes a curve as a test machine's export.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LabRecord {
    /// Rows a second (Hz).
    pub sample_hz: f64,
    /// The ramp's CMOD rate (mm/s).
    pub cmod_rate_mm_per_s: f64,
    /// Ripple amplitude on force (N): a 7.3 Hz hum of 0.7 of it plus white noise of 0.3.
    pub ripple_n: f64,
    /// Pre-load hold before the ramp (s), at [`LabRecord::seating_force_n`].
    pub hold_s: f64,
    /// The seating force the hold stands at (N).
    pub seating_force_n: f64,
    /// Extra CMOD a seating toe adds while the force is below 10 % of the peak (mm).
    pub toe_mm: f64,
    /// Test temperature (°C), written with a small drift.
    pub temperature_c: f64,
    /// Noise seed.
    pub seed: u64,
}

impl Default for LabRecord {
    fn default() -> Self {
        Self {
            sample_hz: 100.0,
            cmod_rate_mm_per_s: 0.017,
            ripple_n: 5.0,
            hold_s: 5.0,
            seating_force_n: 100.0,
            toe_mm: 0.015,
            temperature_c: -16.0,
            seed: 2026,
        }
    }
}

/// The CMOD a gauge reads at `[cmod, force]` of the true curve, with the toe: extra opening
/// growing to `toe_mm` as the force rises to a tenth of the peak before it, then constant.
fn with_toe(curve: &[[f64; 2]], toe_mm: f64) -> Vec<[f64; 2]> {
    let peak_at = curve
        .iter()
        .enumerate()
        .max_by(|a, b| a.1[1].total_cmp(&b.1[1]))
        .map_or(0, |(i, _)| i);
    let knee = 0.1 * curve[peak_at][1];
    curve
        .iter()
        .enumerate()
        .map(|(i, &[c, f])| {
            let x = if i <= peak_at {
                (f / knee).min(1.0)
            } else {
                1.0
            };
            [c + toe_mm * (2.0 * x - x * x), f]
        })
        .collect()
}

/// A simulated curve (`[[cmod_mm, force_n], …]`, from the origin) written as a DC(T) machine
/// exports it: a preamble, tab separated, `Time (s)`, `Actuator displacement (mm)`,
/// `Force (kN)` recorded negative, `CMOD (mm)`, `Temperature (°C)`; a pre-load hold, then
/// the ramp at a constant CMOD rate sampled at `sample_hz`, with ripple and a seating toe.
pub fn lab_record(curve: &[[f64; 2]], r: &LabRecord) -> String {
    let gauge = with_toe(curve, r.toe_mm);
    let mut rng = Rng::new(r.seed);
    // The CMOD where the pre-peak branch reaches the seating force.
    let seat = gauge
        .windows(2)
        .find(|w| w[0][1] <= r.seating_force_n && w[1][1] > r.seating_force_n)
        .map_or(0.0, |w| {
            w[0][0] + (r.seating_force_n - w[0][1]) / (w[1][1] - w[0][1]) * (w[1][0] - w[0][0])
        });
    let end = gauge.last().map_or(0.0, |p| p[0]);
    let dt = 1.0 / r.sample_hz;
    let hold_rows = (r.hold_s * r.sample_hz).round() as usize;
    let ramp_rows = ((end - seat) / (r.cmod_rate_mm_per_s * dt)).floor() as usize;
    let mut out = String::with_capacity(64 * (hold_rows + ramp_rows));
    out.push_str("Test: ASTM D7313\nSpecimen type: DC(T)\n");
    out.push_str("Specimen ID: SYN-1 (synthetic: written by fracfit_calib::twin::lab_record)\n");
    out.push_str(&format!(
        "Sample rate (Hz): {}\nCMOD rate (mm/s): {}\n",
        r.sample_hz, r.cmod_rate_mm_per_s
    ));
    out.push_str("Time (s)\tActuator displacement (mm)\tForce (kN)\tCMOD (mm)\tTemperature (°C)\n");
    for i in 0..hold_rows + ramp_rows {
        let t = i as f64 * dt;
        let cmod = if i < hold_rows {
            seat
        } else {
            seat + r.cmod_rate_mm_per_s * (t - hold_rows as f64 * dt)
        };
        let force = if i < hold_rows {
            r.seating_force_n
        } else {
            crate::residuals::interpolate(&gauge, cmod)
        };
        let ripple =
            r.ripple_n * (0.7 * (2.0 * std::f64::consts::PI * 7.3 * t).sin() + 0.3 * rng.normal());
        let temperature = r.temperature_c + 0.05 * (t / 30.0).sin();
        out.push_str(&format!(
            "{t:.3}\t{:.5}\t{:.5}\t{cmod:.5}\t{temperature:.2}\n",
            1.3 * cmod,
            -(force + ripple) / 1e3,
        ));
    }
    out
}
