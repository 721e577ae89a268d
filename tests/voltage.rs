//! Voltage control (issue 6, the paper's Fig. 9), asserted on the recipes'
//! results. The paper says its conclusions would be the same under voltage
//! control; in this model that holds for the friction parameters but not,
//! with the RE30's 0.611 Ω, for the inertia: the back-EMF makes the speed
//! follow the voltage within the electrical time constant J·R/(n·kt)²
//! ≈ 0.05 s, so a command can be found that J does not affect. These tests
//! pin down that finding, that it is not an artefact of the run-out (a drive
//! switched off after the stroke gives the same), and that a slow electrical
//! time constant brings the paper's conclusion back.

use std::path::Path;

use equifinal::recipe::{LoadedRecipe, Results};

use equifinal::arm1dof as _;
use equifinal::solvers as _;

fn run(name: &str) -> Results {
    LoadedRecipe::load(Path::new(&format!("experiments/{name}.toml")))
        .unwrap()
        .run(2, None, &())
        .unwrap()
}

/// `(E_min, f)` of `parameter` in a plain (not swept) study.
fn row(r: &Results, parameter: &str) -> (f64, f64) {
    let row = r.table.iter().find(|t| t.parameter == parameter).unwrap();
    assert!(row.feasible, "{}: {parameter} infeasible", r.recipe_name);
    (row.e_min.unwrap(), row.f.unwrap())
}

#[test]
fn friction_and_inertia_are_compensable_under_voltage_control() {
    for name in ["table2-voltage", "table2-voltage-coast"] {
        let r = run(name);
        for p in ["coulomb_friction", "viscous_friction", "torque_friction"] {
            let (e_min, f) = row(&r, p);
            assert!(f >= 0.9 && e_min < 1e-3, "{name} {p}: E_min {e_min}, f {f}");
        }
        // Unlike the paper's Fig. 9, whichever the run-out; and the motor
        // constant's E_min falls below the 0.025 rad allowance too.
        let (e_min, f) = row(&r, "inertia");
        assert!(
            e_min < 1e-4 && f > 0.99,
            "{name} inertia: E_min {e_min}, f {f}"
        );
        let (e_min, _) = row(&r, "torque_constant");
        assert!(e_min < 0.025, "{name} motor constant: E_min {e_min}");
    }
}

#[test]
fn a_slow_electrical_time_constant_restores_the_paper_s_conclusion() {
    let r = run("voltage-resistance");
    let sweep = r.sweep.as_ref().unwrap();
    let f = |resistance: f64, parameter: &str| {
        let point = sweep.points.iter().find(|p| p.value == resistance).unwrap();
        point
            .table
            .iter()
            .find(|t| t.parameter == parameter)
            .unwrap()
            .f
    };
    // Fast (RE30, 0.05 s): the inertia is compensable.
    assert!(f(0.611, "inertia").unwrap() > 0.99);
    // Slow (20 Ω, 1.6 s): friction is more compensable than inertia and
    // motor constant, which are not, as under current control.
    let (j, kt) = (
        f(20.0, "inertia").unwrap(),
        f(20.0, "torque_constant").unwrap(),
    );
    assert!(
        j < 0.3 && kt < 0.5,
        "20 Ω: f inertia {j}, motor constant {kt}"
    );
    for p in ["coulomb_friction", "viscous_friction", "torque_friction"] {
        let fp = f(20.0, p).unwrap();
        assert!(
            fp > kt.max(j),
            "20 Ω: f {p} {fp} not above inertia and motor constant"
        );
    }
    // 60 Ω leaves 0.4 A at 24 V: too little to make the stroke.
    assert_eq!(f(60.0, "inertia"), None);
    // The inertia's f falls as the time constant grows.
    let js: Vec<f64> = [0.611, 2.0, 6.0, 20.0]
        .iter()
        .map(|&r| f(r, "inertia").unwrap())
        .collect();
    assert!(
        js.windows(2).all(|w| w[1] <= w[0] + 0.01),
        "inertia f {js:?}"
    );
}
