//! The plugin's module graph is one-way: no module depends on itself through
//! others, the records do not name the `Rig` trait or the replay, and only
//! the replay and the driver name the `Rig` trait.
//!
//! Dependencies are read from the source: every `crate::` path outside
//! comments, mapped to the top-level module it names (directly, or through a
//! re-export in `lib.rs` such as `crate::RigError`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

type Graph = BTreeMap<String, BTreeSet<String>>;

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// The source without comment lines.
fn code(text: &str) -> String {
    text.lines()
        .filter(|l| !l.trim_start().starts_with("//"))
        .collect::<Vec<_>>()
        .join("\n")
}

fn ident(s: &str) -> String {
    s.trim_start()
        .chars()
        .take_while(|c| c.is_alphanumeric() || *c == '_')
        .collect()
}

/// The first path segment after each `crate::` in `text`; for a group
/// `crate::{a, b::c}`, each member's first segment.
fn crate_paths(text: &str) -> Vec<String> {
    let mut out = vec![];
    let mut rest = text;
    while let Some(i) = rest.find("crate::") {
        rest = &rest[i + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 0;
            let mut member = String::new();
            for c in group.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.push(ident(&member));
                        member.clear();
                        continue;
                    }
                    _ => {}
                }
                member.push(c);
            }
            out.push(ident(&member));
        } else {
            out.push(ident(rest));
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

/// The top-level modules: `src/x.rs` or `src/x/mod.rs`, with their files.
fn modules() -> BTreeMap<String, Vec<PathBuf>> {
    let mut m = BTreeMap::new();
    for entry in std::fs::read_dir(src()).expect("src") {
        let path = entry.expect("entry").path();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        if path.is_dir() {
            let mut files = vec![];
            let mut stack = vec![path];
            while let Some(dir) = stack.pop() {
                for e in std::fs::read_dir(dir).expect("dir") {
                    let p = e.expect("entry").path();
                    if p.is_dir() {
                        stack.push(p);
                    } else if p.extension().is_some_and(|x| x == "rs") {
                        files.push(p);
                    }
                }
            }
            m.insert(name, files);
        } else if name != "lib" && path.extension().is_some_and(|x| x == "rs") {
            m.insert(name, vec![path]);
        }
    }
    m
}

/// Names re-exported by `lib.rs` (`pub use module::{A, B}`) → their module.
fn reexports() -> BTreeMap<String, String> {
    let lib = code(&std::fs::read_to_string(src().join("lib.rs")).expect("lib.rs"));
    let mut m = BTreeMap::new();
    for stmt in lib.split(';') {
        let Some(body) = stmt.trim().strip_prefix("pub use ") else {
            continue;
        };
        let Some((module, names)) = body.split_once("::") else {
            continue;
        };
        for name in names.trim_matches(|c| c == '{' || c == '}').split(',') {
            let name = ident(name.rsplit("::").next().unwrap_or(""));
            if !name.is_empty() {
                m.insert(name, module.trim().to_string());
            }
        }
    }
    m
}

fn graph() -> Graph {
    let modules = modules();
    let names = reexports();
    let mut g = Graph::new();
    for (module, files) in &modules {
        let deps = g.entry(module.clone()).or_default();
        for f in files {
            let text = code(&std::fs::read_to_string(f).expect("source"));
            for first in crate_paths(&text) {
                let target = if modules.contains_key(&first) {
                    first
                } else if let Some(m) = names.get(&first) {
                    m.clone()
                } else {
                    panic!(
                        "{}: crate::{first} is neither a module nor a re-export",
                        f.display()
                    );
                };
                if &target != module {
                    deps.insert(target);
                }
            }
        }
    }
    g
}

/// A cycle in `g`, if there is one (depth-first search).
fn cycle(g: &Graph) -> Option<Vec<String>> {
    fn visit(
        g: &Graph,
        node: &str,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(i) = path.iter().position(|p| p == node) {
            let mut c = path[i..].to_vec();
            c.push(node.to_string());
            return Some(c);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in g.get(node).into_iter().flatten() {
            if let Some(c) = visit(g, next, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    for node in g.keys() {
        if let Some(c) = visit(g, node, &mut vec![], &mut done) {
            return Some(c);
        }
    }
    None
}

fn render(g: &Graph) -> String {
    g.iter()
        .map(|(m, d)| {
            format!(
                "{m} -> {}",
                d.iter().cloned().collect::<Vec<_>>().join(", ")
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn the_parser_reads_groups_and_reexports() {
    assert_eq!(
        crate_paths("use crate::{RigError, replay::{a, b}};\nuse crate::rig::Rig;"),
        ["RigError", "replay", "rig"]
    );
    let names = reexports();
    assert_eq!(names["RigError"], "error");
    assert_eq!(names["Rig"], "rig");
    assert_eq!(names["Measurement"], "measurement");
}

#[test]
fn the_module_graph_has_no_cycle() {
    let g = graph();
    assert!(g.contains_key("replay") && g.contains_key("measurement"));
    if let Some(c) = cycle(&g) {
        panic!("module cycle {}\n\n{}", c.join(" -> "), render(&g));
    }
}

#[test]
fn the_layers_point_one_way() {
    let g = graph();
    let deps = |m: &str| g[m].iter().map(String::as_str).collect::<BTreeSet<_>>();
    // The drive's data and the options are plain data.
    assert!(
        deps("drive").is_subset(&["protocol"].into()),
        "{}",
        render(&g)
    );
    assert!(
        deps("options").is_subset(&["drive"].into()),
        "{}",
        render(&g)
    );
    // The records name drive types and options, nothing of the trait or replay.
    for forbidden in ["rig", "replay", "error", "epos2", "emulator"] {
        assert!(
            !deps("measurement").contains(forbidden),
            "measurement -> {forbidden}"
        );
    }
    assert!(!deps("rig").contains("replay"), "rig -> replay");
    // Only the replay and the driver name the Rig trait.
    let users: BTreeSet<&str> = g
        .iter()
        .filter(|(_, d)| d.contains("rig"))
        .map(|(m, _)| m.as_str())
        .collect();
    assert_eq!(users, ["epos2", "replay"].into(), "{}", render(&g));
}
