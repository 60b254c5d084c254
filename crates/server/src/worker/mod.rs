//! The worker pool: N OS threads do the CPU work off the tokio runtime, so the API stays
//! responsive while every worker is busy. Each claims a job from the store with a lease,
//! keeps the lease alive while it runs the real calibration or simulation, and records
//! progress, the result or the error, every write fenced by its claim. Any number of
//! processes may run workers on one store: a job whose worker dies goes back to the queue
//! when its lease runs out.

mod jobs;
mod lease;

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use fracfit_store::{Job, JobKind, JobOutcome, Store, Written, now_ms};
use tokio::runtime::Handle;

use lease::Hold;
pub use lease::LeaseOptions;

/// Shared between the API and the workers.
#[derive(Debug, Default)]
pub struct Pool {
    /// Cancel flags of the jobs running in this process.
    running: Mutex<HashMap<i64, Arc<AtomicBool>>>,
    /// Set when the server is shutting down.
    pub shutdown: AtomicBool,
    /// Workers busy now.
    pub busy: AtomicUsize,
    /// Workers started.
    pub size: AtomicUsize,
    /// When this process last swept expired leases (Unix ms).
    swept_at_ms: AtomicI64,
    kick: (Mutex<u64>, Condvar),
}

impl Pool {
    /// Wakes an idle worker (a job was queued).
    pub fn kick(&self) {
        if let Ok(mut n) = self.kick.0.lock() {
            *n += 1;
            self.kick.1.notify_all();
        }
    }

    fn wait(&self, poll_ms: u64) {
        if let Ok(n) = self.kick.0.lock() {
            let _ = self.kick.1.wait_timeout(n, Duration::from_millis(poll_ms));
        }
    }

    /// Stops a job running here at its next evaluation.
    pub fn cancel(&self, id: i64) {
        if let Ok(map) = self.running.lock()
            && let Some(flag) = map.get(&id)
        {
            flag.store(true, Ordering::Relaxed);
        }
    }

    /// Asks every running job to stop (shutdown: they are re-queued).
    pub fn stop_all(&self) {
        self.shutdown.store(true, Ordering::Relaxed);
        if let Ok(map) = self.running.lock() {
            for flag in map.values() {
                flag.store(true, Ordering::Relaxed);
            }
        }
        self.kick();
    }

    fn register(&self, id: i64, flag: Arc<AtomicBool>) {
        if let Ok(mut map) = self.running.lock() {
            map.insert(id, flag);
        }
    }

    fn unregister(&self, id: i64) {
        if let Ok(mut map) = self.running.lock() {
            map.remove(&id);
        }
    }

    /// Whether it is time for this process to sweep expired leases (once per poll).
    fn sweep_due(&self, poll_ms: u64) -> bool {
        let now = now_ms();
        let last = self.swept_at_ms.load(Ordering::Relaxed);
        now - last >= poll_ms as i64
            && self
                .swept_at_ms
                .compare_exchange(last, now, Ordering::Relaxed, Ordering::Relaxed)
                .is_ok()
    }
}

/// A worker thread's context.
#[derive(Debug, Clone)]
struct Worker {
    store: Store,
    pool: Arc<Pool>,
    handle: Handle,
    lease: LeaseOptions,
    /// `host:pid:k`, kept in the job's attempt history.
    name: String,
}

/// This machine's name, for worker names.
fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "localhost".into())
}

/// Starts `n` worker threads; they stop after `pool.stop_all()` once their job is done.
pub fn start(
    n: usize,
    store: Store,
    pool: Arc<Pool>,
    handle: Handle,
    lease: LeaseOptions,
) -> Vec<std::thread::JoinHandle<()>> {
    pool.size.store(n, Ordering::Relaxed);
    let host = hostname();
    (0..n)
        .map(|k| {
            let w = Worker {
                store: store.clone(),
                pool: Arc::clone(&pool),
                handle: handle.clone(),
                lease,
                name: format!("{host}:{}:{k}", std::process::id()),
            };
            std::thread::Builder::new()
                .name(format!("fracfit-worker-{k}"))
                .spawn(move || w.work())
                .unwrap_or_else(|e| panic!("cannot start a worker thread: {e}"))
        })
        .collect()
}

impl Worker {
    fn work(&self) {
        while !self.pool.shutdown.load(Ordering::Relaxed) {
            self.sweep();
            // Counted busy before the claim: a job the store shows running must never meet
            // an idle count (`/healthz` read 0 between the claim and the count, under load).
            self.pool.busy.fetch_add(1, Ordering::SeqCst);
            let claimed = self
                .handle
                .block_on(self.store.claim(&self.name, self.lease.lease_ms));
            if let Ok(Some(job)) = &claimed {
                self.run(job);
            }
            self.pool.busy.fetch_sub(1, Ordering::SeqCst);
            match claimed {
                Ok(Some(_)) => {}
                Ok(None) => self.pool.wait(self.lease.poll_ms),
                Err(e) => {
                    tracing::error!(error = %e, "claiming a job failed");
                    self.pool.wait(self.lease.poll_ms);
                }
            }
        }
    }

    /// Puts jobs whose workers died back in the queue (or fails them after their attempts).
    fn sweep(&self) {
        if !self.pool.sweep_due(self.lease.poll_ms) {
            return;
        }
        match self.handle.block_on(self.store.expire_leases()) {
            Ok(r) if r.requeued + r.failed > 0 => tracing::warn!(
                requeued = r.requeued,
                failed = r.failed,
                "jobs whose worker stopped renewing its lease"
            ),
            Ok(_) => {}
            Err(e) => tracing::error!(error = %e, "sweeping expired leases failed"),
        }
    }

    fn run(&self, job: &Job) {
        let span = tracing::info_span!(
            "job",
            id = job.id,
            attempt = job.claims,
            kind = job.kind.as_str()
        );
        let _enter = span.enter();
        tracing::info!(worker = %self.name, "started");
        let hold = Hold::new(job.claim(), self.lease.lease_ms);
        self.pool.register(job.id, Arc::clone(&hold.cancel));
        let keeper = hold.keep(
            &self.store,
            Duration::from_millis(self.lease.heartbeat_ms),
            &self.handle,
        );
        let (store, handle) = (&self.store, &self.handle);
        let outcome = guarded(|| match job.kind {
            JobKind::Calibration => jobs::calibration(store, handle, job, &hold),
            JobKind::Simulation => jobs::simulation(store, handle, job, &hold),
        });
        keeper.abort();
        self.pool.unregister(job.id);
        if hold.lost.load(Ordering::Relaxed) {
            tracing::warn!("ended without writing: the job is another worker's now");
            return;
        }
        self.record(job, &hold, &outcome);
    }

    /// Stores how the run ended (or puts the job back at shutdown), fenced by the claim.
    fn record(&self, job: &Job, hold: &Hold, outcome: &Outcome) {
        let user_cancel = match self.handle.block_on(self.store.cancel_requested(job.id)) {
            Ok(c) => c,
            Err(e) => {
                tracing::error!(error = %e, "cannot read the cancel flag; the lease will expire");
                return;
            }
        };
        let written = match outcome {
            Outcome::Stopped(_) if self.pool.shutdown.load(Ordering::Relaxed) && !user_cancel => {
                tracing::info!("re-queued at shutdown");
                self.handle.block_on(self.store.requeue(hold.claim))
            }
            Outcome::Done(r) => self.finish(hold, JobOutcome::Succeeded(r)),
            Outcome::Failed(e) => self.finish(hold, JobOutcome::Failed(e)),
            Outcome::Incomplete(error, partial) => {
                self.finish(hold, JobOutcome::Incomplete { error, partial })
            }
            Outcome::Stopped(r) => self.finish(hold, JobOutcome::Cancelled(r.as_ref())),
        };
        match written {
            Ok(Written::Held { .. }) => tracing::info!(outcome = outcome.name(), "ended"),
            Ok(Written::Lost) => hold.saw(Written::Lost),
            Err(e) => {
                tracing::error!(error = %e, "storing the outcome failed; the lease will expire")
            }
        }
    }

    fn finish(
        &self,
        hold: &Hold,
        end: JobOutcome<'_>,
    ) -> Result<Written, fracfit_store::StoreError> {
        self.handle.block_on(self.store.finish(hold.claim, end))
    }
}

/// Runs a job body; a panic in it fails the job with the panic's message instead of killing
/// the worker thread and leaving the job `running` until its lease expires.
fn guarded(body: impl FnOnce() -> Outcome) -> Outcome {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(body)).unwrap_or_else(|panic| {
        let why = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "no message".into());
        tracing::error!(panic = %why, "a job body panicked");
        Outcome::Failed(format!(
            "internal error: the run panicked ({why}); it is logged"
        ))
    })
}

/// How a job body ended.
enum Outcome {
    Done(serde_json::Value),
    Failed(String),
    /// Failed after converged steps: the error and the run up to the last of them.
    Incomplete(String, serde_json::Value),
    Stopped(Option<serde_json::Value>),
}

impl Outcome {
    fn name(&self) -> &'static str {
        match self {
            Self::Done(_) => "succeeded",
            Self::Failed(_) | Self::Incomplete(..) => "failed",
            Self::Stopped(_) => "stopped",
        }
    }
}
