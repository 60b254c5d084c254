//! Checks that a valid-looking scene is also one the solver can represent and finish: step
//! sizes in order, counts of at least one, and a particle count the machine can hold.

use super::{Scene, SolverSpec, SpecimenSpec};
use crate::error::SceneError;

/// Most particles a scene may pack (about 0.07 mm radius on the 150 mm DC(T); the seed's
/// 0.35 mm packs 38,215). Past it the build alone would take the machine's memory.
pub const MAX_PARTICLES: f64 = 1e6;

/// A value as a reader wants it: plain in the usual range, else in e-notation.
fn num(v: f64) -> String {
    if v == 0.0 || (1e-4..1e6).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// min ≤ max step, min ≤ initial step ≤ the largest CMOD, and a step cap of at least one. Out of
/// order they panicked in a clamp (`solver.min_step_mm = 1`, `solver.max_step_mm = 1e-12`), or
/// an initial step of 10³⁰⁰ mm was halved a thousand times before its first step. (An initial
/// step past the largest is allowed: the calibrator caps the largest below the default first.)
pub(super) fn check_steps(s: &SolverSpec, max_cmod_mm: f64) -> Result<(), SceneError> {
    if s.min_step_mm > s.max_step_mm {
        return Err(SceneError::field(
            "solver.min_step_mm",
            format!(
                "must not exceed solver.max_step_mm ({} mm), got {} mm",
                num(s.max_step_mm),
                num(s.min_step_mm)
            ),
        ));
    }
    if !(s.min_step_mm..=max_cmod_mm.max(s.min_step_mm)).contains(&s.initial_step_mm) {
        return Err(SceneError::field(
            "solver.initial_step_mm",
            format!(
                "must lie between solver.min_step_mm ({} mm) and loading.max_cmod_mm ({} mm), \
                 got {} mm",
                num(s.min_step_mm),
                num(max_cmod_mm),
                num(s.initial_step_mm)
            ),
        ));
    }
    if s.max_steps == 0 {
        return Err(SceneError::field("solver.max_steps", "must be at least 1"));
    }
    Ok(())
}

/// The specimen's area over a triangular packing's 2√3·R² per particle, at most
/// [`MAX_PARTICLES`].
pub(super) fn check_particle_count(scene: &Scene) -> Result<(), SceneError> {
    let area_mm2 = match &scene.specimen {
        SpecimenSpec::Dct(g) => std::f64::consts::PI * 0.25 * g.diameter_mm * g.diameter_mm,
        SpecimenSpec::Seb(g) => g.length_mm * g.depth_mm,
    };
    let r = scene.packing.radius_mm;
    let particles = area_mm2 / (2.0 * 3f64.sqrt() * r * r);
    if particles > MAX_PARTICLES {
        let smallest = (area_mm2 / (2.0 * 3f64.sqrt() * MAX_PARTICLES)).sqrt();
        return Err(SceneError::field(
            "packing.radius_mm",
            format!(
                "{} mm would pack about {particles:.1e} particles, more than the \
                 {MAX_PARTICLES:.0e} this build can hold; use at least {smallest:.3} mm",
                num(r)
            ),
        ));
    }
    Ok(())
}
