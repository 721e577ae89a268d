//! `equifinal list`: what plugins are linked in; and the checks that a
//! binary's plugins fit together and can open a results file.

use std::path::Path;

use anyhow::bail;
use serde::de::DeserializeOwned;

use crate::core::{Actuator, Objective, Parameterisation, Plant, Solver};
use crate::recipe::{Results, registered};

/// Prints every registered `type` name, by trait.
pub fn print() {
    let kinds = [
        ("plant", registered::<dyn Plant>()),
        ("actuator", registered::<dyn Actuator>()),
        ("parameterisation", registered::<dyn Parameterisation>()),
        ("objective", registered::<dyn Objective>()),
        ("solver", registered::<dyn Solver>()),
    ];
    for (kind, names) in kinds {
        println!("{kind:<18} {}", names.join(", "));
    }
}

/// The `type` names that two linked crates register for the same trait
/// (typetag then refuses to build either), one message each.
pub fn duplicate_types() -> Vec<String> {
    fn of<T: ?Sized>(kind: &str, out: &mut Vec<String>)
    where
        Box<T>: DeserializeOwned,
    {
        for name in registered::<T>() {
            let probe = serde_json::json!({ "type": name });
            if let Err(e) = serde_json::from_value::<Box<T>>(probe)
                && e.to_string().contains("non-unique tag")
            {
                out.push(format!(
                    "two linked plugin crates both register the {kind} type `{name}`; rename one (`#[typetag::serde(name = \"...\")]`) or link only one of them"
                ));
            }
        }
    }
    let mut out = vec![];
    of::<dyn Plant>("plant", &mut out);
    of::<dyn Actuator>("actuator", &mut out);
    of::<dyn Parameterisation>("parameterisation", &mut out);
    of::<dyn Objective>("objective", &mut out);
    of::<dyn Solver>("solver", &mut out);
    out
}

/// Reads a results file and checks that this binary has every plugin type
/// its recipe needs; if not, says which are missing and how to get a binary
/// that has them.
///
/// # Errors
/// If the file cannot be read, or a plugin type is missing.
pub fn open_results(path: &Path) -> anyhow::Result<Results> {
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
