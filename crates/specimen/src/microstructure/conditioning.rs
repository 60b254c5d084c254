//! An estimate, at validation, of how many digits the stiffness factor keeps: a phase
//! contrast the solver cannot represent is refused, naming the phases, before any run.
//!
//! A lattice's stiffness has a condition number growing with the square of the particles
//! across it; Jacobi scaling takes out the size of the springs but not their contrast within
//! one matrix, so κ ≈ (E_max / E_min)·(extent / 2R)².

use super::MicrostructureSpec;
use crate::error::SceneError;

/// Largest estimated condition number accepted (–): of a double's 16 digits it leaves three
/// for the displacements.
pub const MAX_CONDITION_ESTIMATE: f64 = 1e13;

impl MicrostructureSpec {
    /// κ ≈ (E_max / E_min)·(`extent_mm` / 2`radius_mm`)² and the stiffest and softest phases.
    pub fn condition_estimate(
        &self,
        extent_mm: f64,
        radius_mm: f64,
    ) -> (f64, &'static str, &'static str) {
        let given: Vec<(&'static str, f64)> = self
            .phases
            .named()
            .into_iter()
            .filter_map(|(name, p)| p.youngs_modulus_gpa.map(|e| (name, e)))
            .collect();
        let by_e = |a: &&(&'static str, f64), b: &&(&'static str, f64)| a.1.total_cmp(&b.1);
        let (Some(stiff), Some(soft)) = (given.iter().max_by(by_e), given.iter().min_by(by_e))
        else {
            return (1.0, "mastic", "mastic");
        };
        let across = extent_mm / (2.0 * radius_mm);
        (stiff.1 / soft.1 * across * across, stiff.0, soft.0)
    }

    /// Refuses a contrast whose estimated κ passes [`MAX_CONDITION_ESTIMATE`], naming the
    /// stiffer phase's modulus.
    pub fn check_conditioning(&self, extent_mm: f64, radius_mm: f64) -> Result<(), SceneError> {
        let (kappa, stiff, soft) = self.condition_estimate(extent_mm, radius_mm);
        if kappa.is_finite() && kappa <= MAX_CONDITION_ESTIMATE {
            return Ok(());
        }
        let e = |name: &str| {
            self.phases
                .named()
                .into_iter()
                .find(|(n, _)| *n == name)
                .and_then(|(_, p)| p.youngs_modulus_gpa)
                .unwrap_or(f64::NAN)
        };
        let across = extent_mm / (2.0 * radius_mm);
        let limit = MAX_CONDITION_ESTIMATE / (across * across);
        Err(SceneError::field(
            format!("microstructure.phases.{stiff}.youngs_modulus_gpa"),
            format!(
                "{} GPa against the {soft}'s {} GPa is a contrast of {:.1e}:1; over {across:.0} \
                 particles across, the stiffness's condition number would be about {kappa:.1e}, \
                 leaving the factor fewer than 3 of its 16 digits: keep the contrast below \
                 {limit:.1e}:1 at this radius",
                e(stiff),
                e(soft),
                e(stiff) / e(soft),
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(aggregate_gpa: f64) -> MicrostructureSpec {
        let text = format!(
            r#"{{"phases": {{
                "aggregate": {{"youngs_modulus_gpa": {aggregate_gpa}, "poisson_ratio": 0.15,
                               "strength_mpa": 6.59, "fracture_energy_j_m2": 855}},
                "mastic": {{"youngs_modulus_gpa": 11.4, "poisson_ratio": 0.2,
                            "strength_mpa": 2.31, "fracture_energy_j_m2": 300}},
                "interface": {{"strength_mpa": 2.11, "fracture_energy_j_m2": 273}}}},
               "generated": {{}}}}"#
        );
        serde_json::from_str(&text).expect("spec")
    }

    #[test]
    fn the_estimate_is_the_contrast_times_the_particles_across_squared() {
        let (kappa, stiff, soft) = spec(114.0).condition_estimate(150.0, 1.0);
        assert_eq!((stiff, soft), ("aggregate", "mastic"));
        assert!(
            (kappa / (10.0 * 75.0 * 75.0) - 1.0).abs() < 1e-12,
            "{kappa}"
        );
    }

    #[test]
    fn a_contrast_past_the_digits_is_refused_naming_the_stiffer_phase() {
        assert!(spec(1.14e6).check_conditioning(150.0, 1.0).is_ok());
        let e = spec(1.14e11)
            .check_conditioning(150.0, 1.0)
            .expect_err("refused");
        assert_eq!(
            e.field_name(),
            "microstructure.phases.aggregate.youngs_modulus_gpa"
        );
        assert!(e.to_string().contains("mastic"), "{e}");
    }
}
