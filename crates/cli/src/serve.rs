//! `fracfit serve`: the REST API, the worker pool and the dashboard; `fracfit token create`.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

/// The database file, shared by `serve` and `token`.
#[derive(Debug, Args)]
pub struct DbArg {
    /// SQLite database file (created if missing).
    #[arg(
        long,
        visible_alias = "database",
        env = "FRACFIT_DB",
        default_value = "fracfit.db"
    )]
    pub db: PathBuf,
}

/// Arguments of `serve` (each also from a `FRACFIT_*` environment variable).
#[derive(Debug, Args)]
pub struct ServeArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// Address to listen on.
    #[arg(
        long,
        visible_alias = "listen",
        env = "FRACFIT_ADDR",
        default_value = "127.0.0.1:8080"
    )]
    pub addr: SocketAddr,
    /// Worker threads (default: the number of cores).
    #[arg(long, env = "FRACFIT_WORKERS", value_parser = clap::value_parser!(u16).range(1..=256))]
    pub workers: Option<u16>,
    /// Largest request body (bytes).
    #[arg(long, env = "FRACFIT_MAX_BODY_BYTES", default_value_t = 20 * 1024 * 1024,
          value_parser = clap::value_parser!(u64).range(1024..=1_073_741_824))]
    pub max_body_bytes: u64,
    /// Most points in an uploaded curve.
    #[arg(long, env = "FRACFIT_MAX_POINTS", default_value_t = 1_000_000,
          value_parser = clap::value_parser!(u64).range(20..=100_000_000))]
    pub max_points: u64,
    /// Most particles in a submitted scene (estimated from its area and radius).
    #[arg(long, env = "FRACFIT_MAX_PARTICLES", default_value_t = 150_000,
          value_parser = clap::value_parser!(u64).range(100..=10_000_000))]
    pub max_particles: u64,
    /// Most queued jobs before submissions get 503.
    #[arg(long, env = "FRACFIT_MAX_QUEUED", default_value_t = 1000,
          value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    pub max_queued: u64,
    /// Reads need a token too (default: reads are open, writes need one).
    #[arg(long, env = "FRACFIT_PRIVATE_READS")]
    pub private_reads: bool,
}

/// Arguments of `token create`.
#[derive(Debug, Args)]
pub struct TokenArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// A name for the token (who uses it).
    #[arg(long)]
    pub name: String,
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")
}

/// Runs the service until SIGTERM or Ctrl-C.
pub fn run(args: &ServeArgs) -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,tower_http=info,sqlx=warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let workers = args.workers.map_or_else(
        || std::thread::available_parallelism().map_or(2, std::num::NonZero::get),
        usize::from,
    );
    let limits = fracfit_server::api::Limits {
        max_body_bytes: usize::try_from(args.max_body_bytes)?,
        max_points: usize::try_from(args.max_points)?,
        max_particles: args.max_particles as f64,
        max_queued: i64::try_from(args.max_queued)?,
        public_reads: !args.private_reads,
    };
    runtime()?.block_on(fracfit_server::serve(fracfit_server::ServeOptions {
        database: args.db.db.clone(),
        listen: args.addr,
        workers,
        limits,
    }))?;
    Ok(())
}

/// Creates an API token, stores its hash and prints it once.
pub fn add_token(args: &TokenArgs) -> anyhow::Result<()> {
    let mut bytes = [0u8; 24];
    getrandom::fill(&mut bytes)
        .map_err(|e| anyhow::anyhow!("no random bytes from the system for a token: {e}"))?;
    let token = hex::encode(bytes);
    runtime()?.block_on(async {
        let store = fracfit_store::Store::open(&args.db.db).await?;
        store.add_token(&args.name, &token).await
    })?;
    println!("{token}");
    eprintln!(
        "token '{}' stored (hashed) in {}; writes now need 'Authorization: Bearer TOKEN'",
        args.name,
        args.db.db.display()
    );
    Ok(())
}
