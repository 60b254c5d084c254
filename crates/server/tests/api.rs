//! The service through real HTTP requests (`Router::oneshot`) on a real SQLite file, with the
//! real worker pool running real calibrations and simulations.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use axum::Router;
use axum::body::Body;
use axum::http::{HeaderMap, Method, Request, StatusCode, header};
use fracfit_server::{ROUTES, Service, router};
use http_body_util::BodyExt;
use serde_json::{Value, json};
use tower::ServiceExt;

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A fresh database path in the temp directory.
fn db_path() -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("fracfit-api-{}-{n}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir.join("fracfit.db")
}

fn example(name: &str) -> Vec<u8> {
    let path = format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

struct Reply {
    status: StatusCode,
    headers: HeaderMap,
    body: Value,
    text: String,
}

async fn call(app: &Router, method: Method, uri: &str, content_type: &str, body: Vec<u8>) -> Reply {
    call_with(
        app,
        method,
        uri,
        &[(header::CONTENT_TYPE.as_str(), content_type)],
        body,
    )
    .await
}

async fn call_with(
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

async fn get(app: &Router, uri: &str) -> Reply {
    call(app, Method::GET, uri, "application/json", Vec::new()).await
}

async fn post_json(app: &Router, uri: &str, body: Value) -> Reply {
    call(
        app,
        Method::POST,
        uri,
        "application/json",
        body.to_string().into_bytes(),
    )
    .await
}

async fn upload_synthetic(app: &Router) -> i64 {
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
async fn wait_for(app: &Router, uri: &str, done: impl Fn(&Value) -> bool) -> Value {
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

fn state_is(s: &'static str) -> impl Fn(&Value) -> bool {
    move |j| j["state"] == s
}

fn coarse_calibration(experiment_id: i64) -> Value {
    json!({
        "experiment_id": experiment_id,
        "scene": "dct_homogeneous",
        "set": ["packing.radius_mm=1.5"],
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn upload_then_calibrate_then_read_the_result_events_and_history() {
    let service = Service::start(&db_path(), 1).await.expect("service");
    let app = router(service.state.clone());
    let id = upload_synthetic(&app).await;
    // The same bytes again: the stored experiment, not a second one.
    let again = call(
        &app,
        Method::POST,
        "/v1/experiments",
        "text/csv",
        example("dct_synthetic_lab.tsv"),
    )
    .await;
    assert_eq!(again.status, StatusCode::OK);
    assert_eq!(again.body["id"].as_i64(), Some(id));
    let e = get(&app, &format!("/v1/experiments/{id}")).await;
    assert_eq!(e.body["summary"]["source"]["force_unit"], "kN (header)");
    assert!(
        e.body["curve"]["cmod_mm"]
            .as_array()
            .is_some_and(|a| a.len() == 498)
    );

    let r = post_json(&app, "/v1/calibrations", coarse_calibration(id)).await;
    assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
    let location = r.headers[header::LOCATION]
        .to_str()
        .expect("location")
        .to_string();
    assert_eq!(location, format!("/v1/calibrations/{}", r.body["id"]));
    let job = wait_for(&app, &location, |j| {
        j["state"] != "queued" && j["state"] != "running"
    })
    .await;
    assert_eq!(job["state"], "succeeded", "{job}");
    let result = &job["result"];
    let strength = result["parameters"]["strength_mpa"]["value"]
        .as_f64()
        .expect("strength");
    let gf = result["parameters"]["fracture_energy_j_m2"]["value"]
        .as_f64()
        .expect("gf");
    assert!(
        strength > 2.0 && strength < 5.0 && gf > 300.0 && gf < 550.0,
        "{result}"
    );
    assert!(
        result["parameters"]["strength_mpa"]["std_error"]
            .as_f64()
            .is_some()
    );
    assert!(result["curve_fit"].as_array().is_some_and(|c| c.len() > 20));
    assert!(result["evaluations"].as_u64().is_some_and(|n| n > 3));

    // The event stream of a finished job: every iteration, then the end.
    let events = get(&app, &format!("{location}/events")).await;
    assert_eq!(events.status, StatusCode::OK);
    let progress = events.text.matches("event: progress").count();
    assert!(progress >= 2, "{}", events.text);
    assert!(events.text.contains("event: end"), "{}", events.text);

    // History, filtered and counted.
    let jobs = get(&app, "/v1/jobs?state=succeeded&kind=calibration").await;
    assert_eq!(
        jobs.body["items"].as_array().map(Vec::len),
        Some(1),
        "{}",
        jobs.text
    );
    assert_eq!(jobs.body["counts"]["succeeded"], 1);
    let metrics = get(&app, "/metrics").await;
    assert!(
        metrics.text.contains("fracfit_jobs{state=\"succeeded\"} 1"),
        "{}",
        metrics.text
    );
    assert!(
        metrics
            .text
            .contains("fracfit_job_duration_seconds_count{kind=\"calibration\"} 1")
    );
    service.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_a_queued_job_at_once_and_a_running_one_at_its_next_run_while_the_api_answers() {
    let service = Service::start(&db_path(), 1).await.expect("service");
    let app = router(service.state.clone());
    let id = upload_synthetic(&app).await;
    // A long calibration (Nelder–Mead at R = 1 mm) takes the only worker.
    let long = json!({
        "experiment_id": id, "scene": "dct_homogeneous", "set": ["packing.radius_mm=1.0"],
        "solver": "nelder-mead", "max_evals": 2000,
    });
    let first = post_json(&app, "/v1/calibrations", long.clone()).await;
    let second = post_json(&app, "/v1/calibrations", long).await;
    let (a, b) = (
        first.body["id"].as_i64().expect("id"),
        second.body["id"].as_i64().expect("id"),
    );
    wait_for(&app, &format!("/v1/calibrations/{a}"), state_is("running")).await;
    // While the worker is busy the API still answers.
    assert_eq!(get(&app, "/healthz").await.body["busy"], 1);
    let c = post_json(&app, &format!("/v1/calibrations/{b}/cancel"), json!({})).await;
    assert_eq!(c.status, StatusCode::ACCEPTED);
    assert_eq!(
        c.body["state"], "cancelled",
        "a queued job is cancelled at once"
    );
    let c = post_json(&app, &format!("/v1/calibrations/{a}/cancel"), json!({})).await;
    assert_eq!(c.body["cancel_requested"], true);
    let end = wait_for(
        &app,
        &format!("/v1/calibrations/{a}"),
        state_is("cancelled"),
    )
    .await;
    // Cancelled mid-run, it keeps its best point so far.
    assert!(
        end["result"]["parameters"]["strength_mpa"]["value"].is_number(),
        "{end}"
    );
    service.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_is_a_problem_naming_the_field_never_a_500() {
    let service = Service::start(&db_path(), 1).await.expect("service");
    let app = router(service.state.clone());
    let nan = "CMOD (mm),Force (kN)\n0.0,0.0\n0.1,NaN\n";
    let r = call(
        &app,
        Method::POST,
        "/v1/experiments",
        "text/csv",
        nan.as_bytes().to_vec(),
    )
    .await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(r.headers[header::CONTENT_TYPE], "application/problem+json");
    assert_eq!(r.body["errors"][0]["field"], "Force (kN)");
    assert_eq!(r.body["errors"][0]["line"], 3);
    let id = upload_synthetic(&app).await;
    let cases = [
        (
            json!({"experiment_id": id, "scene": "dct_homogeneous", "set": ["material.poisson_ratio=0.3"]}),
            "scene.material.poisson_ratio",
        ),
        (
            json!({"experiment_id": 999, "scene": "dct_homogeneous"}),
            "experiment_id",
        ),
        (
            json!({"experiment_id": id, "scene": "no_such_scene"}),
            "scene",
        ),
        (
            json!({"experiment_id": id, "scene": "dct_homogeneous", "fit": ["toughness"]}),
            "fit",
        ),
        (
            json!({"experiment_id": id, "scene": "dct_homogeneous", "solver": "genetic"}),
            "solver",
        ),
        (
            json!({"experiment_id": id, "scene": "dct_homogeneous", "max_evals": 0}),
            "max_evals",
        ),
        (
            json!({"experiment_id": id, "scene": "dct_homogeneous", "set": ["packing.radius_mm=0.1"]}),
            "scene.packing.radius_mm",
        ),
        (
            json!({"experiment_id": id, "scene": "dct_homogeneous", "colour": "red"}),
            "colour",
        ),
    ];
    for (body, field) in cases {
        let r = post_json(&app, "/v1/calibrations", body.clone()).await;
        assert_eq!(
            r.status,
            StatusCode::UNPROCESSABLE_ENTITY,
            "{body}: {}",
            r.text
        );
        assert_eq!(r.body["errors"][0]["field"], field, "{body}: {}", r.text);
    }
    let r = call(
        &app,
        Method::POST,
        "/v1/calibrations",
        "application/json",
        b"{not json".to_vec(),
    )
    .await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY, "{}", r.text);
    for uri in ["/v1/calibrations/77", "/v1/experiments/77", "/v1/nothing"] {
        let r = get(&app, uri).await;
        assert_eq!(r.status, StatusCode::NOT_FOUND, "{uri}");
        assert_eq!(r.headers[header::CONTENT_TYPE], "application/problem+json");
    }
    let r = get(&app, "/v1/jobs?state=finished").await;
    assert_eq!(r.body["errors"][0]["field"], "state");
    let r = get(&app, "/v1/calibrations/abc").await;
    assert_eq!(r.status, StatusCode::UNPROCESSABLE_ENTITY);
    // Nothing was queued by any of these.
    assert_eq!(
        get(&app, "/v1/jobs").await.body["items"]
            .as_array()
            .map(Vec::len),
        Some(0)
    );
    service.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idempotency_key_returns_the_first_job_and_pages_walk_the_history() {
    let service = Service::start(&db_path(), 1).await.expect("service");
    let app = router(service.state.clone());
    let sim = json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]})
        .to_string()
        .into_bytes();
    let headers = [
        ("content-type", "application/json"),
        ("idempotency-key", "lab-42"),
    ];
    let a = call_with(&app, Method::POST, "/v1/simulations", &headers, sim.clone()).await;
    let b = call_with(&app, Method::POST, "/v1/simulations", &headers, sim.clone()).await;
    assert_eq!(a.status, StatusCode::ACCEPTED, "{}", a.text);
    assert_eq!(a.body["id"], b.body["id"]);
    for _ in 0..2 {
        post_json(
            &app,
            "/v1/simulations",
            json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]}),
        )
        .await;
    }
    let done = wait_for(
        &app,
        &format!("/v1/simulations/{}", a.body["id"]),
        state_is("succeeded"),
    )
    .await;
    assert!(
        done["result"]["peak_force_n"]
            .as_f64()
            .is_some_and(|p| p > 100.0),
        "{done}"
    );
    let first = get(&app, "/v1/jobs?page_size=2").await;
    let ids: Vec<i64> = first.body["items"]
        .as_array()
        .expect("items")
        .iter()
        .filter_map(|j| j["id"].as_i64())
        .collect();
    assert_eq!(ids.len(), 2);
    assert!(ids[0] > ids[1], "newest first");
    let token = first.body["next_page_token"].as_str().expect("a next page");
    let second = get(&app, &format!("/v1/jobs?page_size=2&page_token={token}")).await;
    let more: Vec<i64> = second.body["items"]
        .as_array()
        .expect("items")
        .iter()
        .filter_map(|j| j["id"].as_i64())
        .collect();
    assert_eq!(more.len(), 1);
    assert!(more[0] < ids[1]);
    service.stop().await;
}

/// Queues a simulation straight in the store.
async fn enqueue_simulation(store: &fracfit_store::Store, spec: &Value) -> fracfit_store::Job {
    store
        .enqueue(fracfit_store::NewJob {
            kind: fracfit_store::JobKind::Simulation,
            experiment_id: None,
            scene_id: None,
            spec,
            idempotency_key: None,
            max_attempts: 3,
        })
        .await
        .expect("queued")
        .0
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_left_running_by_a_dead_process_runs_again_after_a_restart() {
    let path = db_path();
    let store = fracfit_store::Store::open(&path).await.expect("store");
    let spec = json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]});
    let job = enqueue_simulation(&store, &spec).await;
    // What a killed server leaves behind: claimed, running, no worker.
    let claimed = store.claim().await.expect("claim").expect("a job");
    assert_eq!(claimed.id, job.id);
    drop(store);
    let service = Service::start(&path, 1).await.expect("restart");
    let app = router(service.state.clone());
    let done = wait_for(
        &app,
        &format!("/v1/simulations/{}", job.id),
        state_is("succeeded"),
    )
    .await;
    assert_eq!(done["attempts"], 1, "{done}");
    service.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_workers_never_claim_the_same_job() {
    let store = fracfit_store::Store::open(&db_path()).await.expect("store");
    let spec = json!({});
    for _ in 0..40 {
        enqueue_simulation(&store, &spec).await;
    }
    let claim_all = |s: fracfit_store::Store| async move {
        let mut got = Vec::new();
        while let Some(j) = s.claim().await.expect("claim") {
            got.push(j.id);
        }
        got
    };
    let (a, b) = tokio::join!(
        tokio::spawn(claim_all(store.clone())),
        tokio::spawn(claim_all(store.clone()))
    );
    let (a, b) = (a.expect("task"), b.expect("task"));
    let mut all: Vec<i64> = a.iter().chain(&b).copied().collect();
    all.sort_unstable();
    all.dedup();
    assert_eq!(all.len(), 40);
    assert_eq!(a.len() + b.len(), 40, "a job was claimed twice");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_json_is_the_yaml_in_the_repo_and_describes_every_route() {
    let service = Service::start(&db_path(), 1).await.expect("service");
    let app = router(service.state.clone());
    let served = get(&app, "/v1/openapi.json").await.body;
    let path = format!("{}/../../api/openapi.yaml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let file: Value = serde_yaml_ng::from_str(&text).expect("valid YAML");
    assert_eq!(served, file);
    assert_eq!(file["openapi"], "3.1.0");
    for (method, route) in ROUTES {
        assert!(
            file["paths"][route][method].is_object(),
            "{method} {route} is not in api/openapi.yaml"
        );
    }
    let paths = file["paths"].as_object().expect("paths");
    let described: usize = paths
        .values()
        .map(|p| p.as_object().map_or(0, |m| m.len()))
        .sum();
    assert_eq!(
        described,
        ROUTES.len(),
        "the spec describes a route the server does not have"
    );
    assert_eq!(get(&app, "/healthz").await.body["status"], "ok");
    service.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn writes_need_a_token_once_one_exists() {
    let path = db_path();
    let service = Service::start(&path, 1).await.expect("service");
    service
        .state
        .store
        .add_token("lab", "s3cret")
        .await
        .expect("token");
    let app = router(service.state.clone());
    let csv = example("dct_synthetic_lab.tsv");
    let r = call(
        &app,
        Method::POST,
        "/v1/experiments",
        "text/csv",
        csv.clone(),
    )
    .await;
    assert_eq!(r.status, StatusCode::UNAUTHORIZED);
    let r = call_with(
        &app,
        Method::POST,
        "/v1/experiments",
        &[
            ("content-type", "text/csv"),
            ("authorization", "Bearer s3cret"),
        ],
        csv,
    )
    .await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.text);
    assert_eq!(
        get(&app, "/v1/jobs").await.status,
        StatusCode::OK,
        "reads stay open"
    );
    service.stop().await;
}
