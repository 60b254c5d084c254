//! `fracfit serve` (API and workers), `fracfit worker` (workers alone), `fracfit token
//! create` and `fracfit migrate-store`.

use std::net::SocketAddr;

use anyhow::Context;
use clap::Args;
use fracfit_server::worker::LeaseOptions;
use fracfit_store::DatabaseUrl;

/// The store, shared by every command that opens one.
#[derive(Debug, Args)]
pub struct DbArg {
    /// The store: `sqlite://PATH` or a bare file path (created if missing; the default), or
    /// `postgres://USER[:PASSWORD]@HOST[:PORT]/DB` for many processes on many machines.
    #[arg(
        long = "database",
        visible_alias = "db",
        env = "FRACFIT_DATABASE_URL",
        default_value = "fracfit.db",
        value_parser = parse_database
    )]
    pub database: DatabaseUrl,
}

fn parse_database(s: &str) -> Result<DatabaseUrl, String> {
    s.parse()
        .map_err(|e: fracfit_store::StoreError| e.to_string())
}

/// How this process's workers hold jobs.
#[derive(Debug, Args)]
pub struct LeaseArg {
    /// A running job whose worker has not renewed its lease for this long (s) goes back to
    /// the queue on another worker (its worker was killed or its machine lost).
    #[arg(long, env = "FRACFIT_LEASE_S", default_value_t = LeaseOptions::default().lease_ms as f64 / 1e3)]
    pub lease_s: f64,
}

impl LeaseArg {
    fn options(&self) -> anyhow::Result<LeaseOptions> {
        if !(self.lease_s.is_finite() && (0.3..=3600.0).contains(&self.lease_s)) {
            anyhow::bail!("--lease-s must lie in [0.3, 3600] s, got {}", self.lease_s);
        }
        Ok(LeaseOptions::with_lease_ms(
            (self.lease_s * 1e3).round() as i64
        ))
    }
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
    /// Worker threads (default: the number of cores; 0: the API alone, with workers in
    /// `fracfit worker` processes).
    #[arg(long, env = "FRACFIT_WORKERS", value_parser = clap::value_parser!(u16).range(0..=256))]
    pub workers: Option<u16>,
    #[command(flatten)]
    pub lease: LeaseArg,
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
    /// An event stream closes after this long (s) and the client reconnects where it left
    /// off, so streams spread over API processes.
    #[arg(long, env = "FRACFIT_MAX_STREAM_S", default_value_t = fracfit_server::api::Limits::default().max_stream_s)]
    pub max_stream_s: f64,
}

/// Arguments of `worker`.
#[derive(Debug, Args)]
pub struct WorkerArgs {
    #[command(flatten)]
    pub db: DbArg,
    /// Worker threads (default: the number of cores).
    #[arg(long, env = "FRACFIT_WORKERS", value_parser = clap::value_parser!(u16).range(1..=256))]
    pub workers: Option<u16>,
    #[command(flatten)]
    pub lease: LeaseArg,
    /// Serve `/healthz` and `/metrics` (only those) on this address.
    #[arg(long, env = "FRACFIT_HEALTH_ADDR")]
    pub health: Option<SocketAddr>,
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

/// Arguments of `migrate-store`.
#[derive(Debug, Args)]
pub struct MigrateArgs {
    /// The store to copy from (`sqlite://PATH`, or a path).
    #[arg(long, value_parser = parse_database)]
    pub from: DatabaseUrl,
    /// The new, empty store to copy into (`postgres://…`).
    #[arg(long, value_parser = parse_database)]
    pub to: DatabaseUrl,
}

fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")
}

fn logging() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,tower_http=info,sqlx=warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
}

fn cores(workers: Option<u16>) -> usize {
    workers.map_or_else(
        || std::thread::available_parallelism().map_or(2, std::num::NonZero::get),
        usize::from,
    )
}

/// Runs the service until SIGTERM or Ctrl-C.
pub fn run(args: &ServeArgs) -> anyhow::Result<()> {
    logging();
    let mut options =
        fracfit_server::ServeOptions::new(args.db.database.clone(), cores(args.workers));
    options.listen = Some(args.addr);
    options.lease = args.lease.options()?;
    options.limits = fracfit_server::api::Limits {
        max_body_bytes: usize::try_from(args.max_body_bytes)?,
        max_points: usize::try_from(args.max_points)?,
        max_particles: args.max_particles as f64,
        max_queued: i64::try_from(args.max_queued)?,
        public_reads: !args.private_reads,
        max_stream_s: stream_s(args.max_stream_s)?,
    };
    runtime()?.block_on(fracfit_server::serve(options))?;
    Ok(())
}

fn stream_s(s: f64) -> anyhow::Result<f64> {
    if !(s.is_finite() && (0.1..=86_400.0).contains(&s)) {
        anyhow::bail!("--max-stream-s must lie in [0.1, 86400] s, got {s}");
    }
    Ok(s)
}

/// Runs workers (no API) until SIGTERM or Ctrl-C.
pub fn worker(args: &WorkerArgs) -> anyhow::Result<()> {
    logging();
    let mut options =
        fracfit_server::ServeOptions::new(args.db.database.clone(), cores(args.workers));
    options.listen = args.health;
    options.health_only = true;
    options.lease = args.lease.options()?;
    runtime()?.block_on(fracfit_server::serve(options))?;
    Ok(())
}

/// Creates an API token, stores its hash and prints it once.
pub fn add_token(args: &TokenArgs) -> anyhow::Result<()> {
    let mut bytes = [0u8; 24];
    getrandom::fill(&mut bytes)
        .map_err(|e| anyhow::anyhow!("no random bytes from the system for a token: {e}"))?;
    let token = hex::encode(bytes);
    runtime()?.block_on(async {
        let store = fracfit_store::Store::connect(&args.db.database).await?;
        store.add_token(&args.name, &token).await
    })?;
    println!("{token}");
    eprintln!(
        "token '{}' stored (hashed) in {}; writes now need 'Authorization: Bearer TOKEN'",
        args.name, args.db.database
    );
    Ok(())
}

/// Copies a whole store into a new one and prints the rows per table.
pub fn migrate(args: &MigrateArgs) -> anyhow::Result<()> {
    let copied = runtime()?.block_on(async {
        let from = fracfit_store::Store::connect(&args.from)
            .await
            .with_context(|| format!("--from {}", args.from))?;
        let to = fracfit_store::Store::connect(&args.to)
            .await
            .with_context(|| format!("--to {}", args.to))?;
        from.copy_into(&to)
            .await
            .with_context(|| format!("copying {} into {}", args.from, args.to))
    })?;
    for (table, rows) in &copied.tables {
        println!("{table:<14} {rows:>8} rows");
    }
    eprintln!("copied {} into {}; ids kept", args.from, args.to);
    Ok(())
}
