//! RFC 9457 problem details: every error the API returns, with field-level detail.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// One field's error.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FieldError {
    /// The field: a JSON path (`scene.packing.radius_mm`) or a CSV column.
    pub field: String,
    /// The line of an uploaded file, if the error is on one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

/// A problem response (`application/problem+json`).
#[derive(Debug, Clone, Serialize)]
pub struct Problem {
    /// A URI naming the kind of problem.
    #[serde(rename = "type")]
    pub kind: String,
    /// Short summary.
    pub title: String,
    /// HTTP status.
    pub status: u16,
    /// What happened.
    pub detail: String,
    /// Field-level errors.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub errors: Vec<FieldError>,
}

impl Problem {
    /// A problem of a status with a slug (`invalid-request`, `not-found`, …).
    pub fn new(status: StatusCode, slug: &str, detail: impl Into<String>) -> Self {
        Self {
            kind: format!("https://fracfit.invalid/problems/{slug}"),
            title: status.canonical_reason().unwrap_or("error").to_string(),
            status: status.as_u16(),
            detail: detail.into(),
            errors: Vec::new(),
        }
    }

    /// 422 naming a field.
    pub fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        let field = field.into();
        let message = message.into();
        let mut p = Self::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid-request",
            format!("{field}: {message}"),
        );
        p.errors.push(FieldError {
            field,
            line: None,
            message,
        });
        p
    }

    /// 400 naming a request parameter or header that is not the body's (a query parameter
    /// the route does not take, a malformed header).
    pub fn bad_parameter(field: impl Into<String>, message: impl Into<String>) -> Self {
        let mut p = Self::field(field, message);
        p.status = StatusCode::BAD_REQUEST.as_u16();
        p.title = "Bad Request".into();
        p
    }

    /// The same problem with every field put under `prefix` (`scene.x` → `prefix.scene.x`):
    /// a part of a request checked as a whole one would be.
    pub fn under(mut self, prefix: &str) -> Self {
        for e in &mut self.errors {
            let old = std::mem::take(&mut e.field);
            self.detail = self.detail.replacen(&old, &format!("{prefix}.{old}"), 1);
            e.field = format!("{prefix}.{old}");
        }
        self
    }

    /// 404.
    pub fn not_found(what: impl Into<String>) -> Self {
        Self::new(
            StatusCode::NOT_FOUND,
            "not-found",
            format!("{} does not exist", what.into()),
        )
    }

    /// 500 for a store failure (logged; the body does not leak internals).
    pub fn internal(e: impl std::fmt::Display) -> Self {
        tracing::error!(error = %e, "internal error");
        Self::new(
            StatusCode::INTERNAL_SERVER_ERROR,
            "internal",
            "the server could not complete the request; it is logged",
        )
    }
}

impl IntoResponse for Problem {
    fn into_response(self) -> Response {
        let status = StatusCode::from_u16(self.status).unwrap_or(StatusCode::INTERNAL_SERVER_ERROR);
        let mut r = (status, axum::Json(&self)).into_response();
        r.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        r
    }
}

impl From<fracfit_store::StoreError> for Problem {
    fn from(e: fracfit_store::StoreError) -> Self {
        match e {
            fracfit_store::StoreError::QueueFull(_) => {
                Self::new(StatusCode::SERVICE_UNAVAILABLE, "queue-full", e.to_string())
            }
            e => Self::internal(e),
        }
    }
}

impl From<fracfit_calib::CurveError> for Problem {
    fn from(e: fracfit_calib::CurveError) -> Self {
        let mut p = Self::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "invalid-curve",
            format!("the curve was refused: {e}"),
        );
        p.errors.push(FieldError {
            field: e.column.clone().unwrap_or_else(|| "body".into()),
            line: e.line,
            message: e.reason.clone(),
        });
        p
    }
}

impl From<fracfit_specimen::SceneError> for Problem {
    fn from(e: fracfit_specimen::SceneError) -> Self {
        let fracfit_specimen::SceneError::Field { field, reason } = e;
        Self::field(format!("scene.{}", field.trim_start_matches('.')), reason)
    }
}

impl From<fracfit_calib::CalibError> for Problem {
    fn from(e: fracfit_calib::CalibError) -> Self {
        match e {
            fracfit_calib::CalibError::Field { field, reason } => Self::field(field, reason),
            fracfit_calib::CalibError::Curve(c) => c.into(),
            fracfit_calib::CalibError::Scene(s) => s.into(),
            other => Self::new(
                StatusCode::UNPROCESSABLE_ENTITY,
                "invalid-request",
                other.to_string(),
            ),
        }
    }
}
