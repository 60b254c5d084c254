//! The repository's shape, checked: every test file here is compiled, and no crate's modules
//! depend on one another in a cycle (the module graph reads bottom-up).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// `autotests = false` in this crate: a test file neither a `[[test]]` target nor a module
/// of the suite would never be compiled, and nothing would say so.
#[test]
fn every_test_file_here_is_compiled() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let manifest = std::fs::read_to_string(dir.join("Cargo.toml")).expect("Cargo.toml");
    let suite = std::fs::read_to_string(dir.join("suite.rs")).expect("suite.rs");
    let mut files = 0;
    for f in std::fs::read_dir(dir).expect("tests dir").flatten() {
        let name = f.file_name().to_string_lossy().to_string();
        let Some(stem) = name.strip_suffix(".rs") else {
            continue;
        };
        if name == "support.rs" {
            continue;
        }
        files += 1;
        let target = manifest.contains(&format!("path = \"{name}\""));
        let module = suite.lines().any(|l| l.trim() == format!("mod {stem};"));
        assert!(
            target || module,
            "tests/{name} is neither a [[test]] in tests/Cargo.toml nor a module of suite.rs, so it never runs"
        );
    }
    assert!(files >= 15, "only {files} test files found");
}

/// The top-level module (the first path component under `src/`) of a file.
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).expect("under src");
    let first = rel
        .components()
        .next()
        .map(|c| c.as_os_str().to_string_lossy().to_string())
        .unwrap_or_default();
    first.trim_end_matches(".rs").to_string()
}

/// Edges between a crate's top-level modules: `crate::x` in a file of module `m` (tests and
/// doc comments left out: a test may reach anywhere, a link is not a dependency).
fn module_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let files = rust_files(src);
    let modules: BTreeSet<String> = files.iter().map(|f| module_of(src, f)).collect();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in &files {
        let m = module_of(src, f);
        let text = std::fs::read_to_string(f).expect("source");
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        let deps = graph.entry(m.clone()).or_default();
        for line in code.lines().filter(|l| !l.trim_start().starts_with("//")) {
            for (i, _) in line.match_indices("crate::") {
                let name: String = line[i + 7..]
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if name != m && modules.contains(&name) {
                    deps.insert(name);
                }
            }
        }
    }
    graph
}

/// A cycle in the graph, if any (depth-first search with colours).
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        g: &BTreeMap<String, BTreeSet<String>>,
        v: &str,
        state: &mut BTreeMap<String, u8>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(v.to_string(), 1);
        path.push(v.to_string());
        for w in g.get(v).into_iter().flatten() {
            match state.get(w).copied().unwrap_or(0) {
                1 => {
                    let at = path.iter().position(|p| p == w).unwrap_or(0);
                    let mut cycle = path[at..].to_vec();
                    cycle.push(w.clone());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(g, w, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(v.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for v in graph.keys() {
        if state.get(v).copied().unwrap_or(0) == 0
            && let Some(c) = visit(graph, v, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_crate_has_a_cycle_among_its_top_level_modules() {
    let crates = Path::new(ROOT).join("crates");
    let mut checked = 0;
    for c in std::fs::read_dir(&crates).expect("crates").flatten() {
        let src = c.path().join("src");
        if !src.is_dir() {
            continue;
        }
        let graph = module_graph(&src);
        checked += 1;
        if let Some(cycle) = find_cycle(&graph) {
            panic!(
                "crates/{}: modules depend on one another in a cycle: {}",
                c.file_name().to_string_lossy(),
                cycle.join(" → ")
            );
        }
    }
    assert!(checked >= 6, "only {checked} crates checked");
}

#[test]
fn the_cycle_finder_finds_a_cycle() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let edge = |g: &mut BTreeMap<String, BTreeSet<String>>, a: &str, b: &str| {
        g.entry(a.into()).or_default().insert(b.into());
    };
    edge(&mut g, "scene", "dct");
    edge(&mut g, "dct", "build");
    assert_eq!(find_cycle(&g), None);
    edge(&mut g, "build", "scene");
    let cycle = find_cycle(&g).expect("a cycle");
    assert_eq!(cycle.first(), cycle.last());
    assert_eq!(cycle.len(), 4);
}
