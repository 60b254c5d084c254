//! The hard-case suite (issue "numerical stability on hard cases"): every scene in
//! `tests/hard_cases/` names its expected outcome and a time cap. Each run must end that way
//! within its cap: with the energy balanced to 1 % (`balanced`), or with a typed error of the
//! named kind (`no_convergence`, `singular`, `scene_error:FIELD`). A case may also ask for at
//! least so many snap-backs (`min_snap_backs`) or path-followed steps (`min_followed_steps`).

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
    min_snap_backs: usize,
    min_followed_steps: usize,
}

/// What a run ended in, in the files' words, and what path following did.
struct Outcome {
    kind: String,
    followed_steps: usize,
    snap_backs: Vec<fracfit_specimen::simulate::SnapBackSummary>,
}

impl From<String> for Outcome {
    fn from(kind: String) -> Self {
        Self {
            kind,
            followed_steps: 0,
            snap_backs: Vec::new(),
        }
    }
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
    let count = |k: &str| {
        v.get(k)
            .map_or(0, |c| c.as_u64().expect(k).try_into().expect(k))
    };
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
        min_snap_backs: count("min_snap_backs"),
        min_followed_steps: count("min_followed_steps"),
    }
}

/// What a run ended in.
fn outcome(case_example: &str, set: &[String]) -> Outcome {
    let scene = Scene::parse(&example(case_example), set).and_then(|s| s.validate().map(|_| s));
    let scene = match scene {
        Ok(s) => s,
        Err(e) => return format!("scene_error:{}", e.field_name()).into(),
    };
    let kind = match simulate(&scene, &mut |_| {}) {
        Ok(sim) => {
            let s = sim.summary;
            let finite = s
                .curve
                .iter()
                .chain(&s.traced_curve)
                .flatten()
                .all(|v| v.is_finite());
            let kind = if finite && s.peak_force_n > 0.0 && s.energy_balance_error <= 0.01 {
                "balanced".into()
            } else {
                format!(
                    "unbalanced ({:.3} %, peak {} N)",
                    100.0 * s.energy_balance_error,
                    s.peak_force_n
                )
            };
            return Outcome {
                kind,
                followed_steps: s.followed_steps,
                snap_backs: s.snap_backs,
            };
        }
        Err(SimulateError::Scene(e)) => format!("scene_error:{}", e.field_name()),
        // A run that failed past its first step keeps what converged; its curve is checked.
        Err(e) => match (e.solver_error(), e.partial()) {
            (_, Some(p)) if p.records.len() < 2 || p.summary.curve.is_empty() => {
                format!("a partial run with no steps: {e}")
            }
            // A residual far above any load is a divergence, and the error names its element.
            (
                Some(DemError::NoConvergence {
                    residual_n,
                    element: None,
                    ..
                }),
                _,
            ) if *residual_n > 1e8 => format!("no_convergence at {residual_n} N, no element named"),
            (Some(DemError::NoConvergence { .. }), _) => "no_convergence".into(),
            (Some(DemError::SingularSystem { .. }), _) => "singular".into(),
            _ => format!("other error: {e}"),
        },
    };
    kind.into()
}

/// Runs one case within its cap: its report lines, and what was wrong, if anything.
fn check(case: &Case) -> (String, Option<String>) {
    let (tx, rx) = mpsc::channel();
    let (ex, set) = (case.example.clone(), case.set.clone());
    let start = Instant::now();
    // A run past its cap is reported and left behind: the test fails either way.
    std::thread::spawn(move || {
        let _ = tx.send(outcome(&ex, &set));
    });
    let got = rx
        .recv_timeout(case.time_cap)
        .unwrap_or_else(|_| format!("still running after {:?}", case.time_cap).into());
    let wall = start.elapsed().as_secs_f64();
    let mut report = format!(
        "{:<36} expected {:<32} got {:<32} {wall:.2} s, {} followed steps, {} snap-backs\n",
        case.name,
        case.expect,
        got.kind,
        got.followed_steps,
        got.snap_backs.len()
    );
    for j in &got.snap_backs {
        report += &format!(
            "    snap-back at CMOD {:.5} mm: {:.1} N to {:.1} N, {:.3e} J\n",
            j.cmod_mm, j.force_before_n, j.force_after_n, j.released_j
        );
    }
    let path_ok = got.snap_backs.len() >= case.min_snap_backs
        && got.followed_steps >= case.min_followed_steps;
    let wrong = (got.kind != case.expect || !path_ok).then(|| {
        format!(
            "{}: expected {} (≥ {} snap-backs, ≥ {} followed steps), got {} ({}, {})",
            case.name,
            case.expect,
            case.min_snap_backs,
            case.min_followed_steps,
            got.kind,
            got.snap_backs.len(),
            got.followed_steps
        )
    });
    (report, wrong)
}

/// Cases run two at a time (the CI machine's cores), the longest caps first: each case's
/// cap holds for its own run, which shares the machine with at most one other.
const WORKERS: usize = 2;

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
    let mut cases: Vec<Case> = paths.iter().map(|p| read_case(p)).collect();
    // Popped from the end: the longest caps last in the vector.
    cases.sort_by_key(|c| c.time_cap);
    let queue = std::sync::Mutex::new(cases);
    let done = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..WORKERS {
            s.spawn(|| {
                loop {
                    // The lock dropped before the run: a `while let` would hold it throughout.
                    let next = queue.lock().expect("queue").pop();
                    let Some(case) = next else { break };
                    let (report, wrong) = check(&case);
                    done.lock()
                        .expect("results")
                        .push((case.name, report, wrong));
                }
            });
        }
    });
    let mut done = done.into_inner().expect("results");
    done.sort_by(|a, b| a.0.cmp(&b.0));
    for (_, report, _) in &done {
        print!("{report}");
    }
    let wrong: Vec<String> = done.into_iter().filter_map(|d| d.2).collect();
    assert!(wrong.is_empty(), "{wrong:#?}");
}
