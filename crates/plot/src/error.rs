//! What can go wrong while drawing a figure.

use std::path::PathBuf;

use equifinal_core::SimError;
use equifinal_recipe::RecipeError;

/// Why a figure or table could not be made; every variant names the case,
/// the recipe or the file it concerns.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// Occurs when a figure needs a case the results file does not hold.
    #[error("results of recipe `{recipe}`: no case `{case}` (it has: {known})")]
    MissingCase {
        /// The recipe's name.
        recipe: String,
        /// The case asked for, e.g. `coulomb_friction/minimise`.
        case: String,
        /// The cases the file holds, comma separated.
        known: String,
    },
    /// Occurs when the recipe embedded in the results cannot be rebuilt
    /// (for instance because the plant's plugin is not linked into the
    /// program, so its `type` is unknown).
    #[error("recipe {file} embedded in the results, case `{case}`: {source}")]
    Recipe {
        /// The recipe file named in the results.
        file: String,
        /// The case that needed it.
        case: String,
        /// What the recipe crate reported.
        source: Box<RecipeError>,
    },
    /// Occurs when a case's best command cannot be re-simulated.
    #[error("case `{case}`, {model}: {source}")]
    Simulation {
        /// The case.
        case: String,
        /// Which model failed, e.g. `nominal` or `coulomb_friction −20 %`.
        model: String,
        /// What the plant reported.
        source: SimError,
    },
    /// Occurs when the results hold nothing a figure can show (an empty
    /// table, a case without variants).
    #[error("{figure}: {message}")]
    NoData {
        /// The figure, e.g. `fig4`.
        figure: &'static str,
        /// What is missing.
        message: String,
    },
    /// Occurs when plotters fails to draw or write a file.
    #[error("{path}: drawing failed: {message}")]
    Draw {
        /// The output file.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
    /// Occurs when the output directory cannot be created.
    #[error("{path}: {source}")]
    Io {
        /// The directory or file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}
