//! The REST API under `/v1`: experiments, calibrations, simulations, jobs; health, metrics
//! and the OpenAPI document. One handler per route; errors are problem+json.
//!
//! - `views`: how experiments and jobs look in responses;
//! - `experiments`: upload, list and read curves;
//! - `jobs`: submit, read, cancel and list calibrations and simulations;
//! - `events`: a calibration's progress as server-sent events;
//! - `ops`: health, metrics, the OpenAPI document, the 404 fallback.

mod events;
mod experiments;
mod jobs;
mod ops;
mod views;

use std::sync::Arc;

use axum::http::{HeaderMap, StatusCode, header};
use fracfit_store::Store;
use serde::Deserialize;

use crate::problem::Problem;
use crate::worker::Pool;

pub use events::calibration_events;
pub use experiments::{get_experiment, list_experiments, upload_experiment};
pub use jobs::{
    cancel_calibration, cancel_simulation, get_calibration, get_simulation, list_jobs,
    submit_calibration, submit_simulation,
};
pub use ops::{OPENAPI_YAML, healthz, method_not_allowed, metrics, not_found, openapi};
pub use views::{ExperimentView, JobView};

/// What the server accepts, set at start (flags and `FRACFIT_*` variables).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest request body (bytes).
    pub max_body_bytes: usize,
    /// Most points in an uploaded curve.
    pub max_points: usize,
    /// Most particles in a submitted scene (estimated from its area and radius).
    pub max_particles: f64,
    /// Most queued jobs before submissions are refused (503).
    pub max_queued: i64,
    /// Whether reads need no token.
    pub public_reads: bool,
    /// An event stream is closed after this long (s); clients reconnect with `Last-Event-ID`,
    /// so long streams spread over the API processes behind a load balancer.
    pub max_stream_s: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_body_bytes: 20 * 1024 * 1024,
            max_points: 1_000_000,
            max_particles: 150_000.0,
            max_queued: 1000,
            public_reads: true,
            max_stream_s: 300.0,
        }
    }
}

/// Everything a handler needs.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The store.
    pub store: Store,
    /// The worker threads of this process.
    pub workers: Arc<Pool>,
    /// Limits.
    pub limits: Limits,
    /// Progress notices for this process's event streams.
    pub events: Arc<crate::notices::Hub>,
}

/// 415 unless the request's content type is one of `allowed` (parameters ignored).
pub(crate) fn require_content_type(
    headers: &HeaderMap,
    allowed: &[&str],
) -> Result<String, Problem> {
    let given = headers
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let essence = given
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    if allowed.contains(&essence.as_str()) {
        return Ok(given);
    }
    let mut p = Problem::new(
        StatusCode::UNSUPPORTED_MEDIA_TYPE,
        "unsupported-media-type",
        format!(
            "Content-Type '{given}' is not accepted here; use {}",
            allowed.join(", ")
        ),
    );
    p.errors.push(crate::problem::FieldError {
        field: "Content-Type".into(),
        line: None,
        message: format!("expected one of {}", allowed.join(", ")),
    });
    Err(p)
}

/// Page parameters.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct PageQuery {
    page_size: Option<i64>,
    page_token: Option<String>,
    pub(crate) state: Option<String>,
    pub(crate) kind: Option<String>,
}

pub(crate) fn page(q: &PageQuery) -> Result<(i64, Option<i64>), Problem> {
    let size = q.page_size.unwrap_or(20);
    if !(1..=200).contains(&size) {
        return Err(Problem::field("page_size", "must lie in 1–200"));
    }
    let token = match &q.page_token {
        Some(t) => Some(
            t.parse::<i64>()
                .map_err(|_| Problem::field("page_token", "is not a token this server gave"))?,
        ),
        None => None,
    };
    Ok((size, token))
}

pub(crate) fn parse_id(text: &str) -> Result<i64, Problem> {
    text.parse()
        .map_err(|_| Problem::field("id", format!("'{text}' is not a job or experiment id")))
}

/// A JSON body, or the problem with it (413 past the limit).
pub(crate) fn body_bytes(
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
    limit: usize,
) -> Result<axum::body::Bytes, Problem> {
    body.map_err(|e| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            too_large(limit)
        } else {
            Problem::field("body", e.body_text())
        }
    })
}

pub(crate) fn too_large(limit: usize) -> Problem {
    Problem::new(
        StatusCode::PAYLOAD_TOO_LARGE,
        "too-large",
        format!("the body exceeds this server's limit of {limit} bytes"),
    )
}
