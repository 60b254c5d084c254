//! A scene's viscoelastic bulk (`material.viscoelastic`): a Prony series at a reference
//! temperature with its time–temperature shift, turned into what the quasi-static driver runs
//! at the test's temperature and CMOD rate.
//!
//! The bonds off the fracture region follow the series; the cohesive bonds keep
//! `material.youngs_modulus_gpa` for their elastic branch (their softening is rate-independent
//! as before), and ν is constant, so both springs of a bulk bond relax alike.
//!
//! A heterogeneous scene gives a series per phase instead
//! (`microstructure.phases.<phase>.viscoelastic`): each bond off the fracture region follows
//! its phase's series (aggregate–aggregate, mastic–mastic, interface), a phase without one
//! stays elastic, and each series has its own shift.

use fracfit_dem::viscoelastic::bulk::BulkGroup;
use fracfit_dem::viscoelastic::{Prony, PronyTerm, Shift, ViscoelasticError};
use serde::{Deserialize, Serialize};

use crate::error::SceneError;

/// One Maxwell arm, as the scene gives it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PronyTermSpec {
    /// Spring modulus Eᵢ (GPa).
    pub modulus_gpa: f64,
    /// Relaxation time τᵢ at the reference temperature (s).
    pub tau_s: f64,
}

/// `material.viscoelastic`: E(t) = E∞ + Σ Eᵢ·e^(−t/τᵢ) at the reference temperature.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ViscoelasticSpec {
    /// Equilibrium (long-time) modulus E∞ (GPa).
    #[serde(default)]
    pub equilibrium_modulus_gpa: f64,
    /// The Maxwell arms.
    pub prony: Vec<PronyTermSpec>,
    /// Time–temperature shift (`{"law": "wlf", "c1", "c2_k", "reference_temperature_c"}` or
    /// `{"law": "arrhenius", "activation_j_mol", "reference_temperature_c"}`); absent, the series holds
    /// at every temperature.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shift: Option<Shift>,
    /// A factor on every relaxation time (–), on top of the shift: what a calibration can
    /// fit (`relaxation_time_scale`) where the series came from another mix or test.
    #[serde(default = "unit_scale")]
    pub relaxation_time_scale: f64,
}

fn unit_scale() -> f64 {
    1.0
}

/// Where a homogeneous scene's series is.
pub const MATERIAL_FIELD: &str = "material.viscoelastic";

impl ViscoelasticSpec {
    /// The series at the reference temperature, checked, naming the fields under `field`
    /// (where the scene holds this series).
    pub fn prony(&self, field: &str) -> Result<Prony, SceneError> {
        let terms = self
            .prony
            .iter()
            .map(|t| PronyTerm {
                modulus_pa: 1e9 * t.modulus_gpa,
                tau_s: t.tau_s,
            })
            .collect();
        Prony::new(1e9 * self.equilibrium_modulus_gpa, terms).map_err(|e| {
            let field = match &e {
                ViscoelasticError::Empty => format!("{field}.prony"),
                ViscoelasticError::Equilibrium(_) => format!("{field}.equilibrium_modulus_gpa"),
                ViscoelasticError::Modulus { index, .. } => {
                    format!("{field}.prony[{index}].modulus_gpa")
                }
                ViscoelasticError::Tau { index, .. } => format!("{field}.prony[{index}].tau_s"),
                _ => field.to_string(),
            };
            SceneError::field(field, e.to_string())
        })
    }

    /// The shift factor a_T at `temperature_c` (1 without a shift, or at no temperature).
    pub fn shift_factor(&self, field: &str, temperature_c: Option<f64>) -> Result<f64, SceneError> {
        match (&self.shift, temperature_c) {
            (Some(shift), Some(t)) => shift
                .factor(t)
                .map_err(|e| SceneError::field(format!("{field}.shift"), e.to_string())),
            _ => Ok(1.0),
        }
    }

    /// What the driver runs of this series: shifted to `temperature_c` (τ × a_T), with the
    /// modulus the bonds' springs were built with (GPa).
    pub fn group(
        &self,
        field: &str,
        temperature_c: Option<f64>,
        reference_gpa: f64,
    ) -> Result<BulkGroup, SceneError> {
        let scale = self.relaxation_time_scale;
        if !(scale.is_finite() && scale > 0.0) {
            return Err(SceneError::field(
                format!("{field}.relaxation_time_scale"),
                format!("must be a positive finite number, got {scale}"),
            ));
        }
        let prony = self
            .prony(field)?
            .shifted(self.shift_factor(field, temperature_c)? * scale);
        if prony
            .terms
            .iter()
            .any(|t| !(t.tau_s.is_finite() && t.tau_s > 0.0))
        {
            return Err(SceneError::field(
                format!("{field}.shift"),
                format!(
                    "the shifted relaxation times are not positive finite numbers at {} °C",
                    temperature_c.unwrap_or(f64::NAN)
                ),
            ));
        }
        Ok(BulkGroup {
            prony,
            reference_pa: 1e9 * reference_gpa,
        })
    }
}
