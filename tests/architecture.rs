//! The repository's shape, checked: every test file here is compiled, and no crate's modules
//! depend on one another in a cycle, at the top level or among the submodules of any module
//! (the module graph reads bottom-up). Sources are parsed with `syn`.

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

/// The module path of a file under `src/` (`lib.rs` and `main.rs` are the root, `a/mod.rs`
/// and `a.rs` are `a`, `a/b.rs` is `a::b`).
fn module_path(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).expect("under src");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| {
            c.as_os_str()
                .to_string_lossy()
                .trim_end_matches(".rs")
                .to_string()
        })
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// Every path a file names outside its `#[cfg(test)]` items: `use` trees flattened (`use
/// crate::{a, b::c}` gives `crate::a` and `crate::b::c`) and the paths of expressions and
/// types (`super::x::f()`).
#[derive(Default)]
struct Paths(Vec<Vec<String>>);

fn is_test(attrs: &[syn::Attribute]) -> bool {
    attrs.iter().any(|a| {
        a.path().is_ident("cfg")
            && a.parse_args::<syn::Meta>()
                .is_ok_and(|m| m.path().is_ident("test"))
    })
}

fn flatten(tree: &syn::UseTree, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match tree {
        syn::UseTree::Path(p) => {
            prefix.push(p.ident.to_string());
            flatten(&p.tree, prefix, out);
            prefix.pop();
        }
        syn::UseTree::Name(n) => out.push([prefix.as_slice(), &[n.ident.to_string()]].concat()),
        syn::UseTree::Rename(r) => out.push([prefix.as_slice(), &[r.ident.to_string()]].concat()),
        syn::UseTree::Glob(_) => out.push(prefix.clone()),
        syn::UseTree::Group(g) => g.items.iter().for_each(|t| flatten(t, prefix, out)),
    }
}

impl<'a> syn::visit::Visit<'a> for Paths {
    fn visit_item(&mut self, item: &'a syn::Item) {
        let attrs = match item {
            syn::Item::Mod(m) => &m.attrs,
            syn::Item::Fn(f) => &f.attrs,
            syn::Item::Impl(i) => &i.attrs,
            syn::Item::Use(u) => &u.attrs,
            _ => return syn::visit::visit_item(self, item),
        };
        if !is_test(attrs) {
            syn::visit::visit_item(self, item);
        }
    }
    fn visit_item_use(&mut self, u: &'a syn::ItemUse) {
        flatten(&u.tree, &mut Vec::new(), &mut self.0);
    }
    fn visit_path(&mut self, p: &'a syn::Path) {
        self.0
            .push(p.segments.iter().map(|s| s.ident.to_string()).collect());
        syn::visit::visit_path(self, p);
    }
}

/// `path` named in module `at`, as an absolute module path if it starts at the crate, a
/// parent, itself or a child module; none for other crates and local names.
fn resolve(at: &[String], path: &[String], modules: &BTreeSet<Vec<String>>) -> Option<Vec<String>> {
    let mut base: Vec<String> = at.to_vec();
    let mut rest = path;
    match rest.first().map(String::as_str) {
        Some("crate") => {
            base.clear();
            rest = &rest[1..];
        }
        Some("self") => rest = &rest[1..],
        Some("super") => {
            while rest.first().is_some_and(|s| s == "super") {
                base.pop()?;
                rest = &rest[1..];
            }
        }
        Some(child) if modules.contains(&[at, &[child.to_string()]].concat()) => {}
        _ => return None,
    }
    let full = [base.as_slice(), rest].concat();
    // The longest prefix that is a module is what it depends on.
    (0..=full.len())
        .rev()
        .map(|n| full[..n].to_vec())
        .find(|p| modules.contains(p))
}

/// Edges between sibling modules of a crate, by parent (the root's children are the crate's
/// top-level modules): `a::x` names something of `a::y` or below. A parent using its children
/// and a child using its parent's items are not edges between siblings. Tests and doc
/// comments are left out: a test may reach anywhere, a link is not a dependency.
fn sibling_graphs(src: &Path) -> BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> {
    let files = rust_files(src);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_path(src, f)).collect();
    let mut graphs: BTreeMap<Vec<String>, BTreeMap<String, BTreeSet<String>>> = BTreeMap::new();
    for f in &files {
        let at = module_path(src, f);
        let text = std::fs::read_to_string(f).expect("source");
        let ast = syn::parse_file(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let mut paths = Paths::default();
        syn::visit::Visit::visit_file(&mut paths, &ast);
        for path in &paths.0 {
            let Some(target) = resolve(&at, path, &modules) else {
                continue;
            };
            // The deepest common parent, and the siblings under it on each side.
            let common = at.iter().zip(&target).take_while(|(a, b)| a == b).count();
            let (Some(from), Some(to)) = (at.get(common), target.get(common)) else {
                continue;
            };
            let graph = graphs.entry(at[..common].to_vec()).or_default();
            graph.entry(from.clone()).or_default().insert(to.clone());
        }
    }
    graphs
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
fn no_crate_has_a_cycle_among_sibling_modules() {
    let crates = Path::new(ROOT).join("crates");
    let mut checked = 0;
    let mut cycles = Vec::new();
    for c in std::fs::read_dir(&crates).expect("crates").flatten() {
        let src = c.path().join("src");
        if !src.is_dir() {
            continue;
        }
        for (parent, graph) in sibling_graphs(&src) {
            checked += 1;
            if let Some(cycle) = find_cycle(&graph) {
                cycles.push(format!(
                    "crates/{} {}: modules depend on one another in a cycle: {}",
                    c.file_name().to_string_lossy(),
                    if parent.is_empty() {
                        "(top level)".to_string()
                    } else {
                        parent.join("::")
                    },
                    cycle.join(" → ")
                ));
            }
        }
    }
    assert!(checked >= 12, "only {checked} module levels checked");
    assert!(cycles.is_empty(), "{}", cycles.join("\n"));
}

/// The first graph matched only `crate::x`: a cycle through `super::` or `use crate::{…}`
/// (`quasi_static::drive` and `stepper` imported each other) went unseen. A crate written to
/// disk with such cycles is found at both levels.
#[test]
fn regression_the_module_graph_missed_super_and_grouped_imports() {
    let scratch = tempfile::tempdir().expect("temp dir");
    let dir = scratch.path().join("arch");
    let src = dir.join("src");
    std::fs::create_dir_all(src.join("q")).expect("dirs");
    let write = |p: &str, t: &str| std::fs::write(src.join(p), t).expect("write");
    write("lib.rs", "mod a;\nmod b;\nmod q;\n");
    write("a.rs", "use crate::{b::{self, f}};\npub fn g() { f() }\n");
    write(
        "b.rs",
        "pub fn f() { super::a::g() }\n#[cfg(test)]\nmod t { use crate::q::x; }\n",
    );
    write("q/mod.rs", "mod x;\nmod y;\npub use x::X;\n");
    write("q/x.rs", "use super::y::Y;\npub struct X(Y);\n");
    write("q/y.rs", "pub struct Y(Box<super::x::X>);\n");
    let graphs = sibling_graphs(&src);
    std::fs::remove_dir_all(&dir).ok();
    let top = &graphs[&Vec::<String>::new()];
    assert!(find_cycle(top).is_some(), "{top:?}");
    assert!(
        !top.get("b").is_some_and(|d| d.contains("q")),
        "a test module is no dependency"
    );
    let q = &graphs[&vec!["q".to_string()]];
    assert!(find_cycle(q).is_some(), "{q:?}");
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
