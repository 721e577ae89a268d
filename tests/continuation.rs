//! A continued sweep (`[sweep] continuation = true`) starts each finer
//! command's search from the best coarser result it contains, so E cannot
//! rise where a finer command contains a coarser one; it names the case it
//! continued from, and refuses what it cannot do with the field named.

use std::path::Path;

use equifinal::recipe::{LoadedRecipe, RecipeError, Results, Shard};

/// The one-joint arm, all three frictions at the box corners, a few starts:
/// a search that does not find the best at every N on its own.
fn recipe(values: &str, continuation: bool, field: &str) -> String {
    format!(
        r#"
name = "continued"
seed = 3

[plant]
type = "arm1dof"

[actuator]
type = "current"
max_current = 2.0

[task]
start = 0.0
goal = 1.0
stroke_time = 1.0

[parameterisation]
type = "piecewise_constant"
segments = 5

[objective]
type = "multi_parameter"
design = "corners"
variations = [-0.2, 0.2]
reduction = "rms"

[solver]
type = "sqp"
max_iterations = 60

[search]
starts = 3

[study]
parameters = [["coulomb_friction", "viscous_friction", "torque_friction"]]
directions = ["minimise", "maximise"]

[sweep]
field = "{field}"
values = {values}
continuation = {continuation}
"#
    )
}

fn run(text: String) -> Result<Results, RecipeError> {
    let r = LoadedRecipe::from_text(Path::new("continued.toml"), text)?;
    r.run(2, None, &())
}

fn case<'a>(r: &'a Results, n: usize, direction: &str) -> &'a equifinal::recipe::CaseResult {
    r.cases
        .iter()
        .find(|c| c.sweep_value == Some(n as f64) && c.name.ends_with(direction))
        .unwrap()
}

/// Without continuation this recipe's E rises with N (measured: minimised,
/// E(20) = 0.139 and E(30) = 0.219 against E(10) = 0.062 rad).
#[test]
fn a_finer_command_starts_where_the_coarser_one_ended() {
    let r = run(recipe(
        "[5, 10, 15, 20, 30]",
        true,
        "parameterisation.segments",
    ))
    .unwrap();
    // Which earlier point each case continued from: the best it contains.
    let from = |n: usize, d: &str| case(&r, n, d).continued_from.clone();
    for d in ["minimise", "maximise"] {
        assert_eq!(from(5, d), None);
        let e = |n: usize| case(&r, n, d).objective;
        // (finer, coarser) pairs in which the finer contains the coarser.
        for (fine, coarse) in [
            (10, 5),
            (15, 5),
            (20, 5),
            (20, 10),
            (30, 5),
            (30, 10),
            (30, 15),
        ] {
            let (ef, ec) = (e(fine), e(coarse));
            let ok = match d {
                "minimise" => ef <= ec * (1.0 + 1e-9),
                _ => ef >= ec * (1.0 - 1e-9),
            };
            assert!(ok, "{d}: E({fine}) = {ef} against E({coarse}) = {ec}");
        }
        for n in [10, 15, 20, 30] {
            let name = from(n, d).unwrap_or_else(|| panic!("{n} {d}: not continued"));
            assert!(
                name.ends_with(d) && name.starts_with("parameterisation.segments="),
                "{name}"
            );
        }
        assert!(
            from(15, d)
                .unwrap()
                .starts_with("parameterisation.segments=5/")
        );
    }
    // Deterministic: the same results on one thread, but for the times.
    let text = recipe("[5, 10, 15, 20, 30]", true, "parameterisation.segments");
    let one = LoadedRecipe::from_text(Path::new("continued.toml"), text)
        .unwrap()
        .run(1, None, &())
        .unwrap();
    for (a, b) in r.cases.iter().zip(&one.cases) {
        assert_eq!(
            (a.z.clone(), a.objective),
            (b.z.clone(), b.objective),
            "{}",
            a.name
        );
    }
}

#[test]
fn continuation_is_refused_where_it_cannot_hold() {
    let e = LoadedRecipe::from_text(
        Path::new("continued.toml"),
        recipe("[0.9, 1.0]", true, "task.stroke_time"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("sweep.continuation") && e.contains("task.stroke_time"),
        "{e}"
    );
    let r = LoadedRecipe::from_text(
        Path::new("continued.toml"),
        recipe("[5, 10]", true, "parameterisation.segments"),
    )
    .unwrap();
    let e = r
        .run(2, Some(Shard { index: 0, count: 2 }), &())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("sweep.continuation") && e.contains("sharded"),
        "{e}"
    );
}
