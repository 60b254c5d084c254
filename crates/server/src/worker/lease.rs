//! A worker's hold on a running job: the lease it renews and the flags its job body reads.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use fracfit_store::{Claim, ProgressEvent, Store, Written};
use tokio::runtime::Handle;

/// How long a claim holds, how often it is renewed and how often idle workers look at the
/// queue. The one definition of these defaults (the CLI's `--lease-s` sets `lease_ms`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LeaseOptions {
    /// A job whose worker has not renewed its lease for this long goes back to the queue.
    pub lease_ms: i64,
    /// How often a running job's lease is renewed (and its cancel flag read): a third of
    /// the lease at most, so two missed beats do not lose it.
    pub heartbeat_ms: u64,
    /// How often an idle worker looks at the queue without a wake-up (other processes on
    /// SQLite; a missed notice on PostgreSQL), and expired leases are swept.
    pub poll_ms: u64,
}

impl Default for LeaseOptions {
    fn default() -> Self {
        Self::with_lease_ms(30_000)
    }
}

impl LeaseOptions {
    /// A lease of `lease_ms`, renewed every sixth of it (1 s at least, 5 s at most), with a
    /// poll every two seconds.
    pub fn with_lease_ms(lease_ms: i64) -> Self {
        let beat = (lease_ms / 6)
            .clamp(1_000, 5_000)
            .min(lease_ms / 3)
            .max(100);
        Self {
            lease_ms,
            heartbeat_ms: beat as u64,
            poll_ms: 2_000,
        }
    }
}

/// One running job as its worker holds it.
#[derive(Debug, Clone)]
pub(crate) struct Hold {
    /// The claim every write names.
    pub claim: Claim,
    /// The lease each write renews.
    pub lease_ms: i64,
    /// Set to stop the job at its next evaluation: a cancel, a lost lease or shutdown.
    pub cancel: Arc<AtomicBool>,
    /// Set when the job is no longer this worker's.
    pub lost: Arc<AtomicBool>,
}

impl Hold {
    pub fn new(claim: Claim, lease_ms: i64) -> Self {
        Self {
            claim,
            lease_ms,
            cancel: Arc::new(AtomicBool::new(false)),
            lost: Arc::new(AtomicBool::new(false)),
        }
    }

    /// Acts on what a fenced write found.
    pub fn saw(&self, written: Written) {
        match written {
            Written::Held {
                cancel_requested: true,
            } => self.cancel.store(true, Ordering::Relaxed),
            Written::Held { .. } => {}
            Written::Lost => {
                if !self.lost.swap(true, Ordering::Relaxed) {
                    tracing::warn!(
                        job = self.claim.job_id,
                        attempt = self.claim.attempt,
                        "lease lost: another worker has the job; this run stops and writes nothing"
                    );
                }
                self.cancel.store(true, Ordering::Relaxed);
            }
        }
    }

    /// Records progress (renewing the lease); a store error is logged and the run goes on
    /// (the heartbeat keeps the lease while the store is back within it).
    pub async fn progress(&self, store: &Store, event: &ProgressEvent) {
        match store.progress(self.claim, self.lease_ms, event).await {
            Ok(w) => self.saw(w),
            Err(e) => tracing::warn!(error = %e, "progress not stored"),
        }
    }

    /// Renews the lease every `every` until aborted; reads the cancel flag each time.
    pub fn keep(
        &self,
        store: &Store,
        every: Duration,
        handle: &Handle,
    ) -> tokio::task::JoinHandle<()> {
        let (hold, store) = (self.clone(), store.clone());
        handle.spawn(async move {
            loop {
                tokio::time::sleep(every).await;
                match store.heartbeat(hold.claim, hold.lease_ms).await {
                    Ok(w) => hold.saw(w),
                    Err(e) => tracing::warn!(error = %e, "heartbeat not stored"),
                }
                if hold.lost.load(Ordering::Relaxed) {
                    return;
                }
            }
        })
    }
}
