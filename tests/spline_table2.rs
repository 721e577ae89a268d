//! Table II with smooth commands (issue 6): the study of
//! `experiments/table2.toml` rerun with a clamped cubic B-spline current,
//! once with as many decision variables as the paper's 10 set points
//! (`table2-spline.toml`, 7 intervals) and once with twice as many
//! (`table2-spline-fine.toml`, 17 intervals), against the piecewise-constant
//! table computed here from its own recipe.
//!
//! The claims: every command found ends truly at the goal at rest (the
//! results' residuals are those of the real motion, not of the constraint
//! branch); with 10 control points the smooth current is less robust than
//! 10 set points for every parameter, but the conclusion stands (friction
//! compensable, inertia and motor constant not); with 20 control points its
//! f is within 5 % of the set points' for every parameter.

use std::collections::BTreeMap;
use std::path::Path;

use equifinal::recipe::{LoadedRecipe, Results};

use equifinal::arm1dof as _;
use equifinal::solvers as _;

const PARAMETERS: [&str; 5] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "torque_constant",
];

fn run(name: &str) -> Results {
    LoadedRecipe::load(Path::new(&format!("experiments/{name}.toml")))
        .unwrap()
        .run(2, None, &())
        .unwrap()
}

/// `parameter → (E_min, E_max, f)`, after checking every case is feasible by
/// the true end-of-stroke residuals.
fn table(r: &Results) -> BTreeMap<String, (f64, f64, f64)> {
    for c in &r.cases {
        assert!(
            c.feasible && c.nominal.max_residual <= 1e-9,
            "{} {}: the best command does not end at the goal at rest (residual {:e})",
            r.recipe_name,
            c.name,
            c.nominal.max_residual
        );
    }
    r.table
        .iter()
        .map(|row| {
            let (e_min, e_max, f) = (row.e_min.unwrap(), row.e_max.unwrap(), row.f.unwrap());
            eprintln!(
                "{:>20} {:>17}: E_min {e_min:.6}  E_max {e_max:.6}  f {f:.4}",
                r.recipe_name, row.parameter
            );
            (row.parameter.clone(), (e_min, e_max, f))
        })
        .collect()
}

#[test]
fn smooth_currents_reach_the_set_points_robustness_with_twice_the_points() {
    let steps = table(&run("table2"));
    let coarse = table(&run("table2-spline"));
    let fine = table(&run("table2-spline-fine"));
    for p in PARAMETERS {
        let (_, _, f_steps) = steps[p];
        let (_, _, f_coarse) = coarse[p];
        let (_, _, f_fine) = fine[p];
        assert!(
            f_coarse <= f_steps,
            "{p}: 10 control points f {f_coarse} above 10 set points {f_steps}"
        );
        assert!(
            (f_fine - f_steps).abs() <= 0.05 * f_steps,
            "{p}: 20 control points f {f_fine} not within 5 % of 10 set points {f_steps}"
        );
    }
    // The paper's conclusion holds for both smooth commands.
    for t in [&coarse, &fine] {
        for p in ["coulomb_friction", "viscous_friction", "torque_friction"] {
            assert!(
                t[p].2 >= 0.7,
                "{p}: f {} — friction should be compensable",
                t[p].2
            );
            assert!(
                t[p].0 < 0.025,
                "{p}: E_min {} above the 0.025 rad allowance",
                t[p].0
            );
        }
        for p in ["inertia", "torque_constant"] {
            assert!(
                t[p].2 < 0.5,
                "{p}: f {} — should not be compensable",
                t[p].2
            );
            assert!(t[p].0 > 0.1, "{p}: E_min {} — should stay large", t[p].0);
        }
    }
    // With 20 control points the smooth current beats the set points on
    // the motor constant's E_min (0.1363 against 0.1376 rad when measured).
    assert!(fine["torque_constant"].0 < steps["torque_constant"].0);
}
