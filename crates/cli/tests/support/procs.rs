//! Real `fracfit` processes on one store for the scale-out test and the queue bench: API
//! processes (`serve --workers 0`), worker processes (`worker`), each logging to its own file,
//! killed when dropped; plain HTTP with `ureq`.
#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// A running `fracfit` process.
pub struct Proc {
    pub child: Child,
    /// Its stderr (the tracing log).
    pub log: PathBuf,
    /// Its HTTP port (API or health).
    pub port: u16,
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Proc {
    /// `kill -9`.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }
}

pub fn free_port() -> u16 {
    fracfit_pgtest::free_port().expect("a free port")
}

fn log_path(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("fracfit-procs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("log dir");
    dir.join(format!("{tag}.log"))
}

fn spawn(tag: &str, args: &[String], port: u16) -> Proc {
    let log = log_path(tag);
    let file = std::fs::File::create(&log).expect("log file");
    let child = Command::new(env!("CARGO_BIN_EXE_fracfit"))
        .args(args)
        .env("NO_COLOR", "1")
        .env("RUST_LOG", "info,tower_http=warn,sqlx=warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(file)
        .spawn()
        .expect("start fracfit");
    let p = Proc { child, log, port };
    wait_healthy(&p);
    p
}

/// Waits until the process answers `/healthz`.
fn wait_healthy(p: &Proc) {
    let start = Instant::now();
    while get(p.port, "/healthz").is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "{} did not come up: {}",
            p.log.display(),
            p.log_text()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// An API process with no workers.
pub fn api(url: &str, tag: &str) -> Proc {
    let port = free_port();
    let args = [
        "serve",
        "--workers",
        "0",
        "--max-queued",
        "100000",
        "--database",
        url,
        "--addr",
        &format!("127.0.0.1:{port}"),
    ];
    spawn(tag, &args.map(String::from), port)
}

/// A worker process with `threads` workers and a `lease_s` lease, health on its own port.
pub fn worker(url: &str, tag: &str, threads: usize, lease_s: f64) -> Proc {
    let port = free_port();
    let args = [
        "worker".to_string(),
        "--workers".into(),
        threads.to_string(),
        "--lease-s".into(),
        lease_s.to_string(),
        "--database".into(),
        url.into(),
        "--health".into(),
        format!("127.0.0.1:{port}"),
    ];
    spawn(tag, &args, port)
}

/// `fracfit token create` on the store; the token.
pub fn token(url: &str) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_fracfit"))
        .args(["token", "create", "--name", "tests", "--database", url])
        .output()
        .expect("run fracfit");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(60)))
        .build()
        .into()
}

/// `GET path`: status and JSON (null when not JSON); an error only for a failed connection.
pub fn get(port: u16, path: &str) -> Result<(u16, Value), ureq::Error> {
    let mut r = agent()
        .get(&format!("http://127.0.0.1:{port}{path}"))
        .call()?;
    let status = r.status().as_u16();
    let text = r.body_mut().read_to_string()?;
    Ok((status, serde_json::from_str(&text).unwrap_or(Value::Null)))
}

/// `POST path` with a JSON body, a token and optionally an idempotency key.
pub fn post(
    port: u16,
    path: &str,
    token: &str,
    key: Option<&str>,
    body: &Value,
) -> Result<(u16, Value), ureq::Error> {
    let mut req = agent()
        .post(&format!("http://127.0.0.1:{port}{path}"))
        .header("Authorization", &format!("Bearer {token}"))
        .header("Content-Type", "application/json");
    if let Some(k) = key {
        req = req.header("Idempotency-Key", k);
    }
    let mut r = req.send(body.to_string())?;
    let status = r.status().as_u16();
    let text = r.body_mut().read_to_string()?;
    Ok((status, serde_json::from_str(&text).unwrap_or(Value::Null)))
}

/// A simulation of some tens of milliseconds, made distinct by `k` (its stop force).
pub fn short_simulation(k: usize) -> Value {
    serde_json::json!({"scene": "seb_gregoire2013",
        "set": ["packing.radius_mm=1.0", format!("loading.stop_force_n={}", 20.0 + 0.01 * k as f64)]})
}

/// Submits `short_simulation(k)` with key `key`, trying each port in turn when one refuses
/// the connection (its process died): the key makes the retry safe. The job id.
pub fn submit_anywhere(ports: &[u16], first: usize, token: &str, key: &str, k: usize) -> i64 {
    let body = short_simulation(k);
    let start = Instant::now();
    let mut at = first;
    loop {
        let port = ports[at % ports.len()];
        match post(port, "/v1/simulations", token, Some(key), &body) {
            Ok((202 | 200, j)) => return j["id"].as_i64().expect("job id"),
            Ok((status, j)) => panic!("submission {key}: {status} {j}"),
            Err(_) => at += 1,
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no API took {key}"
        );
    }
}

/// A current-thread runtime for reading the store straight.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

/// Job ids the log says this process started, with the attempt, in order.
pub fn started(log: &str) -> Vec<(i64, i64)> {
    log.lines()
        .filter(|l| l.contains(" started"))
        .filter_map(|l| {
            let rest = &l[l.find("job{id=")? + 7..];
            let id: i64 = rest[..rest.find(' ')?].parse().ok()?;
            let rest = &rest[rest.find("attempt=")? + 8..];
            let end = rest.find(|c: char| !c.is_ascii_digit())?;
            Some((id, rest[..end].parse().ok()?))
        })
        .collect()
}

/// Uploads the bundled synthetic DC(T) curve; the experiment id.
pub fn upload_synthetic(port: u16, token: &str) -> i64 {
    let csv = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/dct_synthetic_lab.tsv"
    ))
    .expect("example curve");
    let mut r = agent()
        .post(&format!("http://127.0.0.1:{port}/v1/experiments"))
        .header("Authorization", &format!("Bearer {token}"))
        .header("Content-Type", "text/csv")
        .send(csv)
        .expect("upload");
    let status = r.status().as_u16();
    let j: Value =
        serde_json::from_str(&r.body_mut().read_to_string().expect("body")).expect("JSON");
    assert!(status == 201 || status == 200, "{status} {j}");
    j["id"].as_i64().expect("experiment id")
}

/// A calibration of several seconds (Nelder–Mead, 60 forward runs at R = 1.0 mm).
pub fn long_calibration(experiment_id: i64) -> Value {
    serde_json::json!({
        "scene": "dct_homogeneous", "set": ["packing.radius_mm=1.0"],
        "optimizer": "nelder_mead", "max_evals": 60, "experiment_id": experiment_id,
    })
}
