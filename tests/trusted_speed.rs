//! Every `min_max` case reports how fast its models move against the speed
//! the plant's friction law is trusted at (where `μc + μt|T| + μv|ω|`, with
//! the paper's negative μv, turns negative and the model would push the
//! joint along): checked against a finer re-simulation with the law
//! written out here, and the cases the book names.

mod common;

use std::process::Command;

use common::TempDir;
use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::core::{Actuator, MotorConstants, Parameterisation, PiecewiseConstant, Plant, Task};
use equifinal::recipe::Results;

fn run(recipe: &str, dir: &std::path::Path) -> (Results, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_equifinal"))
        .args(["run", recipe, "--out"])
        .arg(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stem = std::path::Path::new(recipe)
        .file_stem()
        .unwrap()
        .to_str()
        .unwrap();
    let r = Results::read(&dir.join(format!("{stem}.json"))).unwrap();
    (r, String::from_utf8_lossy(&o.stdout).into_owned())
}

#[test]
fn table2_says_which_commands_leave_the_trusted_speed() {
    let dir = TempDir::new("trusted-speed");
    let (r, text) = run("experiments/table2.toml", &dir);
    let beyond: Vec<&str> = r
        .cases
        .iter()
        .filter(|c| c.speed.as_ref().expect("a speed report").beyond())
        .map(|c| c.name.as_str())
        .collect();
    // The book: only the μc minimiser, in one model of five, and barely.
    assert_eq!(beyond, ["coulomb_friction/minimise"]);
    assert!(text.contains("beyond the trusted speed"), "{text}");
    let case = r.case("coulomb_friction/minimise").unwrap();
    let report = case.speed.as_ref().unwrap();
    assert_eq!((report.models_beyond, report.models), (1, 5));
    // The ratio again, from 20 001 samples of every model and the friction
    // law written out: |ω| against (μc + μt·|K·u|)/|μv| at each instant.
    let plant = Arm1Dof::default();
    let nominal: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
    let task = Task::default();
    let mut signal = PiecewiseConstant { segments: 10 }.signal(&case.z, task.stroke_time);
    signal.hold[0] = case.holding_command[0];
    let mut worst: f64 = 0.0;
    let mut fastest: f64 = 0.0;
    for changes in std::iter::once(vec![]).chain(case.variants.iter().map(|v| v.changes.clone())) {
        let mut values = nominal.clone();
        for (name, c) in &changes {
            let i = plant
                .parameters()
                .iter()
                .position(|p| &p.name == name)
                .unwrap();
            values[i] *= 1.0 + c;
        }
        let (mu_c, mu_v, mu_t) = (values[0], values[1], values[2]);
        let gain = Current::default()
            .torque_law(&MotorConstants {
                torque_constant: values[4],
                gear_ratio: values[5],
            })
            .gain;
        let o = plant
            .simulate(&values, &Current::default(), &signal, &task)
            .unwrap();
        let times: Vec<f64> = (0..=20_000)
            .map(|k| o.rest_time * k as f64 / 20_000.0)
            .collect();
        let states = plant
            .sample(&values, &Current::default(), &signal, &task, &times)
            .unwrap();
        for (&t, s) in times.iter().zip(&states) {
            let w = s.speed[0].abs();
            let trusted = (mu_c + mu_t * (gain * signal.value(t)).abs()) / -mu_v;
            worst = worst.max(w / trusted);
            fastest = fastest.max(w);
        }
    }
    let ratio = report.max_ratio[0];
    assert!(
        (ratio - worst).abs() < 1e-3 * worst,
        "{ratio} against {worst}"
    );
    assert!((report.max_speed[0] - fastest).abs() < 1e-3 * fastest);
    assert!((1.0..1.1).contains(&ratio), "{ratio}");
}

/// The two-link arm's `torque_friction_2/maximise` of
/// experiments/arm2dof.toml (kept in tests/data): E = 13 rad, because its
/// maximiser spins the elbow at 16 rad/s, where in two of the five models
/// the elbow's friction has turned negative.
#[test]
fn the_two_link_maximiser_that_spins_the_elbow_is_reported() {
    let kept: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string("tests/data/arm2dof-torque-friction-2-maximise.json").unwrap(),
    )
    .unwrap();
    let z: Vec<f64> = serde_json::from_value(kept["z"].clone()).unwrap();
    let recipe =
        equifinal::recipe::LoadedRecipe::load(std::path::Path::new("experiments/arm2dof.toml"))
            .unwrap();
    let plan = recipe.plan().unwrap();
    let case = plan
        .cases
        .iter()
        .find(|c| c.case.name == "torque_friction_2/maximise")
        .unwrap();
    let problem = plan.recipes[case.recipe].problem(&case.case.group).unwrap();
    let eval = problem.evaluate(&z).unwrap();
    let e = eval.value;
    assert!((e - kept["objective"].as_f64().unwrap()).abs() < 1e-6 * e);
    let report = equifinal::core::speed_report(&problem, &z, &eval).unwrap();
    assert!(report.beyond() && report.models_beyond == 2, "{report:?}");
    assert!(
        report.max_speed[1] > 15.0 && report.max_ratio[1] > 1.2,
        "{report:?}"
    );
    assert!(
        report.max_ratio[0] < 1.0,
        "the shoulder stays within: {report:?}"
    );
}
