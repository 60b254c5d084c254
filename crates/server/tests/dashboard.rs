//! The dashboard in a real headless Chromium (Debian's `chromium` and `chromium-driver`, which
//! `.ci/run` installs), against the real server on a bound port and a temporary database:
//! upload through the page (a bad file first, whose field error must show next to the form),
//! calibrate, watch it succeed, check the fitted parameters and the two overlaid curves, cancel
//! a queued job from its page, and no console errors throughout. Screenshots go to
//! `target/dashboard/`.

use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use axum::http::Method;
use fantoccini::{Client, ClientBuilder, Locator};
use fracfit_server::{Service, router};
use serde_json::{Value, json};

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn artifacts() -> PathBuf {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../target/dashboard"
    ));
    std::fs::create_dir_all(&dir).expect("artifact dir");
    dir
}

struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn chromedriver(port: u16) -> Driver {
    let child = Command::new("chromedriver")
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| {
            panic!(
                "chromedriver: {e}; install Debian's chromium and chromium-driver, or run the \
                 README's test command, `cargo xtask test`, which installs them"
            )
        });
    let start = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "chromedriver did not start"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    Driver(child)
}

/// ChromeDriver's browser log (`POST /session/{id}/se/log`), which fantoccini does not wrap.
#[derive(Debug)]
struct BrowserLog;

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

async fn severe_console_entries(c: &Client) -> Vec<Value> {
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
async fn text_of(c: &Client, css: &str) -> String {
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
async fn wait_text(c: &Client, css: &str, ok: impl Fn(&str) -> bool) -> String {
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
async fn click(c: &Client, id: &str) {
    c.find(Locator::Id(id))
        .await
        .unwrap_or_else(|e| panic!("#{id}: {e}"))
        .click()
        .await
        .unwrap_or_else(|e| panic!("click #{id}: {e}"));
}

/// Opens a page of the dashboard (a hash route).
async fn open(c: &Client, url: &str) {
    c.goto(url).await.unwrap_or_else(|e| panic!("{url}: {e}"));
}

async fn screenshot(c: &Client, name: &str) {
    let png = c.screenshot().await.expect("screenshot");
    std::fs::write(artifacts().join(name), png).expect("write screenshot");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_uploads_calibrates_plots_and_cancels_in_a_real_browser() {
    // The server, one worker, on a bound port.
    let dir = std::env::temp_dir().join(format!("fracfit-dashboard-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let service = Service::start(&dir.join("fracfit.db"), 1)
        .await
        .expect("service");
    let base = listen(&service, "dashboard-token").await;

    let port = free_port();
    let _driver = chromedriver(port);
    let c = browser(port).await;

    // A bad file: the server's field error shows next to the form.
    let bad = dir.join("bad.csv");
    let mut text = String::from("CMOD (mm),Force (kN)\n");
    for i in 0..30 {
        text.push_str(&format!(
            "{},{}\n",
            i as f64 * 0.01,
            if i == 7 {
                "NaN".into()
            } else {
                format!("{}", i as f64 * 0.1)
            }
        ));
    }
    std::fs::write(&bad, text).expect("bad file");
    open(&c, &format!("{base}/#/upload")).await;
    let token = c
        .wait()
        .for_element(Locator::Id("token"))
        .await
        .expect("token field");
    let tab = char::from(fantoccini::key::Key::Tab);
    token
        .send_keys(&format!("dashboard-token{tab}"))
        .await
        .expect("type the token");
    let file = c
        .wait()
        .for_element(Locator::Id("file"))
        .await
        .expect("file input");
    file.send_keys(&bad.display().to_string())
        .await
        .expect("choose file");
    click(&c, "upload-button").await;
    let err = wait_text(&c, "#upload-errors li", |t| !t.is_empty()).await;
    assert!(
        err.contains("Force (kN)") && err.contains("line 9"),
        "field error shown: {err}"
    );

    // The real curve, then a calibration from the page.
    let good = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/dct_synthetic_lab.tsv"
    ));
    let file = c.find(Locator::Id("file")).await.expect("file input");
    file.clear().await.ok();
    file.send_keys(&good.canonicalize().expect("path").display().to_string())
        .await
        .expect("choose file");
    click(&c, "upload-button").await;
    let stored = wait_text(&c, "#experiment-stored", |t| t.contains("stored")).await;
    assert!(
        stored.contains("498 points") && stored.contains("kN"),
        "{stored}"
    );
    c.find(Locator::Id("overrides"))
        .await
        .expect("overrides")
        .send_keys("packing.radius_mm=1.5")
        .await
        .expect("type");
    click(&c, "calibrate-button").await;
    wait_text(&c, "#job-state", |t| t == "succeeded").await;
    wait_text(&c, "#params tr[data-param=strength_mpa]", |t| {
        t.contains('±') && t.contains("MPa")
    })
    .await;
    let gf = text_of(&c, "#params tr[data-param=fracture_energy_j_m2]").await;
    assert!(gf.contains("J/m²") && gf.contains('±'), "{gf}");
    // The profile-likelihood interval beside the sandwich error.
    let interval = text_of(&c, "#params tr[data-param=strength_mpa] td:nth-child(4)").await;
    assert!(
        interval.contains('–') && interval.chars().any(|c| c.is_ascii_digit()),
        "{interval}"
    );
    let names = series_names(&c).await;
    assert_eq!(
        names,
        ["measured", "fitted"],
        "measured and fitted curves overlaid"
    );
    // The page's default fit is auto: the candidate laws' table and the standard's figures.
    let selection = text_of(&c, "#selection").await;
    assert!(
        ["linear", "bilinear", "exponential", "(chosen)", "BIC"]
            .iter()
            .all(|w| selection.contains(w)),
        "{selection}"
    );
    let standard = text_of(&c, "#standard").await;
    assert!(
        standard.contains("measured") && standard.contains("fitted") && standard.contains("J/m²"),
        "{standard}"
    );
    let scene = text_of(&c, "#scene").await;
    assert!(
        scene.contains("particles") && scene.contains("quasi-static reduced"),
        "{scene}"
    );
    screenshot(&c, "job-succeeded.png").await;

    // Replicates: two scaled copies of the stored curve, one job over all three; its page
    // overlays every measured curve with its own fit and the joint fit.
    let replicates = r#"
        const auth = {"authorization": "Bearer " + localStorage.getItem("fracfit-token")};
        const json = (url, body) => fetch(url, {method: "POST",
            headers: Object.assign({"content-type": "application/json"}, auth),
            body: JSON.stringify(body)}).then(r => r.json());
        return fetch("/v1/experiments/1", {headers: auth}).then(r => r.json()).then(e =>
            Promise.all([0.92, 1.08].map(k => json("/v1/experiments?name=scaled",
                {cmod_mm: e.curve.cmod_mm, force_n: e.curve.force_n.map(f => k * f)})))
        ).then(es => json("/v1/calibrations", {experiment_ids: [1, es[0].id, es[1].id],
            scene: "dct_homogeneous", set: ["packing.radius_mm=1.5"],
            fit: ["strength", "fracture_energy"]})).then(j => j.id);
    "#;
    let job = c
        .execute(replicates, vec![])
        .await
        .expect("submit replicates");
    let job = job.as_i64().expect("job id");
    open(&c, &format!("{base}/#/jobs/calibration/{job}")).await;
    wait_text(&c, "#job-state", |t| t == "succeeded").await;
    wait_text(&c, "#replicates tr[data-replicate='2']", |t| {
        t.contains("experiment")
    })
    .await;
    let names = series_names(&c).await;
    assert_eq!(
        names.len(),
        7,
        "three measured, three own fits, the joint fit: {names:?}"
    );
    assert_eq!(
        names.iter().filter(|n| n.starts_with("measured")).count(),
        3
    );
    assert_eq!(names.iter().filter(|n| n.starts_with("own fit")).count(), 3);
    assert_eq!(names.last().map(String::as_str), Some("joint fit"));
    let table = text_of(&c, "#replicates").await;
    assert!(
        table.contains("spread of") && table.contains("CV"),
        "{table}"
    );
    // The cost plot follows the joint fit alone: its best cost never rises.
    let costs = c
        .execute("return window.costs.map(p => p[1]);", vec![])
        .await
        .expect("costs");
    let costs: Vec<f64> = costs
        .as_array()
        .expect("an array")
        .iter()
        .filter_map(Value::as_f64)
        .collect();
    assert!(
        costs.len() >= 2 && costs.windows(2).all(|w| w[1] <= w[0]),
        "{costs:?}"
    );
    // Its log axis over a narrow range once read "1.2e+0" at every tick: each tick differs.
    let ticks = strings(
        &c,
        "return [...document.querySelectorAll('#cost-plot .y-tick')].map(t => t.textContent);",
    )
    .await;
    let distinct: std::collections::HashSet<&String> = ticks.iter().collect();
    assert!(
        ticks.len() == 6 && distinct.len() == 6,
        "regression: the cost plot's log ticks read alike: {ticks:?}"
    );
    screenshot(&c, "job-replicates.png").await;

    // Specimens of two scenes: the stored DC(T) curve and a beam's (a scaled copy stands in),
    // the strength each scene's own; the page draws each measured curve and each scene's
    // fit, and lists the scenes and both strengths.
    let specimens = r#"
        const auth = {"authorization": "Bearer " + localStorage.getItem("fracfit-token")};
        const json = (url, body) => fetch(url, {method: "POST",
            headers: Object.assign({"content-type": "application/json"}, auth),
            body: JSON.stringify(body)}).then(r => r.json());
        return fetch("/v1/experiments/1", {headers: auth}).then(r => r.json()).then(e =>
            json("/v1/experiments?name=beam", {cmod_mm: e.curve.cmod_mm,
                force_n: e.curve.force_n.map(f => 0.35 * f)})
        ).then(b => json("/v1/calibrations", {experiment_id: 1, scene: "dct_homogeneous",
            set: ["packing.radius_mm=1.5"], max_evals: 30, per_scene: ["strength"],
            other_specimens: [{scene: "seb_asphalt", set: ["packing.radius_mm=1.0"],
                experiment_ids: [b.id]}]})).then(j => j.id || JSON.stringify(j));
    "#;
    let job = c
        .execute(specimens, vec![])
        .await
        .expect("submit specimens");
    let job = job.as_i64().unwrap_or_else(|| panic!("job id: {job}"));
    open(&c, &format!("{base}/#/jobs/calibration/{job}")).await;
    wait_text(&c, "#job-state", |t| t == "succeeded").await;
    let row = wait_text(&c, "#specimens tr[data-specimen='1']", |t| {
        t.contains("seb_asphalt")
    })
    .await;
    assert!(row.chars().any(|c| c.is_ascii_digit()), "{row}");
    let names = series_names(&c).await;
    assert_eq!(names.len(), 4, "two measured curves, two fits: {names:?}");
    assert_eq!(&names[2..], ["fit: dct_homogeneous", "fit: seb_asphalt"]);
    // The strength is each scene's own: one row per scene, in MPa.
    let own = text_of(&c, "#params tr[data-param='strength_mpa@1']").await;
    assert!(
        own.contains("tensile strength (scene 2)") && own.contains("MPa"),
        "{own}"
    );
    screenshot(&c, "job-specimens.png").await;

    // Two long jobs through the API from the page; the second waits in the queue.
    let submit = r#"
        const body = JSON.stringify({experiment_id: 1, scene: "dct_homogeneous",
            set: ["packing.radius_mm=1.0"], optimizer: "nelder_mead", max_evals: 3000});
        const post = () => fetch("/v1/calibrations", {method: "POST",
            headers: {"content-type": "application/json",
                      "authorization": "Bearer " + localStorage.getItem("fracfit-token")},
            body}).then(r => r.json());
        return post().then(a => post().then(b => [a.id, b.id]));
    "#;
    let ids = c.execute(submit, vec![]).await.expect("submit jobs");
    let (long, queued) = (ids[0].as_i64().expect("id"), ids[1].as_i64().expect("id"));
    open(&c, &format!("{base}/#/jobs/calibration/{queued}")).await;
    wait_text(&c, "#job-state", |t| t == "queued").await;
    click(&c, "cancel").await;
    wait_text(&c, "#job-state", |t| t == "cancelled").await;
    open(&c, &format!("{base}/#/")).await;
    wait_text(&c, "#tab-cancelled", |t| t.contains("(1)")).await;
    let row = wait_text(&c, &format!("tr[data-job='{long}']"), |t| {
        t.contains("running")
    })
    .await;
    assert!(row.contains("calibration"), "{row}");
    screenshot(&c, "jobs.png").await;
    open(&c, &format!("{base}/#/jobs/calibration/{long}")).await;
    c.wait()
        .for_element(Locator::Id("cancel"))
        .await
        .expect("cancel");
    wait_text(&c, "#job-state", |t| t == "running").await;
    click(&c, "cancel").await;
    wait_text(&c, "#job-state", |t| t == "cancelled").await;

    // No JavaScript error or console error; the one failed request Chrome logs is the bad
    // upload's 422, which the page showed as a field error.
    let severe = severe_console_entries(&c).await;
    let (network, script): (Vec<&Value>, Vec<&Value>) =
        severe.iter().partition(|e| e["source"] == "network");
    assert!(script.is_empty(), "console errors: {script:?}");
    assert!(
        network.len() == 1
            && network[0]["message"]
                .as_str()
                .is_some_and(|m| m.contains("422")),
        "unexpected failed requests: {network:?}"
    );
    c.close().await.expect("close session");
    service.stop().await;
}

/// The plotted series' names, read in one script: the page redraws every second, and
/// elements read one by one can go stale between reads (a replicate job's plot once read
/// two of its three measured curves).
async fn series_names(c: &Client) -> Vec<String> {
    strings(
        c,
        "return [...document.querySelectorAll('#curve-plot polyline.series')]\
         .map(p => p.getAttribute('data-name'));",
    )
    .await
}

/// The strings a page script returns (an array; a non-string entry reads as "").
async fn strings(c: &Client, script: &str) -> Vec<String> {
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
async fn submit_in_page(c: &Client, token: &str, radius_mm: &str) -> i64 {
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

async fn browser(port: u16) -> Client {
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

/// Under `--private-reads` the job page's live progress used an EventSource, which cannot
/// send the token: the stream was refused and the cost plot stayed empty without a word.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regression_live_progress_failed_silently_under_private_reads() {
    let dir = std::env::temp_dir().join(format!("fracfit-private-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let limits = fracfit_server::api::Limits {
        public_reads: false,
        ..Default::default()
    };
    let service = Service::start_with(&dir.join("fracfit.db"), 1, limits)
        .await
        .expect("service");
    let base = listen(&service, "private-token").await;
    let port = free_port();
    let _driver = chromedriver(port);
    let c = browser(port).await;
    // The upload page reads nothing, so nothing is refused before the token is set.
    open(&c, &format!("{base}/#/upload")).await;
    // The token in the page's storage, an experiment and a calibration through the API.
    let id = submit_in_page(&c, "private-token", "1.5").await;
    open(&c, &format!("{base}/#/jobs/calibration/{id}")).await;
    wait_text(&c, "#job-state", |t| t == "succeeded").await;
    // The progress events reached the page: one point of the cost plot per iteration.
    let start = Instant::now();
    let costs = loop {
        let n = c
            .execute("return window.costs.length;", vec![])
            .await
            .expect("costs")
            .as_u64()
            .unwrap_or(0);
        if n >= 2 || start.elapsed() > Duration::from_secs(30) {
            break n;
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    assert!(costs >= 2, "{costs} progress events reached the page");
    assert_eq!(text_of(&c, "#job-error").await, "", "no error shown");
    let severe = severe_console_entries(&c).await;
    assert!(severe.is_empty(), "console errors: {severe:?}");
    c.close().await.expect("close session");
    service.stop().await;
}

/// The event stream closes every 0.3 s here (`max_stream_s`), as it does behind a load
/// balancer or when an API process goes away: the page opens it again with `Last-Event-ID`
/// and draws every iteration once, none twice and none missed.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_closed_event_stream_is_resumed_with_last_event_id_and_draws_each_point_once() {
    let dir = std::env::temp_dir().join(format!("fracfit-resume-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let limits = fracfit_server::api::Limits {
        max_stream_s: 0.3,
        ..Default::default()
    };
    let service = Service::start_with(&dir.join("fracfit.db"), 1, limits)
        .await
        .expect("service");
    let base = listen(&service, "resume-token").await;
    let port = free_port();
    let _driver = chromedriver(port);
    let c = browser(port).await;
    open(&c, &format!("{base}/#/upload")).await;
    let id = submit_in_page(&c, "resume-token", "1.0").await;
    open(&c, &format!("{base}/#/jobs/calibration/{id}")).await;
    wait_text(&c, "#job-state", |t| t == "succeeded").await;
    let events = service.state.store.events(id, 0).await.expect("events");
    // Every fit-stage event of every candidate law is one drawn point (the profiles' are
    // not drawn: their best cost stays the optimum's).
    let joint = events
        .iter()
        .filter(|e| e.payload.get("replicate").is_none() && e.payload["stage"] != "profile")
        .count();
    let start = Instant::now();
    let (costs, connections) = loop {
        let got = c
            .execute(
                "return [Object.values(window.costsBy).reduce((n, s) => n + s.length, 0), \
                 window.streamConnections];",
                vec![],
            )
            .await
            .expect("costs");
        let n = |k: usize| got[k].as_u64().unwrap_or(0) as usize;
        if n(0) >= joint || start.elapsed() > Duration::from_secs(30) {
            break (n(0), n(1));
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    };
    assert_eq!(costs, joint, "one point per iteration, none twice");
    assert!(
        connections >= 2,
        "the stream was resumed ({connections} connections)"
    );
    assert_eq!(text_of(&c, "#job-error").await, "", "no error shown");
    let severe = severe_console_entries(&c).await;
    assert!(severe.is_empty(), "console errors: {severe:?}");
    c.close().await.expect("close session");
    service.stop().await;
}

/// Gives the service an API token and serves it on a bound local port; returns its base URL.
async fn listen(service: &Service, token: &str) -> String {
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
