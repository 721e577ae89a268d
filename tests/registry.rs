//! The explicit registry (`register!`) and typetag's own table agree, for
//! every trait, in a binary that links every plugin crate of the repository.

use equifinal::core::registry;
use equifinal::core::{Actuator, Objective, Parameterisation, Plant, Solver};
use serde::de::DeserializeOwned;

// Link every plugin crate, as the command line does.
use equifinal_rig as _;

/// The `type` names typetag knows for a trait, sorted: typetag keeps no
/// public list, so this asks its deserializer for an unknown name and reads
/// the expected ones from the answer.
fn typetag_names<T: ?Sized>() -> Vec<String>
where
    Box<T>: DeserializeOwned,
{
    let err = match serde_json::from_str::<Box<T>>(r#"{"type":"\u0001"}"#) {
        Ok(_) => return vec![],
        Err(e) => e.to_string(),
    };
    let list = err
        .split_once("expected one of ")
        .or_else(|| err.split_once("expected "))
        .map(|(_, rest)| rest)
        .unwrap_or("");
    let mut names: Vec<String> = list
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    names.sort();
    names.dedup();
    names
}

fn agree<T: ?Sized>(kind: &str)
where
    Box<T>: DeserializeOwned,
{
    let listed = registry::names(kind);
    assert!(!listed.is_empty(), "no {kind} registered");
    for name in &listed {
        let probe = serde_json::json!({ "type": name });
        if let Err(e) = serde_json::from_value::<Box<T>>(probe) {
            let e = e.to_string();
            assert!(
                !e.contains("unknown variant") && !e.contains("non-unique"),
                "the registry lists the {kind} `{name}` but typetag says: {e}"
            );
        }
    }
    let known = typetag_names::<T>();
    assert!(!known.is_empty(), "typetag lists no {kind}");
    for name in &known {
        assert!(
            listed.contains(&name.as_str()),
            "typetag knows the {kind} `{name}`, the registry does not: add `register!({kind} \"{name}\")` beside its impl"
        );
    }
}

#[test]
fn registry_and_typetag_agree_for_every_kind() {
    agree::<dyn Plant>("plant");
    agree::<dyn Actuator>("actuator");
    agree::<dyn Parameterisation>("parameterisation");
    agree::<dyn Objective>("objective");
    agree::<dyn Solver>("solver");
    agree::<dyn equifinal::core::Search>("search");
    agree::<dyn equifinal::recipe::Study>("study");
    assert!(registry::duplicates().is_empty());
}

#[test]
fn every_registration_names_its_crate() {
    let all = registry::all();
    let krate = |name: &str| all.iter().find(|r| r.name == name).map(|r| r.krate);
    assert_eq!(krate("arm1dof"), Some("equifinal-arm1dof"));
    assert_eq!(krate("pendulum"), Some("equifinal-pendulum"));
    assert_eq!(krate("sqp"), Some("equifinal-solvers"));
    assert_eq!(krate("rms"), Some("equifinal-core"));
}
