//! Malformed requests as a table: each must get the right 4xx problem+json naming the field,
//! and the database must not change.

use axum::Router;
use axum::http::{Method, StatusCode, header};
use fracfit_server::Service;
use serde_json::{Value, json};

use super::call;

/// One malformed request and what it must get.
pub struct Bad {
    method: Method,
    uri: String,
    content_type: &'static str,
    body: Vec<u8>,
    status: StatusCode,
    /// The field the problem must name (`errors[0].field`), if any.
    field: Option<&'static str>,
}

pub fn bad(
    method: Method,
    uri: &str,
    content_type: &'static str,
    body: impl Into<Vec<u8>>,
    status: u16,
    field: Option<&'static str>,
) -> Bad {
    Bad {
        method,
        uri: uri.to_string(),
        content_type,
        body: body.into(),
        status: StatusCode::from_u16(status).expect("status"),
        field,
    }
}

/// A calibration of experiment `id` on the DC(T), with `extra` fields.
pub fn calibration_case(id: i64, extra: Value) -> Vec<u8> {
    let mut body = json!({"experiment_id": id, "scene": "dct_homogeneous"});
    if let (Some(b), Some(e)) = (body.as_object_mut(), extra.as_object()) {
        for (k, v) in e {
            b.insert(k.clone(), v.clone());
        }
    }
    body.to_string().into_bytes()
}

/// A calibration of experiment `id` on the DC(T) with one other specimen.
pub fn other_specimen(id: i64, other: Value) -> Vec<u8> {
    calibration_case(id, json!({ "other_specimens": [other] }))
}

impl Bad {
    /// What a failure calls the case: its number, request, a body excerpt and what it expects.
    fn label(&self, k: usize) -> String {
        let body = String::from_utf8_lossy(&self.body);
        let excerpt: String = body.chars().take(120).collect();
        format!(
            "case {k}: {} {} [{excerpt}] expecting {} naming {:?}",
            self.method, self.uri, self.status, self.field
        )
    }
}

/// Sends every case and checks its problem, and that it stored nothing; every failing case
/// is reported, each by its label.
pub async fn refused_unchanged(service: &Service, app: &Router, cases: Vec<Bad>) {
    let mut failures = Vec::new();
    for (k, case) in cases.into_iter().enumerate() {
        let label = case.label(k);
        let before = service.state.store.table_counts().await.expect("counts");
        let r = call(
            app,
            case.method.clone(),
            &case.uri,
            case.content_type,
            case.body.clone(),
        )
        .await;
        let after = service.state.store.table_counts().await.expect("counts");
        let mut wrong = Vec::new();
        if r.status != case.status {
            wrong.push(format!("status {}", r.status));
        }
        if r.headers[header::CONTENT_TYPE] != "application/problem+json" {
            wrong.push(format!(
                "content type {:?}",
                r.headers[header::CONTENT_TYPE]
            ));
        }
        if r.body["status"] != case.status.as_u16() {
            wrong.push(format!("problem status {}", r.body["status"]));
        }
        if r.body["detail"].as_str().is_none_or(str::is_empty) {
            wrong.push("no detail".into());
        }
        if let Some(field) = case.field
            && r.body["errors"][0]["field"] != field
        {
            wrong.push(format!("field {}", r.body["errors"][0]["field"]));
        }
        if before != after {
            wrong.push("the database changed".into());
        }
        if !wrong.is_empty() {
            failures.push(format!("{label}: {} ({})", wrong.join(", "), r.text));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
