//! The dashboard tests' browser: a chromedriver on a free port, a headless Chromium session,
//! and the page reads and actions they share.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use axum::http::Method;
use fantoccini::{Client, ClientBuilder, Locator};
use fracfit_server::{Service, router};
use serde_json::{Value, json};

pub fn artifacts() -> PathBuf {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../target/dashboard"
    ));
    std::fs::create_dir_all(&dir).expect("artifact dir");
    dir
}

pub struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A chromedriver on a free local port, and the port. A port found free by binding and
/// dropping a listener may be taken before chromedriver binds it (four tests raced so): a
/// chromedriver that exits at start, or another process answering on the port, is retried on
/// another port.
pub fn chromedriver() -> (Driver, u16) {
    for _ in 0..10 {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("a free port");
        let mut child = Command::new("chromedriver")
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| {
                panic!(
                    "chromedriver: {e}; install Debian's chromium and chromium-driver, or run \
                     the README's test command, `cargo xtask test`, which installs them"
                )
            });
        let start = Instant::now();
        let up = loop {
            if child.try_wait().ok().flatten().is_some() {
                break false;
            }
            if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
                // Still ours a moment later: it did not exit for want of the port.
                std::thread::sleep(Duration::from_millis(100));
                break child.try_wait().ok().flatten().is_none();
            }
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "chromedriver did not start"
            );
            std::thread::sleep(Duration::from_millis(100));
        };
        if up {
            return (Driver(child), port);
        }
        let _ = child.kill();
        let _ = child.wait();
    }
    panic!("chromedriver found no free port in 10 tries");
}

/// ChromeDriver's browser log (`POST /session/{id}/se/log`), which fantoccini does not wrap.
#[derive(Debug)]
pub struct BrowserLog;

impl fantoccini::wd::WebDriverCompatibleCommand for BrowserLog {
    fn endpoint(
        &self,
        base: &url::Url,
        session: Option<&str>,
    ) -> Result<url::Url, url::ParseError> {
        base.join(&format!("session/{}/se/log", session.unwrap_or_default()))
    }

    fn method_and_body(&self, _: &url::Url) -> (Method, Option<String>) {
        (Method::POST, Some(json!({"type": "browser"}).to_string()))
    }
}

pub async fn severe_console_entries(c: &Client) -> Vec<Value> {
    let log = c.issue_cmd(BrowserLog).await.expect("browser log");
    log.as_array()
        .map(|entries| {
            entries
                .iter()
                .filter(|e| e["level"] == "SEVERE")
                .cloned()
                .collect()
        })
        .unwrap_or_default()
}

/// The text of the element `css` selects, or "" when there is none.
pub async fn text_of(c: &Client, css: &str) -> String {
    // The job page re-renders its tables every second: an element found just before that is
    // stale when its text is read, so it is found again (the CI of cffbe87 read "" so).
    for _ in 0..20 {
        let Ok(e) = c.find(Locator::Css(css)).await else {
            return String::new();
        };
        match e.text().await {
            Ok(t) => return t,
            Err(_) => tokio::time::sleep(Duration::from_millis(25)).await,
        }
    }
    panic!("{css}: its text could not be read in 20 tries");
}

/// Waits until the element's text satisfies `ok` (or 120 s).
pub async fn wait_text(c: &Client, css: &str, ok: impl Fn(&str) -> bool) -> String {
    let start = Instant::now();
    loop {
        let t = text_of(c, css).await;
        if ok(&t) {
            return t;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{css} never matched; last '{t}'"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// Clicks the element with this id.
pub async fn click(c: &Client, id: &str) {
    c.find(Locator::Id(id))
        .await
        .unwrap_or_else(|e| panic!("#{id}: {e}"))
        .click()
        .await
        .unwrap_or_else(|e| panic!("click #{id}: {e}"));
}

/// Opens a page of the dashboard (a hash route).
pub async fn open(c: &Client, url: &str) {
    c.goto(url).await.unwrap_or_else(|e| panic!("{url}: {e}"));
}

pub async fn screenshot(c: &Client, name: &str) {
    let png = c.screenshot().await.expect("screenshot");
    std::fs::write(artifacts().join(name), png).expect("write screenshot");
}

/// The plotted series' names, read in one script: the page redraws every second, and
/// elements read one by one can go stale between reads (a replicate job's plot once read
/// two of its three measured curves).
pub async fn series_names(c: &Client) -> Vec<String> {
    strings(
        c,
        "return [...document.querySelectorAll('#curve-plot polyline.series')]\
         .map(p => p.getAttribute('data-name'));",
    )
    .await
}

/// The strings a page script returns (an array; a non-string entry reads as "").
pub async fn strings(c: &Client, script: &str) -> Vec<String> {
    let values = c.execute(script, vec![]).await.expect(script);
    values
        .as_array()
        .expect("an array")
        .iter()
        .map(|v| v.as_str().unwrap_or_default().to_string())
        .collect()
}

/// A headless Chromium session through a chromedriver on `port`.
/// From the page: keeps `token` in its storage, uploads the bundled curve and submits a
/// DC(T) calibration at `radius_mm`, all through the API; the job id.
pub async fn submit_in_page(c: &Client, token: &str, radius_mm: &str) -> i64 {
    let curve = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/dct_synthetic_lab.tsv"
    ))
    .expect("example curve");
    let submit = r#"
        const [curve, token, radius] = arguments;
        localStorage.setItem("fracfit-token", token);
        const auth = {"authorization": "Bearer " + token};
        return fetch("/v1/experiments?name=lab", {method: "POST",
                headers: Object.assign({"content-type": "text/csv"}, auth), body: curve})
            .then(r => r.json())
            .then(e => fetch("/v1/calibrations", {method: "POST",
                headers: Object.assign({"content-type": "application/json"}, auth),
                body: JSON.stringify({experiment_id: e.id, scene: "dct_homogeneous",
                                      set: ["packing.radius_mm=" + radius]})}))
            .then(r => r.json()).then(j => j.id);
    "#;
    c.execute(submit, vec![json!(curve), json!(token), json!(radius_mm)])
        .await
        .expect("submit")
        .as_i64()
        .expect("a job id")
}

pub async fn browser(port: u16) -> Client {
    let mut caps = serde_json::Map::new();
    caps.insert(
        "goog:chromeOptions".into(),
        json!({
            "binary": "/usr/bin/chromium",
            "args": ["--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1300,1100"],
        }),
    );
    caps.insert("goog:loggingPrefs".into(), json!({"browser": "ALL"}));
    ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new())
        .capabilities(caps)
        .connect(&format!("http://127.0.0.1:{port}"))
        .await
        .expect("a WebDriver session")
}

/// Gives the service an API token and serves it on a bound local port; returns its base URL.
pub async fn listen(service: &Service, token: &str) -> String {
    service
        .state
        .store
        .add_token("browser", token)
        .await
        .expect("token");
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
        .await
        .expect("bind");
    let base = format!("http://{}", listener.local_addr().expect("addr"));
    let app = router(service.state.clone());
    tokio::spawn(async move { axum::serve(listener, app).await });
    base
}
