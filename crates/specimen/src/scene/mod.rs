//! Scene files: the specimen, packing, material, fracture region, loading and solver, in
//! JSON with the unit in every key. Every field has a default except the SE(B) geometry;
//! unknown fields are errors; `--set dotted.path=value` overrides any field.

use fracfit_dem::Plane;
use fracfit_dem::error::require_positive;
use serde::{Deserialize, Serialize};
use serde_json::Value;

mod bulk;
mod limits;
mod overrides;
mod renamed;

pub use crate::dct::DctGeometry;
pub use crate::error::SceneError;
use crate::error::json_error_field;
pub use crate::material::{Kink, MaterialSpec, SofteningName};
use crate::microstructure::MicrostructureSpec;
use crate::packing::Arrangement;
pub use crate::seb::SebGeometry;
pub use crate::units::mm;
pub use overrides::apply_override;

/// The specimen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum SpecimenSpec {
    /// Disk-shaped compact tension, ASTM D7313.
    Dct(DctGeometry),
    /// Single-edge notched beam in three-point bending.
    Seb(SebGeometry),
}

impl Default for SpecimenSpec {
    fn default() -> Self {
        SpecimenSpec::Dct(DctGeometry::default())
    }
}

impl SpecimenSpec {
    /// `"dct"` or `"seb"`.
    pub fn name(&self) -> &'static str {
        match self {
            SpecimenSpec::Dct(_) => "dct",
            SpecimenSpec::Seb(_) => "seb",
        }
    }

    /// Thickness (mm).
    pub fn thickness_mm(&self) -> f64 {
        match self {
            SpecimenSpec::Dct(g) => g.thickness_mm,
            SpecimenSpec::Seb(g) => g.thickness_mm,
        }
    }
}

/// Particle packing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PackingSpec {
    /// Particle radius R (mm).
    pub radius_mm: f64,
    /// `"horizontal"` or `"vertical"`; default: the one whose bonds all cross the specimen's
    /// crack at the same angle (horizontal for DC(T), vertical for SE(B)).
    pub arrangement: Option<Arrangement>,
}

impl Default for PackingSpec {
    fn default() -> Self {
        Self {
            radius_mm: 0.35,
            arrangement: None,
        }
    }
}

/// Where bonds may soften and fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FractureRegion {
    /// Only the bonds across the ligament line (the seed's homogeneous model).
    #[default]
    Ligament,
    /// Every bond.
    Everywhere,
}

impl FractureRegion {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            FractureRegion::Ligament => "ligament",
            FractureRegion::Everywhere => "everywhere",
        }
    }
}

/// Loading, as in the lab.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoadingSpec {
    /// CMOD rate (mm/s): the time scale of a viscoelastic bulk; for an elastic one it only
    /// sets the reported test time.
    pub cmod_rate_mm_per_s: f64,
    /// Stop once the post-peak force falls below this (kN).
    pub stop_force_n: f64,
    /// Stop at this CMOD (mm).
    pub max_cmod_mm: f64,
    /// Test temperature (°C): where a viscoelastic bulk's shift is evaluated; absent, at
    /// the shift's reference temperature.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature_c: Option<f64>,
}

impl Default for LoadingSpec {
    fn default() -> Self {
        Self {
            cmod_rate_mm_per_s: 0.017,
            stop_force_n: 100.0,
            max_cmod_mm: 10.0,
            temperature_c: None,
        }
    }
}

/// Which solver level runs the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SolverLevel {
    /// The cheapest level that is exact for the scene: reduced for a `"ligament"` region,
    /// full otherwise (neither the growing region nor the lazy level is faster there yet:
    /// thousands of bonds soften at once, and their dense active-set system costs more than
    /// the sparse full solve).
    #[default]
    Auto,
    /// Quasi-static on every particle's DOFs.
    Full,
    /// Quasi-static condensed onto the cohesive bonds and contacts (exact when every other
    /// bond stays elastic, as on a `"ligament"`).
    Reduced,
    /// Quasi-static condensed onto the elements that load, activated as they do (exact:
    /// every element outside stays below `solver.lazy_activation_of_strength` of its strength). Fast
    /// where few bonds soften at once (brittle mixtures); on request only.
    Lazy,
    /// The explicit dynamic reference (PFC-style), servo-controlled on CMOD.
    Explicit,
}

/// How the full level iterates a load step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SolverIteration {
    /// The secant stiffness with Anderson acceleration.
    #[default]
    Secant,
    /// Newton's method with the consistent tangent (sparse LU of the bordered system).
    Newton,
    /// Newton, and the secant iteration for a step that Newton does not converge.
    Auto,
}

impl From<SolverIteration> for fracfit_dem::quasi_static::Iteration {
    fn from(i: SolverIteration) -> Self {
        use fracfit_dem::quasi_static::Iteration;
        match i {
            SolverIteration::Secant => Iteration::Secant,
            SolverIteration::Newton => Iteration::Newton,
            SolverIteration::Auto => Iteration::Auto,
        }
    }
}

/// Explicit solver settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExplicitSpec {
    /// PFC's local damping α (–).
    pub local_damping: f64,
    /// Fraction of the critical time step (–).
    pub safety: f64,
    /// Density scaling (–): changes the physical time, not the steps (reported).
    pub density_scale: f64,
    /// CMOD ramp per step (µm): smaller is closer to quasi-static and slower.
    pub cmod_per_step_um: f64,
    /// Fraction of the lag behind the ramp the servo makes up each step (–).
    pub servo_gain: f64,
    /// Record the curve every this much CMOD (mm).
    pub record_every_mm: f64,
    /// Safety cap on steps.
    pub max_steps: usize,
    /// Search for new contacts between unlinked particles (every pair that touches at the
    /// start is already a bond or a contact element, so the search only matters for large
    /// motions).
    pub detect_contacts: bool,
}

impl Default for ExplicitSpec {
    fn default() -> Self {
        Self {
            local_damping: 0.7,
            safety: 0.8,
            density_scale: 1.0,
            cmod_per_step_um: 0.001,
            servo_gain: 0.02,
            record_every_mm: 0.002,
            max_steps: 20_000_000,
            detect_contacts: false,
        }
    }
}

/// Quasi-static solver settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SolverSpec {
    /// `"auto"`, `"full"`, `"reduced"`, `"lazy"` or `"explicit"` ([`SolverLevel`]).
    pub level: SolverLevel,
    /// The full level's iteration: `"secant"`, `"newton"` or `"auto"` (the condensed levels
    /// have their own).
    pub iteration: SolverIteration,
    /// First CMOD step (mm).
    pub initial_step_mm: f64,
    /// Largest CMOD step (mm).
    pub max_step_mm: f64,
    /// Smallest CMOD step before the run fails (mm).
    pub min_step_mm: f64,
    /// Force residual tolerance as a share of the largest bond strength (–).
    pub tolerance_of_strength: f64,
    /// Iterations per step before the step is cut.
    pub max_iterations: usize,
    /// Largest force change per step as a share of the peak so far (–).
    pub max_force_change_of_peak: f64,
    /// Largest gap between the curve and a step's chord, as a share of the peak (–, 0 off).
    pub max_curve_error_of_peak: f64,
    /// Safety cap on steps.
    pub max_steps: usize,
    /// Reduced `"everywhere"`: half-width of the starting band about the crack line (mm).
    pub band_mm: f64,
    /// Reduced `"everywhere"`: grow where a condensed bond's force over strength passes this.
    pub growth_threshold: f64,
    /// Reduced `"everywhere"`: most runs before giving up growing (the result says so).
    pub max_growth_rounds: usize,
    /// Lazy level: an element whose force over strength passes this joins the iterated set.
    pub lazy_watch_of_strength: f64,
    /// Lazy level: a step at whose end an element outside passes this is redone with it in.
    pub lazy_activation_of_strength: f64,
    /// Lazy level: most iterated variables (two per element). A run that needs more ends
    /// with `ActiveSetLimit` naming this field; nothing falls back to the full level (ask for
    /// `"full"`, or `"auto"`, which does not choose the lazy level).
    pub lazy_max_variables: usize,
}

impl SolverSpec {
    /// The lazy level's settings.
    pub fn lazy(&self) -> fracfit_dem::reduced::LazySettings {
        fracfit_dem::reduced::LazySettings {
            watch: self.lazy_watch_of_strength,
            activation: self.lazy_activation_of_strength,
            max_variables: self.lazy_max_variables,
        }
    }
}

/// The lazy level's defaults, defined once in `dem`.
const LAZY: fracfit_dem::reduced::LazySettings = fracfit_dem::reduced::LazySettings::DEFAULT;

impl Default for SolverSpec {
    fn default() -> Self {
        Self {
            level: SolverLevel::Auto,
            iteration: SolverIteration::Secant,
            initial_step_mm: 0.002,
            max_step_mm: 0.1,
            min_step_mm: 1e-7,
            tolerance_of_strength: 1e-4,
            max_iterations: 60,
            max_force_change_of_peak: 0.04,
            max_curve_error_of_peak: 3e-4,
            max_steps: 5000,
            band_mm: 3.0,
            growth_threshold: 0.8,
            max_growth_rounds: 8,
            lazy_watch_of_strength: LAZY.watch,
            lazy_activation_of_strength: LAZY.activation,
            lazy_max_variables: LAZY.max_variables,
        }
    }
}

/// A whole scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scene {
    /// The specimen and its geometry.
    pub specimen: SpecimenSpec,
    /// Particles.
    pub packing: PackingSpec,
    /// `"strain"` or `"stress"`.
    pub plane: Plane,
    /// The material.
    pub material: MaterialSpec,
    /// Where bonds may fail.
    pub fracture_region: FractureRegion,
    /// Loading.
    pub loading: LoadingSpec,
    /// Solver.
    pub solver: SolverSpec,
    /// The explicit solver (used when `solver.level` is `"explicit"`).
    pub explicit: ExplicitSpec,
    /// Heterogeneous microstructure: phases per particle; absent, `material` is everywhere.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub microstructure: Option<MicrostructureSpec>,
    /// Fields the scene or its overrides gave by an old name, each read by its new one: the
    /// warnings to show.
    #[serde(skip)]
    pub deprecations: Vec<String>,
}

impl Scene {
    /// Parses a scene from JSON text with `--set` overrides (`dotted.path=value`; the value is
    /// JSON if it parses, else a string).
    pub fn parse(text: &str, overrides: &[String]) -> Result<Self, SceneError> {
        let mut value: Value = serde_json::from_str(text)
            .map_err(|e| SceneError::field("scene", format!("not valid JSON: {e}")))?;
        let mut deprecations = renamed::migrate(&mut value)?;
        for o in overrides {
            let (o, warning) = renamed::migrate_override(o)?;
            deprecations.extend(warning);
            apply_override(&mut value, &o)?;
        }
        let mut scene: Scene = serde_path_to_error::deserialize(value).map_err(|e| {
            let (field, reason) = json_error_field(e, "scene");
            SceneError::field(field, reason)
        })?;
        scene.validate()?;
        scene.deprecations = deprecations;
        Ok(scene)
    }

    /// E (GPa) every stiffness of the scene is proportional to: the material's, or in a
    /// heterogeneous scene the mastic's.
    pub fn reference_modulus_gpa(&self) -> f64 {
        self.microstructure
            .as_ref()
            .and_then(|m| m.phases.mastic.youngs_modulus_gpa)
            .unwrap_or(self.material.youngs_modulus_gpa)
    }

    /// The solver level, resolving `"auto"`.
    pub fn level(&self) -> SolverLevel {
        match (self.solver.level, self.fracture_region) {
            (SolverLevel::Auto, FractureRegion::Ligament) => SolverLevel::Reduced,
            (SolverLevel::Auto, FractureRegion::Everywhere) => SolverLevel::Full,
            (level, _) => level,
        }
    }

    /// The packing arrangement, resolving the default.
    pub fn arrangement(&self) -> Arrangement {
        self.packing.arrangement.unwrap_or(match self.specimen {
            SpecimenSpec::Dct(_) => Arrangement::Horizontal,
            SpecimenSpec::Seb(_) => Arrangement::Vertical,
        })
    }

    /// Range checks, naming the field.
    pub fn validate(&self) -> Result<(), SceneError> {
        let positive = |field: &str, v: f64| -> Result<(), SceneError> {
            require_positive(field, v)?;
            Ok(())
        };
        positive("packing.radius_mm", self.packing.radius_mm)?;
        let m = &self.material;
        self.material
            .elastic()
            .validate(self.plane)
            .map_err(|e| SceneError::from_dem(e, "material"))?;
        positive("material.strength_mpa", m.strength_mpa)?;
        positive("material.fracture_energy_j_m2", m.fracture_energy_j_m2)?;
        positive("material.density_kg_m3", m.density_kg_m3)?;
        if !(m.friction.is_finite() && m.friction >= 0.0) {
            return Err(SceneError::field(
                "material.friction",
                format!("must be ≥ 0, got {}", m.friction),
            ));
        }
        for (field, v) in [
            (
                "material.softening_kink.opening_ratio",
                m.softening_kink.opening_ratio,
            ),
            (
                "material.softening_kink.force_ratio",
                m.softening_kink.force_ratio,
            ),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return Err(SceneError::field(
                    field,
                    format!("must lie in (0, 1), got {v}"),
                ));
            }
        }
        positive(
            "loading.cmod_rate_mm_per_s",
            self.loading.cmod_rate_mm_per_s,
        )?;
        positive("loading.stop_force_n", self.loading.stop_force_n)?;
        self.validate_bulk()?;
        positive("loading.max_cmod_mm", self.loading.max_cmod_mm)?;
        let s = &self.solver;
        positive("solver.initial_step_mm", s.initial_step_mm)?;
        positive("solver.max_step_mm", s.max_step_mm)?;
        positive("solver.min_step_mm", s.min_step_mm)?;
        positive("solver.tolerance_of_strength", s.tolerance_of_strength)?;
        positive(
            "solver.max_force_change_of_peak",
            s.max_force_change_of_peak,
        )?;
        if !(s.max_curve_error_of_peak.is_finite() && s.max_curve_error_of_peak >= 0.0) {
            return Err(SceneError::field(
                "solver.max_curve_error_of_peak",
                format!("must be a share ≥ 0, got {}", s.max_curve_error_of_peak),
            ));
        }
        limits::check_steps(s, self.loading.max_cmod_mm)?;
        positive("solver.band_mm", s.band_mm)?;
        positive("solver.growth_threshold", s.growth_threshold)?;
        s.lazy().validate()?;
        if s.max_iterations == 0 {
            return Err(SceneError::field(
                "solver.max_iterations",
                "must be at least 1",
            ));
        }
        if let Some(m) = &self.microstructure {
            m.validate(self.plane)?;
            let extent_mm = match &self.specimen {
                SpecimenSpec::Dct(g) => g.diameter_mm,
                SpecimenSpec::Seb(g) => g.length_mm,
            };
            m.check_conditioning(extent_mm, self.packing.radius_mm)?;
        }
        let x = &self.explicit;
        positive("explicit.safety", x.safety)?;
        positive("explicit.density_scale", x.density_scale)?;
        positive("explicit.cmod_per_step_um", x.cmod_per_step_um)?;
        positive("explicit.servo_gain", x.servo_gain)?;
        positive("explicit.record_every_mm", x.record_every_mm)?;
        if !(0.0..1.0).contains(&x.local_damping) || x.safety > 1.0 || x.servo_gain > 1.0 {
            return Err(SceneError::field(
                "explicit",
                "local_damping must lie in [0, 1), safety and servo_gain in (0, 1]",
            ));
        }
        match &self.specimen {
            SpecimenSpec::Dct(g) => crate::dct::validate(g, self.packing.radius_mm)?,
            SpecimenSpec::Seb(g) => {
                crate::seb::validate(g, self.packing.radius_mm, self.material.friction)?;
            }
        }
        limits::check_particle_count(self)
    }
}
