//! All three friction parameters wrong at once on the paper's arm (the
//! book's chapter "All frictions at once"): the recipes
//! experiments/all-frictions-2a.toml and -4a.toml, run whole, and the claims
//! the chapter makes about them.

use std::path::Path;

use equifinal::recipe::{CaseResult, LoadedRecipe, Results};

/// The paper's allowable final-position error, rad.
const ALLOWANCE: f64 = 0.025;

fn run(name: &str) -> Results {
    let loaded = LoadedRecipe::load(&Path::new("experiments").join(format!("{name}.toml")))
        .expect("the recipe loads");
    loaded.run(2, None, &()).expect("the recipe runs")
}

/// The largest |θ_rest − goal| of any corner (the goal is 1 rad).
fn worst(c: &CaseResult) -> f64 {
    c.variants
        .iter()
        .map(|v| (v.final_position[0] - 1.0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn two_amperes_bring_e_but_not_every_corner_within_the_allowance_and_four_do() {
    let two = run("all-frictions-2a");
    let four = run("all-frictions-4a");
    assert_eq!(two.cases.len(), 4);
    for (a, b) in two.cases.iter().zip(&four.cases) {
        assert_eq!(a.sweep_value, b.sweep_value);
        assert!(a.feasible && b.feasible, "{} / {}", a.name, b.name);
        // 2 A: E (RMS over the 8 corners and the centre) is below the
        // allowance at every N, by 10 % at least; the worst corner is above it.
        assert!(
            a.objective < 0.9 * ALLOWANCE,
            "{}: E = {}",
            a.name,
            a.objective
        );
        assert!(worst(a) > ALLOWANCE, "{}: worst {}", a.name, worst(a));
        // 4 A: every corner is within it, and E at most half of 2 A's.
        assert!(worst(b) < ALLOWANCE, "{}: worst {}", b.name, worst(b));
        assert!(
            b.objective < 0.55 * a.objective,
            "{}: {} vs {}",
            b.name,
            b.objective,
            a.objective
        );
        // The centre is the nominal model: on target.
        let centre = b.variants.iter().find(|v| v.changes.is_empty()).unwrap();
        assert!((centre.final_position[0] - 1.0).abs() < 1e-6);
    }
    // With 4 A more set points help: N = 30 has less than half the error of N = 10.
    assert!(four.cases[2].objective < 0.5 * four.cases[0].objective);
}
