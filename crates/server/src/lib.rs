//! The fracfit service: axum routes under `/v1`, a worker pool of OS threads over the SQLite
//! job queue, health, metrics, the OpenAPI document and the dashboard.

pub mod api;
pub mod problem;
pub mod specs;
pub mod worker;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

use axum::Router;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::{StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use fracfit_store::Store;

pub use api::AppState;
use problem::Problem;
use worker::Pool;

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
    /// SQLite file.
    pub database: PathBuf,
    /// Address to listen on.
    pub listen: SocketAddr,
    /// Worker threads.
    pub workers: usize,
    /// Limits and access.
    pub limits: api::Limits,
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
    /// Opens the store, recovers jobs a dead process left running, starts the workers.
    pub async fn start(database: &std::path::Path, workers: usize) -> Result<Self, ServeError> {
        Self::start_with(database, workers, api::Limits::default()).await
    }

    /// [`Service::start`] with limits.
    pub async fn start_with(
        database: &std::path::Path,
        workers: usize,
        limits: api::Limits,
    ) -> Result<Self, ServeError> {
        let store = Store::open(database).await?;
        let recovered = store.recover().await?;
        if recovered.requeued + recovered.failed > 0 {
            tracing::warn!(
                requeued = recovered.requeued,
                failed = recovered.failed,
                "recovered jobs left running by a stopped server"
            );
        }
        let pool = Arc::new(Pool::default());
        let handles = worker::start(
            workers.max(1),
            store.clone(),
            Arc::clone(&pool),
            tokio::runtime::Handle::current(),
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
                limits,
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

/// Serves until SIGTERM or Ctrl-C, then shuts down gracefully.
pub async fn serve(options: ServeOptions) -> Result<(), ServeError> {
    let service = Service::start_with(&options.database, options.workers, options.limits).await?;
    let listener = tokio::net::TcpListener::bind(options.listen).await?;
    tracing::info!(
        address = %listener.local_addr()?,
        database = %options.database.display(),
        workers = options.workers,
        "fracfit serving"
    );
    let app = router(service.state.clone());
    axum::serve(listener, app)
        .with_graceful_shutdown(shutdown_signal())
        .await?;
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
