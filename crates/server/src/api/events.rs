//! `GET /v1/calibrations/{id}/events`: a calibration's progress as server-sent events.

use std::convert::Infallible;
use std::time::{Duration, Instant};

use axum::extract::{Path, State};
use axum::http::HeaderMap;
use axum::response::sse::{Event, KeepAlive, Sse};
use fracfit_store::{JobKind, Store, StoreError};
use futures_util::stream::{self, Stream};
use tokio::sync::broadcast;

use super::AppState;
use super::jobs::job_of_kind;
use super::views::job_view;
use crate::notices::news_of;
use crate::problem::Problem;

/// `GET /v1/calibrations/{id}/events`: one server-sent event per optimiser iteration
/// (`progress`, its `id` the event's row id), then one `end` event with the job's final
/// state. Events come from the store, so any API process streams what any worker wrote; a
/// reconnecting client's `Last-Event-ID` resumes after the last event it got. A stream still
/// open after `max_stream_s` closes without `end`, and the client reconnects.
pub async fn calibration_events(
    State(app): State<AppState>,
    Path(id): Path<String>,
    headers: HeaderMap,
) -> Result<Sse<impl Stream<Item = Result<Event, Infallible>>>, Problem> {
    let job = job_of_kind(&app, JobKind::Calibration, &id).await?;
    let poll = Poll {
        store: app.store.clone(),
        id: job.id,
        after: last_event_id(&headers)?,
        wake: app.events.subscribe(),
        until: Instant::now() + Duration::from_secs_f64(app.limits.max_stream_s),
        fallback: app.events.fallback,
        done: false,
        pending: Vec::new(),
    };
    let s = stream::unfold(poll, |mut poll| async move {
        if let Some(e) = poll.pending.pop() {
            return Some((Ok(e), poll));
        }
        // Past its time the stream closes without `end`: the client reconnects.
        if poll.done || Instant::now() >= poll.until {
            return None;
        }
        poll.fetch().await;
        if poll.pending.is_empty() {
            news_of(&mut poll.wake, poll.id, poll.fallback).await;
        }
        // A comment line keeps the stream moving between polls.
        Some((Ok(Event::default().comment("poll")), poll))
    });
    Ok(Sse::new(s).keep_alive(KeepAlive::default()))
}

/// The `Last-Event-ID` header: the id of the last event a reconnecting client got (0 when
/// absent). Anything but a non-negative integer is a 400 naming the header.
fn last_event_id(headers: &HeaderMap) -> Result<i64, Problem> {
    let Some(value) = headers.get("last-event-id") else {
        return Ok(0);
    };
    value
        .to_str()
        .ok()
        .and_then(|v| v.trim().parse::<i64>().ok())
        .filter(|id| *id >= 0)
        .ok_or_else(|| {
            Problem::bad_parameter(
                "Last-Event-ID",
                "must be the id of an event this stream sent (a non-negative integer)",
            )
        })
}

/// The stream's state: events after `after` go out in order (`pending` holds them reversed).
struct Poll {
    store: Store,
    id: i64,
    after: i64,
    done: bool,
    pending: Vec<Event>,
    /// Notices of new progress (PostgreSQL), so the stream reads the store when there is news.
    wake: broadcast::Receiver<i64>,
    /// How long it waits without news before reading anyway.
    fallback: Duration,
    /// When the stream closes (`Limits::max_stream_s`).
    until: Instant,
}

/// An event whose data is a JSON value (its `Display` is the JSON text, and cannot fail).
fn json_event(name: &str, data: &serde_json::Value) -> Event {
    Event::default().event(name).data(data.to_string())
}

impl Poll {
    /// New progress events, and `end` once the job is over. A database error ends the
    /// stream with an `error` event naming it, instead of a stream that goes quiet.
    async fn fetch(&mut self) {
        let read = async {
            let events = self.store.events(self.id, self.after).await?;
            let job = self.store.job(self.id).await?;
            Ok::<_, StoreError>((events, job))
        };
        let (events, job) = match read.await {
            Ok(found) => found,
            Err(e) => {
                let problem =
                    serde_json::json!({ "title": "store error", "detail": e.to_string() });
                self.pending.push(json_event("error", &problem));
                self.done = true;
                return;
            }
        };
        self.after = events.last().map_or(self.after, |e| e.id);
        let finished = job.as_ref().is_none_or(|j| j.state.is_terminal());
        if finished {
            let end = match job.map(|j| serde_json::to_value(job_view(j, false))) {
                Some(Ok(v)) => v,
                Some(Err(e)) => {
                    serde_json::json!({ "title": "view error", "detail": e.to_string() })
                }
                None => serde_json::Value::Null,
            };
            self.pending.push(json_event("end", &end));
        }
        for ev in events.into_iter().rev() {
            self.pending
                .push(json_event("progress", &ev.payload).id(ev.id.to_string()));
        }
        self.done = finished;
    }
}
