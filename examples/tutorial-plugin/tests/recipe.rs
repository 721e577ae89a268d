//! The tutorial plugin end to end: exact against a hand computation, and a
//! recipe that uses it by its `type` name.

use std::path::Path;

use equifinal::core::{Current, Plant, Signal, Task};
use equifinal::recipe::LoadedRecipe;
use sliding_mass::SlidingMass;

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
fn the_recipe_names_the_plugin_and_runs() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("sliding-mass.toml");
    let recipe = LoadedRecipe::load(&path).unwrap();
    let results = recipe.run(1, None, &()).unwrap();
    assert!(
        results.cases.iter().all(|c| c.feasible),
        "nominal constraints met"
    );
    assert_eq!(results.plugins.plant, "sliding_mass");
    assert_eq!(results.plugins.objective, "mean_absolute");
    for row in &results.table {
        let (lo, hi) = (row.e_min.unwrap(), row.e_max.unwrap());
        assert!(lo < hi, "{}: E_min {lo} < E_max {hi}", row.parameter);
    }
}

#[test]
fn the_binary_lists_the_plugin() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sliding-mass"))
        .arg("list")
        .output()
        .unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(out.status.success());
    assert!(text.contains("sliding_mass"), "{text}");
    assert!(text.contains("mean_absolute"), "{text}");
    assert!(text.contains("arm1dof"), "the framework's own plants too: {text}");
}
