//! The service through real HTTP requests (`Router::oneshot`) on a real SQLite file, with the
//! real worker pool running real calibrations and simulations.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use axum::Router;
use axum::body::Body;
use axum::http::{HeaderMap, Method, Request, StatusCode, header};
use fracfit_server::api::Limits;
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

/// The API token every test server has.
const TOKEN: &str = "test-token";

/// A service on a fresh database with one API token, and its router.
async fn serve(workers: usize) -> (Service, Router) {
    serve_at(&db_path(), workers, Limits::default()).await
}

async fn serve_at(path: &std::path::Path, workers: usize, limits: Limits) -> (Service, Router) {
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
async fn call(app: &Router, method: Method, uri: &str, content_type: &str, body: Vec<u8>) -> Reply {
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
    let (service, app) = serve(1).await;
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
    let (service, app) = serve(1).await;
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

/// One malformed request and what it must get.
struct Bad {
    method: Method,
    uri: String,
    content_type: &'static str,
    body: Vec<u8>,
    status: StatusCode,
    /// The field the problem must name (`errors[0].field`), if any.
    field: Option<&'static str>,
}

fn bad(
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

fn calibration_case(id: i64, extra: Value) -> Vec<u8> {
    let mut body = json!({"experiment_id": id, "scene": "dct_homogeneous"});
    if let (Some(b), Some(e)) = (body.as_object_mut(), extra.as_object()) {
        for (k, v) in e {
            b.insert(k.clone(), v.clone());
        }
    }
    body.to_string().into_bytes()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_requests_get_the_right_4xx_problem_and_change_nothing() {
    let limits = Limits {
        max_body_bytes: 64 * 1024,
        ..Default::default()
    };
    let (service, app) = serve_at(&db_path(), 1, limits).await;
    let id = upload_synthetic(&app).await;
    let done = post_json(
        &app,
        "/v1/simulations",
        json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]}),
    )
    .await;
    let sim = done.body["id"].as_i64().expect("id");
    wait_for(
        &app,
        &format!("/v1/simulations/{sim}"),
        state_is("succeeded"),
    )
    .await;
    let csv = |rows: &str| format!("CMOD (mm),Force (kN)\n{rows}").into_bytes();
    // 30 rows with one bad cell at row `at`.
    let with_bad_cell = |at: usize, cell: &str| -> String {
        (0..30)
            .map(|i| {
                let f = if i == at {
                    cell.to_string()
                } else {
                    i.to_string()
                };
                format!("{},{f}\n", i as f64 * 0.01)
            })
            .collect()
    };
    let (many, word) = (with_bad_cell(8, "NaN"), with_bad_cell(3, "abc"));
    let (post, get_) = (Method::POST, Method::GET);
    let cal = "/v1/calibrations";
    let cases = vec![
        bad(
            post.clone(),
            "/v1/experiments",
            "text/csv",
            csv(&many),
            422,
            Some("Force (kN)"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "text/csv",
            csv(&word),
            422,
            Some("Force (kN)"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "text/csv",
            csv("0,0\n0.1,1\n"),
            422,
            Some("body"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "text/csv",
            b"x,y\n1,2\n".to_vec(),
            422,
            Some("body"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "image/png",
            csv(&many),
            415,
            Some("Content-Type"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "application/json",
            b"{\"cmod_mm\": [1, 2]}".to_vec(),
            422,
            Some("force_n"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "text/csv",
            vec![0xff, 0xfe, 0x00, 0x41],
            422,
            Some("body"),
        ),
        bad(
            post.clone(),
            "/v1/experiments?force_unit=tonnes",
            "text/csv",
            csv(&many),
            422,
            Some("force_unit"),
        ),
        bad(
            post.clone(),
            "/v1/experiments?colour=red",
            "text/csv",
            csv(&many),
            422,
            Some("query"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "text/csv",
            vec![b'0'; 100 * 1024],
            413,
            None,
        ),
        bad(
            post.clone(),
            cal,
            "text/plain",
            calibration_case(id, json!({})),
            415,
            Some("Content-Type"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            b"{not json".to_vec(),
            422,
            None,
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            vec![b' '; 100 * 1024],
            413,
            None,
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"set": ["material.poisson_ratio=0.3"]})),
            422,
            Some("scene.material.poisson_ratio"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(999, json!({})),
            422,
            Some("experiment_id"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"scene": "no_such_scene"})),
            422,
            Some("scene"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"fit": ["toughness"]})),
            422,
            Some("fit"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"solver": "genetic"})),
            422,
            Some("solver"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"max_evals": 0})),
            422,
            Some("max_evals"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"set": ["packing.radius_mm=0.1"]})),
            422,
            Some("scene.packing.radius_mm"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"colour": "red"})),
            422,
            Some("colour"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(
                id,
                json!({"bounds": {"strength_mpa": {"lower": 5.0, "upper": 6.0}}}),
            ),
            422,
            Some("bounds.strength_mpa.initial"),
        ),
        bad(
            post.clone(),
            "/v1/simulations",
            "application/json",
            b"{}".to_vec(),
            422,
            Some("scene"),
        ),
        bad(
            post.clone(),
            "/v1/simulations",
            "application/json",
            json!({
                "scene": "dct_heterogeneous_case2",
                "set": ["microstructure.generated=null", "microstructure.image={\"path\": \"/etc/passwd\"}"]
            })
            .to_string()
            .into_bytes(),
            422,
            Some("scene.microstructure.image.path"),
        ),
        bad(
            post.clone(),
            "/v1/calibrations/77/cancel",
            "application/json",
            Vec::new(),
            404,
            None,
        ),
        bad(
            get_.clone(),
            "/v1/calibrations/abc",
            "application/json",
            Vec::new(),
            422,
            Some("id"),
        ),
        bad(
            get_.clone(),
            "/v1/calibrations/77",
            "application/json",
            Vec::new(),
            404,
            None,
        ),
        bad(
            get_.clone(),
            &format!("/v1/calibrations/{sim}"),
            "application/json",
            Vec::new(),
            404,
            None,
        ),
        bad(
            get_.clone(),
            "/v1/experiments/77",
            "application/json",
            Vec::new(),
            404,
            None,
        ),
        bad(
            get_.clone(),
            "/v1/nothing",
            "application/json",
            Vec::new(),
            404,
            None,
        ),
        bad(
            get_.clone(),
            "/v1/jobs?state=finished",
            "application/json",
            Vec::new(),
            422,
            Some("state"),
        ),
        bad(
            get_.clone(),
            "/v1/jobs?page_size=0",
            "application/json",
            Vec::new(),
            422,
            Some("page_size"),
        ),
        bad(
            get_.clone(),
            "/v1/jobs?page_token=xyz",
            "application/json",
            Vec::new(),
            422,
            Some("page_token"),
        ),
    ];
    assert!(cases.len() >= 20);
    for case in cases {
        let before = service.state.store.table_counts().await.expect("counts");
        let r = call(
            &app,
            case.method.clone(),
            &case.uri,
            case.content_type,
            case.body,
        )
        .await;
        let label = format!("{} {}", case.method, case.uri);
        assert_eq!(r.status, case.status, "{label}: {}", r.text);
        assert_eq!(
            r.headers[header::CONTENT_TYPE],
            "application/problem+json",
            "{label}"
        );
        assert_eq!(r.body["status"], case.status.as_u16(), "{label}");
        assert!(
            r.body["detail"].as_str().is_some_and(|d| !d.is_empty()),
            "{label}"
        );
        if let Some(field) = case.field {
            assert_eq!(r.body["errors"][0]["field"], field, "{label}: {}", r.text);
        }
        let after = service.state.store.table_counts().await.expect("counts");
        assert_eq!(before, after, "{label} changed the database");
    }
    let long_key = "k".repeat(201);
    let auth = format!("Bearer {TOKEN}");
    let r = call_with(
        &app,
        Method::POST,
        "/v1/simulations",
        &[
            ("content-type", "application/json"),
            ("authorization", &auth),
            ("idempotency-key", &long_key),
        ],
        json!({"scene": "seb_gregoire2013"})
            .to_string()
            .into_bytes(),
    )
    .await;
    assert_eq!(r.body["errors"][0]["field"], "Idempotency-Key");
    service.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn idempotency_key_returns_the_first_job_and_pages_walk_the_history() {
    let (service, app) = serve(1).await;
    let sim = json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]})
        .to_string()
        .into_bytes();
    let auth = format!("Bearer {TOKEN}");
    let headers = [
        ("content-type", "application/json"),
        ("idempotency-key", "lab-42"),
        ("authorization", auth.as_str()),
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
    let (service, app) = serve_at(&path, 1, Limits::default()).await;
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
    let (service, app) = serve(1).await;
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
async fn writes_need_a_valid_token_and_tokens_are_stored_hashed() {
    let (service, app) = serve(1).await;
    let csv = example("dct_synthetic_lab.tsv");
    for auth in [
        None,
        Some("Bearer wrong"),
        Some("test-token"),
        Some("Basic dGVzdA=="),
    ] {
        let mut headers = vec![("content-type", "text/csv")];
        if let Some(a) = auth {
            headers.push(("authorization", a));
        }
        let r = call_with(&app, Method::POST, "/v1/experiments", &headers, csv.clone()).await;
        assert_eq!(r.status, StatusCode::UNAUTHORIZED, "{auth:?}: {}", r.text);
        assert_eq!(r.body["errors"][0]["field"], "Authorization");
    }
    let r = call(&app, Method::POST, "/v1/experiments", "text/csv", csv).await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.text);
    assert_eq!(
        get(&app, "/v1/jobs").await.status,
        StatusCode::OK,
        "reads are open by default"
    );
    let hashes = service.state.store.token_hashes().await.expect("hashes");
    assert_eq!(hashes.len(), 1);
    assert!(
        !hashes[0].contains(TOKEN) && hashes[0].len() == 64,
        "stored: {}",
        hashes[0]
    );
    service.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn private_reads_need_the_token_too_but_health_and_the_spec_stay_open() {
    let limits = Limits {
        public_reads: false,
        ..Default::default()
    };
    let (service, app) = serve_at(&db_path(), 1, limits).await;
    let anonymous = |uri: &'static str| call_with(&app, Method::GET, uri, &[], Vec::new());
    assert_eq!(anonymous("/v1/jobs").await.status, StatusCode::UNAUTHORIZED);
    let auth = format!("Bearer {TOKEN}");
    let r = call_with(
        &app,
        Method::GET,
        "/v1/jobs",
        &[("authorization", &auth)],
        Vec::new(),
    )
    .await;
    assert_eq!(r.status, StatusCode::OK);
    for open in ["/healthz", "/metrics", "/v1/openapi.json", "/"] {
        assert_eq!(anonymous(open).await.status, StatusCode::OK, "{open}");
    }
    service.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn two_hundred_submissions_from_twenty_clients_all_finish_each_claimed_once() {
    let (service, app) = serve(2).await;
    let clients: Vec<_> = (0..20)
        .map(|c| {
            let app = app.clone();
            tokio::spawn(async move {
                let mut ids = Vec::new();
                for k in 0..10 {
                    // Distinct scenes (a different stop force) so no two requests are the same.
                    let body = json!({"scene": "seb_gregoire2013",
                        "set": ["packing.radius_mm=1.0", format!("loading.stop_force_kn={}", 0.02 + 0.001 * (10 * c + k) as f64)]});
                    let r = post_json(&app, "/v1/simulations", body).await;
                    assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
                    ids.push(r.body["id"].as_i64().expect("id"));
                }
                ids
            })
        })
        .collect();
    let mut ids = Vec::new();
    for c in clients {
        ids.extend(c.await.expect("client"));
    }
    assert_eq!(ids.len(), 200);
    // Health while both workers are busy (measured and reported, not asserted as a timing).
    let mut latencies_ms = Vec::new();
    for _ in 0..100 {
        let t = Instant::now();
        let r = get(&app, "/healthz").await;
        latencies_ms.push(t.elapsed().as_secs_f64() * 1e3);
        assert_eq!(r.status, StatusCode::OK);
    }
    latencies_ms.sort_by(f64::total_cmp);
    println!(
        "healthz while {} workers busy: median {:.2} ms, p99 {:.2} ms",
        service.state.workers.busy.load(Ordering::Relaxed),
        latencies_ms[50],
        latencies_ms[98]
    );
    let start = Instant::now();
    loop {
        let counts = service.state.store.counts().await.expect("counts");
        let ended: i64 = counts
            .iter()
            .filter(|(s, _)| s.is_terminal())
            .map(|c| c.1)
            .sum();
        if ended == 200 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(600), "{counts:?}");
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    let jobs = service
        .state
        .store
        .jobs(&fracfit_store::JobQuery {
            limit: 1000,
            ..Default::default()
        })
        .await
        .expect("jobs");
    assert_eq!(jobs.len(), 200);
    for j in &jobs {
        assert_eq!(
            j.state,
            fracfit_store::JobState::Succeeded,
            "job {}: {:?}",
            j.id,
            j.error
        );
        assert_eq!(j.claims, 1, "job {} claimed {} times", j.id, j.claims);
    }
    println!(
        "200 simulations on 2 workers in {:.1} s",
        start.elapsed().as_secs_f64()
    );
    service.stop().await;
}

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

/// Concurrent submissions with one Idempotency-Key queue one job and all get it; a retry
/// after the queue filled gets its job too, not a 503.
#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn regression_concurrent_submissions_with_one_idempotency_key_got_a_500() {
    let limits = Limits {
        max_queued: 2,
        ..Limits::default()
    };
    let (service, app) = serve_at(&db_path(), 1, limits).await;
    // A long calibration takes the only worker, so what comes next stays queued.
    let experiment = upload_synthetic(&app).await;
    let long = json!({
        "experiment_id": experiment, "scene": "dct_homogeneous", "set": ["packing.radius_mm=1.0"],
        "solver": "nelder-mead", "max_evals": 2000,
    });
    let busy = post_json(&app, "/v1/calibrations", long).await;
    let busy = busy.body["id"].as_i64().expect("id");
    wait_for(
        &app,
        &format!("/v1/calibrations/{busy}"),
        state_is("running"),
    )
    .await;
    let sim = json!({"scene": "seb_gregoire2013", "set": ["packing.radius_mm=1.0"]})
        .to_string()
        .into_bytes();
    let auth = format!("Bearer {TOKEN}");
    let submit = |key: &'static str| {
        let (app, sim, auth) = (app.clone(), sim.clone(), auth.clone());
        tokio::spawn(async move {
            let headers = [
                ("content-type", "application/json"),
                ("idempotency-key", key),
                ("authorization", auth.as_str()),
            ];
            call_with(&app, Method::POST, "/v1/simulations", &headers, sim).await
        })
    };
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
    post_json(&app, &format!("/v1/calibrations/{busy}/cancel"), json!({})).await;
    wait_for(
        &app,
        &format!("/v1/calibrations/{busy}"),
        state_is("cancelled"),
    )
    .await;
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
