//! `--set dotted.path=value`: an override of any scene field, applied to the JSON before it
//! is deserialised (the value is JSON if it parses, else a string).

use serde_json::Value;

use crate::error::SceneError;

/// Applies one `dotted.path=value` override.
pub fn apply_override(root: &mut Value, assignment: &str) -> Result<(), SceneError> {
    let Some((path, raw)) = assignment.split_once('=') else {
        return Err(SceneError::field(
            "--set",
            format!("`{assignment}` is not of the form dotted.path=value"),
        ));
    };
    let path = path.trim();
    if path.is_empty() || path.split('.').any(str::is_empty) {
        return Err(SceneError::field(
            "--set",
            format!("`{path}` is not a dotted field path"),
        ));
    }
    let value =
        serde_json::from_str(raw.trim()).unwrap_or_else(|_| Value::String(raw.trim().into()));
    let mut node = root;
    let parts: Vec<&str> = path.split('.').collect();
    for (k, part) in parts.iter().enumerate() {
        let Value::Object(map) = node else {
            return Err(SceneError::field(
                parts[..k].join("."),
                "is not an object, so it has no fields to set",
            ));
        };
        if k + 1 == parts.len() {
            map.insert((*part).to_string(), value);
            return Ok(());
        }
        node = map
            .entry((*part).to_string())
            .or_insert_with(|| Value::Object(Default::default()));
    }
    Ok(())
}
