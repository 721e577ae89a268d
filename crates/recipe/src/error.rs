//! Errors of loading, validating and running recipes.

use std::path::PathBuf;

/// What went wrong with a recipe or a results file; every variant names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecipeError {
    /// Occurs when a file cannot be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Occurs when the TOML is malformed or does not match the recipe's
    /// shape (unknown field, unknown `type`, wrong value type, ...).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and field.
        message: String,
    },
    /// Occurs when a value is out of range or inconsistent with another.
    #[error("{path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field's path in the recipe, e.g. `parameterisation.segments`.
        field: String,
        /// What is wrong, with the value.
        message: String,
    },
    /// Occurs when a results file is malformed or does not fit the request.
    #[error("{path}: {message}")]
    Results {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Occurs when a study fails while it runs (a replay aborted, say).
    #[error("{path}: {message}")]
    Study {
        /// The recipe.
        path: PathBuf,
        /// What went wrong, with where.
        message: String,
    },
    /// Occurs when a run is cancelled (Ctrl-C): no results are written.
    #[error(
        "{path}: interrupted during {current}, after {done} of {total} {unit} had finished; no results written"
    )]
    Interrupted {
        /// The recipe.
        path: PathBuf,
        /// Units of work finished before the interruption.
        done: usize,
        /// Units of work the run had.
        total: usize,
        /// What they are: `cases`, `replays`.
        unit: &'static str,
        /// What was running, e.g. `case inertia/minimise`.
        current: String,
    },
}
