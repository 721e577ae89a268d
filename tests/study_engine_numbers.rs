//! The study-engine redesign keeps the numbers: Table II and the four Fig. 8
//! sweeps, rerun now through the executor and the typed search, equal the
//! results files that the commit before it (60156a1) wrote, kept in
//! `tests/data/before-12/`: every field of every case (decision vector,
//! objective, variants, nominal state, holding command, per-start
//! statistics, counters) and the summary tables, timing aside.

use std::path::Path;

use equifinal::arm1dof as _;
use equifinal::recipe::{LoadedRecipe, Results};
use equifinal::solvers as _;
use serde_json::Value;

/// The results as JSON without what may differ between runs: wall times,
/// thread count and where the recipe was read from.
fn comparable(r: &Results) -> Value {
    let mut v = serde_json::to_value(r).expect("results serialise");
    let o = v.as_object_mut().expect("an object");
    o.remove("timing");
    o.remove("recipe_file");
    for case in o["cases"].as_array_mut().expect("cases") {
        case.as_object_mut().expect("a case").remove("wall_time_s");
    }
    v
}

fn rerun_and_compare(name: &str) {
    let stored = format!("tests/data/before-12/{name}.json");
    let old = Results::read(Path::new(&stored)).expect("the stored file reads");
    let loaded =
        LoadedRecipe::load(Path::new(&format!("experiments/{name}.toml"))).expect("recipe loads");
    assert_eq!(
        loaded.text, old.recipe_text,
        "experiments/{name}.toml changed since {stored} was written"
    );
    let new = loaded.run(2, None, &()).expect("recipe runs");
    let (new, old) = (comparable(&new), comparable(&old));
    let (nc, oc) = (
        new["cases"].as_array().unwrap(),
        old["cases"].as_array().unwrap(),
    );
    assert_eq!(nc.len(), oc.len(), "{name}: case count");
    for (n, o) in nc.iter().zip(oc) {
        assert_eq!(n, o, "{name}: case {}", o["name"]);
    }
    assert_eq!(new, old, "{name}: summary");
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test study_engine_numbers"
)]
fn table2_is_unchanged() {
    rerun_and_compare("table2");
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test study_engine_numbers"
)]
fn the_fig8_sweeps_are_unchanged() {
    for name in [
        "fig8-distance",
        "fig8-current",
        "fig8-segments",
        "fig8-time",
    ] {
        rerun_and_compare(name);
    }
}
