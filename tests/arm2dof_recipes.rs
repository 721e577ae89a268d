//! The two-link arm's recipes (`experiments/arm2dof*.toml`), shrunk to a
//! CI-sized share (fewer parameters, starts and sweep points; the book runs
//! them whole) and run as the CLI runs them: every case feasible, the
//! nominal command ends at the goal at rest, and E_min ≤ E_max.

use std::path::Path;

use equifinal::core::Direction;
use equifinal::recipe::{CaseResult, LoadedRecipe, Results, TableRow};

// Link the plugins so their types are registered.
use equifinal::arm2dof as _;
use equifinal::solvers as _;

/// The recipe `name` with each `(from, to)` edit applied (each must apply).
fn run(name: &str, edits: &[(&str, &str)]) -> Results {
    let path = format!("experiments/{name}.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{path} has `{from}`");
        text = text.replacen(from, to, 1);
    }
    LoadedRecipe::from_text(Path::new(&path), text)
        .unwrap()
        .run(2, None, &())
        .unwrap()
}

fn check_case(c: &CaseResult) {
    assert!(c.feasible, "{}: infeasible", c.name);
    assert_eq!(
        c.z.len() % 2,
        0,
        "{}: one block of variables per joint",
        c.name
    );
    assert!(
        c.z.iter().all(|u| u.abs() <= 2.0 + 1e-9),
        "{}: |I| ≤ 2 A",
        c.name
    );
    let rest = c.nominal.rest_position.as_ref().unwrap();
    for (j, goal) in [1.0, 0.5].iter().enumerate() {
        assert!(
            (c.nominal.position[j] - goal).abs() < 1e-6,
            "{}: {:?}",
            c.name,
            c.nominal
        );
        assert!(
            c.nominal.speed[j].abs() < 1e-6,
            "{}: {:?}",
            c.name,
            c.nominal
        );
        assert!(
            (rest[j] - goal).abs() < 1e-6,
            "{}: rests at {rest:?}",
            c.name
        );
    }
    assert!(c.objective.is_finite() && c.objective >= 0.0, "{}", c.name);
    assert!(!c.variants.is_empty());
}

fn check_row(r: &TableRow) {
    let (lo, hi) = (r.e_min.unwrap(), r.e_max.unwrap());
    assert!(r.feasible, "{}", r.parameter);
    assert!(
        0.0 <= lo && lo <= hi,
        "{}: E_min {lo} E_max {hi}",
        r.parameter
    );
    let f = r.f.unwrap();
    assert!((0.0..=1.0).contains(&f), "{}: f {f}", r.parameter);
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised: cargo test --release --test arm2dof_recipes"
)]
fn one_parameter_at_a_time() {
    let r = run(
        "arm2dof",
        &[
            ("starts = 8", "starts = 3"),
            ("refine = 4", "refine = 1"),
            (
                "\"coulomb_friction_2\", \"viscous_friction_2\", \"torque_friction_2\",",
                "",
            ),
            (
                "\"coulomb_friction_1\", \"viscous_friction_1\", \"torque_friction_1\",",
                "\"coulomb_friction_1\",",
            ),
        ],
    );
    assert_eq!(r.cases.len(), 6);
    r.cases.iter().for_each(check_case);
    assert_eq!(r.table.len(), 3);
    r.table.iter().for_each(check_row);
    for c in &r.cases {
        let dir = match c.direction {
            Direction::Minimise => "min",
            Direction::Maximise => "max",
        };
        println!("{:32} {dir} E {:.6}", c.parameters.join("+"), c.objective);
    }
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised: cargo test --release --test arm2dof_recipes"
)]
fn all_friction_parameters_at_once() {
    let r = run(
        "arm2dof-friction",
        &[
            ("starts = 6", "starts = 2"),
            ("values = [5, 10, 15, 20]", "values = [5, 10]"),
        ],
    );
    let sweep = r.sweep.as_ref().unwrap();
    assert_eq!(sweep.points.len(), 2);
    assert_eq!(r.cases.len(), 4);
    r.cases.iter().for_each(check_case);
    for p in &sweep.points {
        assert_eq!(p.table.len(), 1);
        p.table.iter().for_each(check_row);
        // 64 corners and the centre.
        let c = r
            .cases
            .iter()
            .find(|c| c.sweep_value == Some(p.value))
            .unwrap();
        assert_eq!(c.variants.len(), 65);
        assert_eq!(c.z.len(), 2 * p.value as usize);
    }
}
