//! The store's behaviour, every test on both backends: a SQLite file and a throwaway
//! PostgreSQL cluster (`fracfit_pgtest`), through the same `Store` API.

use std::time::Duration;

use fracfit_store::{
    Backend, DatabaseUrl, JobKind, JobOutcome, JobState, NewExperiment, NewJob, ProgressEvent,
    Store, StoreError, Written,
};
use serde_json::json;

/// A new, empty store on `backend`.
async fn fresh(backend: Backend) -> Store {
    let url = match backend {
        Backend::Sqlite => DatabaseUrl::Sqlite(std::env::temp_dir().join(format!(
            "fracfit-store-{}-{}-{}.db",
            std::process::id(),
            fracfit_store::now_ms(),
            fracfit_pgtest::free_port().expect("a unique number")
        ))),
        Backend::Postgres => DatabaseUrl::Postgres(fracfit_pgtest::database()),
    };
    Store::connect(&url).await.expect("store opens")
}

/// One test body, run as `NAME::sqlite` and `NAME::postgres`.
macro_rules! both {
    ($name:ident, $body:ident) => {
        mod $name {
            #[tokio::test(flavor = "multi_thread", worker_threads = 4)]
            async fn sqlite() {
                super::$body(super::fresh(fracfit_store::Backend::Sqlite).await).await;
            }
            #[tokio::test(flavor = "multi_thread", worker_threads = 4)]
            async fn postgres() {
                super::$body(super::fresh(fracfit_store::Backend::Postgres).await).await;
            }
        }
    };
}

fn job<'a>(spec: &'a serde_json::Value, key: Option<&'a str>, room: Option<i64>) -> NewJob<'a> {
    NewJob {
        kind: JobKind::Simulation,
        experiment_id: None,
        scene_id: None,
        spec,
        idempotency_key: key,
        max_attempts: 2,
        max_queued: room,
    }
}

async fn count(store: &Store, state: JobState) -> i64 {
    let counts = store.counts().await.expect("counts");
    counts.iter().find(|(s, _)| *s == state).map_or(0, |c| c.1)
}

/// The room check is part of the insert: 16 concurrent submissions against room for two
/// queue two and are refused as full, never a third; a key already queued still gets its
/// job when the queue is full. (The API checked the room, then inserted: submissions
/// racing between the two could pass the check together.)
async fn queue_limit(store: Store) {
    let spec = json!({"scene": "dct_homogeneous"});
    let (keyed, created) = store
        .enqueue(job(&spec, Some("k"), Some(2)))
        .await
        .expect("first");
    assert!(created);
    let tasks: Vec<_> = (0..16)
        .map(|_| {
            let (store, spec) = (store.clone(), spec.clone());
            tokio::spawn(async move { store.enqueue(job(&spec, None, Some(2))).await.map(|j| j.1) })
        })
        .collect();
    let (mut ok, mut full) = (0, 0);
    for t in tasks {
        match t.await.expect("task") {
            Ok(true) => ok += 1,
            Err(StoreError::QueueFull(2)) => full += 1,
            other => panic!("unexpected {other:?}"),
        }
    }
    assert_eq!((ok, full), (1, 15));
    assert_eq!(count(&store, JobState::Queued).await, 2);
    let (again, created) = store
        .enqueue(job(&spec, Some("k"), Some(2)))
        .await
        .expect("retry");
    assert_eq!((again.id, created), (keyed.id, false));
}
both!(
    regression_the_queue_limit_was_checked_apart_from_the_insert,
    queue_limit
);

/// Twenty concurrent submissions with one idempotency key queue one job and all get it.
async fn one_key_one_job(store: Store) {
    let spec = json!({"scene": "seb_gregoire2013"});
    let tasks: Vec<_> = (0..20)
        .map(|_| {
            let (store, spec) = (store.clone(), spec.clone());
            tokio::spawn(async move { store.enqueue(job(&spec, Some("same"), None)).await })
        })
        .collect();
    let mut ids = Vec::new();
    let mut created = 0;
    for t in tasks {
        let (j, new) = t.await.expect("task").expect("enqueue");
        ids.push(j.id);
        created += usize::from(new);
    }
    ids.dedup();
    assert_eq!((ids.len(), created), (1, 1), "{ids:?}");
}
both!(
    concurrent_submissions_with_one_key_queue_one_job,
    one_key_one_job
);

/// Three claimers draining 60 jobs take each exactly once, and each claim is recorded as
/// an attempt of its worker.
async fn claims(store: Store) {
    let spec = json!({});
    for _ in 0..60 {
        store.enqueue(job(&spec, None, None)).await.expect("queued");
    }
    let tasks: Vec<_> = (0..3)
        .map(|w| {
            let store = store.clone();
            tokio::spawn(async move {
                let mut got = Vec::new();
                while let Some(j) = store.claim(&format!("w{w}"), 60_000).await.expect("claim") {
                    assert_eq!(j.worker.as_deref(), Some(format!("w{w}").as_str()));
                    got.push(j.id);
                }
                got
            })
        })
        .collect();
    let mut all = Vec::new();
    for t in tasks {
        all.extend(t.await.expect("claimer"));
    }
    let n = all.len();
    all.sort_unstable();
    all.dedup();
    assert_eq!((n, all.len()), (60, 60), "a job was claimed twice");
    let attempts = store.attempts(all[0]).await.expect("attempts");
    assert_eq!(attempts.len(), 1);
    assert_eq!(attempts[0].attempt, 1);
    assert_eq!(attempts[0].outcome, None);
}
both!(concurrent_claimers_take_each_job_once, claims);

/// A worker whose lease ran out loses the job: the job is queued again with one attempt
/// counted, another worker takes it, and every write of the first (progress, heartbeat,
/// finish) is refused as `Lost` and changes nothing. After `max_attempts` expiries the job
/// fails, saying why; the attempt history tells the whole story.
async fn leases(store: Store) {
    let spec = json!({});
    let (queued, _) = store.enqueue(job(&spec, None, None)).await.expect("queued");
    let first = store.claim("dead", 1).await.expect("claim").expect("a job");
    let stale = first.claim();
    tokio::time::sleep(Duration::from_millis(20)).await;
    let r = store.expire_leases().await.expect("expire");
    assert_eq!((r.requeued, r.failed), (1, 0));
    let second = store
        .claim("alive", 60_000)
        .await
        .expect("claim")
        .expect("again");
    assert_eq!(
        (second.id, second.claims, second.attempts),
        (queued.id, 2, 1)
    );
    let event = ProgressEvent {
        store_event: true,
        iteration: Some(1),
        evaluations: Some(1),
        best_cost: Some(1.0),
        payload: json!({"from": "the dead worker"}),
    };
    assert_eq!(
        store.progress(stale, 60_000, &event).await.expect("p"),
        Written::Lost
    );
    assert_eq!(
        store.heartbeat(stale, 60_000).await.expect("h"),
        Written::Lost
    );
    let done = json!({"by": "dead"});
    let lost = store
        .finish(stale, JobOutcome::Succeeded(&done))
        .await
        .expect("f");
    assert_eq!(lost, Written::Lost);
    assert!(store.events(queued.id, 0).await.expect("events").is_empty());
    let now = store.job(queued.id).await.expect("job").expect("exists");
    assert_eq!((now.state, now.progress.clone()), (JobState::Running, None));
    // The live worker's lease expires too: its second expiry uses up max_attempts = 2.
    let held = store.heartbeat(second.claim(), 1).await.expect("renew");
    assert_eq!(
        held,
        Written::Held {
            cancel_requested: false
        }
    );
    tokio::time::sleep(Duration::from_millis(20)).await;
    let r = store.expire_leases().await.expect("expire");
    assert_eq!((r.requeued, r.failed), (0, 1));
    let failed = store.job(queued.id).await.expect("job").expect("exists");
    assert_eq!((failed.state, failed.attempts), (JobState::Failed, 2));
    assert!(
        failed.error.as_deref().is_some_and(|e| e.contains("lease")),
        "{failed:?}"
    );
    let history = store.attempts(queued.id).await.expect("attempts");
    let told: Vec<(&str, Option<&str>)> = history
        .iter()
        .map(|a| (a.worker.as_str(), a.outcome.as_deref()))
        .collect();
    assert_eq!(
        told,
        [
            ("dead", Some("lease expired")),
            ("alive", Some("lease expired"))
        ]
    );
}
both!(an_expired_lease_requeues_and_fences_the_old_worker, leases);

/// Progress renews the lease and reports a cancel asked for through any process; a queued
/// job is cancelled at once; finish closes the attempt.
async fn progress_and_cancel(store: Store) {
    let spec = json!({});
    let (a, _) = store.enqueue(job(&spec, None, None)).await.expect("a");
    let (b, _) = store.enqueue(job(&spec, None, None)).await.expect("b");
    let running = store.claim("w", 60_000).await.expect("claim").expect("a");
    assert_eq!(running.id, a.id);
    let event = ProgressEvent {
        store_event: true,
        iteration: Some(3),
        evaluations: Some(7),
        best_cost: Some(0.25),
        payload: json!({"iteration": 3}),
    };
    let held = |cancel_requested| Written::Held { cancel_requested };
    let w = store.progress(running.claim(), 60_000, &event).await;
    assert_eq!(w.expect("progress"), held(false));
    let cancelled = store.cancel(b.id).await.expect("cancel").expect("b");
    assert_eq!(cancelled.state, JobState::Cancelled);
    let flagged = store.cancel(a.id).await.expect("cancel").expect("a");
    assert_eq!(
        (flagged.state, flagged.cancel_requested),
        (JobState::Running, true)
    );
    let w = store.progress(running.claim(), 60_000, &event).await;
    let w = w.expect("progress");
    assert_eq!(w, held(true));
    assert!(w.should_stop());
    let events = store.events(a.id, 0).await.expect("events");
    assert_eq!(events.len(), 2);
    assert_eq!(events[0].best_cost, Some(0.25));
    assert_eq!(
        store.events(a.id, events[0].id).await.expect("after").len(),
        1
    );
    let end = store
        .finish(running.claim(), JobOutcome::Cancelled(None))
        .await
        .expect("end");
    assert!(matches!(end, Written::Held { .. }));
    let history = store.attempts(a.id).await.expect("attempts");
    assert_eq!(history[0].outcome.as_deref(), Some("cancelled"));
    assert!(store.claim("w", 60_000).await.expect("claim").is_none());
}
both!(progress_renews_and_carries_cancels, progress_and_cancel);

/// Identical concurrent uploads store one experiment; scenes dedupe by content; tokens are
/// kept hashed.
async fn experiments_scenes_tokens(store: Store) {
    let original = b"cmod_mm\tforce_kn\n0\t0\n0.1\t1\n".to_vec();
    let tasks: Vec<_> = (0..10)
        .map(|_| {
            let (store, original) = (store.clone(), original.clone());
            tokio::spawn(async move {
                store
                    .insert_experiment(NewExperiment {
                        name: "lab",
                        content_type: "text/tab-separated-values",
                        original: &original,
                        curve: json!({"cmod_mm": [0, 0.1]}),
                        summary: json!({"points": 2}),
                    })
                    .await
            })
        })
        .collect();
    let mut ids = Vec::new();
    for t in tasks {
        ids.push(t.await.expect("task").expect("insert").0.id);
    }
    ids.dedup();
    assert_eq!(ids.len(), 1);
    assert_eq!(
        store.experiment_original(ids[0]).await.expect("o"),
        Some(original)
    );
    let s1 = store.insert_scene(&json!({"a": 1})).await.expect("scene");
    assert_eq!(
        store.insert_scene(&json!({"a": 1})).await.expect("again"),
        s1
    );
    assert_eq!(store.scene(s1).await.expect("scene"), Some(json!({"a": 1})));
    assert!(!store.tokens_exist().await.expect("none"));
    store.add_token("lab", "secret").await.expect("token");
    assert!(store.token_valid("secret").await.expect("valid"));
    assert!(!store.token_valid("other").await.expect("invalid"));
    assert!(
        !store
            .token_hashes()
            .await
            .expect("hashes")
            .contains(&"secret".to_string())
    );
    let [e, s, j, v, t] = store.table_counts().await.expect("counts");
    assert_eq!((e, s, j, v, t), (1, 1, 0, 0, 1));
    assert!(store.durations().await.expect("durations").is_empty());
}
both!(uploads_scenes_and_tokens, experiments_scenes_tokens);

/// PostgreSQL announces queued jobs, progress and cancels to listeners in other connections; SQLite
/// has no listener (its workers poll).
async fn notifications(store: Store) {
    let listener = store.listen().await.expect("listen");
    let Some(mut listener) = listener else {
        assert_eq!(store.backend(), Backend::Sqlite);
        return;
    };
    let spec = json!({});
    let (queued, _) = store.enqueue(job(&spec, None, None)).await.expect("queued");
    let n = tokio::time::timeout(Duration::from_secs(10), listener.recv()).await;
    assert_eq!(
        n.expect("in time").expect("notice"),
        fracfit_store::Notice::JobQueued
    );
    let running = store.claim("w", 60_000).await.expect("claim").expect("job");
    let event = ProgressEvent {
        store_event: true,
        iteration: Some(1),
        evaluations: Some(1),
        best_cost: None,
        payload: json!({}),
    };
    let w = store.progress(running.claim(), 60_000, &event).await;
    assert!(matches!(w, Ok(Written::Held { .. })));
    let n = tokio::time::timeout(Duration::from_secs(10), listener.recv()).await;
    let notice = n.expect("in time").expect("notice");
    assert_eq!(notice, fracfit_store::Notice::Progress(queued.id));
    store.cancel(queued.id).await.expect("cancel");
    let n = tokio::time::timeout(Duration::from_secs(10), listener.recv()).await;
    assert_eq!(
        n.expect("in time").expect("notice"),
        fracfit_store::Notice::Cancel(queued.id)
    );
}
both!(
    queued_jobs_progress_and_cancels_are_announced,
    notifications
);

/// `migrate-store`: every row of one store, ids kept, into a new one of the other backend;
/// ids continue after the copied ones; a destination with rows is refused.
async fn copy(store: Store) {
    let spec = json!({"n": 1});
    let (a, _) = store
        .enqueue(job(&spec, Some("k1"), None))
        .await
        .expect("a");
    let (b, _) = store.enqueue(job(&spec, None, None)).await.expect("b");
    let claimed = store.claim("w", 60_000).await.expect("claim").expect("a");
    let event = ProgressEvent {
        store_event: true,
        iteration: Some(1),
        evaluations: Some(2),
        best_cost: Some(0.5),
        payload: json!({"i": 1}),
    };
    store
        .progress(claimed.claim(), 60_000, &event)
        .await
        .expect("p");
    let result = json!({"ok": true});
    store
        .finish(claimed.claim(), JobOutcome::Succeeded(&result))
        .await
        .expect("f");
    store.add_token("lab", "t").await.expect("token");
    let other = match store.backend() {
        Backend::Sqlite => Backend::Postgres,
        Backend::Postgres => Backend::Sqlite,
    };
    let dest = fresh(other).await;
    let copied = store.copy_into(&dest).await.expect("copy");
    let rows: u64 = copied.tables.iter().map(|t| t.1).sum();
    assert_eq!(rows, 2 + 1 + 1 + 1, "{copied:?}");
    assert_eq!(
        dest.job(a.id).await.expect("a"),
        store.job(a.id).await.expect("a")
    );
    assert_eq!(
        dest.job(b.id).await.expect("b"),
        store.job(b.id).await.expect("b")
    );
    assert_eq!(
        dest.events(a.id, 0).await.expect("e"),
        store.events(a.id, 0).await.expect("e")
    );
    assert_eq!(
        dest.attempts(a.id).await.expect("h"),
        store.attempts(a.id).await.expect("h")
    );
    assert!(dest.token_valid("t").await.expect("token"));
    let (c, _) = dest.enqueue(job(&spec, None, None)).await.expect("c");
    assert!(
        c.id > b.id,
        "ids go on after the copied ones: {} after {}",
        c.id,
        b.id
    );
    match store.copy_into(&dest).await {
        Err(StoreError::NotEmpty(n)) => assert!(n > 0),
        other => panic!("copy into a store with rows: {other:?}"),
    }
}
both!(history_moves_between_backends_with_ids_kept, copy);
