//! `/v1/calibrations`, `/v1/simulations` and `/v1/jobs`: submit, read, cancel and list.

use axum::Json;
use axum::extract::{Path, Query, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use fracfit_calib::MeasuredCurve;
use fracfit_calib::joint::specimen_mismatch;
use fracfit_specimen::error::json_error_field;
use fracfit_store::{Job, JobKind, JobQuery, JobState, NewJob, Store};
use serde::Serialize;

use super::views::{JobView, attempt_view, job_view, path_of};
use super::{AppState, PageQuery, body_bytes, page, parse_id, require_content_type};
use crate::problem::Problem;
use crate::specs::{CalibrationRequest, SimulationRequest};

async fn queue_has_room(store: &Store, max_queued: i64) -> Result<(), Problem> {
    let queued = store
        .counts()
        .await?
        .iter()
        .find(|(s, _)| *s == JobState::Queued)
        .map_or(0, |c| c.1);
    if queued >= max_queued {
        return Err(Problem::new(
            StatusCode::SERVICE_UNAVAILABLE,
            "queue-full",
            format!("{queued} jobs are queued; try again later"),
        ));
    }
    Ok(())
}

fn idempotency_key(headers: &HeaderMap) -> Result<Option<String>, Problem> {
    match headers.get("idempotency-key") {
        None => Ok(None),
        Some(v) => {
            let k = v
                .to_str()
                .map_err(|_| Problem::field("Idempotency-Key", "is not visible ASCII"))?;
            if k.is_empty() || k.len() > 200 {
                return Err(Problem::field(
                    "Idempotency-Key",
                    "must have 1–200 characters",
                ));
            }
            Ok(Some(k.to_string()))
        }
    }
}

fn accepted(job: Job) -> Response {
    let location = path_of(job.kind, job.id);
    let mut r = (StatusCode::ACCEPTED, Json(job_view(job, false))).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    r
}

/// A JSON request body: 415 unless `application/json`, 413 past the limit, and 422 naming
/// the failing field (its path, from `serde_path_to_error`).
fn json_request<T: serde::de::DeserializeOwned>(
    app: &AppState,
    headers: &HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> Result<T, Problem> {
    require_content_type(headers, &["application/json"])?;
    let body = body_bytes(body, app.limits.max_body_bytes)?;
    let mut json = serde_json::Deserializer::from_slice(&body);
    serde_path_to_error::deserialize(&mut json).map_err(|e| {
        let (field, reason) = json_error_field(e, "body");
        Problem::field(field, reason)
    })
}

/// `POST /v1/calibrations`.
pub async fn submit_calibration(
    State(app): State<AppState>,
    headers: HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> Result<Response, Problem> {
    let mut request: CalibrationRequest = json_request(&app, &headers, body)?;
    let plan = request.plan(app.limits.max_particles)?;
    request.pin_other_specimens()?;
    let experiments = request.experiments()?;
    let mut curves = Vec::with_capacity(experiments.len());
    for (field, id) in &experiments {
        let Some(e) = app.store.experiment(*id).await? else {
            return Err(Problem::field(
                field.as_str(),
                format!("experiment {id} does not exist"),
            ));
        };
        curves.push(serde_json::from_value::<MeasuredCurve>(e.curve).map_err(Problem::internal)?);
    }
    if let Some((k, why)) = specimen_mismatch(&curves, &plan.curve_scenes, &plan.scenes) {
        let (field, id) = &experiments[k];
        return Err(Problem::field(
            field.as_str(),
            format!("experiment {id} {why}"),
        ));
    }
    let scene = request.scene.pinned()?;
    // The job's experiment column holds the first curve; the request lists them all.
    let first = experiments.first().map(|(_, id)| *id);
    let job = (JobKind::Calibration, first, scene);
    submit(&app, &headers, job, &request).await
}

/// `POST /v1/simulations`.
pub async fn submit_simulation(
    State(app): State<AppState>,
    headers: HeaderMap,
    body: Result<axum::body::Bytes, axum::extract::rejection::BytesRejection>,
) -> Result<Response, Problem> {
    let request: SimulationRequest = json_request(&app, &headers, body)?;
    request
        .scene
        .resolve(&request.set, app.limits.max_particles)?;
    let scene = request.scene.pinned()?;
    submit(&app, &headers, (JobKind::Simulation, None, scene), &request).await
}

/// Queues a job: its kind, experiment and the scene it runs (pinned: an example's JSON, not
/// its name), with the request as submitted.
async fn submit<T: Serialize>(
    app: &AppState,
    headers: &HeaderMap,
    (kind, experiment_id, scene): (JobKind, Option<i64>, serde_json::Value),
    request: &T,
) -> Result<Response, Problem> {
    let key = idempotency_key(headers)?;
    // A retry of an accepted submission gets its job, even when the queue is now full.
    if let Some(k) = key.as_deref()
        && let Some(job) = app.store.job_by_idempotency_key(k).await?
    {
        return same_kind(job, kind).map(accepted);
    }
    // A cheap early answer for a full queue (nothing stored); the insert checks again.
    if let Err(full) = queue_has_room(&app.store, app.limits.max_queued).await {
        // A submission with the same key may have filled the queue since the lookup above.
        if let Some(k) = key.as_deref()
            && let Some(job) = app.store.job_by_idempotency_key(k).await?
        {
            return same_kind(job, kind).map(accepted);
        }
        return Err(full);
    }
    let spec = serde_json::to_value(request).map_err(Problem::internal)?;
    let scene_id = Some(app.store.insert_scene(&scene).await?);
    let (job, created) = app
        .store
        .enqueue(NewJob {
            kind,
            experiment_id,
            scene_id,
            spec: &spec,
            idempotency_key: key.as_deref(),
            max_attempts: 3,
            max_queued: Some(app.limits.max_queued),
        })
        .await?;
    let job = same_kind(job, kind)?;
    if created {
        app.workers.kick();
    }
    Ok(accepted(job))
}

/// The job an Idempotency-Key names, if it is of the kind submitted (409 otherwise).
fn same_kind(job: Job, kind: JobKind) -> Result<Job, Problem> {
    if job.kind == kind {
        Ok(job)
    } else {
        Err(Problem::new(
            StatusCode::CONFLICT,
            "idempotency-conflict",
            "this Idempotency-Key was used for another kind of job",
        ))
    }
}

pub(crate) async fn job_of_kind(app: &AppState, kind: JobKind, id: &str) -> Result<Job, Problem> {
    let id = parse_id(id)?;
    match app.store.job(id).await? {
        Some(j) if j.kind == kind => Ok(j),
        _ => Err(Problem::not_found(format!("{} {id}", kind.as_str()))),
    }
}

/// `GET /v1/calibrations/{id}`.
pub async fn get_calibration(
    State(app): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, Problem> {
    one_job(&app, JobKind::Calibration, &id).await
}

/// `GET /v1/simulations/{id}`.
pub async fn get_simulation(
    State(app): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, Problem> {
    one_job(&app, JobKind::Simulation, &id).await
}

/// One job with its result and its attempt history.
async fn one_job(app: &AppState, kind: JobKind, id: &str) -> Result<Response, Problem> {
    let job = job_of_kind(app, kind, id).await?;
    let attempts = app.store.attempts(job.id).await?;
    let mut view = job_view(job, true);
    view.attempt_history = Some(attempts.into_iter().map(attempt_view).collect());
    Ok(Json(view).into_response())
}

async fn cancel(app: &AppState, kind: JobKind, id: &str) -> Result<Response, Problem> {
    let job = job_of_kind(app, kind, id).await?;
    let job = app
        .store
        .cancel(job.id)
        .await?
        .ok_or_else(|| Problem::not_found(format!("job {}", job.id)))?;
    app.workers.cancel(job.id);
    Ok((StatusCode::ACCEPTED, Json(job_view(job, false))).into_response())
}

/// `POST /v1/calibrations/{id}/cancel`.
pub async fn cancel_calibration(
    State(app): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, Problem> {
    cancel(&app, JobKind::Calibration, &id).await
}

/// `POST /v1/simulations/{id}/cancel`.
pub async fn cancel_simulation(
    State(app): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, Problem> {
    cancel(&app, JobKind::Simulation, &id).await
}

/// `GET /v1/jobs?state=&kind=&page_size=&page_token=`: newest first.
pub async fn list_jobs(
    State(app): State<AppState>,
    query: Result<Query<PageQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Response, Problem> {
    let Query(q) = query.map_err(|e| Problem::field("query", e.body_text()))?;
    let (size, before) = page(&q)?;
    let state = match &q.state {
        Some(s) if !s.is_empty() => Some(
            s.parse::<JobState>()
                .map_err(|e| Problem::field("state", e))?,
        ),
        _ => None,
    };
    let kind = match &q.kind {
        Some(k) if !k.is_empty() => Some(
            k.parse::<JobKind>()
                .map_err(|e| Problem::field("kind", e))?,
        ),
        _ => None,
    };
    let jobs = app
        .store
        .jobs(&JobQuery {
            state,
            kind,
            before_id: before,
            limit: size,
        })
        .await?;
    let next = (jobs.len() as i64 == size)
        .then(|| jobs.last().map(|j| j.id.to_string()))
        .flatten();
    let counts: serde_json::Map<String, serde_json::Value> = app
        .store
        .counts()
        .await?
        .into_iter()
        .map(|(s, n)| (s.as_str().to_string(), n.into()))
        .collect();
    let items: Vec<JobView> = jobs.into_iter().map(|j| job_view(j, false)).collect();
    Ok(Json(serde_json::json!({
        "items": items,
        "next_page_token": next,
        "counts": counts,
    }))
    .into_response())
}
