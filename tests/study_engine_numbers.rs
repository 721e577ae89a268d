//! The study-engine redesign keeps the numbers: Table II and the four Fig. 8
//! sweeps, rerun now through the executor and the typed search, equal the
//! results files that the commit before it (60156a1) wrote, kept in
//! `tests/data/before-12/`: every field of every case (decision vector,
//! objective, variants, nominal state, holding command, per-start
//! statistics, counters) and the summary tables, timing aside, and the
//! split of the evaluations between values and gradients, which changed
//! later (see `common::take_evaluation_counts`).

use std::path::Path;

use equifinal::arm1dof as _;
use equifinal::recipe::{LoadedRecipe, Results};
use equifinal::solvers as _;
use serde_json::Value;

mod common;

/// The results as JSON without what may differ between runs: wall times,
/// thread count and where the recipe was read from.
fn comparable(r: &Results) -> Value {
    let mut v = serde_json::to_value(r).expect("results serialise");
    let o = v.as_object_mut().expect("an object");
    o.remove("timing");
    o.remove("recipe_file");
    for case in o["cases"].as_array_mut().expect("cases") {
        let case = case.as_object_mut().expect("a case");
        case.remove("wall_time_s");
        // The range report between the samples is newer than the stored
        // files: what it measures is checked by tests/range.rs.
        case.remove("range");
        // So is the convergence certificate (tests/certificates.rs).
        case.remove("certificate");
        // And the speed report (tests/trusted_speed.rs).
        case.remove("speed");
    }
    v
}

/// Every case of `new` equals the one of `old` in every field but the
/// solver's statistics, and has the same winning start.
fn assert_same_cases(new: &Value, old: &Value, name: &str) {
    let (nc, oc) = (
        new["cases"].as_array().unwrap(),
        old["cases"].as_array().unwrap(),
    );
    assert_eq!(nc.len(), oc.len(), "{name}: case count");
    for (n, o) in nc.iter().zip(oc) {
        for (key, value) in o.as_object().unwrap() {
            if key != "solver" {
                assert_eq!(&n[key], value, "{name} {}: {key}", o["name"]);
            }
        }
        assert_eq!(
            n["solver"]["best_start"], o["solver"]["best_start"],
            "{name} {}: the winner",
            o["name"]
        );
    }
}

/// The tests here run one at a time: Table IV's emulated rig is timed by
/// the host, and two busy neighbours make it stall.
static ALONE: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn rerun_and_compare(name: &str) {
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
    let stored = format!("tests/data/before-12/{name}.json");
    let old = Results::read(Path::new(&stored)).expect("the stored file reads");
    let loaded =
        LoadedRecipe::load(Path::new(&format!("experiments/{name}.toml"))).expect("recipe loads");
    assert_eq!(
        loaded.text, old.recipe_text,
        "experiments/{name}.toml changed since {stored} was written"
    );
    let new = loaded.run(2, None, &()).expect("recipe runs");
    let (mut new, mut old) = (comparable(&new), comparable(&old));
    common::take_evaluation_counts(&mut new, &mut old, name);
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

/// Table II, without the starts' race, is the stored file in every field;
/// with it (the recipe as it is), every case is the same bit for bit
/// (decision vector, objective, variants, nominal state, holding command,
/// the winning start) and so is every start that was not pruned; each
/// pruned start stopped at one of the race's rounds (iteration 80 or 120),
/// before it would have ended.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test study_engine_numbers"
)]
fn table2_is_unchanged() {
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
    let path = Path::new("experiments/table2.toml");
    let raced = LoadedRecipe::load(path).expect("recipe loads");
    let stored = Path::new("tests/data/before-12/table2.json");
    let old = Results::read(stored).expect("the stored file reads");
    let plain = common::without_race(&raced);
    assert_eq!(
        plain.text, old.recipe_text,
        "experiments/table2.toml changed since {stored:?} was written, besides its race"
    );
    let (mut new, mut old_json) = (
        comparable(&plain.run(2, None, &()).expect("runs")),
        comparable(&old),
    );
    common::take_evaluation_counts(&mut new, &mut old_json, "table2 unraced");
    assert_eq!(new, old_json, "table2 without the race");

    let new = comparable(&raced.run(2, None, &()).expect("runs"));
    let old_json = comparable(&old);
    assert_same_cases(&new, &old_json, "raced table2");
    let (nc, oc) = (
        new["cases"].as_array().unwrap(),
        old_json["cases"].as_array().unwrap(),
    );
    let mut pruned = [0, 0];
    for (n, o) in nc.iter().zip(oc) {
        let name = &o["name"];
        let (nstarts, ostarts) = (
            n["solver"]["starts"].as_array().unwrap(),
            o["solver"]["starts"].as_array().unwrap(),
        );
        assert_eq!(nstarts.len(), ostarts.len());
        for (k, (a, b)) in nstarts.iter().zip(ostarts).enumerate() {
            if a["status"] == "pruned" {
                let at = a["iterations"].as_u64().unwrap();
                let round = [80, 120].iter().position(|&r| r == at);
                let round = round.unwrap_or_else(|| panic!("{name}: start {k} pruned at {at}"));
                pruned[round] += 1;
                assert!(b["iterations"].as_u64().unwrap() > at, "{name}: start {k}");
            } else {
                let (mut a, mut b) = (a.clone(), b.clone());
                common::take_evaluation_counts(&mut a, &mut b, "a start");
                assert_eq!(a, b, "{name}: start {k}, not pruned");
            }
        }
    }
    // 236 of the 1500 at iteration 80 (most maximisations end before it),
    // and more at 120.
    assert!(
        pruned[0] >= 200 && pruned[1] > 0,
        "only {pruned:?} starts pruned"
    );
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

/// Table IV through `equifinal run`'s path (the grid study of the unified
/// recipe) against the file `equifinal rig table4` wrote at 60156a1. What
/// the exact model computes is identical bit for bit: the grid (every
/// profile, Newton's iterations, the solutions counted), each replay's
/// model prediction, E of the model per profile, the model's Table IV
/// columns and the dense model curve. What the emulated rig measures is
/// timed by real serial I/O on a shared machine (the applied set points'
/// times jitter with the host's load), so a run's rig side is not
/// reproducible bit for bit, before this change or after; it is held to
/// the claim the rig tests make (plugins/rig/tests/table4.rs): in both the
/// stored and the new run, E on the rig is within 5e-3 rad of E of the model
/// fed the set points as applied, for every profile and for Table IV's
/// extremes. It runs alone (the other tests here wait), as the rig's tests do.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test study_engine_numbers"
)]
fn table4_is_unchanged() {
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
    use equifinal::recipe::StudyResults;
    use equifinal_rig::grid::Table4Results;
    let old = Table4Results::read(Path::new("tests/data/before-12/table4.json")).unwrap();
    let loaded = LoadedRecipe::load(Path::new("experiments/table4.toml")).expect("loads");
    let exec = equifinal::core::Executor::new();
    let dir = std::env::temp_dir().join(format!("equifinal-t4-numbers-{}", std::process::id()));
    let Ok(StudyResults::Other(output)) = loaded.run_study(2, None, &exec, &(), None, &dir) else {
        panic!("the grid study runs and is not made of cases");
    };
    let path = output.write(&dir).expect("written");
    let new = Table4Results::read(&path).expect("reads");
    // Figs. 6 and 7, from the results and the measurements beside them.
    let figures = output.figures(&dir, &dir.join("figures")).expect("drawn");
    assert_eq!(figures.len(), 6, "{figures:?}");
    let plotted = equifinal_rig::grid::figures(
        &new,
        &dir,
        &dir.join("plotted"),
        &[equifinal_plot::Format::Svg],
    )
    .expect("the results file alone draws them too");
    assert_eq!(plotted.len(), 3);
    std::fs::remove_dir_all(&dir).unwrap();

    assert_eq!(new.grid, old.grid, "the grid and its nominal solves");
    assert_eq!(new.model_curve, old.model_curve, "the dense model curve");
    assert_eq!(new.profiles.len(), old.profiles.len());
    // The rig's side, in the new run as in the stored one: E on the rig
    // within the rig tests' bound of E of the model fed the set points as
    // the drive applied them (backlash, quantisation and current lag: at
    // most 2.2e-3 rad over the grid; plugins/rig/tests/table4.rs). The
    // applied times move with the host's load, so E of the model at the
    // nominal times is no reference for the rig.
    const RIG: f64 = 5e-3;
    for (n, o) in new.profiles.iter().zip(&old.profiles) {
        assert_eq!((n.index, &n.profile), (o.index, &o.profile));
        for (pn, po) in n.parameters.iter().zip(&o.parameters) {
            let at = format!("profile {} {}", n.index, pn.parameter);
            assert_eq!(pn.e_model, po.e_model, "{at}: E of the model");
            for run in [pn, po] {
                assert!(
                    (run.e_rig - run.e_model_applied).abs() <= RIG,
                    "{at}: E on the rig {} against the applied model's {}",
                    run.e_rig,
                    run.e_model_applied
                );
            }
            for (rn, ro) in pn.replays.iter().zip(&po.replays) {
                assert_eq!(
                    (rn.value, rn.nominal, rn.extra, rn.model),
                    (ro.value, ro.nominal, ro.extra, ro.model),
                    "{at}"
                );
            }
        }
    }
    assert_eq!(new.table.len(), old.table.len());
    for (n, o) in new.table.iter().zip(&old.table) {
        assert_eq!(
            n.model, o.model,
            "{}: the model's Table IV columns",
            n.parameter
        );
        assert_eq!(n.reference, o.reference);
        for row in [n, o] {
            assert!(
                (row.rig.e_min - row.model_applied.e_min).abs() <= RIG,
                "{row:?}"
            );
            assert!(
                (row.rig.e_max - row.model_applied.e_max).abs() <= RIG,
                "{row:?}"
            );
        }
    }
}

/// The other recipes that race Table II's search give every case as
/// without their race, bit for bit.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test study_engine_numbers"
)]
fn the_raced_recipes_keep_every_case() {
    let _alone = ALONE.lock().unwrap_or_else(|e| e.into_inner());
    for name in [
        "rms-ranges-05",
        "rms-ranges-20",
        "rms-ranges-40",
        "table2-spline",
    ] {
        let path = format!("experiments/{name}.toml");
        let raced = LoadedRecipe::load(Path::new(&path)).expect("loads");
        let plain = common::without_race(&raced);
        assert_ne!(plain.text, raced.text, "{name} races its starts");
        let (a, b) = (
            comparable(&raced.run(2, None, &()).expect("runs")),
            comparable(&plain.run(2, None, &()).expect("runs")),
        );
        assert_same_cases(&a, &b, name);
        assert_eq!(a["table"], b["table"], "{name}: the table");
    }
}
