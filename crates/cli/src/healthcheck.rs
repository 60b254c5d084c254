//! `fracfit healthcheck`: asks a running server's `/healthz` and exits 0 only if it answers
//! 200 with `"status": "ok"`. The Docker image's `HEALTHCHECK` runs it (the image has no curl,
//! and `/dev/tcp` is a bash feature the image's `/bin/sh` lacks).

use std::time::Duration;

use anyhow::{Context, bail};
use clap::Args;

/// Arguments of `healthcheck`.
#[derive(Debug, Args)]
pub struct HealthcheckArgs {
    /// The health URL of the server.
    #[arg(long, default_value = "http://127.0.0.1:8080/healthz")]
    pub url: String,
    /// Give up after this many seconds (s).
    #[arg(long, default_value_t = 5.0)]
    pub timeout_s: f64,
}

/// Exits with an error naming what failed: no answer, a status other than 200, or a body
/// without `"status": "ok"`.
pub fn run(args: &HealthcheckArgs) -> anyhow::Result<()> {
    if !(args.timeout_s.is_finite() && args.timeout_s > 0.0 && args.timeout_s <= 3600.0) {
        bail!(
            "--timeout-s must lie in (0, 3600] s, got {}",
            args.timeout_s
        );
    }
    let agent: ureq::Agent = ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs_f64(args.timeout_s)))
        .build()
        .into();
    let mut response = agent
        .get(&args.url)
        .call()
        .with_context(|| format!("{} does not answer", args.url))?;
    let status = response.status().as_u16();
    let body = response
        .body_mut()
        .read_to_string()
        .with_context(|| format!("{}: unreadable body", args.url))?;
    if status != 200 {
        bail!("{} answered {status}: {body}", args.url);
    }
    let json: serde_json::Value =
        serde_json::from_str(&body).with_context(|| format!("{}: not JSON: {body}", args.url))?;
    if json["status"] != "ok" {
        bail!("{} is not healthy: {body}", args.url);
    }
    println!("{body}");
    Ok(())
}
