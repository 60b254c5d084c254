//! The fracfit service: axum routes under `/v1`, a worker pool of OS threads over the store's
//! job queue (SQLite or PostgreSQL), health, metrics, the OpenAPI document and the dashboard.
//! API and workers may run in one process or in many, on many machines sharing PostgreSQL.

pub mod api;
pub mod notices;
pub mod problem;
pub mod specs;
pub mod worker;

use std::net::SocketAddr;
use std::sync::Arc;

use axum::Router;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use fracfit_store::{DatabaseUrl, Store};

pub use api::AppState;
use problem::Problem;
use worker::{LeaseOptions, Pool};

/// Every route, as (method, path) — the OpenAPI test checks each is described.
pub const ROUTES: [(&str, &str); 15] = [
    ("post", "/v1/experiments"),
    ("get", "/v1/experiments"),
    ("get", "/v1/experiments/{id}"),
    ("post", "/v1/calibrations"),
    ("get", "/v1/calibrations/{id}"),
    ("get", "/v1/calibrations/{id}/events"),
    ("post", "/v1/calibrations/{id}/cancel"),
    ("post", "/v1/simulations"),
    ("get", "/v1/simulations/{id}"),
    ("post", "/v1/simulations/{id}/cancel"),
    ("get", "/v1/jobs"),
    ("get", "/v1/openapi.json"),
    ("get", "/healthz"),
    ("get", "/metrics"),
    ("get", "/"),
];

/// The router over a store and a pool.
pub fn router(state: AppState) -> Router {
    Router::new()
        .route(
            "/v1/experiments",
            post(api::upload_experiment).get(api::list_experiments),
        )
        .route("/v1/experiments/{id}", get(api::get_experiment))
        .route("/v1/calibrations", post(api::submit_calibration))
        .route("/v1/calibrations/{id}", get(api::get_calibration))
        .route("/v1/calibrations/{id}/events", get(api::calibration_events))
        .route(
            "/v1/calibrations/{id}/cancel",
            post(api::cancel_calibration),
        )
        .route("/v1/simulations", post(api::submit_simulation))
        .route("/v1/simulations/{id}", get(api::get_simulation))
        .route("/v1/simulations/{id}/cancel", post(api::cancel_simulation))
        .route("/v1/jobs", get(api::list_jobs))
        .route("/v1/openapi.json", get(api::openapi))
        .route("/healthz", get(api::healthz))
        .route("/metrics", get(api::metrics))
        .route("/", get(dashboard))
        .fallback(api::not_found)
        .method_not_allowed_fallback(api::method_not_allowed)
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
        .layer(DefaultBodyLimit::max(state.limits.max_body_bytes))
        .layer(tower_http::trace::TraceLayer::new_for_http())
        .with_state(state)
}

/// Paths any client may read: health, metrics, the spec and the dashboard page itself.
pub const ALWAYS_OPEN: [&str; 4] = ["/healthz", "/metrics", "/v1/openapi.json", "/"];

/// Writes need `Authorization: Bearer TOKEN` (`fracfit token create --name NAME`); reads too
/// unless the server was started with public reads (the default).
async fn require_token(State(app): State<AppState>, request: Request, next: Next) -> Response {
    let read = request.method() == axum::http::Method::GET;
    if read && (app.limits.public_reads || ALWAYS_OPEN.contains(&request.uri().path())) {
        return next.run(request).await;
    }
    let token = request
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::to_string);
    let valid = match &token {
        Some(t) => match app.store.token_valid(t).await {
            Ok(v) => v,
            Err(e) => return Problem::from(e).into_response(),
        },
        None => false,
    };
    if valid {
        return next.run(request).await;
    }
    let detail = match (token, app.store.tokens_exist().await.unwrap_or(false)) {
        (_, false) => "no API token exists yet: create one with `fracfit token create --name NAME`",
        (None, true) => "this request needs 'Authorization: Bearer TOKEN'",
        (Some(_), true) => "the token is not valid",
    };
    let mut p = Problem::new(StatusCode::UNAUTHORIZED, "unauthorized", detail);
    p.errors.push(problem::FieldError {
        field: "Authorization".into(),
        line: None,
        message: detail.into(),
    });
    p.into_response()
}

/// The dashboard page.
async fn dashboard() -> Response {
    (
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        DASHBOARD_HTML,
    )
        .into_response()
}

/// The dashboard (embedded, no CDN).
pub const DASHBOARD_HTML: &str = include_str!("../assets/index.html");

/// How to run the service.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// The store: a SQLite file or a PostgreSQL URL.
    pub database: DatabaseUrl,
    /// Address to listen on (`None`: a worker process with no HTTP at all).
    pub listen: Option<SocketAddr>,
    /// Worker threads in this process (0: the API alone).
    pub workers: usize,
    /// Limits and access.
    pub limits: api::Limits,
    /// Leases of the jobs this process's workers run.
    pub lease: LeaseOptions,
    /// Serve only `/healthz` and `/metrics` (a worker process's small port).
    pub health_only: bool,
}

impl ServeOptions {
    /// API and workers on `database` with the default limits and leases.
    pub fn new(database: DatabaseUrl, workers: usize) -> Self {
        Self {
            database,
            listen: None,
            workers,
            limits: api::Limits::default(),
            lease: LeaseOptions::default(),
            health_only: false,
        }
    }
}

/// Errors of the service's start.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// The store.
    #[error(transparent)]
    Store(#[from] fracfit_store::StoreError),
    /// The socket.
    #[error("cannot listen: {0}")]
    Io(#[from] std::io::Error),
}

/// A started service: its state and worker threads.
#[derive(Debug)]
pub struct Service {
    /// Shared state.
    pub state: AppState,
    workers: Vec<std::thread::JoinHandle<()>>,
}

impl Service {
    /// A service on the SQLite file at `database`: API and `workers` workers.
    pub async fn start(database: &std::path::Path, workers: usize) -> Result<Self, ServeError> {
        Self::start_with(database, workers, api::Limits::default()).await
    }

    /// [`Service::start`] with limits.
    pub async fn start_with(
        database: &std::path::Path,
        workers: usize,
        limits: api::Limits,
    ) -> Result<Self, ServeError> {
        let mut options = ServeOptions::new(DatabaseUrl::Sqlite(database.to_path_buf()), workers);
        options.limits = limits;
        Self::open(&options).await
    }

    /// Opens the store and starts this process's workers (none with `workers: 0`). Jobs a
    /// dead process left running go back to the queue when their lease runs out: the
    /// workers of every process sweep for them.
    pub async fn open(options: &ServeOptions) -> Result<Self, ServeError> {
        let store = Store::connect(&options.database).await?;
        let pool = Arc::new(Pool::default());
        let hub = Arc::new(notices::Hub::new(store.backend()));
        tokio::spawn(notices::listen(
            store.clone(),
            Arc::clone(&pool),
            Arc::clone(&hub),
        ));
        let handles = worker::start(
            options.workers,
            store.clone(),
            Arc::clone(&pool),
            tokio::runtime::Handle::current(),
            options.lease,
        );
        if !store.tokens_exist().await? {
            tracing::warn!(
                "no API token yet: writes are refused until `fracfit token create --name NAME`"
            );
        }
        Ok(Self {
            state: AppState {
                store,
                workers: pool,
                limits: options.limits,
                events: hub,
            },
            workers: handles,
        })
    }

    /// Stops the workers: running jobs stop at their next evaluation and go back to the
    /// queue; waits for the threads.
    pub async fn stop(self) {
        self.state.workers.stop_all();
        let workers = self.workers;
        let _ = tokio::task::spawn_blocking(move || {
            for w in workers {
                let _ = w.join();
            }
        })
        .await;
    }
}

/// Only health and metrics: a worker process's optional port.
pub fn health_router(state: AppState) -> Router {
    Router::new()
        .route("/healthz", get(api::healthz))
        .route("/metrics", get(api::metrics))
        .fallback(api::not_found)
        .with_state(state)
}

/// Serves until SIGTERM or Ctrl-C, then shuts down gracefully.
pub async fn serve(options: ServeOptions) -> Result<(), ServeError> {
    let service = Service::open(&options).await?;
    tracing::info!(
        database = %options.database,
        workers = options.workers,
        lease_ms = options.lease.lease_ms,
        "fracfit started"
    );
    match options.listen {
        Some(addr) => {
            let listener = tokio::net::TcpListener::bind(addr).await?;
            tracing::info!(address = %listener.local_addr()?, "listening");
            let app = if options.health_only {
                health_router(service.state.clone())
            } else {
                router(service.state.clone())
            };
            axum::serve(listener, app)
                .with_graceful_shutdown(shutdown_signal())
                .await?;
        }
        None => shutdown_signal().await,
    }
    tracing::info!("stopping workers; running jobs go back to the queue");
    service.stop().await;
    Ok(())
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        () = ctrl_c => {},
        () = term => {},
    }
}
