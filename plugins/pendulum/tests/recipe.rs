//! `experiments/pendulum.toml` end to end: Table II's study on the pendulum,
//! run once (in release about 21 CPU-s: 11 s on 2 threads, 18-21 s with
//! the cores shared) and shared by the tests below: its results make
//! sense, and every stored rest position agrees with the independent
//! reference (tests/common).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use equifinal_core::{Joints, MotorConstants, Signal};
use equifinal_recipe::{LoadedRecipe, Results};

// Link the plugin and the solvers so `type = "pendulum"` and `type = "sqp"` are registered.
use equifinal_pendulum as _;
use equifinal_solvers as _;

mod common;

use common::{Ref, holding};

fn recipe_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/pendulum.toml")
}

/// The recipe as the book runs it, whole, on 2 threads: run once for all
/// the tests of this file (the first to ask runs it, the others wait).
fn results() -> &'static Results {
    static RESULTS: OnceLock<Results> = OnceLock::new();
    RESULTS.get_or_init(|| {
        let recipe = LoadedRecipe::load(&recipe_path()).unwrap();
        recipe.run(2, None, &()).unwrap()
    })
}

#[test]
#[cfg_attr(debug_assertions, ignore = "about 20 s in release; run with --release")]
fn the_pendulum_recipe_runs_and_makes_sense() {
    let results = results();
    assert_eq!(results.table.len(), 5);
    assert_eq!(results.cases.len(), 10);
    for case in &results.cases {
        assert!(case.feasible, "{}: infeasible", case.name);
        // The nominal holding command, m g l_c sin(1)/(n kt).
        let hold = 0.5 * 9.81 * 0.2 * 1f64.sin() / (54.0 * 0.0267);
        assert!(
            (case.holding_command[0] - hold).abs() < 1e-12,
            "{}",
            case.name
        );
        // The nominal motion ends at the goal at rest and sticks there.
        let rest = case.nominal.rest_position.as_ref().unwrap()[0];
        assert!(
            (rest - 1.0).abs() < 1e-6,
            "{}: nominal rests at {rest}",
            case.name
        );
        assert!(
            case.nominal.rest_time.unwrap() - 1.0 < 1e-3,
            "{}",
            case.name
        );
        assert_eq!(case.variants.len(), 4, "{}", case.name);
    }
    for row in &results.table {
        let (lo, hi) = (row.e_min.unwrap(), row.e_max.unwrap());
        assert!(
            row.feasible && 0.0 <= lo && lo <= hi,
            "{}: E_min {lo}, E_max {hi}",
            row.parameter
        );
        // Every parameter here moves the final position when the command
        // does not care about it: E_max is at least a few centiradians.
        assert!(hi > 0.02, "{}: E_max {hi}", row.parameter);
    }
}

/// Every case of experiments/pendulum.toml, as the book runs it (all 10:
/// five parameters × minimise and maximise, nothing filtered), re-simulated
/// by the independent reference (tests/common: fixed-step RK4 at 1e-5 s
/// with its own event location, not crates/ode, not the plugin's
/// `simulate`), for the nominal model and each of the case's 4 variants:
/// the stored rest positions (`nominal.rest_position`,
/// `variants[].final_position`) and the nominal end-of-stroke position
/// agree within 1e-7 rad.
///
/// What the reference is given is the recipe's, taken from the run, not
/// assumed: the parameter values are the plant's as the recipe builds it
/// (its `[plant]` table over the defaults), each variant's `changes`
/// applied as `nominal × (1 + change)`; the command is the case's stored
/// `z` as equal pieces over the task's stroke time (checked to be the
/// signal the recipe's parameterisation makes of it) holding the case's
/// stored `holding_command` after the stroke (checked against the
/// reference's own `m g l_c sin(goal)/(n kt)`), from rest at the task's
/// start. The reference does not clip and takes the torque as `n kt I`:
/// the test checks that the actuator's torque laws (stroke and run-out)
/// are exactly that and that every level and the holding command are
/// within its limit.
#[test]
#[cfg_attr(debug_assertions, ignore = "about 20 s in release; run with --release")]
fn every_case_of_the_pendulum_recipe_agrees_with_the_reference() {
    let recipe = LoadedRecipe::load(&recipe_path()).unwrap();
    let results = results();
    let r = &recipe.recipe;
    assert_eq!(results.plugins.plant, "pendulum");
    // The parameters in the order `Ref::from_values` reads them.
    let parameters = r.plant.parameters();
    let names: Vec<&str> = parameters.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "coulomb_friction",
            "viscous_friction",
            "torque_friction",
            "inertia",
            "mass",
            "com_distance",
            "gravity",
            "torque_constant",
            "gear_ratio",
        ]
    );
    let nominal: Vec<f64> = parameters.iter().map(|p| p.nominal).collect();
    // The drive as the reference models it: torque n kt I, no damping, in
    // the stroke and the run-out alike.
    let motor = MotorConstants {
        torque_constant: nominal[7],
        gear_ratio: nominal[8],
    };
    for law in [
        r.actuator.torque_law(&motor),
        r.actuator.runout_torque_law(&motor),
    ] {
        assert_eq!((law.gain, law.damping), (nominal[7] * nominal[8], 0.0));
    }
    let limit = r.actuator.limit();
    let (start, goal, t_f) = (r.task.start[0], r.task.goal[0], r.task.stroke_time);
    let hold = holding(&Ref::from_values(&nominal), goal);
    assert_eq!(results.cases.len(), 10);
    let (mut models, mut worst) = (0, (0.0f64, String::new()));
    for case in &results.cases {
        let z = &case.z;
        assert!(z.iter().all(|u| u.abs() <= limit), "{}: {z:?}", case.name);
        let stored_hold = case.holding_command[0];
        assert!(
            (stored_hold - hold).abs() <= 1e-14 && stored_hold.abs() <= limit,
            "{}: holding command {stored_hold}, the reference's {hold}",
            case.name
        );
        let mut signal = Signal::piecewise_constant(t_f, z);
        signal.hold = Joints::one(stored_hold);
        let made = r.parameterisation.signal(z, t_f);
        assert_eq!(
            (&made.breaks, made.order, &made.coefficients),
            (&signal.breaks, signal.order, &signal.coefficients),
            "{}",
            case.name
        );
        let nominal_model = (Vec::new(), case.nominal.rest_position.as_ref().unwrap()[0]);
        let variants = case
            .variants
            .iter()
            .map(|v| (v.changes.clone(), v.final_position[0]));
        for (changes, stored) in std::iter::once(nominal_model).chain(variants) {
            let mut values = nominal.clone();
            for (name, c) in &changes {
                let i = names
                    .iter()
                    .position(|n| n == name)
                    .unwrap_or_else(|| panic!("{}: no parameter {name}", case.name));
                values[i] = nominal[i] * (1.0 + c);
            }
            let reference = Ref::from_values(&values).simulate(&signal, start);
            let mut compared = vec![("rest position", stored, reference.rest)];
            if changes.is_empty() {
                compared.push((
                    "end-of-stroke position",
                    case.nominal.position[0],
                    reference.end_theta,
                ));
            }
            for (what, stored, reference) in compared {
                let err = (stored - reference).abs();
                let at = format!(
                    "pendulum.toml, case {}, model {changes:?}: {what} stored {stored} reference {reference} ({err:e})",
                    case.name
                );
                assert!(err < 1e-7, "{at}");
                if err >= worst.0 {
                    worst = (err, at);
                }
            }
            models += 1;
        }
    }
    eprintln!("{models} models re-simulated; worst: {}", worst.1);
    assert_eq!(models, 10 * 5);
}
