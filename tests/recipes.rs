//! Recipes through the `equifinal` binary: bad input is refused with a
//! specific message and no results file; good input gives reproducible files.

use std::path::Path;
use std::process::{Command, Output};

mod common;

use common::TempDir;

const SMALL: &str = include_str!("data/small.toml");

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_equifinal"))
}

fn run(recipe: &Path, out: &Path, threads: usize) -> Output {
    bin()
        .args([
            "run",
            recipe.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .args(["--threads", &threads.to_string()])
        .output()
        .unwrap()
}

/// `(class, edit of the small recipe, text the error must contain)`.
fn bad_recipes() -> Vec<(&'static str, String, &'static str)> {
    let with = |from: &str, to: &str| {
        assert!(SMALL.contains(from), "test bug: {from:?} not in the recipe");
        SMALL.replacen(from, to, 1)
    };
    vec![
        (
            "syntax error",
            with("name = \"small\"", "name = \"small"),
            "TOML parse error",
        ),
        (
            "unknown top-level field",
            format!("colour = 1\n{SMALL}"),
            "unknown field `colour`",
        ),
        (
            "unknown plant field",
            with(
                "type = \"arm1dof\"",
                "type = \"arm1dof\"\ncolomb_friction = 0.2",
            ),
            "unknown field `colomb_friction`, expected one of `coulomb_friction`",
        ),
        (
            "a wrong type inside a component: the field and its line are named",
            with("segments = 6", "segments = \"ten\""),
            "line 17: parameterisation.segments: invalid type: string \"ten\", expected usize",
        ),
        (
            "a typo'd key inside a component: its line is named",
            with("segments = 6", "segmnts = 6"),
            "line 17: parameterisation.segmnts: unknown field `segmnts`",
        ),
        (
            "a size that cannot fit in memory",
            with("segments = 6", "segments = 1000000000000"),
            "at most 4096 variables (128 MiB per start) are allowed",
        ),
        (
            "a goal beyond what the actuator reaches in the stroke time",
            with("stroke_time = 1.0", "stroke_time = 1.0\ngoal = 1e6"),
            "the nominal model moves at most 8.4812 rad within actuator.max_current = ±2",
        ),
        (
            "unknown type",
            with("type = \"arm1dof\"", "type = \"arm9dof\""),
            "unknown variant `arm9dof`, expected one of `arm1dof`, `arm2dof`, `pendulum`",
        ),
        (
            "unknown solver type",
            with("type = \"sqp\"", "type = \"gauss_seidel\""),
            "unknown variant `gauss_seidel`, expected one of",
        ),
        (
            "NaN value",
            with(
                "type = \"arm1dof\"",
                "type = \"arm1dof\"\ncoulomb_friction = nan",
            ),
            "plant.coulomb_friction: NaN must be finite",
        ),
        (
            "infinite value",
            with("stroke_time = 1.0", "stroke_time = 1.0\ngoal = inf"),
            "task.goal: inf must be finite",
        ),
        (
            "negative stroke time",
            with("stroke_time = 1.0", "stroke_time = -1.0"),
            "task.stroke_time: -1 must be finite and > 0",
        ),
        (
            "zero segments",
            with("segments = 6", "segments = 0"),
            "parameterisation.segments: 0 must be at least 2",
        ),
        (
            "wrong value type",
            with("segments = 6", "segments = \"six\""),
            "invalid type: string \"six\"",
        ),
        (
            "negative current limit",
            with("max_current = 2.0", "max_current = -2.0"),
            "actuator.max_current: -2 must be finite and > 0",
        ),
        (
            "unknown voltage run-out",
            with(
                "type = \"current\"\nmax_current = 2.0",
                "type = \"voltage\"\nrunout = \"float\"",
            ),
            "unknown variant `float`, expected `brake` or `coast`",
        ),
        (
            "unknown parameter",
            with("[\"coulomb_friction\", \"inertia\"]", "[\"friction\"]"),
            "unknown parameter `friction`; the plant has: coulomb_friction",
        ),
        (
            "parameter that may not vary",
            with("[\"coulomb_friction\", \"inertia\"]", "[\"gear_ratio\"]"),
            "parameter `gear_ratio` may not be varied",
        ),
        (
            "empty study",
            with("[\"coulomb_friction\", \"inertia\"]", "[]"),
            "study.parameters: is empty",
        ),
        (
            "parameter studied twice",
            with(
                "[\"coulomb_friction\", \"inertia\"]",
                "[\"inertia\", \"inertia\"]",
            ),
            "`inertia` is studied twice",
        ),
        (
            "unknown direction",
            with("[\"minimise\", \"maximise\"]", "[\"sideways\"]"),
            "unknown variant `sideways`, expected `minimise` or `maximise`",
        ),
        (
            "zero variation",
            with("type = \"rms\"", "type = \"rms\"\nvariations = [0.0, 0.1]"),
            "objective.variations[0]: 0 must be finite, > -1 and not 0",
        ),
        (
            "variation below -100 %",
            with("type = \"rms\"", "type = \"rms\"\nvariations = [-1.5]"),
            "objective.variations[0]: -1.5 must be finite, > -1 and not 0",
        ),
        (
            "missing section",
            with("[solver]\ntype = \"sqp\"\n", ""),
            "missing field `solver`",
        ),
        (
            "zero starts",
            with("starts = 4", "starts = 0"),
            "search.starts: 0 must be at least 1",
        ),
        (
            "initial guess of the wrong length",
            with("starts = 4", "starts = 4\ninitial_guess = [0.5, -0.5]"),
            "search.initial_guess: has 2 values; the parameterisation has 6",
        ),
        (
            "initial guess beyond the limit",
            with(
                "starts = 4",
                "starts = 4\ninitial_guess = [3.0, 0, 0, 0, 0, 0]",
            ),
            "search.initial_guess[0]: 3 must be finite and within ±2",
        ),
        (
            "torque friction of 100 %",
            with(
                "type = \"arm1dof\"",
                "type = \"arm1dof\"\ntorque_friction = 1.0",
            ),
            "plant.torque_friction: 1 must be in [0, 1)",
        ),
        (
            "reference to a parameter not studied",
            format!("{SMALL}\n[[reference]]\nparameter = \"torque_friction\"\ne_min = 0.1\n"),
            "reference[0].parameter: `torque_friction` is not in study.parameters",
        ),
    ]
}

#[test]
fn every_bad_recipe_class_is_refused_with_its_message_and_no_results() {
    let dir = TempDir::new("bad");
    let cases = bad_recipes();
    assert!(cases.len() >= 15);
    for (class, text, want) in cases {
        let recipe = dir.join("bad.toml");
        std::fs::write(&recipe, &text).unwrap();
        let out_dir = dir.join("out");
        let out = run(&recipe, &out_dir, 1);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{class}: exit status {}", out.status);
        assert!(
            stderr.contains(want),
            "{class}: stderr lacks {want:?}:\n{stderr}"
        );
        assert!(
            stderr.contains(recipe.to_str().unwrap()),
            "{class}: the message must name the file:\n{stderr}"
        );
        assert!(
            !out_dir.join("small.json").exists() && !out_dir.join("x.json").exists(),
            "{class}: a results file was written"
        );
        // `check` refuses it the same way.
        let check = bin()
            .args(["check", recipe.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!check.status.success(), "{class}: check accepted it");
    }
}

fn without_timing(path: &Path) -> String {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let obj = v.as_object_mut().unwrap();
    assert!(obj.remove("timing").is_some());
    obj.remove("recipe_file");
    for case in obj["cases"].as_array_mut().unwrap() {
        assert!(
            case.as_object_mut()
                .unwrap()
                .remove("wall_time_s")
                .is_some()
        );
    }
    serde_json::to_string_pretty(&v).unwrap()
}

#[test]
fn reruns_are_byte_identical_apart_from_timing_on_one_and_two_threads() {
    let dir = TempDir::new("repeat");
    let recipe = dir.join("small.toml");
    std::fs::write(&recipe, SMALL).unwrap();
    let mut files = vec![];
    for (i, threads) in [1, 2, 2].into_iter().enumerate() {
        let out = dir.join(format!("out{i}"));
        let o = run(&recipe, &out, threads);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        files.push(without_timing(&out.join("small.json")));
    }
    assert_eq!(files[0], files[1], "1 thread vs 2 threads");
    assert_eq!(files[1], files[2], "rerun on 2 threads");
}

#[test]
fn simulate_reproduces_a_stored_case() {
    let dir = TempDir::new("simulate");
    let recipe = dir.join("small.toml");
    std::fs::write(&recipe, SMALL).unwrap();
    let o = run(&recipe, &dir, 2);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let results = dir.join("small.json");
    let sim = bin()
        .args([
            "simulate",
            results.to_str().unwrap(),
            "--case",
            "inertia/maximise",
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&sim.stdout);
    assert!(
        sim.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    assert!(
        stdout.contains("inertia -20%") && stdout.contains("inertia +20%"),
        "{stdout}"
    );
    let missing = bin()
        .args(["simulate", results.to_str().unwrap(), "--case", "nope"])
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no case `nope`"));
}

#[test]
fn list_names_every_registered_type() {
    let o = bin().arg("list").output().unwrap();
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    for name in [
        "arm1dof",
        "arm2dof",
        "pendulum",
        "current",
        "voltage",
        "piecewise_constant",
        "rms",
        "worst_case",
        "expected",
        "effort",
        "monte_carlo",
        "sqp",
        "nelder_mead",
        "cma_es",
    ] {
        assert!(s.contains(name), "list lacks {name}:\n{s}");
    }
}
