//! `cargo xtask test [ARGS…]`: the README's test command. On a fresh Debian machine with Rust,
//! it installs the system packages the tests need (Debian's `chromium` and `chromium-driver`,
//! for the dashboard's headless-browser test; `postgresql`, whose server binaries the store
//! tests run as a throwaway cluster), saying what and why, with `sudo` when not
//! root; then it runs `cargo test --workspace --release [ARGS…]` and closes with one line
//! over every test binary: `total: N passed, M failed`.
//!
//! When it cannot install (no apt-get, no rights), it stops with a message naming the
//! packages, before any test runs.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, ExitCode, Stdio};

/// A system package the tests need: the command that shows it is there, and why.
struct Need {
    package: &'static str,
    command: &'static str,
    /// Where the command is when it is not on the PATH: `DIR/<version>/bin/COMMAND`
    /// (PostgreSQL's server binaries on Debian).
    versioned_under: Option<&'static str>,
    why: &'static str,
}

const NEEDS: &[Need] = &[
    Need {
        package: "chromium",
        command: "chromium",
        versioned_under: None,
        why: "the dashboard test drives a real headless browser",
    },
    Need {
        package: "chromium-driver",
        command: "chromedriver",
        versioned_under: None,
        why: "the dashboard test talks WebDriver to that browser",
    },
    Need {
        package: "postgresql",
        command: "initdb",
        versioned_under: Some("/usr/lib/postgresql"),
        why: "the store's tests and the scale-out test start a throwaway PostgreSQL cluster",
    },
];

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("test") => match test(&args[1..]) {
            Ok(code) => code,
            Err(e) => {
                eprintln!("xtask test: {e}");
                ExitCode::FAILURE
            }
        },
        _ => {
            eprintln!("usage: cargo xtask test [ARGS passed to cargo test]");
            ExitCode::from(2)
        }
    }
}

/// True if `command` is on the PATH.
fn has(command: &str) -> bool {
    std::env::var_os("PATH")
        .is_some_and(|path| std::env::split_paths(&path).any(|dir| dir.join(command).is_file()))
}

/// True if what `n` needs is installed.
fn present(n: &Need) -> bool {
    match n.versioned_under {
        None => has(n.command),
        Some(dir) => std::fs::read_dir(dir).is_ok_and(|versions| {
            versions
                .filter_map(Result::ok)
                .any(|v| v.path().join("bin").join(n.command).is_file())
        }),
    }
}

fn is_root() -> bool {
    Command::new("id")
        .arg("-u")
        .output()
        .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "0")
}

/// How to run apt-get for `names`: directly (`None`) or through `sudo`; or why it cannot.
fn installer(
    names: &[&str],
    apt: bool,
    root: bool,
    sudo: bool,
) -> Result<Option<&'static str>, String> {
    if !apt {
        return Err(format!(
            "cannot install {}: no apt-get on this machine; install them with your package \
             manager, then run `cargo xtask test` again",
            names.join(", ")
        ));
    }
    match (root, sudo) {
        (true, _) => Ok(None),
        (false, true) => Ok(Some("sudo")),
        (false, false) => Err(format!(
            "cannot install {}: not root and no sudo; ask an administrator to run \
             `apt-get install {}`",
            names.join(", "),
            names.join(" ")
        )),
    }
}

/// Installs the missing packages with apt-get, or says why it cannot.
fn install_missing() -> Result<(), String> {
    let missing: Vec<&Need> = NEEDS.iter().filter(|n| !present(n)).collect();
    if missing.is_empty() {
        return Ok(());
    }
    let names: Vec<&str> = missing.iter().map(|n| n.package).collect();
    for n in &missing {
        println!(
            "xtask: installing Debian's `{}` (no `{}` found): {}",
            n.package, n.command, n.why
        );
    }
    let sudo = installer(&names, has("apt-get"), is_root(), has("sudo"))?;
    let apt = |args: &[&str]| -> Result<(), String> {
        let mut cmd = match sudo {
            Some(s) => {
                let mut c = Command::new(s);
                c.arg("apt-get");
                c
            }
            None => Command::new("apt-get"),
        };
        let status = cmd
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .status()
            .map_err(|e| format!("apt-get: {e}"))?;
        if status.success() {
            Ok(())
        } else {
            Err(format!(
                "`{}apt-get {}` failed ({status}): install {} by hand, then run `cargo xtask \
                 test` again",
                sudo.map(|s| format!("{s} ")).unwrap_or_default(),
                args.join(" "),
                names.join(", ")
            ))
        }
    };
    apt(&["update", "-qq"])?;
    let mut install = vec!["install", "-y", "-qq"];
    install.extend(&names);
    apt(&install)?;
    match missing.iter().find(|n| !present(n)) {
        Some(n) => Err(format!(
            "`{}` installed but `{}` is still not found",
            n.package, n.command
        )),
        None => Ok(()),
    }
}

/// Sums "N passed; M failed" over cargo test's `test result:` lines.
fn count(line: &str, totals: &mut (u64, u64)) {
    let Some(rest) = line.trim_start().strip_prefix("test result: ") else {
        return;
    };
    for part in rest.split(';') {
        let mut words = part.split_whitespace().rev();
        let (Some(what), Some(n)) = (words.next(), words.next()) else {
            continue;
        };
        let n: u64 = n.parse().unwrap_or(0);
        match what {
            "passed" => totals.0 += n,
            "failed" => totals.1 += n,
            _ => {}
        }
    }
}

fn test(args: &[String]) -> Result<ExitCode, String> {
    install_missing()?;
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    println!("xtask: cargo test --workspace --release {}", args.join(" "));
    let mut child = Command::new(cargo)
        .args(["test", "--workspace", "--release"])
        .args(args)
        .stdout(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cargo test: {e}"))?;
    let mut totals = (0, 0);
    if let Some(out) = child.stdout.take() {
        let mut stdout = std::io::stdout().lock();
        for line in BufReader::new(out).lines() {
            let line = line.map_err(|e| format!("reading cargo test's output: {e}"))?;
            count(&line, &mut totals);
            // A closed stdout (a pipe to `head`) must not stop the tests.
            let _ = writeln!(stdout, "{line}");
        }
    }
    let status = child.wait().map_err(|e| format!("cargo test: {e}"))?;
    println!("total: {} passed, {} failed", totals.0, totals.1);
    if !status.success() {
        return Ok(ExitCode::FAILURE);
    }
    if totals.0 == 0 {
        return Err("no test ran".into());
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_every_test_result_line() {
        let mut t = (0, 0);
        count(
            "test result: ok. 12 passed; 0 failed; 1 ignored; 0 measured; 0 filtered out; finished in 1.2s",
            &mut t,
        );
        count(
            "test result: FAILED. 3 passed; 2 failed; 0 ignored; 0 measured",
            &mut t,
        );
        count("running 5 tests", &mut t);
        assert_eq!(t, (15, 2));
    }

    #[test]
    fn installs_as_root_through_sudo_otherwise_and_names_the_packages_when_it_cannot() {
        let names = ["chromium", "chromium-driver"];
        assert_eq!(installer(&names, true, true, false), Ok(None));
        assert_eq!(installer(&names, true, false, true), Ok(Some("sudo")));
        for (apt, root, sudo, why) in [
            (false, true, true, "no apt-get"),
            (true, false, false, "no sudo"),
        ] {
            let e = installer(&names, apt, root, sudo).expect_err(why);
            assert!(
                e.contains(why) && e.contains("chromium, chromium-driver"),
                "{e}"
            );
        }
    }
}
