//! `api/openapi.yaml` against the Rust request types: the same fields, the same defaults, and
//! enums whose every value the server accepts. The YAML is written by hand; these tests keep
//! it from drifting from the types the handlers deserialise.

use fracfit_calib::Param;
use fracfit_calib::calibrate::Method;
use fracfit_server::api::OPENAPI_YAML;
use fracfit_server::specs::{CalibrationRequest, OtherSpecimen, SimulationRequest};
use serde_json::{Value, json};

fn schema(name: &str) -> Value {
    let doc: Value = serde_yaml_ng::from_str(OPENAPI_YAML).expect("valid YAML");
    let s = doc["components"]["schemas"][name].clone();
    assert!(s.is_object(), "no schema {name}");
    s
}

/// A request with only its required fields, as the server fills it in.
fn filled<T: serde::de::DeserializeOwned + serde::Serialize>(minimal: Value) -> Value {
    let parsed: T = serde_json::from_value(minimal).expect("the minimal request parses");
    serde_json::to_value(parsed).expect("serialises")
}

/// Same field names (a `deprecated` one is read but not written back, so it must only parse);
/// the schema's `required` are exactly the fields without a default; every default the server
/// fills in is the schema's `default`.
fn check_against<T: serde::de::DeserializeOwned + serde::Serialize>(name: &str, minimal: Value) {
    let s = schema(name);
    let rust = filled::<T>(minimal.clone());
    let props = s["properties"].as_object().expect("properties");
    let mut rust_keys: Vec<&String> = rust.as_object().expect("an object").keys().collect();
    let deprecated = |k: &str| props[k]["deprecated"] == json!(true);
    let mut doc_keys: Vec<&String> = props.keys().filter(|k| !deprecated(k)).collect();
    for old in props.keys().filter(|k| deprecated(k)) {
        let mut with = minimal.clone();
        let value = props[old]["enum"][0].clone();
        with.as_object_mut().map(|m| m.insert(old.clone(), value));
        assert!(
            serde_json::from_value::<T>(with).is_ok(),
            "{name}.{old}: deprecated in the YAML, but the Rust type refuses it"
        );
    }
    rust_keys.sort();
    doc_keys.sort();
    assert_eq!(rust_keys, doc_keys, "{name}: fields differ");
    let mut required: Vec<&str> = s["required"]
        .as_array()
        .expect("required")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    let mut minimal_keys: Vec<&str> = minimal
        .as_object()
        .expect("an object")
        .keys()
        .map(String::as_str)
        .collect();
    required.sort_unstable();
    minimal_keys.sort_unstable();
    assert_eq!(required, minimal_keys, "{name}: required fields differ");
    for field in &required {
        let mut without = minimal.clone();
        without.as_object_mut().map(|m| m.remove(*field));
        assert!(
            serde_json::from_value::<T>(without).is_err(),
            "{name}.{field} is required in the YAML but has a default in Rust"
        );
    }
    for (field, value) in rust.as_object().expect("an object") {
        if required.contains(&field.as_str()) {
            continue;
        }
        let documented = props[field].get("default");
        match (value, documented) {
            (Value::Null, None) => {}
            (v, Some(d)) => {
                // 0 in YAML is an integer; 0.0 in Rust a float: the same number.
                let same = match (v.as_f64(), d.as_f64()) {
                    (Some(a), Some(b)) => a == b,
                    _ => v == d,
                };
                assert!(same, "{name}.{field}: Rust default {v}, YAML {d}");
            }
            (v, None) => panic!("{name}.{field}: Rust fills in {v}; the YAML states no default"),
        }
    }
}

#[test]
fn the_calibration_request_schema_matches_the_rust_type() {
    // Serde takes either curve field; `experiment_id` or `experiment_ids` is checked by the
    // server (a 422 naming the field), so only the scene is required in the schema.
    check_against::<CalibrationRequest>("CalibrationRequest", json!({"scene": "dct_homogeneous"}));
    let ids = &schema("CalibrationRequest")["properties"]["experiment_ids"];
    assert_eq!(
        ids["maxItems"].as_u64(),
        Some(fracfit_server::specs::MAX_REPLICATES as u64)
    );
}

#[test]
fn the_other_specimen_schema_matches_the_rust_type() {
    check_against::<OtherSpecimen>(
        "OtherSpecimen",
        json!({"scene": "seb_asphalt", "experiment_ids": [2]}),
    );
}

#[test]
fn the_simulation_request_schema_matches_the_rust_type() {
    check_against::<SimulationRequest>("SimulationRequest", json!({"scene": "dct_homogeneous"}));
}

#[test]
fn every_enum_value_of_the_calibration_schema_is_accepted() {
    let props = schema("CalibrationRequest")["properties"].clone();
    let optimizers = props["optimizer"]["enum"]
        .as_array()
        .expect("optimizer enum");
    let names: Vec<&str> = optimizers.iter().filter_map(Value::as_str).collect();
    assert_eq!(
        names,
        Method::NAMES,
        "the optimisers by the names results use"
    );
    for s in props["solver"]["enum"].as_array().expect("solver enum") {
        let s = s.as_str().expect("a name");
        assert!(Method::parse(s).is_ok(), "solver {s}");
    }
    let fit = props["fit"]["items"]["enum"].as_array().expect("fit enum");
    for p in fit {
        let p = p.as_str().expect("a name");
        assert!(
            p == fracfit_calib::select::AUTO || Param::parse_list(p).is_ok(),
            "fit {p}"
        );
    }
    assert!(Method::parse("no-such-solver").is_err());
}

#[test]
fn the_library_cli_and_api_share_one_definition_of_each_fit_default() {
    use fracfit_calib::SolverConfig;
    use fracfit_calib::defaults;
    let config = SolverConfig::default();
    assert_eq!(Method::parse(defaults::OPTIMIZER).ok(), Some(config.method));
    assert_eq!(config.method, Method::default());
    assert_eq!(config.max_evaluations, defaults::MAX_EVALUATIONS);
    assert_eq!(config.residuals.points, defaults::POINTS);
    let api = filled::<CalibrationRequest>(json!({"experiment_id": 1, "scene": "x"}));
    assert_eq!(api["optimizer"], defaults::OPTIMIZER);
    assert_eq!(api["max_evals"], defaults::MAX_EVALUATIONS);
    assert_eq!(api["fit"], json!([defaults::FIT]));
}

/// The document marked `/healthz` and `/metrics` as needing a token, which they never did:
/// every path the server keeps open must say `security: []`, and every other operation
/// inherits the bearer requirement.
#[test]
fn regression_the_openapi_said_health_and_metrics_need_a_token() {
    let doc: Value = serde_yaml_ng::from_str(OPENAPI_YAML).expect("valid YAML");
    assert_eq!(doc["security"][0]["bearer"], json!([]));
    let open = fracfit_server::ALWAYS_OPEN;
    for (path, ops) in doc["paths"].as_object().expect("paths") {
        for (method, op) in ops.as_object().expect("operations") {
            let says_open = op.get("security") == Some(&json!([]));
            assert_eq!(
                says_open,
                open.contains(&path.as_str()),
                "{method} {path}: security {:?}",
                op.get("security")
            );
        }
    }
}
