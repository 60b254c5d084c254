//! Malformed requests: each gets the right 4xx problem+json naming the field, and nothing is
//! stored.

mod common;

use axum::http::Method;
use fracfit_server::api::Limits;
use serde_json::json;

use common::refusals::{bad, calibration_case, refused_unchanged};
use common::*;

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
    // Lab exports gone wrong: no CMOD channel, time running back, a peak at the 5th row.
    let rise_fall = |i: usize| {
        if i < 5 {
            i as f64
        } else {
            5.0 * (-(i as f64 - 5.0) / 8.0).exp()
        }
    };
    let no_cmod: String = std::iter::once("Time (s),Force (kN)\n".to_string())
        .chain((0..30).map(|i| format!("{i},{}\n", rise_fall(i))))
        .collect();
    let time_back: String = std::iter::once("Time (s),CMOD (mm),Force (kN)\n".to_string())
        .chain((0..30).map(|i| {
            let t = if i == 12 { 3.0 } else { i as f64 };
            format!("{t},{},{}\n", i as f64 * 0.01, rise_fall(i.min(4) + i / 6))
        }))
        .collect();
    let early_peak: String = std::iter::once("CMOD (mm),Force (kN)\n".to_string())
        .chain((0..30).map(|i| format!("{},{}\n", i as f64 * 0.01, rise_fall(i))))
        .collect();
    let (post, get_) = (Method::POST, Method::GET);
    let cal = "/v1/calibrations";
    let mut cases = vec![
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
            "text/csv",
            no_cmod.into_bytes(),
            422,
            Some("body"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "text/csv",
            time_back.into_bytes(),
            422,
            Some("Time (s)"),
        ),
        bad(
            post.clone(),
            "/v1/experiments",
            "text/csv",
            early_peak.into_bytes(),
            422,
            Some("Force (kN)"),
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
        // Realisations: only of a generated microstructure, 1..=16 of them.
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"realisations": 4})),
            422,
            Some("realisations"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(
                id,
                json!({"scene": "dct_heterogeneous_case2", "realisations": 0}),
            ),
            422,
            Some("realisations"),
        ),
        // Replicates: exactly one of the two curve fields, each id once, each one stored.
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"experiment_ids": [id]})),
            422,
            Some("experiment_ids"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            json!({"scene": "dct_homogeneous"}).to_string(),
            422,
            Some("experiment_id"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            json!({"experiment_ids": [id, 999], "scene": "dct_homogeneous"}).to_string(),
            422,
            Some("experiment_ids[1]"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            json!({"experiment_ids": [id, id], "scene": "dct_homogeneous"}).to_string(),
            422,
            Some("experiment_ids[1]"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            json!({"experiment_ids": (0..17).collect::<Vec<i64>>(), "scene": "dct_homogeneous"})
                .to_string(),
            422,
            Some("experiment_ids"),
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
        // The default scene's bulk is elastic: it has no relaxation times to scale.
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"fit": ["strength", "relaxation_time_scale"]})),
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
            calibration_case(id, json!({"optimizer": "genetic"})),
            422,
            Some("optimizer"),
        ),
        bad(
            post.clone(),
            cal,
            "application/json",
            calibration_case(id, json!({"optimizer": "nelder_mead", "solver": "lm"})),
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
        // The job list's filters on the experiment list: 400, not silently ignored.
        bad(
            get_.clone(),
            "/v1/experiments?state=running",
            "application/json",
            Vec::new(),
            400,
            Some("state"),
        ),
        bad(
            get_.clone(),
            "/v1/experiments?kind=calibration",
            "application/json",
            Vec::new(),
            400,
            Some("kind"),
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
    cases.extend(viscoelastic_cases(&post));
    assert!(cases.len() >= 20);
    refused_unchanged(&service, &app, cases).await;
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

/// A viscoelastic simulation with a bad series or shift: 422 naming the field.
fn viscoelastic_cases(post: &Method) -> Vec<common::refusals::Bad> {
    let sim = |set: &[&str]| {
        json!({"scene": "dct_viscoelastic", "set": set})
            .to_string()
            .into_bytes()
    };
    vec![
        bad(
            post.clone(),
            "/v1/simulations",
            "application/json",
            sim(&["material.viscoelastic.prony[3].tau_s=-1"]),
            422,
            Some("scene.material.viscoelastic.prony[3].tau_s"),
        ),
        bad(
            post.clone(),
            "/v1/simulations",
            "application/json",
            sim(&["material.viscoelastic.prony=[]"]),
            422,
            Some("scene.material.viscoelastic.prony"),
        ),
        bad(
            post.clone(),
            "/v1/simulations",
            "application/json",
            sim(&[
                "loading.temperature_c=-50",
                "material.viscoelastic.shift.activation_j_mol=1e9",
            ]),
            422,
            Some("scene.material.viscoelastic.shift"),
        ),
        bad(
            post.clone(),
            "/v1/simulations",
            "application/json",
            sim(&["material.viscoelastic.relaxation_time_scale=0"]),
            422,
            Some("scene.material.viscoelastic.relaxation_time_scale"),
        ),
        bad(
            post.clone(),
            "/v1/simulations",
            "application/json",
            json!({"scene": "dct_heterogeneous_case2", "set": [
                "fracture_region=ligament",
                "microstructure.phases.mastic.viscoelastic={\"prony\":[{\"modulus_gpa\":1,\"tau_s\":-1}]}",
            ]})
            .to_string()
            .into_bytes(),
            422,
            Some("scene.microstructure.phases.mastic.viscoelastic.prony[0].tau_s"),
        ),
    ]
}
