//! Running the `fracfit` binary as a user would, for the CLI tests.

use std::process::{Command, Output};

/// Runs `fracfit` with `args`.
pub fn fracfit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fracfit"))
        .args(args)
        .output()
        .expect("run fracfit")
}

/// Runs `fracfit` with `args`, which must succeed (else the test fails with its stderr):
/// its JSON on stdout and its stderr.
pub fn fracfit_json(args: &[&str]) -> (serde_json::Value, String) {
    let out = fracfit(args);
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{stderr}");
    let v = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    (v, stderr)
}

/// The path of a bundled example (`examples/NAME`).
pub fn example(name: &str) -> String {
    format!("{}/../../examples/{name}", env!("CARGO_MANIFEST_DIR"))
}
