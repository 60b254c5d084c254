//! The hard-case suite (issue "numerical stability on hard cases"): every scene in
//! `tests/hard_cases/` names its expected outcome and a time cap. Each run must end that way
//! within its cap: with the energy balanced to 1 % (`balanced`), or with a typed error of the
//! named kind (`no_convergence`, `singular`, `scene_error:FIELD`). A snap-back ends in
//! `no_convergence` until path following is built; that is the expected outcome written in
//! those files, not a pass by default.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use fracfit_dem::DemError;
use fracfit_specimen::Scene;
use fracfit_specimen::simulate::{SimulateError, simulate};
use fracfit_tests::example;

/// One case file.
struct Case {
    name: String,
    example: String,
    set: Vec<String>,
    expect: String,
    time_cap: Duration,
}

fn read_case(path: &std::path::Path) -> Case {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let v: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let field = |k: &str| {
        v.get(k)
            .unwrap_or_else(|| panic!("{path:?}: no field {k}"))
            .clone()
    };
    let string = |k: &str| field(k).as_str().map(str::to_string).expect(k);
    Case {
        name: path
            .file_stem()
            .and_then(|s| s.to_str())
            .map(str::to_string)
            .expect("name"),
        example: string("example"),
        set: field("set")
            .as_array()
            .expect("set")
            .iter()
            .map(|s| s.as_str().map(str::to_string).expect("set entry"))
            .collect(),
        expect: string("expect"),
        time_cap: Duration::from_secs_f64(field("time_cap_s").as_f64().expect("time_cap_s")),
    }
}

/// What a run ended in, in the files' words.
fn outcome(case_example: &str, set: &[String]) -> String {
    let scene = Scene::parse(&example(case_example), set).and_then(|s| s.validate().map(|_| s));
    let scene = match scene {
        Ok(s) => s,
        Err(e) => return format!("scene_error:{}", e.field_name()),
    };
    match simulate(&scene, &mut |_| {}) {
        Ok(sim) => {
            let s = sim.summary;
            let finite = s.curve.iter().flatten().all(|v| v.is_finite());
            if finite && s.peak_force_n > 0.0 && s.energy_balance_error <= 0.01 {
                "balanced".into()
            } else {
                format!(
                    "unbalanced ({:.3} %, peak {} N)",
                    100.0 * s.energy_balance_error,
                    s.peak_force_n
                )
            }
        }
        Err(SimulateError::Scene(e)) => format!("scene_error:{}", e.field_name()),
        Err(SimulateError::Solver(DemError::NoConvergence { .. })) => "no_convergence".into(),
        Err(SimulateError::Solver(DemError::SingularSystem { .. })) => "singular".into(),
        Err(e) => format!("other error: {e}"),
    }
}

#[test]
fn every_hard_case_ends_as_its_file_expects_within_its_time_cap() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("hard_cases");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/hard_cases")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    assert!(paths.len() >= 10, "only {} hard cases", paths.len());
    let mut wrong = Vec::new();
    for path in &paths {
        let case = read_case(path);
        let (tx, rx) = mpsc::channel();
        let (ex, set) = (case.example.clone(), case.set.clone());
        let start = Instant::now();
        // A run past its cap is reported and left behind: the test fails either way.
        std::thread::spawn(move || {
            let _ = tx.send(outcome(&ex, &set));
        });
        let got = rx
            .recv_timeout(case.time_cap)
            .unwrap_or_else(|_| format!("still running after {:?}", case.time_cap));
        let wall = start.elapsed().as_secs_f64();
        println!(
            "{:<36} expected {:<32} got {:<32} {wall:.2} s",
            case.name, case.expect, got
        );
        if got != case.expect {
            wrong.push(format!(
                "{}: expected {}, got {got}",
                case.name, case.expect
            ));
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}
