//! The service through real HTTP requests (`Router::oneshot`) on a real SQLite file, with the
//! real worker pool running real calibrations and simulations: the main flows.

mod common;

use axum::http::{Method, StatusCode, header};
use serde_json::json;

use common::*;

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
    // A reconnecting client sends the id of the last event it got and gets only the later
    // ones, each once; a Last-Event-ID that is no event id is a 400 naming the header.
    let ids: Vec<i64> = events
        .text
        .lines()
        .filter_map(|l| l.strip_prefix("id: ")?.trim().parse().ok())
        .collect();
    assert_eq!(ids.len(), progress, "every progress event has an id");
    let auth = format!("Bearer {TOKEN}");
    let resumed = call_with(
        &app,
        Method::GET,
        &format!("{location}/events"),
        &[
            ("authorization", &auth),
            ("last-event-id", &ids[0].to_string()),
        ],
        Vec::new(),
    )
    .await;
    let again: Vec<i64> = resumed
        .text
        .lines()
        .filter_map(|l| l.strip_prefix("id: ")?.trim().parse().ok())
        .collect();
    assert_eq!(again, ids[1..], "{}", resumed.text);
    assert!(resumed.text.contains("event: end"));
    let bad = call_with(
        &app,
        Method::GET,
        &format!("{location}/events"),
        &[("authorization", &auth), ("last-event-id", "yesterday")],
        Vec::new(),
    )
    .await;
    assert_eq!(bad.status, StatusCode::BAD_REQUEST, "{}", bad.text);
    assert_eq!(bad.body["errors"][0]["field"], "Last-Event-ID");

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
        "optimizer": "nelder_mead", "max_evals": 2000,
    });
    let first = post_json(&app, "/v1/calibrations", long.clone()).await;
    let second = post_json(&app, "/v1/calibrations", long).await;
    let (a, b) = (
        first.body["id"].as_i64().expect("id"),
        second.body["id"].as_i64().expect("id"),
    );
    // Running, with a best point booked (cancelled before its first run ends, it would
    // rightly have none to keep).
    wait_for(&app, &format!("/v1/calibrations/{a}"), |j| {
        j["state"] == "running" && j["progress"]["best_cost"].is_number()
    })
    .await;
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

/// Replicates through the API: three stored curves (the synthetic one and copies 8 % softer
/// and 8 % stronger) in one request, one joint fit and each curve's own, labelled by id.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn experiment_ids_fit_replicates_jointly_and_each_alone() {
    let (service, app) = serve(1).await;
    let base = upload_synthetic(&app).await;
    let stored = get(&app, &format!("/v1/experiments/{base}")).await.body;
    let cmod = stored["curve"]["cmod_mm"].clone();
    let mut ids = vec![base];
    for scale in [0.92, 1.08] {
        let force: Vec<f64> = stored["curve"]["force_n"]
            .as_array()
            .expect("forces")
            .iter()
            .map(|f| scale * f.as_f64().expect("a force"))
            .collect();
        let r = post_json(
            &app,
            "/v1/experiments?name=scaled",
            json!({"cmod_mm": cmod, "force_n": force}),
        )
        .await;
        assert_eq!(r.status, StatusCode::CREATED, "{}", r.text);
        ids.push(r.body["id"].as_i64().expect("id"));
    }
    let mut body = coarse_calibration(base);
    body.as_object_mut().map(|b| b.remove("experiment_id"));
    body["experiment_ids"] = json!(ids);
    let job = calibrated(&app, body).await;
    assert_eq!(job["experiment_id"].as_i64(), Some(base));
    let rep = &job["result"]["replicates"];
    let curves = rep["curves"].as_array().expect("replicate curves");
    assert_eq!(curves.len(), 3, "{rep}");
    let own: Vec<f64> = curves
        .iter()
        .map(|c| c["parameters"]["strength_mpa"].as_f64().expect("strength"))
        .collect();
    for (c, id) in curves.iter().zip(&ids) {
        assert_eq!(c["label"], format!("experiment {id}"));
        assert!(c["curve_fit"].as_array().is_some_and(|p| p.len() > 20));
    }
    // Softer curve, weaker fit; the joint strength lies between the extremes.
    assert!(own[1] < own[0] && own[0] < own[2], "{own:?}");
    let joint = job["result"]["parameters"]["strength_mpa"]["value"]
        .as_f64()
        .expect("joint strength");
    assert!(own[1] < joint && joint < own[2], "{joint} against {own:?}");
    let sd = rep["spread"]["strength_mpa"]["std_dev"]
        .as_f64()
        .expect("spread");
    assert!(sd > 0.0, "{rep}");
    assert!(
        rep["outlier_rule"]
            .as_str()
            .is_some_and(|s| s.contains("MAD"))
    );
    service.stop().await;
}

/// A stored noise-free twin curve of bundled example `name` at R = 1.0 mm with 2.9 MPa and
/// 420 J/m², uploaded as measured on that specimen (the name's first three letters); its id.
async fn twin_experiment(app: &axum::Router, name: &str) -> i64 {
    twin_with(app, name, &["packing.radius_mm=1.0"]).await
}

/// As [`twin_experiment`], with the scene overrides `set`.
async fn twin_with(app: &axum::Router, name: &str, set: &[&str]) -> i64 {
    let text = String::from_utf8(example(&format!("{name}.json"))).expect("UTF-8");
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let mut scene = fracfit_specimen::Scene::parse(&text, &set).expect("scene");
    scene.material.strength_mpa = 2.9;
    scene.material.fracture_energy_j_m2 = 420.0;
    let sim = fracfit_specimen::simulate::simulate(&scene, &mut |_| {}).expect("simulates");
    let (cmod, force): (Vec<f64>, Vec<f64>) =
        sim.summary.curve.iter().map(|p| (p[0], p[1])).unzip();
    let r = post_json(
        app,
        &format!("/v1/experiments?name={name}-twin&specimen={}", &name[..3]),
        json!({"cmod_mm": cmod, "force_n": force}),
    )
    .await;
    assert_eq!(r.status, StatusCode::CREATED, "{}", r.text);
    r.body["id"].as_i64().expect("id")
}

/// Specimens of one material through the API: a DC(T) curve and an SE(B) curve, the second
/// in `other_specimens`; one strength and Gf for both, a fitted curve per scene, and the
/// stored request keeps the beam's scene as it ran.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn other_specimens_share_the_fitted_parameters_across_scenes() {
    let (service, app) = serve(1).await;
    let dct = twin_experiment(&app, "dct_homogeneous").await;
    let seb = twin_experiment(&app, "seb_asphalt").await;
    let body = json!({
        "experiment_id": dct, "scene": "dct_homogeneous", "set": ["packing.radius_mm=1.0"],
        "other_specimens": [{"scene": "seb_asphalt", "experiment_ids": [seb]}],
    });
    let job = calibrated(&app, body).await;
    let value = |key: &str| {
        job["result"]["parameters"][key]["value"]
            .as_f64()
            .expect(key)
    };
    let errors = [
        value("strength_mpa") / 2.9 - 1.0,
        value("fracture_energy_j_m2") / 420.0 - 1.0,
    ];
    assert!(errors.iter().all(|e| e.abs() < 0.02), "{errors:?}");
    let specimens = job["result"]["specimens"].as_array().expect("specimens");
    let names: Vec<&str> = specimens
        .iter()
        .filter_map(|s| s["scene"].as_str())
        .collect();
    assert_eq!(names, ["dct_homogeneous", "seb_asphalt"]);
    assert_eq!(specimens[1]["curves"], json!([1]));
    assert!(
        specimens[1]["curve_fit"]
            .as_array()
            .is_some_and(|c| c.len() > 20)
    );
    let other = &job["spec"]["other_specimens"][0];
    assert!(other["scene"].is_object(), "pinned: {other}");
    assert_eq!(other["name"], "seb_asphalt");
    // The strength free in each scene (both of one truth here), Gf shared.
    let mut body = job["spec"].clone();
    body["per_scene"] = json!(["strength"]);
    let job = calibrated(&app, body).await;
    for key in ["strength_mpa@0", "strength_mpa@1"] {
        let s = job["result"]["parameters"][key]["value"]
            .as_f64()
            .expect(key);
        assert!((s / 2.9 - 1.0).abs() < 0.02, "{key} {s}");
    }
    service.stop().await;
}

/// Submits calibration `body`, which must be accepted and succeed: the finished job.
async fn calibrated(app: &axum::Router, body: serde_json::Value) -> serde_json::Value {
    let r = post_json(app, "/v1/calibrations", body).await;
    assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
    let uri = format!("/v1/calibrations/{}", r.body["id"]);
    let job = wait_for(app, &uri, |j| {
        j["state"] != "queued" && j["state"] != "running"
    })
    .await;
    assert_eq!(job["state"], "succeeded", "{job}");
    job
}

/// Microstructure realisations through the API: two draws of case 2 per forward run (a short,
/// budgeted fit of the strength scale), and the result's band of their spread.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn realisations_fit_the_mean_of_two_draws_and_report_their_band() {
    let (service, app) = serve(1).await;
    let coarse = [
        "packing.radius_mm=1.5",
        "loading.max_cmod_mm=0.5",
        "solver.tolerance_of_strength=1e-3",
    ];
    let id = twin_with(&app, "dct_heterogeneous_case2", &coarse).await;
    let job = calibrated(
        &app,
        json!({"experiment_id": id, "scene": "dct_heterogeneous_case2", "set": coarse,
               "fit": ["strength"], "realisations": 2, "max_evals": 3, "time_budget_s": 30}),
    )
    .await;
    let band = &job["result"]["realisations"];
    assert_eq!(band["realisations"], 2, "{band}");
    assert_eq!(band["seeds"], json!([1, 2]));
    assert_eq!(band["peak_force_n"].as_array().map(Vec::len), Some(2));
    let curve = band["curve"].as_array().expect("band curve");
    assert!(curve.len() > 20, "{band}");
    // Each point: CMOD, mean, lower, upper; the band holds the mean.
    for p in curve {
        let v: Vec<f64> = p
            .as_array()
            .expect("a point")
            .iter()
            .filter_map(|x| x.as_f64())
            .collect();
        assert!(v[2] <= v[1] && v[1] <= v[3], "{p}");
    }
    service.stop().await;
}

/// A simulation that fails after converged steps ends `failed` with its error and, as its
/// result, the run to the last converged step (the dashboard draws that curve).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn regression_a_failed_simulation_job_had_no_curve() {
    let (service, app) = serve(1).await;
    let set = [
        "packing.radius_mm=1.5",
        "solver.level=full",
        "solver.max_iterations=14",
        "solver.initial_step_mm=0.01",
        "solver.min_step_mm=0.01",
        "solver.max_step_mm=0.01",
        "loading.max_cmod_mm=0.3",
    ];
    let r = post_json(
        &app,
        "/v1/simulations",
        json!({"scene": "dct_homogeneous", "set": set}),
    )
    .await;
    assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
    let done = wait_for(
        &app,
        &format!("/v1/simulations/{}", r.body["id"]),
        state_is("failed"),
    )
    .await;
    let error = done["error"].as_str().expect("an error");
    assert!(error.contains("did not converge"), "{done}");
    assert!(error.contains("last converged step"), "{done}");
    let result = &done["result"];
    let steps = result["steps"].as_u64().expect("the partial run's steps");
    assert!(steps >= 2, "{done}");
    assert_eq!(
        result["curve"].as_array().map(Vec::len),
        Some(steps as usize + 1)
    );
    assert!(result["error"].as_str().is_some(), "{done}");
    service.stop().await;
}

/// `solver` named the optimiser while a scene's `solver` block is the DEM's: the field is
/// `optimizer` now, and a request that still says `solver` runs with a warning in its result.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_naming_the_optimiser_solver_runs_and_its_result_warns() {
    let (service, app) = serve(1).await;
    let id = upload_synthetic(&app).await;
    let mut request = coarse_calibration(id);
    request["solver"] = json!("nelder-mead");
    request["max_evals"] = json!(6);
    let r = post_json(&app, "/v1/calibrations", request).await;
    assert_eq!(r.status, StatusCode::ACCEPTED, "{}", r.text);
    let job = wait_for(&app, &format!("/v1/calibrations/{}", r.body["id"]), |j| {
        j["state"] != "queued" && j["state"] != "running"
    })
    .await;
    assert_eq!(job["state"], "succeeded", "{job}");
    assert_eq!(job["result"]["config"]["method"], "nelder_mead", "{job}");
    let warnings = job["result"]["warnings"].to_string();
    assert!(
        warnings.contains("`solver` is deprecated") && warnings.contains("`optimizer`"),
        "{warnings}"
    );
    service.stop().await;
}
