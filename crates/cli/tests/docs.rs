//! The README's and the user guide's command lines name only flags the binary has and scene
//! fields a scene has: every `fracfit …` line of a shell block, and every inline
//! `` `fracfit …` `` or `` `--set …` `` span, is checked against the subcommand's `--help`, and each
//! `--set PATH=VALUE` against a bundled scene.

mod support {
    #[allow(dead_code)] // `fracfit_json` is for the tests that read a command's JSON.
    pub mod run;
}
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use fracfit_specimen::Scene;
use support::run::{example, fracfit};

/// One command line found in a document.
#[derive(Debug)]
struct Line {
    /// Where: the file and its line number.
    at: String,
    words: Vec<String>,
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The README, ARCHITECTURE.md and every page of `docs/`.
fn documents() -> Vec<PathBuf> {
    let mut out = vec![root().join("README.md"), root().join("ARCHITECTURE.md")];
    let mut pages: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .expect("docs/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    pages.sort();
    out.extend(pages);
    out
}

/// The words after `fracfit` (or `cargo run … --bin fracfit --`), `[`, `]`, `|` and `…` taken
/// off, a trailing comment dropped; none when the text runs no fracfit.
fn invocation(text: &str) -> Option<Vec<String>> {
    let text = text.split(" # ").next().unwrap_or(text);
    let words =
        shlex::split(text).unwrap_or_else(|| text.split_whitespace().map(String::from).collect());
    // The line must start with the binary, or run it through cargo.
    let first = words.first()?;
    let runs = first == "fracfit" || first.ends_with("/fracfit") || first == "cargo";
    let start = words
        .iter()
        .position(|w| w == "fracfit" || w.ends_with("/fracfit") || w == "--bin=fracfit")
        .filter(|_| runs)?;
    let mut rest = &words[start + 1..];
    if let Some(dash) = rest.iter().position(|w| w == "--")
        && rest[..dash]
            .iter()
            .all(|w| w.starts_with('-') || w == "fracfit")
    {
        rest = &rest[dash + 1..];
    }
    let cleaned = rest
        .iter()
        .map(|w| w.trim_matches(|c| matches!(c, '[' | ']' | '…' | '`' | ',' | ';' | ')' | '(')))
        .map(|w| w.trim_end_matches("...").to_string())
        .filter(|w| !w.is_empty())
        .collect();
    Some(cleaned)
}

/// Shell blocks' lines (a trailing `\` joins the next) and inline spans that run fracfit.
fn lines_of(path: &Path, text: &str) -> Vec<Line> {
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let mut out = Vec::new();
    let mut block: Option<String> = None;
    let mut pending = String::new();
    for (i, raw) in text.lines().enumerate() {
        let at = format!("{name}:{}", i + 1);
        if let Some(fence) = raw.trim_start().strip_prefix("```") {
            block = match block {
                Some(_) => None,
                None => Some(fence.trim().to_string()),
            };
            continue;
        }
        match block.as_deref() {
            Some("sh" | "bash" | "console" | "") => {
                pending.push_str(raw.trim_end().trim_end_matches('\\'));
                pending.push(' ');
                if raw.trim_end().ends_with('\\') {
                    continue;
                }
                if let Some(words) = invocation(&std::mem::take(&mut pending)) {
                    out.push(Line { at, words });
                }
            }
            Some(_) => {}
            None => {
                for span in raw.split('`').skip(1).step_by(2) {
                    // A bare `--set path=value` is checked as a simulation's override.
                    let span = match span.strip_prefix("--set ") {
                        Some(set) => format!("fracfit simulate --set {set}"),
                        None => span.to_string(),
                    };
                    if span.starts_with("fracfit ")
                        && let Some(words) = invocation(&span)
                    {
                        out.push(Line {
                            at: at.clone(),
                            words,
                        });
                    }
                }
            }
        }
    }
    out
}

/// The subcommand path of a line (`token create` is two words) and the flags it uses.
fn command_and_flags(words: &[String], nested: &[&str]) -> (Vec<String>, Vec<String>) {
    let mut command = Vec::new();
    if let Some(first) = words.first().filter(|w| !w.starts_with('-')) {
        command.push(first.clone());
        if nested.contains(&first.as_str())
            && let Some(second) = words.get(1).filter(|w| !w.starts_with('-'))
        {
            command.push(second.clone());
        }
    }
    let flags = words
        .iter()
        .filter(|w| w.starts_with("--") && w.len() > 2)
        .map(|w| w.split(['=', '[', ']']).next().unwrap_or(w).to_string())
        .collect();
    (command, flags)
}

/// `fracfit COMMAND --help`, cached.
fn help<'a>(cache: &'a mut BTreeMap<Vec<String>, String>, command: &[String]) -> &'a str {
    cache.entry(command.to_vec()).or_insert_with(|| {
        let mut args: Vec<&str> = command.iter().map(String::as_str).collect();
        args.push("--help");
        let out = fracfit(&args);
        let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
        if !out.status.success() {
            text.clear();
        }
        text
    })
}

/// Whether `help` lists `flag` as a flag (not as the start of a longer one).
fn lists(help: &str, flag: &str) -> bool {
    help.match_indices(flag).any(|(i, _)| {
        let next = help[i + flag.len()..].chars().next();
        !next.is_some_and(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    })
}

/// The `--set` values of a line, with the bundled scene it names (else the DC(T)'s).
fn overrides(words: &[String]) -> (String, Vec<String>) {
    let scene = words
        .iter()
        .find(|w| w.starts_with("examples/") && w.ends_with(".json"))
        .map_or_else(
            || example("dct_homogeneous.json"),
            |w| format!("{}/{w}", root().display()),
        );
    let sets = words
        .windows(2)
        .filter(|p| p[0] == "--set")
        .map(|p| p[1].clone())
        .filter(|s| {
            // Placeholders, not fields.
            let key = s.split('=').next().unwrap_or(s);
            !["k", "key", "path", "dotted.path", "PATH", "DOTTED.PATH"].contains(&key)
        })
        .collect();
    (scene, sets)
}

/// What is wrong with one line: unknown commands, flags and scene fields.
fn problems(line: &Line, cache: &mut BTreeMap<Vec<String>, String>) -> Vec<String> {
    let (command, flags) = command_and_flags(&line.words, &["token", "help"]);
    let mut out = Vec::new();
    // `fracfit <pid>` names a session, not a command.
    let placeholder = command
        .first()
        .is_some_and(|c| !c.chars().all(|c| c.is_ascii_lowercase() || c == '-'));
    if command.is_empty() || placeholder {
        return out;
    }
    let text = help(cache, &command).to_string();
    if text.is_empty() {
        out.push(format!(
            "{}: `fracfit {}` is no command",
            line.at,
            command.join(" ")
        ));
        return out;
    }
    for flag in flags.iter().filter(|f| !lists(&text, f)) {
        out.push(format!(
            "{}: `fracfit {}` has no {flag}",
            line.at,
            command.join(" ")
        ));
    }
    let (scene, sets) = overrides(&line.words);
    let Ok(scene_text) = std::fs::read_to_string(&scene) else {
        out.push(format!("{}: no scene {scene}", line.at));
        return out;
    };
    for set in sets {
        if let Err(e) = Scene::parse(&scene_text, std::slice::from_ref(&set))
            && e.to_string().contains("unknown field")
        {
            out.push(format!("{}: --set {set}: {e}", line.at));
        }
    }
    out
}

#[test]
fn every_documented_command_line_names_real_flags_and_scene_fields() {
    let mut cache = BTreeMap::new();
    let mut checked = 0;
    let mut wrong = Vec::new();
    for path in documents() {
        let text = std::fs::read_to_string(&path).expect("document");
        for line in lines_of(&path, &text) {
            checked += 1;
            wrong.extend(problems(&line, &mut cache));
        }
    }
    println!("{checked} command lines checked");
    assert!(checked >= 40, "only {checked} command lines found");
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The checker itself finds a wrong flag, a wrong command and a wrong scene field.
#[test]
fn the_document_check_finds_a_flag_a_command_and_a_field_that_do_not_exist() {
    let text = "```sh\nfracfit simulate examples/dct_homogeneous.json --bogus-flag \\\n  --set packing.bogus_mm=1\nfracfit nosuchcommand\n```\nand `fracfit calibrate --scene x --no-such`.\n";
    let mut cache = BTreeMap::new();
    let lines = lines_of(Path::new("test.md"), text);
    assert_eq!(lines.len(), 3, "{lines:?}");
    let found: Vec<String> = lines.iter().flat_map(|l| problems(l, &mut cache)).collect();
    let all = found.join("\n");
    assert!(
        all.contains("test.md:3: `fracfit simulate` has no --bogus-flag"),
        "{all}"
    );
    assert!(all.contains("--set packing.bogus_mm=1"), "{all}");
    assert!(
        all.contains("`fracfit nosuchcommand` is no command"),
        "{all}"
    );
    assert!(
        all.contains("`fracfit calibrate` has no --no-such"),
        "{all}"
    );
    assert_eq!(found.len(), 4, "{all}");
}
