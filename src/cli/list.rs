//! `equifinal list`: what plugins are linked in; and the checks that a
//! binary's plugins fit together and can open a results file.

use super::out::outln;
use std::path::Path;

use anyhow::bail;
use serde::de::DeserializeOwned;

use crate::core::registry;
use crate::core::{Actuator, Objective, Parameterisation, Plant, Search, Solver};
use crate::recipe::{Results, Study};

/// Prints every registered `type` name, by trait.
pub fn print() {
    for kind in registry::KINDS {
        outln!("{kind:<18} {}", registry::names(kind).join(", "));
    }
}

/// The `type` names that two linked crates register for the same trait
/// (typetag then refuses to build either), one message each, naming the
/// crates.
pub fn duplicate_types() -> Vec<String> {
    let mut out: Vec<String> = registry::duplicates()
        .into_iter()
        .map(|d| {
            format!(
                "two linked plugin crates register the {} type `{}`: {}; rename one (`#[typetag::serde(name = \"...\")]` and its `register!` line) or link only one of them",
                d.kind,
                d.name,
                d.crates
                    .iter()
                    .map(|c| format!("`{c}`"))
                    .collect::<Vec<_>>()
                    .join(" and ")
            )
        })
        .collect();
    // A second crate that registers a listed name with typetag but forgot
    // `register!`: typetag knows the name twice, the registry once.
    fn unlisted<T: ?Sized>(kind: &'static str, out: &mut Vec<String>)
    where
        Box<T>: DeserializeOwned,
    {
        let listed = registry::all();
        for name in registry::names(kind) {
            let crates: Vec<&str> = listed
                .iter()
                .filter(|r| r.kind == kind && r.name == name)
                .map(|r| r.krate)
                .collect();
            if crates.len() > 1 {
                continue;
            }
            let probe = serde_json::json!({ "type": name });
            if let Err(e) = serde_json::from_value::<Box<T>>(probe)
                && e.to_string().contains("non-unique tag")
            {
                out.push(format!(
                    "two linked plugin crates register the {kind} type `{name}`: `{}` and one that does not declare it with `register!`; rename one or link only one of them",
                    crates.join("")
                ));
            }
        }
    }
    unlisted::<dyn Plant>("plant", &mut out);
    unlisted::<dyn Actuator>("actuator", &mut out);
    unlisted::<dyn Parameterisation>("parameterisation", &mut out);
    unlisted::<dyn Objective>("objective", &mut out);
    unlisted::<dyn Solver>("solver", &mut out);
    unlisted::<dyn Search>("search", &mut out);
    unlisted::<dyn Study>("study", &mut out);
    out
}

/// The study kind a results file names in its `study` field (a grid
/// study's, which has none, by its `rig_version`), if it is not a min_max
/// run's (those have neither).
fn other_study(path: &Path) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    match v.get("study") {
        Some(kind) => kind.as_str().map(str::to_string),
        // A grid study's results (Table IV on the rig) carry the rig
        // plugin's version instead.
        None => v.get("rig_version").map(|_| "grid".to_string()),
    }
}

/// Reads a results file and checks that this binary has every plugin type
/// its recipe needs; if not, says which are missing and how to get a binary
/// that has them.
///
/// # Errors
/// If the file cannot be read, or a plugin type is missing.
pub fn open_results(path: &Path) -> anyhow::Result<Results> {
    if let Some(kind) = other_study(path) {
        bail!(
            "{}: it holds the results of a `{kind}` study, not a min_max run's cases; `equifinal plot {}` draws its figures",
            path.display(),
            path.display()
        );
    }
    let results = Results::read(path)?;
    let missing = results.missing_types();
    if !missing.is_empty() {
        let list: Vec<String> = missing
            .iter()
            .map(|(kind, name)| format!("{kind} `{name}`"))
            .collect();
        bail!(
            "{}: its recipe needs {}, which this binary ({}) does not link.\n\
             Open it with the binary that wrote it, or build one that links the plugin crate: \
             a crate depending on `equifinal` and the plugin, whose main.rs is\n\
             \n    use the_plugin as _;\n    fn main() -> std::process::ExitCode {{ equifinal::cli::main() }}\n\n\
             (see the book's chapter \"Tutorial: a new plant as a plugin\"). `equifinal list` shows what this binary has.",
            path.display(),
            list.join(", "),
            std::env::args()
                .next()
                .unwrap_or_else(|| "equifinal".into())
        );
    }
    Ok(results)
}
