//! `/v1/experiments`: upload a measured curve (CSV, JSON or a multipart form), list, read.

use axum::Json;
use axum::extract::{FromRequest, Multipart, Path, Query, Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use fracfit_calib::curve::{Filter, SpecimenKind};
use fracfit_calib::{ColumnChoice, ForceUnit, MeasuredCurve, ReadOptions};
use fracfit_store::{NewExperiment, rfc3339};
use serde::Deserialize;

use super::views::{ExperimentView, experiment_view};
use super::{AppState, PageQuery, page, parse_id, require_content_type, too_large};
use crate::problem::Problem;

/// Content types an upload may have.
const UPLOAD_TYPES: [&str; 6] = [
    "text/csv",
    "text/plain",
    "text/tab-separated-values",
    "application/json",
    "application/octet-stream",
    "multipart/form-data",
];

/// Query of an upload.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UploadQuery {
    name: Option<String>,
    force_unit: Option<String>,
    column: Option<String>,
    specimen: Option<String>,
    filter: Option<String>,
}

/// `POST /v1/experiments`: a CSV (`text/csv`, multipart `file`) or JSON curve.
pub async fn upload_experiment(
    State(app): State<AppState>,
    query: Result<Query<UploadQuery>, axum::extract::rejection::QueryRejection>,
    request: Request,
) -> Result<Response, Problem> {
    let Query(q) = query.map_err(|e| Problem::field("query", e.body_text()))?;
    let content_type = require_content_type(request.headers(), &UPLOAD_TYPES)?;
    let limit = app.limits.max_body_bytes;
    let (bytes, file_name) = if content_type.starts_with("multipart/form-data") {
        multipart_file(request, limit).await?
    } else {
        let body = axum::body::to_bytes(request.into_body(), limit)
            .await
            .map_err(|_| too_large(limit))?;
        (body.to_vec(), None)
    };
    let text = String::from_utf8(bytes.clone())
        .map_err(|e| Problem::field("body", format!("not UTF-8 text: {e}")))?;
    let options = ReadOptions {
        force_unit: match q.force_unit.as_deref() {
            Some(u) => Some(
                ForceUnit::parse(u)
                    .ok_or_else(|| Problem::field("force_unit", format!("'{u}' is not N or kN")))?,
            ),
            None => None,
        },
        column: q
            .column
            .as_deref()
            .map(ColumnChoice::parse)
            .unwrap_or_default(),
        filter: match q.filter.as_deref() {
            None => Filter::default(),
            Some(f) => Filter::parse(f)
                .ok_or_else(|| Problem::field("filter", format!("'{f}' is not auto or none")))?,
        },
    };
    let mut curve = MeasuredCurve::read(&text, &options)?;
    if let Some(stated) = q.specimen.as_deref() {
        let kind = SpecimenKind::parse(stated)
            .ok_or_else(|| Problem::field("specimen", format!("'{stated}' is not dct or seb")))?;
        match curve.source.specimen {
            Some(found) if found != kind => {
                return Err(Problem::field(
                    "specimen",
                    format!(
                        "the file states a {} specimen, not {}",
                        found.as_str(),
                        kind.as_str()
                    ),
                ));
            }
            _ => curve.source.specimen = Some(kind),
        }
    }
    if curve.cmod_mm.len() > app.limits.max_points {
        return Err(Problem::field(
            "body",
            format!(
                "{} points; this server takes at most {}",
                curve.cmod_mm.len(),
                app.limits.max_points
            ),
        ));
    }
    let summary = serde_json::json!({
        "curve": curve.summary(),
        "source": curve.source,
    });
    let name = q
        .name
        .or(file_name)
        .unwrap_or_else(|| format!("upload {}", rfc3339(fracfit_store::now_ms())));
    let (stored, created) = app
        .store
        .insert_experiment(NewExperiment {
            name: &name,
            content_type: &content_type,
            original: &bytes,
            curve: serde_json::to_value(&curve).map_err(Problem::internal)?,
            summary,
        })
        .await?;
    let location = format!("/v1/experiments/{}", stored.id);
    let status = if created {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    let mut r = (status, Json(experiment_view(stored, false))).into_response();
    if let Ok(v) = HeaderValue::from_str(&location) {
        r.headers_mut().insert(header::LOCATION, v);
    }
    Ok(r)
}

async fn multipart_file(
    request: Request,
    limit: usize,
) -> Result<(Vec<u8>, Option<String>), Problem> {
    let mut form = Multipart::from_request(request, &())
        .await
        .map_err(|e| Problem::field("body", e.body_text()))?;
    while let Some(field) = form
        .next_field()
        .await
        .map_err(|e| Problem::field("body", e.body_text()))?
    {
        if field.name() == Some("file") {
            let name = field.file_name().map(str::to_string);
            // Only a field past the limit is a 413; a broken form is the client's to fix.
            let bytes = field.bytes().await.map_err(|e| {
                if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                    too_large(limit)
                } else {
                    Problem::field("file", e.body_text())
                }
            })?;
            return Ok((bytes.to_vec(), name));
        }
    }
    Err(Problem::field("file", "the form has no 'file' field"))
}

pub async fn list_experiments(
    State(app): State<AppState>,
    query: Result<Query<PageQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Response, Problem> {
    let Query(q) = query.map_err(|e| Problem::field("query", e.body_text()))?;
    // The job list's filters are not the experiment list's: a client that sends them
    // means a filter this list does not apply.
    for (name, given) in [("state", &q.state), ("kind", &q.kind)] {
        if given.is_some() {
            return Err(Problem::bad_parameter(
                name,
                "filters the job list (/v1/jobs), not the experiments",
            ));
        }
    }
    let (size, before) = page(&q)?;
    let items = app.store.experiments(before, size).await?;
    let next = (items.len() as i64 == size).then(|| items.last().map(|e| e.id.to_string()));
    let items: Vec<ExperimentView> = items
        .into_iter()
        .map(|e| experiment_view(e, false))
        .collect();
    Ok(
        Json(serde_json::json!({ "items": items, "next_page_token": next.flatten() }))
            .into_response(),
    )
}

/// `GET /v1/experiments/{id}`.
pub async fn get_experiment(
    State(app): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, Problem> {
    let id = parse_id(&id)?;
    let e = app
        .store
        .experiment(id)
        .await?
        .ok_or_else(|| Problem::not_found(format!("experiment {id}")))?;
    Ok(Json(experiment_view(e, true)).into_response())
}
