//! `fracfit serve` as a real process over a real socket: an end-to-end calibration followed
//! over SSE matches `fracfit calibrate`; jobs in flight survive `kill -9` and a restart, with
//! the history intact; SIGTERM puts a running job back in the queue.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn temp_db(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fracfit-serve-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join("fracfit.db")
}

struct Server {
    child: Child,
}

/// Runs the binary to the end; panics with its stderr if it fails.
fn fracfit(args: &[&std::ffi::OsStr]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_fracfit"))
        .args(args)
        .output()
        .expect("run fracfit");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Creates an API token with `fracfit token create` and returns it.
fn token(db: &Path) -> String {
    let out = fracfit(&[
        "token".as_ref(),
        "create".as_ref(),
        "--name".as_ref(),
        "tests".as_ref(),
        "--db".as_ref(),
        db.as_os_str(),
    ]);
    let t = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert_eq!(t.len(), 48, "token '{t}'");
    t
}

/// `fracfit serve` on `db` at `port`, once it answers `/healthz`; none when the process
/// exits first (its port was taken).
fn try_start(db: &Path, port: u16) -> Option<Server> {
    let child = Command::new(env!("CARGO_BIN_EXE_fracfit"))
        .args(["serve", "--workers", "1", "--lease-s", "3", "--addr"])
        .arg(format!("127.0.0.1:{port}"))
        .arg("--db")
        .arg(db)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start fracfit serve");
    let mut server = Server { child };
    let start = Instant::now();
    loop {
        if server.child.try_wait().ok().flatten().is_some() {
            return None;
        }
        // Ours only when it answers as fracfit does, and is still running.
        if let Ok((200, v)) = http(port, "GET", "/healthz", "", "", "")
            && v["status"] == "ok"
            && server.child.try_wait().ok().flatten().is_none()
        {
            return Some(server);
        }
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the server did not come up"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// `fracfit serve` on `db` at a free port, and the port. A port found free by binding and
/// dropping a listener may be taken before the server binds it: it is retried on another.
fn start_free(db: &Path) -> (Server, u16) {
    for _ in 0..10 {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("a free port");
        if let Some(server) = try_start(db, port) {
            return (server, port);
        }
    }
    panic!("fracfit serve found no free port in 10 tries");
}

/// One request with `ureq`: status and JSON body (null when the body is not JSON). A 4xx or
/// 5xx is a status to check, not an error; an error is only a failed connection.
fn http(
    port: u16,
    method: &str,
    path: &str,
    token: &str,
    content_type: &str,
    body: &str,
) -> Result<(u16, Value), ureq::Error> {
    let (status, _, text) = http_text(port, method, path, token, content_type, body)?;
    Ok((status, serde_json::from_str(&text).unwrap_or(Value::Null)))
}

/// Status, content type and the whole body as text (for the event stream, read until the
/// server closes it).
fn http_text(
    port: u16,
    method: &str,
    path: &str,
    token: &str,
    content_type: &str,
    body: &str,
) -> Result<(u16, String, String), ureq::Error> {
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(120)))
        .build()
        .into();
    let url = format!("http://127.0.0.1:{port}{path}");
    let auth = format!("Bearer {token}");
    let mut response = match method {
        "GET" => agent.get(&url).header("Authorization", &auth).call()?,
        "DELETE" => agent.delete(&url).header("Authorization", &auth).call()?,
        _ => agent
            .post(&url)
            .header("Authorization", &auth)
            .header("Content-Type", content_type)
            .send(body)?,
    };
    let status = response.status().as_u16();
    let kind = response
        .headers()
        .get("content-type")
        .and_then(|v| v.to_str().ok())
        .unwrap_or("")
        .to_string();
    let text = response.body_mut().read_to_string()?;
    Ok((status, kind, text))
}

fn job(port: u16, id: i64) -> Value {
    http(port, "GET", &format!("/v1/calibrations/{id}"), "", "", "")
        .expect("GET job")
        .1
}

fn wait(port: u16, id: i64, what: &str, done: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        let j = job(port, id);
        if done(&j) {
            return j;
        }
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "waiting for {what}: {j}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn synthetic_csv() -> String {
    std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/dct_synthetic_lab.tsv"
    ))
    .expect("example curve")
}

/// Uploads the bundled synthetic curve and submits a calibration; returns the job id.
fn submit(port: u16, token: &str, request: &Value) -> i64 {
    let (status, e) = http(
        port,
        "POST",
        "/v1/experiments",
        token,
        "text/csv",
        &synthetic_csv(),
    )
    .expect("upload");
    assert!(status == 201 || status == 200, "{status} {e}");
    let mut body = request.clone();
    body["experiment_id"] = e["id"].clone();
    let (status, j) = http(
        port,
        "POST",
        "/v1/calibrations",
        token,
        "application/json",
        &body.to_string(),
    )
    .expect("submit");
    assert_eq!(status, 202, "{j}");
    j["id"].as_i64().expect("job id")
}

/// A calibration of a few seconds (Nelder–Mead at R = 1.0 mm).
fn long_request() -> Value {
    serde_json::json!({
        "scene": "dct_homogeneous", "set": ["packing.radius_mm=1.0"],
        "optimizer": "nelder_mead", "max_evals": 60,
    })
}

fn history(port: u16) -> Vec<i64> {
    let (_, page) = http(port, "GET", "/v1/jobs?page_size=200", "", "", "").expect("history");
    page["items"]
        .as_array()
        .map(|a| a.iter().filter_map(|j| j["id"].as_i64()).collect())
        .unwrap_or_default()
}

fn ended(j: &Value) -> bool {
    ["succeeded", "failed", "cancelled"].contains(&j["state"].as_str().unwrap_or(""))
}

fn evaluations(j: &Value) -> u64 {
    j["progress"]["evaluations"].as_u64().unwrap_or(0)
}

#[test]
fn an_end_to_end_calibration_over_sse_matches_fracfit_calibrate() {
    let db = temp_db("e2e");
    let token = token(&db);
    let (mut server, port) = start_free(&db);
    let request = serde_json::json!({"scene": "dct_homogeneous", "set": ["packing.radius_mm=1.5"]});
    let id = submit(port, &token, &request);
    // Follow the event stream until the server closes it after the final event.
    let (status, kind, stream) = http_text(
        port,
        "GET",
        &format!("/v1/calibrations/{id}/events"),
        &token,
        "",
        "",
    )
    .expect("SSE");
    assert_eq!(status, 200, "{stream}");
    assert!(kind.starts_with("text/event-stream"), "{kind}");
    let progress = stream.matches("event: progress").count();
    assert!(progress >= 2, "{stream}");
    let end = stream.split("event: end").nth(1).expect("an end event");
    assert!(end.contains("\"succeeded\""), "{end}");
    let served = job(port, id)["result"].clone();
    let _ = server.child.kill();
    let _ = server.child.wait();
    // The same calibration through the CLI.
    let examples = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples");
    let (scene, data) = (
        format!("{examples}/dct_homogeneous.json"),
        format!("{examples}/dct_synthetic_lab.tsv"),
    );
    let out = fracfit(&[
        "calibrate".as_ref(),
        "--json".as_ref(),
        "--quiet".as_ref(),
        "--set".as_ref(),
        "packing.radius_mm=1.5".as_ref(),
        "--scene".as_ref(),
        scene.as_ref(),
        "--data".as_ref(),
        data.as_ref(),
    ]);
    let cli: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    for key in ["strength_mpa", "fracture_energy_j_m2"] {
        let (a, b) = (&served["parameters"][key], &cli["parameters"][key]);
        assert_eq!(a["value"], b["value"], "{key}: service {a} against CLI {b}");
        assert_eq!(a["std_error"], b["std_error"], "{key}");
    }
    assert_eq!(served["evaluations"], cli["evaluations"]);
    assert_eq!(served["curve_fit"], cli["curve_fit"]);
}

#[test]
fn jobs_killed_mid_run_survive_a_restart_and_the_history_stays() {
    let db = temp_db("kill");
    let token = token(&db);
    let (mut server, port) = start_free(&db);
    let ids: Vec<i64> = (0..3)
        .map(|_| submit(port, &token, &long_request()))
        .collect();
    wait(port, ids[0], "a few forward runs", |j| {
        j["state"] == "running" && evaluations(j) >= 4
    });
    let before = history(port);
    server.child.kill().expect("kill -9");
    let _ = server.child.wait();
    let (mut server, port) = start_free(&db);
    assert_eq!(history(port), before, "the history survives the restart");
    for &id in &ids {
        let done = wait(port, id, "the job to end", ended);
        assert_eq!(done["state"], "succeeded", "{done}");
        assert!(done["result"]["parameters"]["strength_mpa"]["value"].is_number());
    }
    assert_eq!(
        job(port, ids[0])["attempts"],
        1,
        "the interrupted job counts one attempt"
    );
    assert_eq!(job(port, ids[1])["attempts"], 0);
    let _ = server.child.kill();
    let _ = server.child.wait();
    // Each job ran to success exactly once: claimed twice for the interrupted one, once else.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let claims: Vec<i64> = rt.block_on(async {
        let store = fracfit_store::Store::open(&db).await.expect("store");
        let mut out = Vec::new();
        for &id in &ids {
            out.push(store.job(id).await.expect("job").expect("exists").claims);
        }
        out
    });
    assert_eq!(claims, [2, 1, 1]);
}

#[test]
fn sigterm_puts_a_running_job_back_in_the_queue() {
    let db = temp_db("term");
    let token = token(&db);
    let (mut server, port) = start_free(&db);
    let id = submit(port, &token, &long_request());
    wait(port, id, "a few forward runs", |j| {
        j["state"] == "running" && evaluations(j) >= 2
    });
    let pid = server.child.id().to_string();
    let status = Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .expect("kill -TERM");
    assert!(status.success());
    let exit = server.child.wait().expect("server exits");
    assert!(exit.success(), "graceful exit, got {exit}");
    // Read the queue straight from the database file.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let j = rt
        .block_on(async {
            let store = fracfit_store::Store::open(&db).await?;
            store.job(id).await
        })
        .expect("store")
        .expect("the job");
    assert_eq!(j.state, fracfit_store::JobState::Queued, "{j:?}");
    assert_eq!(j.attempts, 0, "a graceful stop is not a failed attempt");
}

/// The Docker `HEALTHCHECK` opened `/dev/tcp` under `/bin/sh` (dash has no such thing), so
/// the container always reported unhealthy. `fracfit healthcheck` asks `/healthz` instead.
#[test]
fn regression_the_docker_healthcheck_needed_bash_and_always_failed() {
    let dockerfile = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docker/Dockerfile"
    ))
    .expect("Dockerfile");
    let check = dockerfile
        .lines()
        .find(|l| l.starts_with("HEALTHCHECK"))
        .expect("a HEALTHCHECK");
    assert!(check.contains("\"fracfit\", \"healthcheck\""), "{check}");
    assert!(!check.contains("/dev/tcp"), "{check}");
    let db = temp_db("health");
    let (mut server, port) = start_free(&db);
    let url = format!("http://127.0.0.1:{port}/healthz");
    let ok = Command::new(env!("CARGO_BIN_EXE_fracfit"))
        .args(["healthcheck", "--url", &url])
        .output()
        .expect("run fracfit");
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(String::from_utf8_lossy(&ok.stdout).contains("\"ok\""));
    let _ = server.child.kill();
    let _ = server.child.wait();
    let down = Command::new(env!("CARGO_BIN_EXE_fracfit"))
        .args(["healthcheck", "--url", &url, "--timeout-s", "2"])
        .output()
        .expect("run fracfit");
    assert!(!down.status.success());
    let why = String::from_utf8_lossy(&down.stderr);
    assert!(why.contains("does not answer"), "{why}");
}
