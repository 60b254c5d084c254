//! What every API test file shares: a service on a fresh SQLite file with a token, requests
//! through `Router::oneshot`, and polling a job. Not every file uses every helper.
#![allow(dead_code)]

pub mod refusals;

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use axum::Router;
use axum::body::Body;
use axum::http::{HeaderMap, Method, Request, StatusCode};
use fracfit_server::api::Limits;
use fracfit_server::{Service, router};
use http_body_util::BodyExt;
use serde_json::{Value, json};
use tower::ServiceExt;

pub static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A fresh database path in the temp directory.
pub fn db_path() -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("fracfit-api-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir.join("fracfit.db")
}

pub fn example(name: &str) -> Vec<u8> {
    let path = format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

pub struct Reply {
    pub status: StatusCode,
    pub headers: HeaderMap,
    pub body: Value,
    pub text: String,
}

/// The API token every test server has.
pub const TOKEN: &str = "test-token";

/// A service on a fresh database with one API token, and its router.
pub async fn serve(workers: usize) -> (Service, Router) {
    serve_at(&db_path(), workers, Limits::default()).await
}

pub async fn serve_at(path: &std::path::Path, workers: usize, limits: Limits) -> (Service, Router) {
    let service = Service::start_with(path, workers, limits)
        .await
        .expect("service");
    if !service.state.store.token_valid(TOKEN).await.expect("store") {
        service
            .state
            .store
            .add_token("tests", TOKEN)
            .await
            .expect("token");
    }
    let app = router(service.state.clone());
    (service, app)
}

/// A request with the test token.
pub async fn call(
    app: &Router,
    method: Method,
    uri: &str,
    content_type: &str,
    body: Vec<u8>,
) -> Reply {
    let auth = format!("Bearer {TOKEN}");
    call_with(
        app,
        method,
        uri,
        &[("content-type", content_type), ("authorization", &auth)],
        body,
    )
    .await
}

pub async fn call_with(
    app: &Router,
    method: Method,
    uri: &str,
    headers: &[(&str, &str)],
    body: Vec<u8>,
) -> Reply {
    let mut request = Request::builder().method(method).uri(uri);
    for (k, v) in headers {
        request = request.header(*k, *v);
    }
    let response = app
        .clone()
        .oneshot(request.body(Body::from(body)).expect("request"))
        .await
        .expect("router answers");
    let status = response.status();
    let headers = response.headers().clone();
    let bytes = response
        .into_body()
        .collect()
        .await
        .expect("body")
        .to_bytes();
    let text = String::from_utf8_lossy(&bytes).to_string();
    let body = serde_json::from_str(&text).unwrap_or(Value::Null);
    Reply {
        status,
        headers,
        body,
        text,
    }
}

pub async fn get(app: &Router, uri: &str) -> Reply {
    call(app, Method::GET, uri, "application/json", Vec::new()).await
}

pub async fn post_json(app: &Router, uri: &str, body: Value) -> Reply {
    call(
        app,
        Method::POST,
        uri,
        "application/json",
        body.to_string().into_bytes(),
    )
    .await
}

pub async fn upload_synthetic(app: &Router) -> i64 {
    let r = call(
        app,
        Method::POST,
        "/v1/experiments?name=synthetic",
        "text/csv",
        example("dct_synthetic_lab.tsv"),
    )
    .await;
    assert!(
        r.status == StatusCode::CREATED || r.status == StatusCode::OK,
        "{}",
        r.text
    );
    r.body["id"].as_i64().expect("id")
}

/// Polls a job until `done` says so (or 120 s pass).
pub async fn wait_for(app: &Router, uri: &str, done: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        let r = get(app, uri).await;
        assert_eq!(r.status, StatusCode::OK, "{}", r.text);
        if done(&r.body) {
            return r.body;
        }
        let over =
            ["succeeded", "failed", "cancelled"].contains(&r.body["state"].as_str().unwrap_or(""));
        assert!(!over, "{uri} ended otherwise: {}", r.text);
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "gave up on {uri}: {}",
            r.text
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

pub fn state_is(s: &'static str) -> impl Fn(&Value) -> bool {
    move |j| j["state"] == s
}

pub fn coarse_calibration(experiment_id: i64) -> Value {
    json!({
        "experiment_id": experiment_id,
        "scene": "dct_homogeneous",
        "set": ["packing.radius_mm=1.5"],
    })
}
