//! The drift figure of a cycles study's results, drawn by `equifinal-plot`
//! (`drift`): `P^k(s) − s` against the cycle `k`, one panel per profile and
//! joint, one line per model.

use std::path::{Path, PathBuf};

use equifinal_plot::{DriftData, DriftModel, DriftProfile, Format};
use equifinal_recipe::RecipeError;

use crate::study::CyclesResults;

/// Draws `figures/NAME.svg`; its path.
///
/// # Errors
/// If the file cannot be written.
pub(crate) fn drift(results: &CyclesResults, figures: &Path) -> Result<PathBuf, RecipeError> {
    let data = DriftData {
        title: format!(
            "{}: drift after k cycles, P^k(start) − start",
            results.recipe_name
        ),
        joints: results.joints.clone(),
        cycles: results.cycles,
        profiles: results
            .profiles
            .iter()
            .map(|p| DriftProfile {
                label: p.label.clone(),
                contraction_term: p.contraction_term,
                models: p
                    .models
                    .iter()
                    .map(|m| DriftModel {
                        label: m.label.clone(),
                        drift: m.drift.clone(),
                    })
                    .collect(),
            })
            .collect(),
    };
    let out = figures.join(&results.recipe_name);
    equifinal_plot::drift(&data, &out, Format::Svg).map_err(|e| RecipeError::Study {
        path: out.with_extension("svg"),
        message: format!("the drift figure: {e}"),
    })
}
