//! `fracfit`: calibrates bonded-particle fracture models of asphalt concrete.
//!
//! A thin entry point: argument parsing and printing live here, the work in the library crates.

mod bench;
mod calibrate;
mod choices;
mod healthcheck;
mod plot;
mod prony;
mod serve;
mod simulate;
mod validate;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Calibrates bonded-particle (distinct element) fracture models of asphalt concrete against
/// lab tests. Units are SI unless a name says otherwise (`_mm`, `_gpa`, `_mpa`, `_kn`).
#[derive(Debug, Parser)]
#[command(name = "fracfit", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Reproduce the seed paper's validation Tables 1–5 (Kim & Buttlar).
    ///
    /// Tables 1–2: uniform axial compression in plane strain; E and ν from eqs. (9)–(10) against
    /// eqs. (5)–(6). Tables 3–4: cantilever in plane stress; tip deflection against eq. (11) and
    /// a Timoshenko (shear-corrected) deflection. These scenes are dimensionless, as in the
    /// seed ("units": unit particle diameter for Tables 1–2, d = 0.001 for Tables 3–4,
    /// thickness 1). Table 5: contact stiffness (N/m) and bond strength (N) from E (GPa),
    /// ν and strength (MPa) at R = 0.35 mm, t = 50 mm.
    Validate(validate::ValidateArgs),
    /// Simulate a DC(T) or SE(B) scene quasi-statically under CMOD control.
    ///
    /// Prints the peak force (N), CMOD at peak (mm), the ASTM D7313 fracture energy and the
    /// work of fracture (J/m²), and the energy balance; `--json` adds the curves.
    Simulate(simulate::SimulateArgs),
    /// Speed against error of every solver level on the homogeneous DC(T).
    ///
    /// Runs the full and the reduced quasi-static levels at R = 1.0 mm and (without --quick)
    /// at the seed's R = 0.35 mm; errors are against the full level. Times in s, errors in %.
    Bench(bench::BenchArgs),
    /// Fit strength and fracture energy (optionally E, softening shape) to a measured curve.
    ///
    /// Reads the curve (CSV as lab machines write it, or JSON), runs the scene's forward model
    /// under Levenberg–Marquardt or Nelder–Mead, and prints the fitted values with standard
    /// errors (MPa, J/m², GPa), their correlation and the fit errors (% of the measured peak).
    Calibrate(calibrate::CalibrateArgs),
    /// Serve the REST API (`/v1`), the job queue's workers and the dashboard (`/`).
    ///
    /// Jobs live in the store (a SQLite file, or PostgreSQL shared by many processes); a job
    /// whose worker died goes back to the queue when its lease runs out. `--workers 0` serves
    /// the API alone. SIGTERM or Ctrl-C stops gracefully: running jobs go back to the queue.
    Serve(serve::ServeArgs),
    /// Run workers with no API: they claim jobs from the store any API process queued.
    ///
    /// Any number of worker processes on any machines may share one PostgreSQL store.
    /// `--health ADDR` serves `/healthz` and `/metrics` only.
    Worker(serve::WorkerArgs),
    /// Copy a whole store (experiments, scenes, jobs, events, tokens) into a new, empty one,
    /// ids kept: `fracfit migrate-store --from sqlite://fracfit.db --to postgres://…`.
    MigrateStore(serve::MigrateArgs),
    /// API tokens: `fracfit token create --name NAME` prints a new token; writes need one.
    #[command(subcommand)]
    Token(TokenCommand),
    /// Ask a running server's `/healthz`: exit 0 if it is healthy (the Docker HEALTHCHECK).
    Healthcheck(healthcheck::HealthcheckArgs),
    /// Fit a Prony series (E∞ and Maxwell arms Eᵢ, τᵢ) to a dynamic-modulus table.
    ///
    /// Reads |E*| (MPa) and the phase angle (degrees) against frequency (Hz), the output of a
    /// dynamic-modulus test's master curve (AASHTO T 342), and prints the arms (GPa, s) with
    /// the fit's largest errors. Relaxation times are fixed per decade over the table's span;
    /// the moduli come from non-negative least squares.
    Prony(prony::PronyArgs),
}

#[derive(Debug, Subcommand)]
enum TokenCommand {
    /// Create a token (printed once; only its hash is stored).
    Create(serve::TokenArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Validate(args) => validate::run(&args),
        Command::Simulate(args) => simulate::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Calibrate(args) => calibrate::run(&args),
        Command::Serve(args) => serve::run(&args),
        Command::Worker(args) => serve::worker(&args),
        Command::MigrateStore(args) => serve::migrate(&args),
        Command::Token(TokenCommand::Create(args)) => serve::add_token(&args),
        Command::Healthcheck(args) => healthcheck::run(&args),
        Command::Prony(args) => prony::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
