//! Many processes on one PostgreSQL (a throwaway cluster): two API processes and three
//! worker processes, all real `fracfit` processes on local ports. 300 jobs from 20 clients
//! across both APIs all finish, none twice at once and none lost (from the database and from
//! the workers' logs) while one worker is killed with `kill -9` mid-job and one API process
//! is killed; a job cancelled through one API stops on whichever worker runs it.

mod support;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use fracfit_store::{DatabaseUrl, JobState, Store};
use support::procs::{self, Proc};

fn store(rt: &tokio::runtime::Runtime, url: &str) -> Store {
    rt.block_on(Store::connect(&DatabaseUrl::Postgres(url.into())))
        .expect("store")
}

/// Waits until `done` holds for job `id` (read from the store), or fails after `limit`.
fn wait_job(
    rt: &tokio::runtime::Runtime,
    store: &Store,
    id: i64,
    limit: Duration,
    done: impl Fn(&fracfit_store::Job) -> bool,
) -> fracfit_store::Job {
    let start = Instant::now();
    loop {
        let j = rt.block_on(store.job(id)).expect("read").expect("job");
        if done(&j) {
            return j;
        }
        assert!(
            start.elapsed() < limit,
            "waited {limit:?} for job {id}: {j:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn evaluations(j: &fracfit_store::Job) -> i64 {
    j.progress
        .as_ref()
        .and_then(|p| p["evaluations"].as_i64())
        .unwrap_or(0)
}

/// The worker process whose pid is in a job's worker name (`host:pid:k`).
fn owner(j: &fracfit_store::Job, workers: &[Proc]) -> usize {
    let name = j.worker.as_deref().expect("a worker name");
    let pid: u32 = name
        .split(':')
        .nth(1)
        .and_then(|p| p.parse().ok())
        .expect("pid");
    workers
        .iter()
        .position(|w| w.pid() == pid)
        .unwrap_or_else(|| panic!("{name} is none of the worker processes"))
}

/// Uploads the synthetic curve and submits a calibration of several seconds; its id.
fn submit_long(port: u16, token: &str) -> i64 {
    let e = procs::upload_synthetic(port, token);
    let body = procs::long_calibration(e);
    let (status, j) = procs::post(port, "/v1/calibrations", token, None, &body).expect("submit");
    assert_eq!(status, 202, "{j}");
    j["id"].as_i64().expect("id")
}

/// Waits until job `id` runs and has made a few forward runs; the job as it is then.
fn running(rt: &tokio::runtime::Runtime, store: &Store, id: i64) -> fracfit_store::Job {
    wait_job(rt, store, id, Duration::from_secs(120), |j| {
        j.state == JobState::Running && evaluations(j) >= 2
    })
}

#[test]
fn three_worker_and_two_api_processes_run_300_jobs_once_each_through_kills() {
    let url = fracfit_pgtest::database();
    let rt = procs::runtime();
    let store = store(&rt, &url);
    let token = procs::token(&url);
    let mut apis = [procs::api(&url, "api0"), procs::api(&url, "api1")];
    let mut workers: Vec<Proc> = (0..3)
        .map(|k| procs::worker(&url, &format!("w{k}"), 1, 3.0))
        .collect();
    let ports: Vec<u16> = apis.iter().map(|a| a.port).collect();

    // A calibration of several seconds: its worker is killed mid-run below.
    let long_id = submit_long(ports[0], &token);

    // 20 clients, 15 jobs each, each client starting on one API and going over to the other
    // when its API is gone (the idempotency key makes the retry safe). They pause halfway
    // while a worker and an API are killed.
    let halfway = Arc::new(Barrier::new(21));
    let resume = Arc::new(Barrier::new(21));
    let clients: Vec<_> = (0..20)
        .map(|c| {
            let (token, ports) = (token.clone(), ports.clone());
            let (halfway, resume) = (Arc::clone(&halfway), Arc::clone(&resume));
            std::thread::spawn(move || {
                let mut ids = Vec::new();
                for k in 0..15 {
                    if k == 7 {
                        halfway.wait();
                        resume.wait();
                    }
                    let key = format!("client{c}-job{k}");
                    ids.push(procs::submit_anywhere(&ports, c, &token, &key, 15 * c + k));
                }
                ids
            })
        })
        .collect();
    halfway.wait();
    let victim = owner(&running(&rt, &store, long_id), &workers);
    workers[victim].kill();
    apis[1].kill();
    resume.wait();
    let mut ids: Vec<i64> = clients
        .into_iter()
        .flat_map(|c| c.join().expect("client"))
        .collect();
    assert_eq!(ids.len(), 300);
    ids.push(long_id);

    // All finish, on the survivors.
    let start = Instant::now();
    for &id in &ids {
        let left = Duration::from_secs(300).saturating_sub(start.elapsed());
        let j = wait_job(&rt, &store, id, left, |j| j.state.is_terminal());
        assert_eq!(j.state, JobState::Succeeded, "{j:?}");
    }
    let (status, _) = procs::get(ports[0], "/healthz").expect("the surviving API answers");
    assert_eq!(status, 200);

    // From the database: every job has one successful attempt, the last, and its attempts
    // never overlap in time; the killed worker's job ran again elsewhere after its lease.
    for &id in &ids {
        let attempts = rt.block_on(store.attempts(id)).expect("attempts");
        let ok: Vec<_> = attempts
            .iter()
            .filter(|a| a.outcome.as_deref() == Some("succeeded"))
            .collect();
        assert_eq!(ok.len(), 1, "job {id}: {attempts:?}");
        assert_eq!(
            attempts.last(),
            ok.first().copied(),
            "job {id}: {attempts:?}"
        );
        for pair in attempts.windows(2) {
            let ended = pair[0].ended_at_ms.expect("an earlier attempt ended");
            assert!(
                ended <= pair[1].started_at_ms,
                "job {id} ran twice at once: {attempts:?}"
            );
        }
    }
    let long_attempts = rt.block_on(store.attempts(long_id)).expect("attempts");
    assert_eq!(long_attempts.len(), 2, "{long_attempts:?}");
    assert_eq!(long_attempts[0].outcome.as_deref(), Some("lease expired"));
    assert_ne!(long_attempts[0].worker, long_attempts[1].worker);
    let long_job = rt.block_on(store.job(long_id)).expect("read").expect("job");
    assert_eq!(long_job.attempts, 1, "one interrupted run counted");

    // From the workers' logs: each (job, attempt) started once over all workers, every job
    // started as often as the database has attempts, the killed worker started the long one.
    let mut starts: BTreeMap<i64, BTreeSet<i64>> = BTreeMap::new();
    for w in &workers {
        for (id, attempt) in procs::started(&w.log_text()) {
            assert!(
                starts.entry(id).or_default().insert(attempt),
                "job {id} attempt {attempt} started twice"
            );
        }
    }
    for &id in &ids {
        let n = rt.block_on(store.attempts(id)).expect("attempts").len();
        assert_eq!(starts.get(&id).map_or(0, BTreeSet::len), n, "job {id}");
    }
    assert!(procs::started(&workers[victim].log_text()).contains(&(long_id, 1)));
    let jobs_per_worker: Vec<usize> = workers
        .iter()
        .map(|w| procs::started(&w.log_text()).len())
        .collect();
    println!("jobs started per worker process: {jobs_per_worker:?} (worker {victim} killed)");
}

#[test]
fn a_job_cancelled_through_one_api_stops_on_the_worker_running_it() {
    let url = fracfit_pgtest::database();
    let rt = procs::runtime();
    let store = store(&rt, &url);
    let token = procs::token(&url);
    let apis = [
        procs::api(&url, "cancel-api0"),
        procs::api(&url, "cancel-api1"),
    ];
    let workers: Vec<Proc> = (0..2)
        .map(|k| procs::worker(&url, &format!("cancel-w{k}"), 1, 3.0))
        .collect();
    let id = submit_long(apis[0].port, &token);
    let runner = owner(&running(&rt, &store, id), &workers);
    let path = format!("/v1/calibrations/{id}/cancel");
    let (status, _) =
        procs::post(apis[1].port, &path, &token, None, &serde_json::json!({})).expect("cancel");
    assert_eq!(status, 202);
    let events_at_cancel = rt.block_on(store.events(id, 0)).expect("events").len();
    let ended = wait_job(&rt, &store, id, Duration::from_secs(60), |j| {
        j.state.is_terminal()
    });
    assert_eq!(ended.state, JobState::Cancelled, "{ended:?}");
    let events_after = rt.block_on(store.events(id, 0)).expect("events").len();
    assert!(
        events_after <= events_at_cancel + 1,
        "the run went on for {} more iterations after the cancel",
        events_after - events_at_cancel
    );
    let attempts = rt.block_on(store.attempts(id)).expect("attempts");
    assert_eq!(attempts.len(), 1);
    assert_eq!(attempts[0].outcome.as_deref(), Some("cancelled"));
    assert!(
        workers[runner].log_text().contains("ended"),
        "the runner logged its end"
    );
}

/// `fracfit migrate-store` moves a SQLite history to PostgreSQL: the job, its result and the
/// token are there, served by processes on PostgreSQL; a second copy into it is refused.
#[test]
fn migrate_store_moves_a_sqlite_history_to_postgres() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("migrate");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let sqlite = format!("sqlite://{}", dir.join("lab.db").display());
    let token = procs::token(&sqlite);
    let (id, result) = {
        let api = procs::api(&sqlite, "migrate-sqlite-api");
        let _worker = procs::worker(&sqlite, "migrate-sqlite-w", 1, 3.0);
        let id = procs::submit_anywhere(&[api.port], 0, &token, "k", 1);
        let start = Instant::now();
        loop {
            let (_, j) = procs::get(api.port, &format!("/v1/simulations/{id}")).expect("GET");
            if j["state"] == "succeeded" {
                break (id, j["result"].clone());
            }
            assert!(start.elapsed() < Duration::from_secs(60), "{j}");
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    let pg = fracfit_pgtest::database();
    let migrate = |to: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_fracfit"))
            .args(["migrate-store", "--from", &sqlite, "--to", to])
            .output()
            .expect("run fracfit")
    };
    let out = migrate(&pg);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(
        table.contains("jobs") && table.contains("api_tokens"),
        "{table}"
    );
    let api = procs::api(&pg, "migrate-pg-api");
    let (status, j) = procs::get(api.port, &format!("/v1/simulations/{id}")).expect("GET");
    assert_eq!(
        (status, j["state"].as_str()),
        (200, Some("succeeded")),
        "{j}"
    );
    assert!(result.is_object(), "{result}");
    assert_eq!(j["result"], result, "the result as it was stored");
    // The token came along: a keyed retry of the same submission finds the copied job.
    let again = procs::submit_anywhere(&[api.port], 0, &token, "k", 1);
    assert_eq!(again, id);
    let out = migrate(&pg);
    assert!(
        !out.status.success(),
        "a second copy into a store with rows must fail"
    );
    let why = String::from_utf8_lossy(&out.stderr);
    assert!(why.contains("not empty"), "{why}");
}

/// A worker that stalls past its lease (`kill -STOP`, as a machine that hangs or drops off
/// the network) loses the job to another worker; when it wakes (`kill -CONT`) its next write
/// is refused, it stops the run and writes nothing: one success, by the other worker.
#[test]
fn a_worker_stalled_past_its_lease_writes_nothing_when_it_wakes() {
    let pair = Stall::start("stall", 2.0);
    let Stall {
        rt, store, workers, ..
    } = &pair;
    let id = submit_long(pair.api.port, &pair.token);
    let stalled = owner(&running(rt, store, id), workers);
    let signal = |sig: &str| pair.signal(sig, stalled);
    signal("-STOP");
    let taken = wait_job(rt, store, id, Duration::from_secs(60), |j| j.claims == 2);
    assert_ne!(owner(&taken, workers), stalled);
    signal("-CONT");
    let done = wait_job(rt, store, id, Duration::from_secs(180), |j| {
        j.state.is_terminal()
    });
    assert_eq!(done.state, JobState::Succeeded, "{done:?}");
    assert_ne!(
        owner(&done, workers),
        stalled,
        "the result is the other worker's"
    );
    let attempts = rt.block_on(store.attempts(id)).expect("attempts");
    let outcomes: Vec<Option<&str>> = attempts.iter().map(|a| a.outcome.as_deref()).collect();
    assert_eq!(
        outcomes,
        [Some("lease expired"), Some("succeeded")],
        "{attempts:?}"
    );
    says_lease_lost(&workers[stalled]);
}

/// An API process and two single-thread worker processes on a fresh database, for the tests
/// that stop a worker.
struct Stall {
    url: String,
    rt: tokio::runtime::Runtime,
    store: Store,
    token: String,
    api: Proc,
    workers: Vec<Proc>,
}

impl Stall {
    fn start(tag: &str, lease_s: f64) -> Self {
        let url = fracfit_pgtest::database();
        let rt = procs::runtime();
        let store = store(&rt, &url);
        let token = procs::token(&url);
        let api = procs::api(&url, &format!("{tag}-api"));
        let workers = (0..2)
            .map(|k| procs::worker(&url, &format!("{tag}-w{k}"), 1, lease_s))
            .collect();
        Self {
            url,
            rt,
            store,
            token,
            api,
            workers,
        }
    }

    /// Sends `sig` (`-STOP`, `-CONT`) to worker `w`.
    fn signal(&self, sig: &str, w: usize) {
        let ok = std::process::Command::new("kill")
            .args([sig, &self.workers[w].pid().to_string()])
            .status()
            .expect("kill");
        assert!(ok.success(), "kill {sig}");
    }
}

/// Waits until a woken worker says it lost the job (30 s at most).
fn says_lease_lost(worker: &Proc) {
    let start = Instant::now();
    while !worker.log_text().contains("lease lost") {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "{}",
            worker.log_text()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Whether process `pid`'s store session sits idle inside a transaction that has written
/// (holds a row lock): a client stopped between two statements.
fn stalled_in_a_transaction(
    rt: &tokio::runtime::Runtime,
    conn: &mut sqlx::PgConnection,
    pid: u32,
) -> bool {
    let held: i64 = rt
        .block_on(
            sqlx::query_scalar(
                "SELECT count(*) FROM pg_stat_activity WHERE datname = current_database() \
                 AND application_name = $1 AND state = 'idle in transaction' \
                 AND backend_xid IS NOT NULL",
            )
            .bind(format!("fracfit {pid}"))
            .fetch_one(conn),
        )
        .expect("pg_stat_activity");
    held > 0
}

/// Regression (CI of 13f1f08, `a_worker_stalled_past_its_lease_writes_nothing_when_it_wakes`
/// waited 60 s): a worker stopped between two statements of its progress transaction kept
/// the job row locked, and the other worker's lease sweep waited on that lock for good. The
/// job's worker is stopped and woken until it is caught inside a transaction that holds a
/// row; the server must end that transaction (5 s) so the other worker takes the job over,
/// and the woken worker must find it lost.
#[test]
fn regression_a_worker_stopped_inside_a_transaction_does_not_hold_the_job_row() {
    use sqlx::Connection;
    let pair = Stall::start("txstall", 3.0);
    let Stall {
        url,
        rt,
        store,
        token,
        api,
        workers,
    } = &pair;
    let e = procs::upload_synthetic(api.port, token);
    let mut body = procs::long_calibration(e);
    // Many starts: the fit must still be running when the worker is caught (one start
    // converges in about 70 runs, seconds).
    body["max_evals"] = 10_000.into();
    body["starts"] = 64.into();
    let (status, j) =
        procs::post(api.port, "/v1/calibrations", token, None, &body).expect("submit");
    assert_eq!(status, 202, "{j}");
    let id = j["id"].as_i64().expect("id");
    running(rt, store, id);
    let signal = |sig: &str, w: usize| pair.signal(sig, w);
    let mut conn = rt
        .block_on(sqlx::PgConnection::connect(url))
        .expect("connect");
    let start = Instant::now();
    let mut tries = 0;
    // Whoever runs the job is stopped: a lease lost while stopping and waking moves it.
    let (stalled, claims) = loop {
        let j = rt.block_on(store.job(id)).expect("read").expect("job");
        assert_eq!(j.state, JobState::Running, "{j:?}");
        let w = owner(&j, workers);
        signal("-STOP", w);
        std::thread::sleep(Duration::from_millis(20));
        if stalled_in_a_transaction(rt, &mut conn, workers[w].pid()) {
            break (w, j.claims);
        }
        signal("-CONT", w);
        tries += 1;
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the worker was never caught inside a transaction in {tries} tries"
        );
        std::thread::sleep(Duration::from_millis(1 + tries % 7));
    };
    eprintln!("caught inside a transaction after {tries} tries");
    let taken = wait_job(rt, store, id, Duration::from_secs(30), |j| {
        j.claims == claims + 1
    });
    assert_ne!(owner(&taken, workers), stalled);
    signal("-CONT", stalled);
    says_lease_lost(&workers[stalled]);
}
