//! The service as a whole: restarts, claims, the OpenAPI route, tokens and private reads, and
//! many clients at once.

mod common;

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use axum::http::{Method, StatusCode};
use fracfit_server::ROUTES;
use fracfit_server::api::Limits;
use serde_json::{Value, json};

use common::*;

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
            max_queued: None,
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
    // What a killed server leaves behind: claimed, running, no worker, its lease (1 ms)
    // run out.
    let claimed = store
        .claim("killed", 1)
        .await
        .expect("claim")
        .expect("a job");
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
    let history = done["attempt_history"].as_array().expect("attempt history");
    let outcomes: Vec<&str> = history
        .iter()
        .filter_map(|a| a["outcome"].as_str())
        .collect();
    assert_eq!(outcomes, ["lease expired", "succeeded"], "{done}");
    assert_eq!(history[0]["worker"], "killed");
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
        while let Some(j) = s.claim("w", 60_000).await.expect("claim") {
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
                        "set": ["packing.radius_mm=1.0", format!("loading.stop_force_n={}", 20.0 + (10 * c + k) as f64)]});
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
