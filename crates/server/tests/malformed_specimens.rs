//! Malformed requests of fits over several specimens (other specimens, a parameter of each
//! scene, the specimen a curve states): each gets the right 4xx problem+json naming the field,
//! and nothing is stored.

mod common;

use axum::http::Method;
use serde_json::json;

use common::refusals::{bad, calibration_case, other_specimen, refused_unchanged};
use common::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn malformed_specimen_requests_get_the_right_4xx_problem_and_change_nothing() {
    let (service, app) = serve(1).await;
    let id = upload_synthetic(&app).await;
    // The stored curve again (scaled, so another experiment), said to be a beam's.
    let stored = get(&app, &format!("/v1/experiments/{id}")).await.body;
    let half: Vec<f64> = stored["curve"]["force_n"]
        .as_array()
        .expect("forces")
        .iter()
        .filter_map(|f| f.as_f64().map(|f| 0.5 * f))
        .collect();
    let beam_curve = json!({"cmod_mm": stored["curve"]["cmod_mm"], "force_n": half});
    let beam = post_json(&app, "/v1/experiments?specimen=seb", beam_curve.clone()).await;
    assert_eq!(
        beam.body["summary"]["source"]["specimen"], "seb",
        "{}",
        beam.text
    );
    let beam = beam.body["id"].as_i64().expect("id");
    let post = Method::POST;
    let cal = "/v1/calibrations";
    let cases = vec![
        // Other specimens: each with a curve, each curve once and stored, a scene that
        // exists and takes the fitted parameters; a field under other_specimens[k].
        bad(
            post.clone(),
            cal,
            "application/json",
            other_specimen(id, json!({"scene": "seb_asphalt", "experiment_ids": []})),
            422,
            Some("other_specimens[0].experiment_ids"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            other_specimen(id, json!({"scene": "seb_asphalt", "experiment_ids": [id]})),
            422,
            Some("other_specimens[0].experiment_ids[0]"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            other_specimen(id, json!({"scene": "seb_asphalt", "experiment_ids": [999]})),
            422,
            Some("other_specimens[0].experiment_ids[0]"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            other_specimen(
                id,
                json!({"scene": "no_such_scene", "experiment_ids": [999]}),
            ),
            422,
            Some("other_specimens[0].scene"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            other_specimen(
                id,
                json!({"scene": "seb_asphalt", "experiment_ids": [999],
                       "set": ["material.poisson_ratio=0.5"]}),
            ),
            422,
            Some("other_specimens[0].scene.material.poisson_ratio"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            json!({"experiment_id": id, "scene": "dct_heterogeneous_case2",
                   "fit": ["mastic.strength"],
                   "other_specimens": [{"scene": "seb_asphalt", "experiment_ids": [999]}]})
            .to_string(),
            422,
            Some("other_specimens[0].scene"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            other_specimen(
                id,
                json!({"scene": "seb_asphalt", "experiment_ids": [999], "x": 1}),
            ),
            422,
            Some("other_specimens[0].x"),
        ),
        // A beam's curve as a replicate of the DC(T), without its scene: refused naming it.
        bad(
            post.clone(),
            cal,
            "application/json",
            json!({"experiment_ids": [id, beam], "scene": "dct_homogeneous"}).to_string(),
            422,
            Some("experiment_ids[1]"),
        ),
        // A specimen type that is none, and one the file contradicts.
        bad(
            post.clone(),
            "/v1/experiments?specimen=disk",
            "application/json",
            beam_curve.to_string(),
            422,
            Some("specimen"),
        ),
        bad(
            post.clone(),
            "/v1/experiments?specimen=dct",
            "application/json",
            {
                let mut c = beam_curve.clone();
                c["specimen"] = json!("seb");
                c["force_n"] = json!(half.iter().map(|f| 0.9 * f).collect::<Vec<f64>>());
                c.to_string()
            },
            422,
            Some("specimen"),
        ),
        // A parameter of each scene: with other specimens only, a known name, a fitted one.
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"per_scene": ["strength"]})),
            422,
            Some("per_scene"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(
                id,
                json!({"per_scene": ["no_such"],
                       "other_specimens": [{"scene": "seb_asphalt", "experiment_ids": [999]}]}),
            ),
            422,
            Some("per_scene"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(
                id,
                json!({"per_scene": ["youngs_modulus"],
                       "other_specimens": [{"scene": "seb_asphalt", "experiment_ids": [999]}]}),
            ),
            422,
            Some("per_scene"),
        ),
    ];
    refused_unchanged(&service, &app, cases).await;
    service.stop().await;
}
