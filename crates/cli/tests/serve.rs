//! `fracfit serve` as a real process over a real socket: a job in flight survives `kill -9`
//! and a restart; SIGTERM puts a running job back in the queue.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn temp_db(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fracfit-serve-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join("fracfit.db")
}

struct Server {
    child: Child,
}

fn start(db: &Path, port: u16) -> Server {
    let child = Command::new(env!("CARGO_BIN_EXE_fracfit"))
        .args(["serve", "--workers", "1", "--listen"])
        .arg(format!("127.0.0.1:{port}"))
        .arg("--database")
        .arg(db)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start fracfit serve");
    let server = Server { child };
    let start = Instant::now();
    while http(port, "GET", "/healthz", "", "").is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "the server did not come up"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    server
}

/// A minimal HTTP/1.1 client: status and JSON body.
fn http(
    port: u16,
    method: &str,
    path: &str,
    content_type: &str,
    body: &str,
) -> std::io::Result<(u16, Value)> {
    let mut s = TcpStream::connect(("127.0.0.1", port))?;
    s.set_read_timeout(Some(Duration::from_secs(30)))?;
    write!(
        s,
        "{method} {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\nContent-Type: {content_type}\r\nContent-Length: {}\r\n\r\n{body}",
        body.len()
    )?;
    let mut text = String::new();
    s.read_to_string(&mut text)?;
    let status = text
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let body = text.split("\r\n\r\n").nth(1).unwrap_or("");
    Ok((status, serde_json::from_str(body).unwrap_or(Value::Null)))
}

fn job(port: u16, id: i64) -> Value {
    http(port, "GET", &format!("/v1/calibrations/{id}"), "", "")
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

/// Uploads the bundled synthetic curve and submits a calibration of a few seconds.
fn submit(port: u16) -> i64 {
    let csv = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/dct_synthetic_lab.tsv"
    ))
    .expect("example curve");
    let (status, e) = http(port, "POST", "/v1/experiments", "text/csv", &csv).expect("upload");
    assert!(status == 201 || status == 200, "{status} {e}");
    let body = serde_json::json!({
        "experiment_id": e["id"], "scene": "dct_homogeneous", "set": ["packing.radius_mm=1.0"],
        "solver": "nelder-mead", "max_evals": 60,
    });
    let (status, j) = http(
        port,
        "POST",
        "/v1/calibrations",
        "application/json",
        &body.to_string(),
    )
    .expect("submit");
    assert_eq!(status, 202, "{j}");
    j["id"].as_i64().expect("job id")
}

fn evaluations(j: &Value) -> u64 {
    j["progress"]["evaluations"].as_u64().unwrap_or(0)
}

#[test]
fn a_job_killed_mid_run_survives_and_finishes_after_a_restart() {
    let db = temp_db("kill");
    let port = free_port();
    let mut server = start(&db, port);
    let id = submit(port);
    wait(port, id, "a few forward runs", |j| {
        j["state"] == "running" && evaluations(j) >= 4
    });
    server.child.kill().expect("kill -9");
    let _ = server.child.wait();
    let port = free_port();
    let mut server = start(&db, port);
    let done = wait(port, id, "the job to end", |j| {
        ["succeeded", "failed", "cancelled"].contains(&j["state"].as_str().unwrap_or(""))
    });
    assert_eq!(done["state"], "succeeded", "{done}");
    assert_eq!(done["attempts"], 1, "{done}");
    assert!(done["result"]["parameters"]["strength_mpa"]["value"].is_number());
    let _ = server.child.kill();
    let _ = server.child.wait();
}

#[test]
fn sigterm_puts_a_running_job_back_in_the_queue() {
    let db = temp_db("term");
    let port = free_port();
    let mut server = start(&db, port);
    let id = submit(port);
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
