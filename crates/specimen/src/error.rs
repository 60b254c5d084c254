//! Why a scene or a run is refused: errors that name the scene field, or the solver's.

use fracfit_dem::DemError;

/// A scene error, naming the field.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum SceneError {
    /// The JSON does not parse or does not match the schema.
    #[error("scene field `{field}`: {reason}")]
    Field {
        /// Dotted path of the field.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

impl SceneError {
    /// Shorthand.
    pub fn field(field: impl Into<String>, reason: impl Into<String>) -> Self {
        SceneError::Field {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// The dotted field path.
    pub fn field_name(&self) -> &str {
        match self {
            SceneError::Field { field, .. } => field,
        }
    }
}

impl SceneError {
    /// A `dem` error in the scene's terms: `dem` names the quantity it refused
    /// (`poisson_ratio`, `initial_step`), and `material` says whose material quantities are
    /// meant (`material`, or `microstructure.phases.mastic` for a phase).
    pub fn from_dem(e: DemError, material: &str) -> Self {
        match e {
            DemError::InvalidParameter { field, reason } => SceneError::Field {
                field: scene_field(&field, material),
                reason,
            },
            other => SceneError::field("scene", other.to_string()),
        }
    }
}

impl From<DemError> for SceneError {
    fn from(e: DemError) -> Self {
        SceneError::from_dem(e, "material")
    }
}

/// The scene field holding a quantity `dem` names, its unit in the name as the scene has it.
pub fn scene_field(quantity: &str, material: &str) -> String {
    let solver = |f: &str| format!("solver.{f}");
    let explicit = |f: &str| format!("explicit.{f}");
    match quantity {
        "youngs_modulus" => format!("{material}.youngs_modulus_gpa"),
        "poisson_ratio" => format!("{material}.poisson_ratio"),
        "strength" | "bond_strength" => format!("{material}.strength_mpa"),
        "fracture_energy" | "bond_work_to_failure" => format!("{material}.fracture_energy_j_m2"),
        "bond_stiffness" => format!("{material}.youngs_modulus_gpa"),
        "kink_opening_ratio" => "material.softening_kink.opening_ratio".into(),
        "kink_force_ratio" => "material.softening_kink.force_ratio".into(),
        "radius" => "packing.radius_mm".into(),
        "initial_step" | "min_step" | "max_step" => solver(&format!("{quantity}_mm")),
        // The solver's ratios, named in the scene for what they are a share of.
        "tolerance" | "max_force_change" | "max_curve_error" | "lazy_watch" | "lazy_activation" => {
            let share = match quantity {
                "max_force_change" | "max_curve_error" => "peak",
                _ => "strength",
            };
            solver(&format!("{quantity}_of_{share}"))
        }
        "max_iterations" | "lazy_max_variables" => solver(quantity),
        "max_cmod" => "loading.max_cmod_mm".into(),
        "stop_force" => "loading.stop_force_n".into(),
        "local_damping" | "safety" | "density_scale" | "servo_gain" | "max_steps" => {
            explicit(quantity)
        }
        "cmod_per_step" => "explicit.cmod_per_step_um".into(),
        "record_every" => "explicit.record_every_mm".into(),
        // The scene's own checks use dem's helpers with the scene path itself.
        path if path.contains('.') => path.to_string(),
        // Inputs the scene sets itself (thickness from the specimen, the contact law, the
        // viscous ratio): name the quantity.
        other => format!("scene ({other})"),
    }
}

/// The field and the reason of a JSON document that failed to deserialise, from
/// `serde_path_to_error`: the path itself, or for a missing field the path to it (serde
/// names the missing field only in its message, as `` missing field `name` ``); `whole`
/// when the error is on the document itself.
pub fn json_error_field<E: std::fmt::Display>(
    e: serde_path_to_error::Error<E>,
    whole: &str,
) -> (String, String) {
    let path = e.path().to_string();
    let message = e.into_inner().to_string();
    let base = if path == "." { "" } else { path.as_str() };
    let missing = message
        .strip_prefix("missing field `")
        .and_then(|rest| rest.split('`').next());
    let field = match (base, missing) {
        ("", Some(name)) => name.to_string(),
        (base, Some(name)) => format!("{base}.{name}"),
        ("", None) => whole.to_string(),
        (base, None) => base.to_string(),
    };
    (field, message)
}
