//! Experiment recipes: a TOML file names plant, actuator, task,
//! parameterisation, objective, solver, seed and study; this crate loads and
//! validates it (strictly: unknown fields and types are refused, every value
//! is checked, errors name the file and field), runs every case, and writes
//! a results file that embeds the recipe so it reproduces itself.
//!
//! Plugins are typetag objects: linking a plugin crate registers its types,
//! and a recipe names them with `type = "..."`.
#![warn(missing_docs)]

mod checkpoint;
mod error;
mod locate;
mod log;
mod recipe;
mod results;
mod run;
mod study;
mod sweep;

pub use checkpoint::{Checkpoint, Opened};
pub use error::RecipeError;
pub use log::IterationLog;
pub use recipe::{LoadedRecipe, Recipe, Reference};
pub use results::{
    AGREE, CaseResult, Certificate, FORMAT, NominalResult, PluginTypes, Results, Shard,
    SolverStats, StartStats, SweepRow, SweepTable, TableRow, Timing, VariantResult,
    upgrade_format1,
};
pub use run::{Plan, PlannedCase, Progress, case_seed, merge};
pub use study::{Case, MinMax, ParameterGroup, Study, StudyOutput, StudyResults, direction_word};
pub use sweep::{Sweep, SweepPoint};
