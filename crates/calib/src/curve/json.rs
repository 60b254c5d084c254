//! The JSON form of a curve: `{ "cmod_mm": [...], "force_n": [...] }` (or `force_kn`).

use serde::Deserialize;

use super::clean::clean;
use super::{CurveError, CurveSource, Filter, MeasuredCurve, Rows, SpecimenKind};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonCurve {
    cmod_mm: Vec<Option<f64>>,
    #[serde(default)]
    force_n: Option<Vec<Option<f64>>>,
    #[serde(default)]
    force_kn: Option<Vec<Option<f64>>>,
    #[serde(default)]
    specimen: Option<String>,
}

pub(super) fn read_json(text: &str, filter: Filter) -> Result<MeasuredCurve, CurveError> {
    let json: JsonCurve = serde_json::from_str(text)
        .map_err(|e| CurveError::new(Some(e.line()), None, format!("not a curve object: {e}")))?;
    let specimen = match json.specimen.as_deref() {
        None => None,
        Some(t) => Some(SpecimenKind::parse(t).ok_or_else(|| {
            CurveError::new(
                None,
                Some("specimen"),
                format!("'{t}' is not a specimen type (dct or seb)"),
            )
        })?),
    };
    let (name, force, scale) = match (json.force_n, json.force_kn) {
        (Some(f), None) => ("force_n", f, 1.0),
        (None, Some(f)) => ("force_kn", f, 1e3),
        _ => {
            return Err(CurveError::new(
                None,
                Some("force_n"),
                "give exactly one of force_n and force_kn",
            ));
        }
    };
    if force.len() != json.cmod_mm.len() {
        return Err(CurveError::new(
            None,
            Some(name),
            format!(
                "has {} values but cmod_mm has {}",
                force.len(),
                json.cmod_mm.len()
            ),
        ));
    }
    let finite = |field: &str, i: usize, v: Option<f64>| -> Result<f64, CurveError> {
        v.filter(|v| v.is_finite()).ok_or_else(|| {
            CurveError::new(
                None,
                Some(&format!("{field}[{i}]")),
                "is null or not finite",
            )
        })
    };
    let mut rows = Rows {
        filter,
        ..Rows::default()
    };
    for (i, (c, f)) in json.cmod_mm.iter().zip(&force).enumerate() {
        rows.lines.push(i + 1);
        rows.cmod.push(finite("cmod_mm", i, *c)?);
        rows.force.push(finite(name, i, *f)? * scale);
    }
    clean(
        rows,
        CurveSource {
            format: "json".into(),
            cmod_column: "cmod_mm".into(),
            force_columns: vec![name.into()],
            force_unit: format!("{} (field name)", if scale == 1.0 { "N" } else { "kN" }),
            cmod_unit: "mm".into(),
            specimen,
            ..CurveSource::default()
        },
    )
}
