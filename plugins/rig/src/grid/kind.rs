//! The grid study as a kind of `[study]`: `equifinal check` and `equifinal
//! run` take a Table IV recipe like any other.

use std::path::{Path, PathBuf};

use equifinal_core::Executor;
use equifinal_recipe::{Checkpoint, LoadedRecipe, Progress, RecipeError, Study, StudyOutput};

use crate::grid::{
    Grid, GridStudy, KeptProfile, ProfileStore, Table4, Table4Error, Table4Run, figures,
    profiles_with, render_table, run_study_with,
};
use crate::{Interrupt, RigError};

/// A Table IV error as a recipe error of the recipe at `path`.
fn recipe_error(path: &Path, e: Table4Error) -> RecipeError {
    match e {
        Table4Error::Invalid {
            path,
            field,
            message,
        } => RecipeError::Invalid {
            path,
            field,
            message,
        },
        Table4Error::Io { path, error } => RecipeError::Io {
            path,
            source: error,
        },
        Table4Error::Parse { path, message } => RecipeError::Parse { path, message },
        other => RecipeError::Study {
            path: path.to_path_buf(),
            message: other.to_string(),
        },
    }
}

equifinal_core::register!(study "grid");

#[typetag::serde(name = "grid")]
impl Study for GridStudy {
    fn validate(&self, recipe: &LoadedRecipe) -> Result<(), RecipeError> {
        Table4 {
            loaded: recipe,
            study: self,
        }
        .validate()
        .map_err(|e| recipe_error(&recipe.path, e))
    }

    fn labels(&self) -> Vec<String> {
        self.parameters.iter().map(|p| p.name.clone()).collect()
    }

    fn summary(&self, _recipe: &LoadedRecipe) -> Result<String, RecipeError> {
        let values: usize = self.parameters.iter().map(|p| p.values.len()).sum();
        Ok(format!(
            "a grid of {} profiles, each replayed {values} times on the emulated rig",
            self.points
        ))
    }

    fn run(
        &self,
        recipe: &LoadedRecipe,
        exec: &Executor<'_>,
        _threads: usize,
        progress: &dyn Progress,
        checkpoint: Option<&Checkpoint>,
        _out: &Path,
    ) -> Result<Box<dyn StudyOutput>, RecipeError> {
        let t = Table4 {
            loaded: recipe,
            study: self,
        };
        let err = |e| recipe_error(&recipe.path, e);
        let interrupted = |done: usize, total: usize, current: &str| RecipeError::Interrupted {
            path: recipe.path.clone(),
            done,
            total,
            unit: "replays",
            current: current.to_string(),
        };
        let case = exec.case("grid");
        let control = case.control(0);
        let grid = profiles_with(t, &control).map_err(err)?;
        if exec.cancelled() {
            return Err(interrupted(0, 0, "the grid's nominal solves"));
        }
        let mut last = (0, 0, String::new());
        let interrupt = Interrupt(exec.cancel_flag());
        let run = run_study_with(
            t,
            &grid,
            &interrupt,
            &control,
            &mut |done: usize, total: usize, what: &str| {
                last = (done, total, what.to_string());
                progress.step(done, total, what);
            },
            checkpoint.map(|c| c as &dyn ProfileStore),
        );
        let run = match run {
            Err(Table4Error::Rig { error, context })
                if matches!(error.cause(), RigError::Interrupted) =>
            {
                return Err(interrupted(last.0, last.1, &context));
            }
            other => other.map_err(err)?,
        };
        if exec.cancelled() {
            return Err(interrupted(last.0, last.1, "the model curve"));
        }
        Ok(Box::new(Table4Output {
            summary: grid_summary(&grid, t.limit()),
            run,
        }))
    }
}

/// A checkpoint keeps a grid study's finished profiles, one record each.
impl ProfileStore for Checkpoint {
    fn load(&self, index: usize) -> Option<KeptProfile> {
        self.load_value(index, &format!("profile {index}"))
    }

    fn save(&self, kept: &KeptProfile) -> Result<(), Table4Error> {
        let index = kept.run.index;
        self.save_value(index, &format!("profile {index}"), kept)
            .map_err(|e| Table4Error::Io {
                path: self.dir().to_path_buf(),
                error: std::io::Error::other(e.to_string()),
            })
    }
}

/// The grid's line: its range, and how many values have a profile.
fn grid_summary(grid: &Grid, limit: f64) -> String {
    format!(
        "grid: {} first set points in [{:+.4}, {:+.4}] A, {} with a profile, {} without a solution within ±{limit} A{}",
        grid.profiles.len(),
        grid.range.0,
        grid.range.1,
        grid.feasible().count(),
        grid.infeasible(),
        grid.scan_infeasible.map_or(String::new(), |n| format!(
            " (span = feasible: {n} of {} over [{:+}, {:+}] A had none)",
            grid.profiles.len(),
            grid.asked.0,
            grid.asked.1
        ))
    )
}

/// A finished grid study, as `equifinal run` writes and prints it.
struct Table4Output {
    summary: String,
    run: Table4Run,
}

impl StudyOutput for Table4Output {
    fn write(&self, dir: &Path) -> Result<PathBuf, RecipeError> {
        self.run
            .write(dir)
            .map_err(|e| recipe_error(Path::new(&self.run.results.recipe_file), e))
    }

    fn render(&self) -> String {
        format!("{}\n{}", self.summary, render_table(&self.run.results))
    }

    fn figures(&self, dir: &Path, out: &Path) -> Result<Vec<PathBuf>, RecipeError> {
        figures(&self.run.results, dir, out, &equifinal_plot::Format::ALL)
            .map_err(|e| recipe_error(Path::new(&self.run.results.recipe_file), e))
    }
}
