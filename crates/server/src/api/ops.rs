//! Health, metrics, the OpenAPI document and the 404 fallback.

use std::sync::atomic::Ordering;

use axum::Json;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use fracfit_store::JobState;

use super::AppState;
use crate::problem::Problem;

/// `GET /healthz`.
pub async fn healthz(State(app): State<AppState>) -> Response {
    match app.store.ping().await {
        Ok(()) => Json(serde_json::json!({
            "status": "ok",
            "workers": app.workers.size.load(Ordering::Relaxed),
            "busy": app.workers.busy.load(Ordering::SeqCst),
        }))
        .into_response(),
        Err(e) => Problem::new(StatusCode::SERVICE_UNAVAILABLE, "unhealthy", e.to_string())
            .into_response(),
    }
}

/// `GET /metrics`: Prometheus text.
pub async fn metrics(State(app): State<AppState>) -> Result<Response, Problem> {
    let mut out = String::new();
    out.push_str("# HELP fracfit_jobs Jobs by state.\n# TYPE fracfit_jobs gauge\n");
    let counts = app.store.counts().await?;
    for (s, n) in &counts {
        out.push_str(&format!("fracfit_jobs{{state=\"{}\"}} {n}\n", s.as_str()));
    }
    let queued = counts
        .iter()
        .find(|(s, _)| *s == JobState::Queued)
        .map_or(0, |c| c.1);
    out.push_str(&format!(
        "# HELP fracfit_queue_depth Jobs waiting for a worker.\n# TYPE fracfit_queue_depth gauge\nfracfit_queue_depth {queued}\n"
    ));
    out.push_str(&format!(
        "# HELP fracfit_workers_busy Workers running a job.\n# TYPE fracfit_workers_busy gauge\nfracfit_workers_busy {}\n",
        app.workers.busy.load(Ordering::Relaxed)
    ));
    out.push_str("# HELP fracfit_job_duration_seconds Wall time of finished jobs.\n# TYPE fracfit_job_duration_seconds summary\n");
    for (kind, n, sum) in app.store.durations().await? {
        out.push_str(&format!(
            "fracfit_job_duration_seconds_sum{{kind=\"{kind}\"}} {sum}\nfracfit_job_duration_seconds_count{{kind=\"{kind}\"}} {n}\n"
        ));
    }
    let mut r = out.into_response();
    r.headers_mut().insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("text/plain; version=0.0.4"),
    );
    Ok(r)
}

/// The OpenAPI document (`api/openapi.yaml`, embedded).
pub const OPENAPI_YAML: &str = include_str!("../../../../api/openapi.yaml");

/// `GET /v1/openapi.json`.
pub async fn openapi() -> Result<Response, Problem> {
    let doc: serde_json::Value =
        serde_yaml_ng::from_str(OPENAPI_YAML).map_err(Problem::internal)?;
    Ok(Json(doc).into_response())
}

/// A known path with a method it does not take: 405 as problem+json.
pub async fn method_not_allowed(request: Request) -> Problem {
    Problem::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method-not-allowed",
        format!(
            "{} is not a method of {}; see /v1/openapi.json",
            request.method(),
            request.uri().path()
        ),
    )
}

/// Fallback: 404 as problem+json.
pub async fn not_found(request: Request) -> Problem {
    Problem::not_found(format!(
        "route {} {}",
        request.method(),
        request.uri().path()
    ))
}
