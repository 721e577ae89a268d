//! The framework as plugin authors meet it: objectives that see the command,
//! results files that name their plugin types, format-1 files still read,
//! and a binary that says what it lacks.

use std::path::Path;

use equifinal::arm1dof::Arm1Dof;
use equifinal::core::{
    Current, EffortPenalty, Objective, PiecewiseConstant, Problem, Rms, Spline, Task,
};
use equifinal::recipe::{LoadedRecipe, Results};

fn arm_problem(objective: Box<dyn Objective>, parameterisation: bool) -> Problem {
    let p: Box<dyn equifinal::core::Parameterisation> = if parameterisation {
        Box::new(PiecewiseConstant { segments: 10 })
    } else {
        Box::new(Spline {
            knots: 6,
            degree: 3,
        })
    };
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current::default()),
        p,
        objective,
        &["coulomb_friction"],
    )
    .unwrap()
}

/// The effort penalty's exact gradient, through the problem and the
/// parameterisation's pull-back, against central differences.
#[test]
fn effort_penalty_gradient_matches_central_differences() {
    for pc in [true, false] {
        let p = arm_problem(
            Box::new(EffortPenalty {
                weight: 0.01,
                inner: Box::new(Rms::default()),
            }),
            pc,
        );
        let z: Vec<f64> = (0..p.dim())
            .map(|k| 1.2 * (0.7 * k as f64 + 0.3).sin())
            .collect();
        let (_, g) = p.evaluate_with_gradient(&z).unwrap();
        assert!(g.exact);
        let f = |z: &[f64]| p.evaluate(z).unwrap().surrogate;
        for i in 0..z.len() {
            let h = 1e-6;
            let (mut up, mut dn) = (z.clone(), z.clone());
            up[i] += h;
            dn[i] -= h;
            let fd = (f(&up) - f(&dn)) / (2.0 * h);
            assert!(
                (g.surrogate[i] - fd).abs() <= 1e-6 * fd.abs().max(1e-2),
                "piecewise constant {pc}, z[{i}]: exact {} vs {fd}",
                g.surrogate[i]
            );
        }
        // The penalty moves the surrogate but not the reported E.
        let plain = arm_problem(Box::new(Rms::default()), pc);
        let (a, b) = (p.evaluate(&z).unwrap(), plain.evaluate(&z).unwrap());
        assert_eq!(a.value, b.value);
        assert!(a.surrogate > b.surrogate);
    }
}

/// Every simulation is counted, finite differences included.
#[test]
fn simulations_are_counted_with_finite_differences() {
    let p = arm_problem(Box::new(Rms::default()), true);
    let z = [0.5; 10];
    p.evaluate(&z).unwrap();
    assert_eq!(p.simulations(), 5, "nominal and four variants");
    p.evaluate_with_gradient(&z).unwrap();
    assert_eq!(p.simulations(), 10);
}

#[test]
fn a_format1_file_is_read_and_upgraded() {
    let r = Results::read(Path::new("tests/data/format1/table2-voltage.json")).unwrap();
    assert_eq!(r.format, 2);
    assert_eq!(r.plugins.plant, "arm1dof");
    assert_eq!(r.plugins.actuator, "voltage");
    assert_eq!(r.joints[0].unit, "rad");
    for c in &r.cases {
        assert_eq!(c.holding_command, vec![0.0]);
        assert!(c.variants.iter().all(|v| v.final_position.len() == 1));
        assert_eq!(c.nominal.position.len(), 1);
        assert_eq!(c.nominal.rest_position, None);
        assert_eq!(c.solver.simulations, None);
        assert!(c.solver.gradient_evaluations > 0);
    }
    assert!(r.missing_types().is_empty());
}

#[test]
fn unknown_formats_and_missing_plugins_are_named() {
    let text = std::fs::read_to_string("tests/data/format1/table2-voltage.json").unwrap();
    let newer = text.replacen("\"format\": 1", "\"format\": 9", 1);
    let err = Results::from_json(Path::new("x.json"), &newer).unwrap_err();
    assert!(err.to_string().contains("format 9"), "{err}");
    let mut r = Results::from_json(Path::new("x.json"), &text).unwrap();
    r.plugins.plant = "two_link_crane".into();
    r.plugins.objective = "rms, my_objective".into();
    let missing = r.missing_types();
    assert_eq!(
        missing,
        vec![
            ("plant", "two_link_crane".to_string()),
            ("objective", "my_objective".to_string())
        ]
    );
    let dir = std::env::temp_dir().join(format!("equifinal-plugins-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("needs.json");
    r.write_atomic(&file).unwrap();
    let err = equifinal::cli::open_results(&file).unwrap_err().to_string();
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(err.contains("plant `two_link_crane`"), "{err}");
    assert!(err.contains("equifinal::cli::main()"), "{err}");
}

#[test]
fn a_recipe_with_an_unlinked_type_says_how_to_link_it() {
    let text = "name = \"x\"\nseed = 1\n[plant]\ntype = \"two_link_crane\"\n";
    let err = LoadedRecipe::from_text(Path::new("x.toml"), text.into()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("two_link_crane") && msg.contains("not linked"),
        "{msg}"
    );
}

#[test]
fn a_goal_the_plant_cannot_hold_is_refused_before_any_work() {
    let recipe = std::fs::read_to_string("experiments/pendulum.toml").unwrap();
    // The goal, 1 rad, needs m g l_c sin(1)/(n kt) ≈ 0.57 A: fine at 2 A, not at 0.5 A.
    let text = recipe.replace("max_current = 2.0", "max_current = 0.5");
    assert_ne!(text, recipe, "the pendulum recipe sets max_current = 2.0");
    let err = LoadedRecipe::from_text(Path::new("pendulum.toml"), text)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("task.goal") && err.contains("holding current"),
        "{err}"
    );
}

#[test]
fn a_task_must_have_one_value_per_joint() {
    let recipe = std::fs::read_to_string("experiments/table2.toml").unwrap();
    let text = recipe.replacen("goal = 1.0", "goal = [1.0, 0.5]", 1);
    assert_ne!(text, recipe);
    let err = LoadedRecipe::from_text(Path::new("t.toml"), text.clone())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("task.goal") && err.contains("one value per joint"),
        "{err}"
    );
    let both = text.replacen("start = 0.0", "start = [0.0, 0.0]", 1);
    let err = LoadedRecipe::from_text(Path::new("t.toml"), both)
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("task.start") && err.contains("1 joint"),
        "{err}"
    );
}

/// The tutorial plugin's release profile is the framework's, per-crate table
/// included: cargo reuses a compiled dependency only for the same settings,
/// so a plugin built into the framework's `target` folder (as the book and
/// CI do) would otherwise compile every dependency a second time.
#[test]
fn the_tutorial_plugin_builds_with_the_frameworks_release_profile() {
    let profile = |path: &str| -> toml::Value {
        let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
            .unwrap_or_else(|e| panic!("{path}: {e}"));
        let manifest: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
        manifest["profile"]["release"].clone()
    };
    assert_eq!(
        profile("examples/tutorial-plugin/Cargo.toml"),
        profile("Cargo.toml"),
        "examples/tutorial-plugin/Cargo.toml: [profile.release] differs from the framework's"
    );
}
