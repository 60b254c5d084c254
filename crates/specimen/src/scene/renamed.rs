//! Scene fields renamed so that their names explain themselves (a force in N like every
//! other, a ratio saying what it is a share of). Saved scenes and `--set` overrides with the
//! old names still load: each old field is moved to its new one (its value converted where
//! the unit changed) with a deprecation warning the caller shows.

use serde_json::Value;

use crate::error::SceneError;

/// One renamed field: its old and new dotted paths (`*` stands for any key, as a phase's
/// name) and the factor from the old unit to the new.
struct Renamed {
    old: &'static str,
    new: &'static str,
    factor: f64,
}

const fn renamed(old: &'static str, new: &'static str, factor: f64) -> Renamed {
    Renamed { old, new, factor }
}

/// Every renamed field.
const RENAMED: [Renamed; 11] = [
    renamed("loading.stop_force_kn", "loading.stop_force_n", 1e3),
    renamed("specimen.w_mm", "specimen.load_line_to_back_mm", 1.0),
    renamed("solver.tolerance", "solver.tolerance_of_strength", 1.0),
    renamed(
        "solver.max_force_change",
        "solver.max_force_change_of_peak",
        1.0,
    ),
    renamed(
        "solver.max_curve_error",
        "solver.max_curve_error_of_peak",
        1.0,
    ),
    renamed("solver.lazy_watch", "solver.lazy_watch_of_strength", 1.0),
    renamed(
        "solver.lazy_activation",
        "solver.lazy_activation_of_strength",
        1.0,
    ),
    renamed(
        "material.viscoelastic.equilibrium_gpa",
        "material.viscoelastic.equilibrium_modulus_gpa",
        1.0,
    ),
    renamed(
        "material.viscoelastic.shift.reference_c",
        "material.viscoelastic.shift.reference_temperature_c",
        1.0,
    ),
    renamed(
        "microstructure.phases.*.viscoelastic.equilibrium_gpa",
        "microstructure.phases.*.viscoelastic.equilibrium_modulus_gpa",
        1.0,
    ),
    renamed(
        "microstructure.phases.*.viscoelastic.shift.reference_c",
        "microstructure.phases.*.viscoelastic.shift.reference_temperature_c",
        1.0,
    ),
];

/// The warning for a field read by its old name.
fn warning(old: &str, new: &str, factor: f64) -> String {
    let unit = if factor == 1.0 {
        String::new()
    } else {
        format!(" (its value × {factor})")
    };
    format!("scene field `{old}` is deprecated: it is read as `{new}`{unit}")
}

/// The objects `pattern` (dotted, `*` for any key) reaches in `node`, with their paths.
fn reach<'v>(
    node: &'v mut Value,
    pattern: &[&str],
    at: String,
    out: &mut Vec<(String, &'v mut Value)>,
) {
    let Some((first, rest)) = pattern.split_first() else {
        out.push((at, node));
        return;
    };
    let Value::Object(map) = node else {
        return;
    };
    let join = |k: &str| {
        if at.is_empty() {
            k.to_string()
        } else {
            format!("{at}.{k}")
        }
    };
    for (k, v) in map.iter_mut() {
        if *first == "*" || k == first {
            let path = join(k);
            reach(v, rest, path, out);
        }
    }
}

/// Moves every old field of `root` to its new name; the warnings, or an error naming a field
/// given by both names or an old one whose value cannot be converted.
pub fn migrate(root: &mut Value) -> Result<Vec<String>, SceneError> {
    let mut warnings = Vec::new();
    for r in &RENAMED {
        let (parent, old_key) = r.old.rsplit_once('.').unwrap_or(("", r.old));
        let new_key = r.new.rsplit('.').next().unwrap_or(r.new);
        let pattern: Vec<&str> = parent.split('.').filter(|s| !s.is_empty()).collect();
        let mut objects = Vec::new();
        reach(root, &pattern, String::new(), &mut objects);
        for (at, object) in objects {
            let Value::Object(map) = object else {
                continue;
            };
            let Some(value) = map.remove(old_key) else {
                continue;
            };
            let old = format!("{at}.{old_key}");
            let new = format!("{at}.{new_key}");
            if map.contains_key(new_key) {
                return Err(SceneError::field(
                    old,
                    format!("is the old name of `{new}`, which the scene also gives: keep one"),
                ));
            }
            let value = convert(value, r.factor).map_err(|why| SceneError::field(&old, why))?;
            map.insert(new_key.to_string(), value);
            warnings.push(warning(&old, &new, r.factor));
        }
    }
    Ok(warnings)
}

/// An override `path=value` by a field's old name, rewritten to its new name and unit.
pub fn migrate_override(assignment: &str) -> Result<(String, Option<String>), SceneError> {
    let Some((path, raw)) = assignment.split_once('=') else {
        return Ok((assignment.to_string(), None));
    };
    let path = path.trim();
    let matches = |pattern: &str| {
        let (p, q): (Vec<&str>, Vec<&str>) =
            (pattern.split('.').collect(), path.split('.').collect());
        p.len() == q.len() && p.iter().zip(&q).all(|(a, b)| *a == "*" || a == b)
    };
    let Some(r) = RENAMED.iter().find(|r| matches(r.old)) else {
        return Ok((assignment.to_string(), None));
    };
    let parts: Vec<&str> = path.split('.').collect();
    let new: Vec<&str> = r
        .new
        .split('.')
        .zip(&parts)
        .map(|(n, p)| if n == "*" { *p } else { n })
        .collect();
    let new = new.join(".");
    let value = match serde_json::from_str::<Value>(raw.trim()) {
        Ok(v) => convert(v, r.factor).map_err(|why| SceneError::field(path, why))?,
        Err(_) => Value::String(raw.trim().into()),
    };
    Ok((
        format!("{new}={value}"),
        Some(warning(path, &new, r.factor)),
    ))
}

fn convert(value: Value, factor: f64) -> Result<Value, String> {
    if factor == 1.0 {
        return Ok(value);
    }
    match value.as_f64() {
        Some(v) => Ok(Value::from(v * factor)),
        None => Err(format!("must be a number, got {value}")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn an_old_field_moves_to_its_new_name_and_unit_with_a_warning() {
        let mut v = json!({"loading": {"stop_force_kn": 0.2}, "solver": {"tolerance": 1e-4},
            "microstructure": {"phases": {"mastic": {"viscoelastic": {"equilibrium_gpa": 0.1}}}}});
        let warnings = migrate(&mut v).expect("migrates");
        assert_eq!(v["loading"]["stop_force_n"], json!(200.0));
        assert_eq!(v["solver"]["tolerance_of_strength"], json!(1e-4));
        assert_eq!(
            v["microstructure"]["phases"]["mastic"]["viscoelastic"]["equilibrium_modulus_gpa"],
            json!(0.1)
        );
        assert!(v["loading"].get("stop_force_kn").is_none());
        assert_eq!(warnings.len(), 3, "{warnings:?}");
        assert!(warnings[0].contains("`loading.stop_force_kn`") && warnings[0].contains("× 1000"));
        assert!(
            warnings
                .iter()
                .any(|w| w.contains("microstructure.phases.mastic.viscoelastic"))
        );
    }

    #[test]
    fn both_names_at_once_or_a_bad_value_is_an_error_naming_the_old_field() {
        let mut both = json!({"loading": {"stop_force_kn": 0.2, "stop_force_n": 100.0}});
        let e = migrate(&mut both).expect_err("both names");
        assert!(e.to_string().contains("loading.stop_force_kn"), "{e}");
        let mut text = json!({"loading": {"stop_force_kn": "much"}});
        let e = migrate(&mut text).expect_err("not a number");
        assert!(e.to_string().contains("loading.stop_force_kn"), "{e}");
    }

    #[test]
    fn an_override_by_an_old_name_is_rewritten() {
        let (o, w) = migrate_override("loading.stop_force_kn=0.05").expect("rewrites");
        assert_eq!(o, "loading.stop_force_n=50.0");
        assert!(w.is_some_and(|w| w.contains("deprecated")));
        let (o, w) =
            migrate_override("microstructure.phases.interface.viscoelastic.shift.reference_c=-10")
                .expect("rewrites");
        assert_eq!(
            o,
            "microstructure.phases.interface.viscoelastic.shift.reference_temperature_c=-10"
        );
        assert!(w.is_some());
        let (o, w) = migrate_override("packing.radius_mm=1.0").expect("unchanged");
        assert_eq!((o.as_str(), w), ("packing.radius_mm=1.0", None));
    }
}
