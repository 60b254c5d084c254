//! Notices from other processes, one listener per process (PostgreSQL's `LISTEN/NOTIFY`): a
//! queued job wakes this process's idle workers, a cancel stops the job if it runs here, and
//! new progress wakes this process's event streams of that job. On SQLite there is no
//! listener: workers and streams look at the store at their poll interval.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use fracfit_store::{Backend, Notice, Store};
use tokio::sync::broadcast;

use crate::worker::Pool;

/// Fans progress notices out to this process's event streams.
#[derive(Debug)]
pub struct Hub {
    tx: broadcast::Sender<i64>,
    /// How long a stream waits for a notice before it looks at the store anyway.
    pub fallback: Duration,
}

impl Hub {
    /// A hub for a store on `backend`: streams poll every 300 ms on SQLite (no notices) and
    /// every 5 s on PostgreSQL (in case a notice was lost with a connection).
    pub fn new(backend: Backend) -> Self {
        Self {
            tx: broadcast::channel(1024).0,
            fallback: match backend {
                Backend::Sqlite => Duration::from_millis(300),
                Backend::Postgres => Duration::from_secs(5),
            },
        }
    }

    /// Notices of jobs with new progress, from now on.
    pub fn subscribe(&self) -> broadcast::Receiver<i64> {
        self.tx.subscribe()
    }
}

/// Waits until job `id` has news, or `hub.fallback` has passed.
pub(crate) async fn news_of(rx: &mut broadcast::Receiver<i64>, id: i64, fallback: Duration) {
    let deadline = tokio::time::sleep(fallback);
    tokio::pin!(deadline);
    loop {
        tokio::select! {
            () = &mut deadline => return,
            got = rx.recv() => match got {
                Ok(n) if n == id => return,
                Ok(_) => {}
                // Missed notices: look at the store now.
                Err(broadcast::error::RecvError::Lagged(_)) => return,
                Err(broadcast::error::RecvError::Closed) => {
                    (&mut deadline).await;
                    return;
                }
            },
        }
    }
}

/// Listens until shutdown (PostgreSQL only; returns at once on SQLite).
pub(crate) async fn listen(store: Store, pool: Arc<Pool>, hub: Arc<Hub>) {
    let mut listener = loop {
        match store.listen().await {
            Ok(Some(l)) => break l,
            Ok(None) => return,
            Err(e) => {
                tracing::warn!(error = %e, "cannot listen for notices; retrying in 5 s");
                tokio::time::sleep(Duration::from_secs(5)).await;
            }
        }
    };
    while !pool.shutdown.load(Ordering::Relaxed) {
        match listener.recv().await {
            Ok(Notice::JobQueued) => pool.kick(),
            Ok(Notice::Cancel(id)) => pool.cancel(id),
            Ok(Notice::Progress(id)) => {
                // No stream of this job in this process is not an error.
                let _ = hub.tx.send(id);
            }
            Err(e) => {
                // Notices sent while disconnected are gone: look at the queue once.
                tracing::warn!(error = %e, "notice listener failed; reconnecting");
                tokio::time::sleep(Duration::from_secs(1)).await;
                pool.kick();
            }
        }
    }
}
