//! `experiments/pendulum.toml` end to end: Table II's study on the pendulum.

use std::path::Path;

use equifinal_recipe::LoadedRecipe;

// Link the plugin and the solvers so `type = "pendulum"` and `type = "sqp"` are registered.
use equifinal_pendulum as _;
use equifinal_solvers as _;

#[test]
#[cfg_attr(debug_assertions, ignore = "about 45 s in release; run with --release")]
fn the_pendulum_recipe_runs_and_makes_sense() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/pendulum.toml");
    let recipe = LoadedRecipe::load(&path).unwrap();
    let results = recipe.run(2, None, &()).unwrap();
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
