//! The tutorial plugin end to end: exact against a hand computation, and a
//! recipe that uses it by its `type` name.

use std::path::Path;

use equifinal_core::{Current, Plant, Signal, Task};
use equifinal_recipe::LoadedRecipe;
use equifinal_sliding_mass::SlidingMass;

// Link the solvers so `type = "sqp"` is registered.
use equifinal_solvers as _;

#[test]
fn constant_push_then_coast_matches_hand_computation() {
    let plant = SlidingMass::default();
    let values: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
    // 1 A for 0.5 s: F = 5 N against 1.5 N friction on 2 kg.
    let signal = Signal::piecewise_constant(0.5, &[1.0]);
    let drive = Current { max_current: 2.0 };
    let o = plant
        .simulate(&values, &drive, &signal, &Task::default())
        .unwrap();
    let a = (5.0 - 1.5) / 2.0;
    let v = a * 0.5;
    let x = 0.5 * a * 0.25;
    assert!((o.end_of_stroke.speed[0] - v).abs() < 1e-12);
    assert!((o.end_of_stroke.position[0] - x).abs() < 1e-12);
    // Coasting decelerates at F_c/m until it sticks.
    let d = 1.5 / 2.0;
    assert!((o.rest_position[0] - (x + v * v / (2.0 * d))).abs() < 1e-12);
    assert!((o.rest_time - (0.5 + v / d)).abs() < 1e-12);
}

#[test]
fn a_recipe_names_the_plugin_and_runs() {
    let text = r#"
name = "sliding"
seed = 3
[plant]
type = "sliding_mass"
[actuator]
type = "current"
max_current = 2.0
[task]
goal = 0.5
[parameterisation]
type = "piecewise_constant"
segments = 6
[objective]
type = "mean_absolute"
variations = [-0.2, 0.2]
[solver]
type = "sqp"
[search]
starts = 4
[study]
parameters = ["friction_force"]
"#;
    let recipe = LoadedRecipe::from_text(Path::new("sliding.toml"), text.into()).unwrap();
    let results = recipe.run(1, None, &()).unwrap();
    let row = &results.table[0];
    assert!(
        results.cases.iter().all(|c| c.feasible),
        "nominal constraints met"
    );
    let (lo, hi) = (row.e_min.unwrap(), row.e_max.unwrap());
    assert!(lo < hi, "E_min {lo} < E_max {hi}");
}
