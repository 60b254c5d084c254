//! The fitted parameters, their bounds, and the map to an unbounded variable.
//!
//! Each parameter v in [lower, upper] is v = T(u) with u ∈ ℝ: log-scaled then logistic for
//! the positive material values, logistic for the ratios. No clipping: every u is a valid v.

use serde::{Deserialize, Serialize};

use fracfit_specimen::scene::{Scene, SofteningName};

use crate::CalibError;

mod per_scene;
mod phase;

use phase::{PHASE_KEYS, parse_phase};
pub use phase::{PhaseName, PhaseValue};

/// A parameter the calibration can free.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    /// Tensile strength (MPa).
    Strength,
    /// Fracture energy (J/m²).
    FractureEnergy,
    /// Young's modulus (GPa).
    YoungsModulus,
    /// Bilinear softening: opening at the kink over the final opening (–).
    KinkOpeningRatio,
    /// Bilinear softening: force at the kink over the strength (–).
    KinkForceRatio,
    /// A factor on a viscoelastic bulk's relaxation times (–), on top of the shift.
    RelaxationTimeScale,
    /// One phase's own value in a heterogeneous scene (the others stay).
    Phase(PhaseName, PhaseValue),
}

impl Param {
    /// The key in results and requests, with its unit.
    pub fn key(self) -> &'static str {
        match self {
            Self::Strength => "strength_mpa",
            Self::FractureEnergy => "fracture_energy_j_m2",
            Self::YoungsModulus => "youngs_modulus_gpa",
            Self::KinkOpeningRatio => "softening_kink_opening_ratio",
            Self::KinkForceRatio => "softening_kink_force_ratio",
            Self::RelaxationTimeScale => "relaxation_time_scale",
            Self::Phase(p, v) => PHASE_KEYS[p as usize][v as usize],
        }
    }

    /// Parses a `--fit` list: `strength`, `fracture_energy`, `youngs_modulus`,
    /// `softening_shape` (both kink ratios), `relaxation_time_scale`, a phase's own `phase.quantity`
    /// (`mastic.strength`, `interface.fracture_energy`, …), or any key.
    pub fn parse_list(text: &str) -> Result<Vec<Self>, CalibError> {
        let mut out = Vec::new();
        for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            if let Some(p) = parse_phase(name)? {
                if !out.contains(&p) {
                    out.push(p);
                }
                continue;
            }
            let add: &[Self] = match name {
                "strength" | "strength_mpa" => &[Self::Strength],
                "fracture_energy" | "fracture_energy_j_m2" | "gf" => &[Self::FractureEnergy],
                "youngs_modulus" | "youngs_modulus_gpa" | "e" => &[Self::YoungsModulus],
                "softening_shape" => &[Self::KinkOpeningRatio, Self::KinkForceRatio],
                "softening_kink_opening_ratio" => &[Self::KinkOpeningRatio],
                "softening_kink_force_ratio" => &[Self::KinkForceRatio],
                "relaxation_time_scale" => &[Self::RelaxationTimeScale],
                other => {
                    return Err(CalibError::field(
                        "fit",
                        format!(
                            "unknown parameter '{other}' (use strength, fracture_energy, \
                             youngs_modulus, softening_shape, relaxation_time_scale, or phase.quantity such as \
                             mastic.strength)"
                        ),
                    ));
                }
            };
            for p in add {
                if !out.contains(p) {
                    out.push(*p);
                }
            }
        }
        if out.is_empty() {
            return Err(CalibError::field("fit", "names no parameter"));
        }
        for p in &out {
            if let Self::Phase(_, v) = p
                && out.contains(&v.global())
            {
                return Err(CalibError::field(
                    "fit",
                    format!(
                        "{} scales every phase, so it cannot be fitted with {}",
                        v.global().key(),
                        p.key()
                    ),
                ));
            }
        }
        Ok(out)
    }

    /// [`Param::parse_list`] for another request field than `fit` (`per_scene`): its errors
    /// name that field.
    pub fn parse_field(text: &str, field: &str) -> Result<Vec<Self>, CalibError> {
        Self::parse_list(text).map_err(|e| match e {
            CalibError::Field { reason, .. } => CalibError::field(field, reason),
            other => other,
        })
    }

    /// Whether the parameter is a ratio in (0, 1) (linear transform) or a positive value.
    pub fn is_ratio(self) -> bool {
        matches!(self, Self::KinkOpeningRatio | Self::KinkForceRatio)
    }

    /// The value in a scene, in the key's unit. In a heterogeneous scene strength, Gf and E
    /// are the mastic's and stand for a global scale on all three phases.
    pub fn get(self, scene: &Scene) -> f64 {
        if let (Self::Phase(p, v), Some(m)) = (self, scene.microstructure.as_ref()) {
            let spec = p.of(&m.phases);
            return match v {
                PhaseValue::Strength => spec.strength_mpa,
                PhaseValue::FractureEnergy => spec.fracture_energy_j_m2,
                PhaseValue::YoungsModulus => spec.youngs_modulus_gpa.unwrap_or(f64::NAN),
            };
        }
        if let Some(mastic) = scene.microstructure.as_ref().map(|m| &m.phases.mastic) {
            match self {
                Self::Strength => return mastic.strength_mpa,
                Self::FractureEnergy => return mastic.fracture_energy_j_m2,
                Self::YoungsModulus => return scene.reference_modulus_gpa(),
                _ => {}
            }
        }
        let m = &scene.material;
        match self {
            Self::Strength => m.strength_mpa,
            Self::FractureEnergy => m.fracture_energy_j_m2,
            Self::YoungsModulus => m.youngs_modulus_gpa,
            Self::KinkOpeningRatio => m.softening_kink.opening_ratio,
            Self::KinkForceRatio => m.softening_kink.force_ratio,
            // Outside a viscoelastic scene: refused by `Space::new`.
            Self::RelaxationTimeScale => scene
                .matrix_viscoelastic()
                .map_or(f64::NAN, |(v, _)| v.relaxation_time_scale),
            // A phase value outside a heterogeneous scene: refused by `Space::new`.
            Self::Phase(..) => f64::NAN,
        }
    }

    /// Sets the value in a scene. In a heterogeneous scene strength, Gf and E scale all
    /// three phases by the mastic's change, keeping their ratios (Table 5: 2.85 : 1 : 0.91),
    /// and the relaxation-time scale every phase's series by the matrix's.
    pub fn set(self, scene: &mut Scene, value: f64) {
        if let Self::Phase(p, v) = self {
            if let Some(m) = scene.microstructure.as_mut() {
                let spec = p.of_mut(&mut m.phases);
                match v {
                    PhaseValue::Strength => spec.strength_mpa = value,
                    PhaseValue::FractureEnergy => spec.fracture_energy_j_m2 = value,
                    PhaseValue::YoungsModulus => spec.youngs_modulus_gpa = Some(value),
                }
            }
            return;
        }
        let old = self.get(scene);
        if self == Self::RelaxationTimeScale {
            // Every series by the matrix's change: the phases share the binder's times.
            let factor = if old > 0.0 { value / old } else { 1.0 };
            for v in scene.viscoelastic_mut() {
                v.relaxation_time_scale = if v.relaxation_time_scale == old {
                    value
                } else {
                    v.relaxation_time_scale * factor
                };
            }
            return;
        }
        if let Some(micro) = scene.microstructure.as_mut()
            && matches!(
                self,
                Self::Strength | Self::FractureEnergy | Self::YoungsModulus
            )
        {
            let factor = if old > 0.0 { value / old } else { 1.0 };
            for (_, p) in micro.phases.named_mut() {
                match self {
                    Self::Strength => p.strength_mpa *= factor,
                    Self::FractureEnergy => p.fracture_energy_j_m2 *= factor,
                    _ => p.youngs_modulus_gpa = p.youngs_modulus_gpa.map(|e| e * factor),
                }
            }
            return;
        }
        let m = &mut scene.material;
        match self {
            Self::Strength => m.strength_mpa = value,
            Self::FractureEnergy => m.fracture_energy_j_m2 = value,
            Self::YoungsModulus => m.youngs_modulus_gpa = value,
            Self::KinkOpeningRatio => m.softening_kink.opening_ratio = value,
            Self::KinkForceRatio => m.softening_kink.force_ratio = value,
            Self::RelaxationTimeScale | Self::Phase(..) => {}
        }
    }

    /// Why `scene` cannot take this parameter, if it cannot: the relaxation times need a
    /// viscoelastic bulk, a phase's value a heterogeneous scene, and its modulus one that
    /// the phase states.
    fn refused_by(self, scene: &Scene) -> Option<String> {
        if self == Self::RelaxationTimeScale {
            return scene.matrix_viscoelastic().is_none().then(|| {
                format!(
                    "{} needs a viscoelastic bulk (material.viscoelastic, or a phase's); this scene's is elastic",
                    self.key()
                )
            });
        }
        let Self::Phase(p, v) = self else {
            return None;
        };
        let Some(m) = scene.microstructure.as_ref() else {
            return Some(format!(
                "{} needs a heterogeneous scene (microstructure); this one is homogeneous",
                self.key()
            ));
        };
        (v == PhaseValue::YoungsModulus && p.of(&m.phases).youngs_modulus_gpa.is_none()).then(
            || {
                format!(
                    "{} is not stated in the scene (its springs come from the other phases'), \
                     so it cannot be fitted",
                    self.key()
                )
            },
        )
    }

    /// Why `scene` cannot take this parameter, with the softening a ratio needs.
    fn refusal(self, scene: &Scene) -> Option<String> {
        if let Some(why) = self.refused_by(scene) {
            return Some(why);
        }
        (self.is_ratio() && scene.material.softening != SofteningName::Bilinear)
            .then(|| format!("{} needs material.softening = \"bilinear\"", self.key()))
    }

    /// Default bounds about an initial guess: ×/÷ 4 for material values (×/÷ 3 for E, ×/÷ 10
    /// for the relaxation times, which a series from another mix can miss by a decade), and
    /// (0.02, 0.98) for ratios.
    pub fn default_bounds(self, initial: f64) -> (f64, f64) {
        match self {
            Self::YoungsModulus | Self::Phase(_, PhaseValue::YoungsModulus) => {
                (initial / 3.0, initial * 3.0)
            }
            Self::RelaxationTimeScale => (initial / 10.0, initial * 10.0),
            p if p.is_ratio() => (0.02, 0.98),
            _ => (initial / 4.0, initial * 4.0),
        }
    }
}

/// One freed parameter with its bounds and initial guess (in the key's unit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    /// Which.
    pub param: Param,
    /// Initial guess.
    pub initial: f64,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// In a fit of several scenes, the one scene this copy is for; `None`: shared by all.
    #[serde(default)]
    pub scene: Option<usize>,
}

impl ParamSpec {
    /// The key in results: the parameter's, with `@k` for scene k's own copy.
    pub fn key(&self) -> String {
        match self.scene {
            Some(k) => format!("{}@{k}", self.param.key()),
            None => self.param.key().to_string(),
        }
    }
}

/// Bounds or an initial guess stated by the caller for one parameter.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamOverride {
    /// Initial guess (default: the scene's value).
    pub initial: Option<f64>,
    /// Lower bound.
    pub lower: Option<f64>,
    /// Upper bound.
    pub upper: Option<f64>,
}

/// The parameter space of a calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Space {
    /// The freed parameters, in order.
    pub specs: Vec<ParamSpec>,
}

fn logistic(u: f64) -> f64 {
    1.0 / (1.0 + (-u).exp())
}

impl Space {
    /// The space for `params` with defaults from `scene` and any overrides (by key).
    pub fn new(
        scene: &Scene,
        params: &[Param],
        overrides: &std::collections::BTreeMap<String, ParamOverride>,
    ) -> Result<Self, CalibError> {
        for key in overrides.keys() {
            if !params.iter().any(|p| p.key() == key) {
                return Err(CalibError::field(
                    format!("bounds.{key}"),
                    "is not a fitted parameter",
                ));
            }
        }
        let mut specs = Vec::new();
        for &param in params {
            if let Some(why) = param.refusal(scene) {
                return Err(CalibError::field("fit", why));
            }
            let o = overrides.get(param.key()).copied().unwrap_or_default();
            let initial = o.initial.unwrap_or_else(|| param.get(scene));
            let (lo, hi) = param.default_bounds(initial);
            let spec = ParamSpec {
                param,
                initial,
                lower: o.lower.unwrap_or(lo),
                upper: o.upper.unwrap_or(hi),
                scene: None,
            };
            let field = format!("bounds.{}", param.key());
            if !(spec.lower.is_finite() && spec.upper.is_finite() && spec.lower < spec.upper) {
                return Err(CalibError::field(
                    field,
                    format!("needs lower < upper, got {} and {}", spec.lower, spec.upper),
                ));
            }
            if !param.is_ratio() && spec.lower <= 0.0 {
                return Err(CalibError::field(field, "lower bound must be > 0"));
            }
            if param.is_ratio() && (spec.lower <= 0.0 || spec.upper >= 1.0) {
                return Err(CalibError::field(
                    field,
                    "a ratio's bounds must lie in (0, 1)",
                ));
            }
            if !(spec.initial > spec.lower && spec.initial < spec.upper) {
                return Err(CalibError::field(
                    format!("bounds.{}.initial", param.key()),
                    format!(
                        "{} lies outside ({}, {})",
                        spec.initial, spec.lower, spec.upper
                    ),
                ));
            }
            specs.push(spec);
        }
        Ok(Self { specs })
    }

    /// Why another scene of the same fit (a second specimen) cannot take these parameters,
    /// if it cannot: `field` names that scene in the error.
    pub fn admits(&self, scene: &Scene, field: &str) -> Result<(), CalibError> {
        match self.specs.iter().find_map(|s| s.param.refusal(scene)) {
            Some(why) => Err(CalibError::field(field, why)),
            None => Ok(()),
        }
    }

    /// Number of parameters.
    pub fn len(&self) -> usize {
        self.specs.len()
    }

    /// Whether no parameter is free.
    pub fn is_empty(&self) -> bool {
        self.specs.is_empty()
    }

    /// Where the bounds put a parameter, as a fraction t ∈ (0, 1) of the (log) range.
    fn fraction(spec: &ParamSpec, v: f64) -> f64 {
        if spec.param.is_ratio() {
            (v - spec.lower) / (spec.upper - spec.lower)
        } else {
            (v / spec.lower).ln() / (spec.upper / spec.lower).ln()
        }
    }

    fn from_fraction(spec: &ParamSpec, t: f64) -> f64 {
        if spec.param.is_ratio() {
            spec.lower + (spec.upper - spec.lower) * t
        } else {
            spec.lower * (spec.upper / spec.lower).powf(t)
        }
    }

    /// Physical values of an unbounded point.
    pub fn values(&self, u: &[f64]) -> Vec<f64> {
        self.specs
            .iter()
            .zip(u)
            .map(|(s, &u)| Self::from_fraction(s, logistic(u)))
            .collect()
    }

    /// The unbounded point of physical values (strictly inside the bounds).
    pub fn unbounded(&self, values: &[f64]) -> Vec<f64> {
        self.specs
            .iter()
            .zip(values)
            .map(|(s, &v)| {
                let t = Self::fraction(s, v).clamp(1e-12, 1.0 - 1e-12);
                (t / (1.0 - t)).ln()
            })
            .collect()
    }

    /// The unbounded point of a fraction t ∈ (0, 1) of each range (for start designs).
    pub fn unbounded_of_fractions(&self, t: &[f64]) -> Vec<f64> {
        t.iter()
            .map(|&t| {
                let t = t.clamp(1e-9, 1.0 - 1e-9);
                (t / (1.0 - t)).ln()
            })
            .collect()
    }

    /// dv/du of each parameter at `u`.
    pub fn derivative(&self, u: &[f64]) -> Vec<f64> {
        self.specs
            .iter()
            .zip(u)
            .map(|(s, &u)| {
                let t = logistic(u);
                let dt = t * (1.0 - t);
                let v = Self::from_fraction(s, t);
                if s.param.is_ratio() {
                    (s.upper - s.lower) * dt
                } else {
                    v * (s.upper / s.lower).ln() * dt
                }
            })
            .collect()
    }

    /// The fraction of each range at `u` (near 0 or 1: at a bound).
    pub fn fractions(&self, u: &[f64]) -> Vec<f64> {
        u.iter().map(|&u| logistic(u)).collect()
    }

    /// `key → value` of an unbounded point.
    pub fn named(&self, u: &[f64]) -> std::collections::BTreeMap<String, f64> {
        self.specs
            .iter()
            .zip(self.values(u))
            .map(|(s, v)| (s.key(), v))
            .collect()
    }

    /// A scene with the values of `u` set.
    pub fn apply(&self, scene: &Scene, u: &[f64]) -> Scene {
        let mut s = scene.clone();
        for (spec, v) in self.specs.iter().zip(self.values(u)) {
            spec.param.set(&mut s, v);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heterogeneous_scene_scales_all_phases_and_keeps_their_ratios() {
        let text = include_str!("../../../../examples/dct_heterogeneous_case2.json");
        let mut scene = Scene::parse(text, &[]).expect("scene");
        assert_eq!(Param::Strength.get(&scene), 2.31);
        Param::Strength.set(&mut scene, 2.31 * 1.2);
        Param::FractureEnergy.set(&mut scene, 150.0);
        Param::YoungsModulus.set(&mut scene, 22.8);
        let p = &scene.microstructure.as_ref().expect("phases").phases;
        assert!((p.aggregate.strength_mpa - 6.59 * 1.2).abs() < 1e-12);
        assert!((p.interface.strength_mpa - 2.11 * 1.2).abs() < 1e-12);
        assert!((p.aggregate.strength_mpa / p.mastic.strength_mpa - 6.59 / 2.31).abs() < 1e-12);
        assert!((p.aggregate.fracture_energy_j_m2 - 427.5).abs() < 1e-9);
        assert_eq!(p.aggregate.youngs_modulus_gpa, Some(113.6));
        // The homogeneous material is left alone.
        assert_eq!(scene.material.strength_mpa, 3.56);
        scene.validate().expect("still valid");
    }
}
