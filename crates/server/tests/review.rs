//! Defects a review of the service found, each with its regression test.

mod common;

use axum::http::{Method, StatusCode, header};
use fracfit_server::api::Limits;
use serde_json::{Value, json};

use common::*;

/// Two identical uploads at once: the store checked for the hash and then inserted, so the
/// second insert hit the unique index and got a 500. Now one row is stored and both get it.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn regression_identical_concurrent_uploads_got_a_500() {
    let (service, app) = serve(0).await;
    let body = example("dct_synthetic_lab.tsv");
    let uploads = (0..8).map(|_| {
        let (app, body) = (app.clone(), body.clone());
        tokio::spawn(async move {
            call(
                &app,
                Method::POST,
                "/v1/experiments?name=twin",
                "text/csv",
                body,
            )
            .await
        })
    });
    let mut ids = Vec::new();
    for u in uploads {
        let r = u.await.expect("task");
        assert!(r.status.is_success(), "{} {}", r.status, r.text);
        ids.push(r.body["id"].as_i64().expect("an id"));
    }
    ids.dedup();
    assert_eq!(ids.len(), 1, "one experiment for one file: {ids:?}");
    let [experiments, ..] = service.state.store.table_counts().await.expect("counts");
    assert_eq!(experiments, 1);
    service.stop().await;
}

/// A long calibration that takes the only worker, so what comes next stays queued; its id.
async fn occupy_the_worker(app: &axum::Router) -> i64 {
    let experiment = upload_synthetic(app).await;
    let long = json!({
        "experiment_id": experiment, "scene": "dct_homogeneous", "set": ["packing.radius_mm=1.0"],
        "optimizer": "nelder_mead", "max_evals": 2000,
    });
    let busy = post_json(app, "/v1/calibrations", long).await;
    let busy = busy.body["id"].as_i64().expect("id");
    let uri = format!("/v1/calibrations/{busy}");
    wait_for(app, &uri, state_is("running")).await;
    busy
}

/// Cancels the calibration that held the worker and waits until it stopped.
async fn release_the_worker(app: &axum::Router, busy: i64) {
    post_json(app, &format!("/v1/calibrations/{busy}/cancel"), json!({})).await;
    wait_for(
        app,
        &format!("/v1/calibrations/{busy}"),
        state_is("cancelled"),
    )
    .await;
}

/// `POST /v1/simulations` of `sim` on its own task (so several race), with an optional
/// Idempotency-Key.
fn spawn_simulation(
    app: &axum::Router,
    sim: &Value,
    key: Option<&'static str>,
) -> tokio::task::JoinHandle<Reply> {
    let (app, body) = (app.clone(), sim.to_string().into_bytes());
    tokio::spawn(async move {
        let auth = format!("Bearer {TOKEN}");
        let mut headers = vec![
            ("content-type", "application/json"),
            ("authorization", auth.as_str()),
        ];
        if let Some(k) = key {
            headers.push(("idempotency-key", k));
        }
        call_with(&app, Method::POST, "/v1/simulations", &headers, body).await
    })
}

/// Concurrent submissions with one Idempotency-Key queue one job and all get it; a retry
/// after the queue filled gets its job too, not a 503.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn regression_concurrent_submissions_with_one_idempotency_key_got_a_500() {
    let limits = Limits {
        max_queued: 2,
        ..Limits::default()
    };
    let (service, app) = serve_at(&db_path(), 1, limits).await;
    let busy = occupy_the_worker(&app).await;
    let sim = json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]});
    let submit = |key: &'static str| spawn_simulation(&app, &sim, Some(key));
    let mut ids = Vec::new();
    for task in (0..6).map(|_| submit("lab-7")).collect::<Vec<_>>() {
        let r = task.await.expect("task");
        assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
        ids.push(r.body["id"].as_i64().expect("an id"));
    }
    ids.dedup();
    assert_eq!(ids.len(), 1, "one job for one key: {ids:?}");
    // One more fills the queue (room for two); the next is refused.
    let other = submit("lab-8").await.expect("task");
    assert_eq!(other.status, StatusCode::ACCEPTED, "{}", other.text);
    let refused = submit("lab-9").await.expect("task");
    assert_eq!(
        refused.status,
        StatusCode::SERVICE_UNAVAILABLE,
        "{}",
        refused.text
    );
    let retry = submit("lab-7").await.expect("task");
    assert_eq!(retry.status, StatusCode::ACCEPTED, "{}", retry.text);
    assert_eq!(retry.body["id"].as_i64(), Some(ids[0]));
    release_the_worker(&app, busy).await;
    service.stop().await;
}

/// Submissions with one Idempotency-Key racing against a queue one short of full: each looked
/// the key up (not there yet), then one filled the queue and the others found no room and got
/// a 503 instead of the job their key names. Every one must get that job; an unkeyed
/// submission after them gets the 503, and the queue never holds more than its limit.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn regression_a_keyed_submission_racing_its_twin_on_a_nearly_full_queue_got_a_503() {
    let limits = Limits {
        max_queued: 2,
        ..Limits::default()
    };
    let (service, app) = serve_at(&db_path(), 1, limits).await;
    // One queued simulation behind the busy worker leaves room for one.
    let busy = occupy_the_worker(&app).await;
    let first = json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]});
    let r = post_json(&app, "/v1/simulations", first).await;
    assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
    let sim = json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.25"]});
    let submit = |key: Option<&'static str>| spawn_simulation(&app, &sim, key);
    let tasks: Vec<_> = (0..12).map(|_| submit(Some("lab-12"))).collect();
    let mut ids = Vec::new();
    for task in tasks {
        let r = task.await.expect("task");
        assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
        ids.push(r.body["id"].as_i64().expect("an id"));
    }
    ids.dedup();
    assert_eq!(ids.len(), 1, "one job for one key: {ids:?}");
    let full = submit(None).await.expect("task");
    assert_eq!(
        full.status,
        StatusCode::SERVICE_UNAVAILABLE,
        "{}",
        full.text
    );
    assert_eq!(
        full.body["type"]
            .as_str()
            .map(|t| t.ends_with("queue-full")),
        Some(true),
        "{}",
        full.text
    );
    let queued = service.state.store.counts().await.expect("counts");
    let queued = queued
        .iter()
        .find(|(s, _)| *s == fracfit_store::JobState::Queued)
        .map_or(0, |c| c.1);
    assert_eq!(queued, 2);
    release_the_worker(&app, busy).await;
    service.stop().await;
}

/// `GET /v1/calibrations` (a real path, a wrong method) got an empty 405; a simulation's
/// `links.events` pointed to `/v1/simulations/{id}/events`, which does not exist.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regression_a_wrong_method_got_an_empty_405_and_simulations_linked_no_stream() {
    let (service, app) = serve(1).await;
    let r = get(&app, "/v1/calibrations").await;
    assert_eq!(r.status, StatusCode::METHOD_NOT_ALLOWED, "{}", r.text);
    assert_eq!(
        r.headers
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok()),
        Some("application/problem+json")
    );
    assert_eq!(r.body["status"], 405, "{}", r.text);
    let sim = post_json(
        &app,
        "/v1/simulations",
        json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]}),
    )
    .await;
    assert_eq!(sim.status, StatusCode::ACCEPTED, "{}", sim.text);
    assert!(sim.body["links"]["events"].is_null(), "{}", sim.text);
    assert!(sim.body["links"]["self"].is_string());
    let experiment = upload_synthetic(&app).await;
    let cal = post_json(&app, "/v1/calibrations", coarse_calibration(experiment)).await;
    let id = cal.body["id"].as_i64().expect("id");
    assert_eq!(
        cal.body["links"]["events"],
        format!("/v1/calibrations/{id}/events")
    );
    let cancel = post_json(&app, &format!("/v1/calibrations/{id}/cancel"), json!({})).await;
    assert_eq!(cancel.status, StatusCode::ACCEPTED);
    service.stop().await;
}

/// Every multipart error became a 413, so a truncated form read as "too large".
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regression_a_broken_multipart_form_was_called_too_large() {
    let (service, app) = serve(1).await;
    let before = service.state.store.table_counts().await.expect("counts");
    // The file part never ends: no closing boundary.
    let body = b"--XYZ\r\nContent-Disposition: form-data; name=\"file\"; filename=\"a.csv\"\r\n\
                 Content-Type: text/csv\r\n\r\nCMOD (mm),Force (kN)\r\n0.0,0.0\r\n0.01,1.0"
        .to_vec();
    let r = call(
        &app,
        Method::POST,
        "/v1/experiments",
        "multipart/form-data; boundary=XYZ",
        body,
    )
    .await;
    assert!(r.status.is_client_error(), "{} {}", r.status, r.text);
    assert_ne!(r.status, StatusCode::PAYLOAD_TOO_LARGE, "{}", r.text);
    assert_eq!(r.body["errors"][0]["field"], "file", "{}", r.text);
    let after = service.state.store.table_counts().await.expect("counts");
    assert_eq!(before, after, "nothing stored");
    service.stop().await;
}

/// A job naming a bundled example stored only the name, so after an upgrade that changed the
/// example the history misstated what ran. The store now keeps the example's JSON with the
/// job, and the worker runs that.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regression_a_job_naming_an_example_stored_only_the_name() {
    let (service, app) = serve(1).await;
    let store = service.state.store.clone();
    let r = post_json(
        &app,
        "/v1/simulations",
        json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]}),
    )
    .await;
    assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
    let id = r.body["id"].as_i64().expect("id");
    let job = store.job(id).await.expect("store").expect("the job");
    let stored = store
        .scene(job.scene_id.expect("a stored scene"))
        .await
        .expect("store")
        .expect("the scene row");
    let file: serde_json::Value =
        serde_json::from_slice(&example("seb_gregoire2013.json")).expect("example JSON");
    assert_eq!(stored, file, "the example's JSON is kept, not its name");
    assert_eq!(
        job.spec["scene"], "seb_gregoire2013",
        "the request stays as sent"
    );
    // As after an upgrade: the stored scene differs from today's example (R = 1.25 mm where
    // the example has 0.35 mm); the job runs the stored one.
    let mut old = file.clone();
    old["packing"]["radius_mm"] = json!(1.25);
    let old_id = store.insert_scene(&old).await.expect("scene");
    let spec = json!({"scene": "seb_gregoire2013", "set": []});
    let (queued, _) = store
        .enqueue(fracfit_store::NewJob {
            kind: fracfit_store::JobKind::Simulation,
            experiment_id: None,
            scene_id: Some(old_id),
            spec: &spec,
            idempotency_key: None,
            max_attempts: 3,
            max_queued: None,
        })
        .await
        .expect("queued");
    service.state.workers.kick();
    let done = wait_for(
        &app,
        &format!("/v1/simulations/{}", queued.id),
        state_is("succeeded"),
    )
    .await;
    let radius = done["result"]["radius_mm"].as_f64().expect("radius");
    assert!(
        (radius - 1.25).abs() < 0.1,
        "ran R = {radius} mm, not the stored 1.25 mm"
    );
    service.stop().await;
}

/// The event stream's loop dropped database errors: a store that failed under it gave a
/// stream that went quiet (and kept polling). Now it ends with an `error` event naming the
/// failure. The store is broken for real: its events table is dropped under the server.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regression_the_event_stream_dropped_store_errors_and_went_quiet() {
    let path = db_path();
    let (service, app) = serve_at(&path, 1, Limits::default()).await;
    let experiment = upload_synthetic(&app).await;
    let r = post_json(&app, "/v1/calibrations", coarse_calibration(experiment)).await;
    assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
    let location = format!("/v1/calibrations/{}", r.body["id"]);
    wait_for(&app, &location, state_is("succeeded")).await;
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", path.display()))
        .await
        .expect("a second connection to the file");
    sqlx::query("DROP TABLE job_events")
        .execute(&pool)
        .await
        .expect("drop");
    let events = tokio::time::timeout(
        std::time::Duration::from_secs(30),
        get(&app, &format!("{location}/events")),
    )
    .await
    .expect("the stream ends instead of going quiet");
    assert!(events.text.contains("event: error"), "{}", events.text);
    assert!(events.text.contains("store error"), "{}", events.text);
    assert!(!events.text.contains("event: progress"), "{}", events.text);
    service.stop().await;
}
