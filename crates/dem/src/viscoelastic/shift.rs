//! Time–temperature superposition: a test at temperature T behaves as the reference
//! material with every relaxation time multiplied by the shift factor a_T.

use super::ViscoelasticError;

/// Universal gas constant (J/(mol·K)).
const GAS_CONSTANT_J_MOL_K: f64 = 8.314_462_618;

/// A shift-factor law.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "law", rename_all = "snake_case")]
pub enum Shift {
    /// Williams–Landel–Ferry: log₁₀ a_T = −C₁(T − T_ref)/(C₂ + T − T_ref).
    Wlf {
        /// C₁ (–).
        c1: f64,
        /// C₂ (K).
        c2_k: f64,
        /// Reference temperature (°C).
        reference_temperature_c: f64,
    },
    /// Arrhenius: ln a_T = (E_a/R)(1/T − 1/T_ref), temperatures in kelvin.
    Arrhenius {
        /// Activation energy (J/mol).
        activation_j_mol: f64,
        /// Reference temperature (°C).
        reference_temperature_c: f64,
    },
}

impl Shift {
    /// a_T at `temperature_c`, or why it cannot be had (a WLF pole, an overflow).
    pub fn factor(&self, temperature_c: f64) -> Result<f64, ViscoelasticError> {
        let fail = |why: String| Err(ViscoelasticError::Shift(why));
        if !temperature_c.is_finite() || temperature_c <= -273.15 {
            return fail(format!(
                "temperature {temperature_c} °C is not above absolute zero"
            ));
        }
        let a = match *self {
            Self::Wlf {
                c1,
                c2_k,
                reference_temperature_c,
            } => {
                let dt = temperature_c - reference_temperature_c;
                if c2_k + dt <= 0.0 {
                    return fail(format!(
                        "WLF has its pole at C₂ + T − T_ref = 0: {c2_k} K + {dt} K ≤ 0"
                    ));
                }
                10f64.powf(-c1 * dt / (c2_k + dt))
            }
            Self::Arrhenius {
                activation_j_mol,
                reference_temperature_c,
            } => {
                let (t, r) = (temperature_c + 273.15, reference_temperature_c + 273.15);
                (activation_j_mol / GAS_CONSTANT_J_MOL_K * (1.0 / t - 1.0 / r)).exp()
            }
        };
        if a.is_finite() && a > 0.0 {
            Ok(a)
        } else {
            fail(format!(
                "a_T = {a} at {temperature_c} °C: the shift overflows (not a positive finite number)"
            ))
        }
    }
}
