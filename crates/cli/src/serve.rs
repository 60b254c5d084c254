//! `fracfit serve`: the REST API, the worker pool and the dashboard; `fracfit token add`.

use std::net::SocketAddr;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

/// Arguments of `serve`.
#[derive(Debug, Args)]
pub struct ServeArgs {
    /// SQLite database file (created if missing).
    #[arg(long, default_value = "fracfit.db")]
    pub database: PathBuf,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub listen: SocketAddr,
    /// Worker threads (default: the number of cores).
    #[arg(long)]
    pub workers: Option<usize>,
}

/// Arguments of `token add`.
#[derive(Debug, Args)]
pub struct TokenArgs {
    /// SQLite database file.
    #[arg(long, default_value = "fracfit.db")]
    pub database: PathBuf,
    /// A name for the token (who uses it).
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
    let workers = args
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, std::num::NonZero::get));
    runtime()?.block_on(fracfit_server::serve(fracfit_server::ServeOptions {
        database: args.database.clone(),
        listen: args.listen,
        workers,
    }))?;
    Ok(())
}

/// Creates an API token, stores its hash and prints it once.
pub fn add_token(args: &TokenArgs) -> anyhow::Result<()> {
    let mut bytes = [0u8; 24];
    use std::io::Read;
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .context("cannot read /dev/urandom for a token")?;
    let token: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    runtime()?.block_on(async {
        let store = fracfit_store::Store::open(&args.database).await?;
        store.add_token(&args.name, &token).await
    })?;
    println!("{token}");
    eprintln!(
        "token '{}' stored (hashed) in {}; writes now need 'Authorization: Bearer TOKEN'",
        args.name,
        args.database.display()
    );
    Ok(())
}
