//! `equifinal simulate`: re-simulate a stored case from its recipe.

use super::out::{errln, outln};
use std::path::Path;
use std::process::ExitCode;

use crate::recipe::{CaseResult, LoadedRecipe, Plan, PlannedCase};
use anyhow::Context;

/// Rebuilds the case's problem from the embedded recipe, simulates the stored
/// decision vector, and prints each variant's final position beside the
/// stored one. Exits with 1 if any differs by more than 1e-12 rad.
pub fn run(results: &Path, case: &str) -> anyhow::Result<ExitCode> {
    let (stored, plan, planned) = load_case(results, case)?;
    let problem = plan.recipes[planned.recipe].problem(&planned.case.group)?;
    let eval = problem.evaluate(&stored.z)?;
    let params = problem.parameters();
    outln!(
        "case {case}: objective {:.9} (stored {:.9})",
        eval.value,
        stored.objective
    );
    let joints = problem.joints();
    let n = joints.len();
    let r = eval.stroke_residuals(problem.task());
    for (j, joint) in joints.iter().enumerate() {
        let name = if n == 1 {
            String::new()
        } else {
            format!(" {}", joint.name)
        };
        outln!(
            "nominal{name}: θ(t_f) − goal = {:.3e} {u}, ω(t_f) = {:.3e} {u}/s, rests at {:.9} {u} (t = {:.4} s) under the holding command {} {}",
            r[j],
            r[n + j],
            eval.nominal.rest_position[j],
            eval.nominal.rest_time,
            problem.holding_command()[j],
            problem.actuator().command_unit(),
            u = joint.unit,
        );
    }
    outln!(
        "{:<40}  {:>14}  {:>14}  {:>10}",
        "variant",
        "θ_final",
        "stored",
        "diff"
    );
    let mut worst: f64 = (eval.value - stored.objective).abs();
    for ((i, v), s) in problem.variants().iter().enumerate().zip(&stored.variants) {
        let label: Vec<String> = v
            .changes
            .iter()
            .map(|&(i, c)| format!("{} {:+}%", params[i].name, c * 100.0))
            .collect();
        for (j, joint) in joints.iter().enumerate() {
            let (now, then) = (eval.rest_position(i)[j], s.final_position.get(j).copied());
            let diff = then.map_or(f64::INFINITY, |t| now - t);
            worst = worst.max(diff.abs());
            let label = if n == 1 {
                label.join(", ")
            } else {
                format!("{} ({})", label.join(", "), joint.name)
            };
            outln!(
                "{:<40}  {:>14.9}  {:>14.9}  {:>10.1e}",
                label,
                now,
                then.unwrap_or(f64::NAN),
                diff
            );
        }
    }
    Ok(if worst <= 1e-12 {
        ExitCode::SUCCESS
    } else {
        errln!("re-simulation differs from the stored results by {worst:.3e}");
        ExitCode::from(1)
    })
}

/// A stored case of a results file, with the plan of its embedded recipe and
/// the case's entry in it.
///
/// # Errors
/// If the file cannot be read, has no such case, or its recipe no longer
/// builds the case.
pub fn load_case(results: &Path, case: &str) -> anyhow::Result<(CaseResult, Plan, PlannedCase)> {
    let res = super::open_results(results)?;
    let stored = res.case(case).cloned().with_context(|| {
        let names: Vec<&str> = res.cases.iter().map(|c| c.name.as_str()).collect();
        format!(
            "{}: no case `{case}`; it has: {}",
            results.display(),
            names.join(", ")
        )
    })?;
    let recipe = LoadedRecipe::from_text(Path::new(&res.recipe_file), res.recipe_text.clone())
        .with_context(|| format!("{}: the embedded recipe", results.display()))?;
    let plan = recipe.plan()?;
    let planned = plan
        .cases
        .iter()
        .find(|c| c.case.name == case)
        .cloned()
        .with_context(|| format!("case `{case}` is not in the embedded recipe's plan"))?;
    Ok((stored, plan, planned))
}
