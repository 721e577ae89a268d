//! The study: what a recipe does with its components. One concept with
//! kinds, each a typetag object under `[study] type = "..."`:
//!
//! - `min_max` (this crate; the default when `type` is absent): the
//!   objective minimised and maximised for each parameter group, one case
//!   per group and direction, each solved by the recipe's search and
//!   solver; a `[sweep]` reruns it at each value of one field.
//! - `grid` (the rig plugin): the paper's Table IV, a grid of profiles
//!   whose nominal constraints are solved by the recipe's solver, each
//!   replayed on the emulated rig.
//!
//! A plugin adds a kind by implementing [`Study`] and registering it with
//! `#[typetag::serde(name = "...")]`.

use std::fmt::Debug;
use std::path::{Path, PathBuf};

use equifinal_core::{Direction, Executor};
use serde::{Deserialize, Serialize};

use crate::{Checkpoint, LoadedRecipe, Progress, RecipeError, Results, Shard};

/// A kind of study.
///
/// Who calls it: [`LoadedRecipe::validate`] calls [`Study::validate`] once
/// the shared components are valid; `equifinal check` prints
/// [`Study::summary`]; `equifinal run` calls [`LoadedRecipe::run_study`],
/// which runs a [`MinMax`] study case by case through the executor and any
/// other kind through [`Study::run`].
#[typetag::serde(tag = "type")]
pub trait Study: Debug + Send + Sync {
    /// The settings of a min/max study, which the recipe runs case by case
    /// (`None` for any other kind).
    fn min_max(&self) -> Option<&MinMax> {
        None
    }

    /// Checks the study against the recipe it is in.
    ///
    /// # Errors
    /// The first problem, naming the file and the field.
    fn validate(&self, recipe: &LoadedRecipe) -> Result<(), RecipeError>;

    /// The labels a `[[reference]]` row may name.
    fn labels(&self) -> Vec<String>;

    /// One line for `equifinal check`: how much work a run is.
    ///
    /// # Errors
    /// If the work cannot be planned.
    fn summary(&self, recipe: &LoadedRecipe) -> Result<String, RecipeError>;

    /// Runs a study that is not a [`MinMax`] (those run through
    /// [`LoadedRecipe::execute`]): with `exec`'s cancellation and the
    /// recipe's solver, reporting steps to `progress`, keeping each finished
    /// unit of work in `checkpoint` ([`Checkpoint::save_value`]) and taking
    /// the ones it holds from it. `out` is the directory the run writes its
    /// results into (`--out`), where a study may find the results of other
    /// runs it builds on.
    ///
    /// # Errors
    /// If the study fails, or [`RecipeError::Interrupted`].
    fn run(
        &self,
        recipe: &LoadedRecipe,
        exec: &Executor<'_>,
        threads: usize,
        progress: &dyn Progress,
        checkpoint: Option<&Checkpoint>,
        out: &Path,
    ) -> Result<Box<dyn StudyOutput>, RecipeError> {
        let _ = (exec, threads, progress, checkpoint, out);
        Err(RecipeError::Invalid {
            path: recipe.path.clone(),
            field: "study.type".into(),
            message: "this study runs case by case (LoadedRecipe::execute)".into(),
        })
    }
}

/// What a study that is not a [`MinMax`] produced: it writes its own
/// results file and figures.
pub trait StudyOutput: Send {
    /// Writes the results (and any files beside them) into `dir`; the
    /// results file's path.
    ///
    /// # Errors
    /// If a file cannot be written.
    fn write(&self, dir: &Path) -> Result<PathBuf, RecipeError>;

    /// The results as the text `equifinal run` prints.
    fn render(&self) -> String;

    /// Draws the study's figures into `figures` from the results written
    /// into `dir`; the files drawn.
    ///
    /// # Errors
    /// If a figure cannot be drawn.
    fn figures(&self, dir: &Path, figures: &Path) -> Result<Vec<PathBuf>, RecipeError>;
}

/// What running a recipe's study produced.
pub enum StudyResults {
    /// A min/max study's cases and tables (the results format of this crate).
    Cases(Box<Results>),
    /// Any other study's own results.
    Other(Box<dyn StudyOutput>),
}

impl LoadedRecipe {
    /// Runs the recipe's study: a [`MinMax`] study case by case (this shard's
    /// share of its cases), any other kind whole; both resume from and save
    /// to `checkpoint`; `out` is where the results will be written (see
    /// [`Study::run`]).
    ///
    /// # Errors
    /// As [`LoadedRecipe::execute`] or [`Study::run`]; a shard of a study
    /// that is not made of cases is refused.
    pub fn run_study(
        &self,
        threads: usize,
        shard: Option<Shard>,
        exec: &Executor<'_>,
        progress: &dyn Progress,
        checkpoint: Option<&Checkpoint>,
        out: &Path,
    ) -> Result<StudyResults, RecipeError> {
        if self.recipe.study.min_max().is_some() {
            return self
                .execute_resumable(threads, shard, exec, progress, checkpoint)
                .map(|r| StudyResults::Cases(Box::new(r)));
        }
        if shard.is_some() {
            return Err(RecipeError::Invalid {
                path: self.path.clone(),
                field: "study.type".into(),
                message: "only a min_max study is made of cases that shards can split".into(),
            });
        }
        self.recipe
            .study
            .run(self, exec, threads, progress, checkpoint, out)
            .map(StudyResults::Other)
    }
}

/// One entry of `study.parameters`: a single parameter, or several varied
/// together (for the `multi_parameter` objective).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParameterGroup {
    /// One parameter, by name.
    One(String),
    /// Several parameters varied at once.
    Together(Vec<String>),
}

impl ParameterGroup {
    /// The parameter names in this group.
    pub fn names(&self) -> Vec<&str> {
        match self {
            ParameterGroup::One(n) => vec![n.as_str()],
            ParameterGroup::Together(v) => v.iter().map(String::as_str).collect(),
        }
    }

    /// The group's label in tables and case names: names joined by `+`.
    pub fn label(&self) -> String {
        self.names().join("+")
    }
}

/// The paper's study (`[study] type = "min_max"`, the default): which
/// parameters a recipe varies and which way it drives the objective.
///
/// Every group is studied in every direction; each pair is one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MinMax {
    /// Parameter groups, e.g. `["coulomb_friction", "inertia"]` or
    /// `[["coulomb_friction", "viscous_friction"]]`.
    pub parameters: Vec<ParameterGroup>,
    /// Directions (default both: `["minimise", "maximise"]`).
    #[serde(default = "both_directions")]
    pub directions: Vec<Direction>,
}

fn both_directions() -> Vec<Direction> {
    vec![Direction::Minimise, Direction::Maximise]
}

/// One case of a study: a parameter group and a direction.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// `label/direction`, e.g. `coulomb_friction/minimise`.
    pub name: String,
    /// The parameter group.
    pub group: ParameterGroup,
    /// The direction.
    pub direction: Direction,
}

/// The word a direction is written as in recipes and case names.
pub fn direction_word(d: Direction) -> &'static str {
    match d {
        Direction::Minimise => "minimise",
        Direction::Maximise => "maximise",
    }
}

equifinal_core::register!(study "min_max");

#[typetag::serde(name = "min_max")]
impl Study for MinMax {
    fn min_max(&self) -> Option<&MinMax> {
        Some(self)
    }

    fn validate(&self, recipe: &LoadedRecipe) -> Result<(), RecipeError> {
        recipe.validate_min_max(self)
    }

    fn labels(&self) -> Vec<String> {
        self.parameters.iter().map(ParameterGroup::label).collect()
    }

    fn summary(&self, recipe: &LoadedRecipe) -> Result<String, RecipeError> {
        Ok(format!(
            "{} cases × {} starts",
            recipe.plan()?.cases.len(),
            recipe.recipe.search.planned_starts()
        ))
    }
}

impl MinMax {
    /// The cases, group by group, each group in the listed directions.
    pub fn cases(&self) -> Vec<Case> {
        self.parameters
            .iter()
            .flat_map(|g| {
                self.directions.iter().map(move |&d| Case {
                    name: format!("{}/{}", g.label(), direction_word(d)),
                    group: g.clone(),
                    direction: d,
                })
            })
            .collect()
    }
}
