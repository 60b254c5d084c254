//! The dashboard in a real headless Chromium (Debian's `chromium` and `chromium-driver`, which
//! `.ci/run` installs), against the real server on a bound port and a temporary database:
//! upload through the page (a bad file first, whose field error must show next to the form),
//! calibrate, watch it succeed, check the fitted parameters and the two overlaid curves, cancel
//! a queued job from its page, and no console errors throughout. Screenshots go to
//! `target/dashboard/`.

mod browser;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use browser::*;
use fantoccini::Locator;
use fracfit_server::Service;
use serde_json::Value;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn dashboard_uploads_calibrates_plots_and_cancels_in_a_real_browser() {
    // The server, one worker, on a bound port.
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("dashboard");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let service = Service::start(&dir.join("fracfit.db"), 1)
        .await
        .expect("service");
    let base = listen(&service, "dashboard-token").await;

    let (_driver, port) = chromedriver();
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
    // The plots' ticks sit at round numbers (ticks at data-derived values read 0.743, 1.49,
    // 2.23 kN), the iteration axis at whole numbers; the residual plot is drawn.
    for axis in [
        "#curve-plot .x-tick",
        "#curve-plot .y-tick",
        "#residual-plot .x-tick",
    ] {
        let ticks = strings(
            &c,
            &format!("return [...document.querySelectorAll('{axis}')].map(t => t.textContent);"),
        )
        .await;
        assert_round_ticks(axis, &ticks);
    }
    let iterations = strings(
        &c,
        "return [...document.querySelectorAll('#cost-plot .x-tick')].map(t => t.textContent);",
    )
    .await;
    assert!(
        iterations.len() >= 2 && iterations.iter().all(|t| t.parse::<u64>().is_ok()),
        "iteration ticks are whole numbers: {iterations:?}"
    );
    let residual = strings(
        &c,
        "return [...document.querySelectorAll('#residual-plot polyline.series')]\
         .map(p => String(p.getAttribute('points').split(' ').length));",
    )
    .await;
    assert!(
        residual.len() == 1 && residual[0].parse::<usize>().is_ok_and(|n| n > 20),
        "one residual series with its points: {residual:?}"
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
        ticks.len() >= 3 && distinct.len() == ticks.len(),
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
    // The experiment by its upload's name, its number beside.
    let experiment = text_of(&c, &format!("tr[data-job='{long}'] td.experiment")).await;
    assert!(
        experiment.ends_with("(#1)") && experiment.len() > "(#1)".len() + 1,
        "{experiment}"
    );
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

/// Under `--private-reads` the job page's live progress used an EventSource, which cannot
/// send the token: the stream was refused and the cost plot stayed empty without a word.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regression_live_progress_failed_silently_under_private_reads() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("private");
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
    let (_driver, port) = chromedriver();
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
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("resume");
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
    let (_driver, port) = chromedriver();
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

/// Tick labels at a 1-2-5 step: evenly spaced, the step 1, 2 or 5 times a power of ten, and
/// every tick a whole multiple of it.
fn assert_round_ticks(axis: &str, ticks: &[String]) {
    let values: Vec<f64> = ticks.iter().filter_map(|t| t.parse().ok()).collect();
    assert!(
        values.len() >= 3 && values.len() == ticks.len(),
        "{axis}: {ticks:?}"
    );
    let step = values[1] - values[0];
    let mantissa = step / 10f64.powf(step.log10().floor());
    assert!(
        [1.0, 2.0, 5.0].iter().any(|m| (mantissa - m).abs() < 1e-6),
        "{axis}: a step of {step}: {ticks:?}"
    );
    for (k, v) in values.iter().enumerate() {
        assert!(
            ((v - values[0]) - k as f64 * step).abs() < 1e-6 * step
                && (v / step - (v / step).round()).abs() < 1e-6,
            "{axis}: {v} is off the step {step}: {ticks:?}"
        );
    }
}
