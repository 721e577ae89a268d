//! The n-joint core keeps the numbers: Table II, Table II under voltage
//! control and a Fig. 8 sweep, rerun now, equal the results files that the
//! commit before the n-joint change wrote (results format 1, kept in
//! `tests/data/format1/`), in every case's decision vector, objective,
//! variants, nominal end state and per-start statistics. Only timings,
//! what format 1 did not record and how the evaluations split between
//! values and gradients (see `common::take_evaluation_counts`) may differ.

use std::path::Path;

use equifinal::arm1dof as _;
use equifinal::recipe::{LoadedRecipe, Results};
use equifinal::solvers as _;

mod common;

fn rerun_and_compare(recipe: &str, stored: &str) {
    let old = Results::read(Path::new(stored)).expect("the format-1 file reads");
    assert_eq!(old.format, 2, "read files are upgraded to format 2");
    // The starts' race ends some starts early and changes no case; it is
    // checked against the stored file in tests/study_engine_numbers.rs.
    let loaded = common::without_race(&LoadedRecipe::load(Path::new(recipe)).expect("loads"));
    assert_eq!(
        loaded.text, old.recipe_text,
        "{recipe} changed since {stored} was written"
    );
    let new = loaded.run(2, None, &()).expect("recipe runs");
    assert_eq!(new.cases.len(), old.cases.len());
    for (n, o) in new.cases.iter().zip(&old.cases) {
        let c = &n.name;
        assert_eq!(n.name, o.name);
        assert_eq!(n.z, o.z, "{c}: z");
        assert_eq!(n.objective, o.objective, "{c}: objective");
        assert_eq!(n.feasible, o.feasible, "{c}: feasible");
        assert_eq!(n.variants, o.variants, "{c}: variants");
        assert_eq!(n.holding_command, vec![0.0], "{c}: the arm holds at zero");
        assert_eq!(n.nominal.position, o.nominal.position, "{c}: θ(t_f)");
        assert_eq!(n.nominal.speed, o.nominal.speed, "{c}: ω(t_f)");
        assert_eq!(n.nominal.max_residual, o.nominal.max_residual, "{c}");
        assert_eq!(o.nominal.rest_position, None, "format 1 did not record it");
        let rest = n
            .nominal
            .rest_position
            .as_ref()
            .expect("format 2 records it");
        assert!(
            (rest[0] - n.nominal.position[0]).abs() < 1e-9,
            "{c}: nominal rests at θ(t_f)"
        );
        let (ns, os) = (&n.solver, &o.solver);
        assert_eq!(ns.best_start, os.best_start, "{c}: best start");
        let json = |x| serde_json::to_value(x).expect("statistics serialise");
        let (mut nsv, mut osv) = (json(ns), json(os));
        common::take_evaluation_counts(&mut nsv, &mut osv, c);
        assert_eq!(nsv["starts"], osv["starts"], "{c}: per-start statistics");
        assert_eq!(os.simulations, None, "format 1 did not count them");
        let sims = ns.simulations.expect("format 2 counts them");
        let models = 1 + n.variants.len() as u64;
        let evals = (ns.value_evaluations + ns.gradient_evaluations) as u64;
        assert!(
            sims <= models * evals && sims >= evals,
            "{c}: {sims} simulations for {evals} evaluations of {models} models"
        );
    }
    assert_eq!(new.table, old.table, "summary table");
    assert_eq!(new.sweep, old.sweep, "sweep table");
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test format1_numbers"
)]
fn table2_is_unchanged() {
    rerun_and_compare("experiments/table2.toml", "tests/data/format1/table2.json");
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test format1_numbers"
)]
fn table2_voltage_is_unchanged() {
    rerun_and_compare(
        "experiments/table2-voltage.toml",
        "tests/data/format1/table2-voltage.json",
    );
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "a minute unoptimised: cargo test --release --test format1_numbers"
)]
fn distance_sweep_is_unchanged() {
    rerun_and_compare(
        "experiments/fig8-distance.toml",
        "tests/data/format1/fig8-distance.json",
    );
}
