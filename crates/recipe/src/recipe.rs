//! The recipe: a TOML file naming every component of an experiment.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use equifinal_core::{
    Actuator, Objective, Parameterisation, Plant, Problem, Search, Solver, Task, ValidationError,
};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::RecipeError;
use crate::study::{MinMax, ParameterGroup, Study};

/// The default search: 16 seeded starts of the recipe's solver.
fn default_search() -> Box<dyn Search> {
    Box::new(equifinal_solvers::MultiStart::default())
}

/// Reads `[search]`, accepting the form from before searches were typed: a
/// table without `type` is a `multi_start`, or an `elite` keeping `refine`
/// starts when `refine > 0`.
fn deserialize_search<'de, D>(d: D) -> Result<Box<dyn Search>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    let mut table = toml::Table::deserialize(d)?;
    if !table.contains_key("type") {
        let kind = match table.remove("refine") {
            Some(toml::Value::Integer(0)) | None => "multi_start",
            Some(keep) => {
                table.insert("keep".into(), keep);
                "elite"
            }
        };
        table.insert("type".into(), kind.into());
    }
    typed(table)
}

/// A typetag object from its table (with its `type`), the error as the
/// deserializer's.
fn typed<T: DeserializeOwned, E: serde::de::Error>(table: toml::Table) -> Result<T, E> {
    toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| E::custom(e.message()))
}

/// Published values to print beside a study's results (e.g. the paper's Table II).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reference {
    /// The parameter group's label, e.g. `coulomb_friction`.
    pub parameter: String,
    /// Published minimised objective.
    pub e_min: Option<f64>,
    /// Published maximised objective.
    pub e_max: Option<f64>,
    /// Published factor of improvement `1 − e_min/e_max`.
    pub f: Option<f64>,
    /// Where the numbers come from, e.g. `paper Table II`.
    #[serde(default)]
    pub source: String,
}

/// An experiment: plant, actuator, task, parameterisation, objective,
/// solver and study, plus the seed that makes it repeatable.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recipe {
    /// Short name; the results file is `NAME.json`.
    pub name: String,
    /// One line on what the recipe reproduces.
    #[serde(default)]
    pub description: String,
    /// Seed of every random choice (multi-start points, stochastic solvers).
    pub seed: u64,
    /// The model (`type = "arm1dof"`, ...).
    pub plant: Box<dyn Plant>,
    /// The drive (`type = "current"` or `"voltage"`).
    pub actuator: Box<dyn Actuator>,
    /// Start, goal, stroke time and run-out limit (defaults: 0 → 1 rad in 1 s).
    #[serde(default)]
    pub task: Task,
    /// Decision vector → command (`type = "piecewise_constant"`, ...).
    pub parameterisation: Box<dyn Parameterisation>,
    /// Variants and their scoring (`type = "rms"`, `"worst_case"`,
    /// `"multi_parameter"`); a `min_max` study needs one, a `grid` study
    /// computes its own E.
    #[serde(default)]
    pub objective: Option<Box<dyn Objective>>,
    /// The local solver run from every start (`type = "sqp"`, ...).
    pub solver: Box<dyn Solver>,
    /// Where the solver starts and what is done with its runs (`type =
    /// "multi_start"` (the default), `"elite"`, `"none"`).
    #[serde(default = "default_search", deserialize_with = "deserialize_search")]
    pub search: Box<dyn Search>,
    /// What the recipe does: `type = "min_max"` (the default: parameters
    /// and directions) or a plugin's kind (`"grid"`, Table IV).
    #[serde(deserialize_with = "deserialize_study")]
    pub study: Box<dyn Study>,
    /// Published values to print beside the results.
    #[serde(default)]
    pub reference: Vec<Reference>,
    /// Optional: run the study at each value of one numeric field.
    #[serde(default)]
    pub sweep: Option<crate::Sweep>,
}

/// Reads `[study]`; a table without `type` is a `min_max` study (the only
/// kind before studies were typed).
fn deserialize_study<'de, D>(d: D) -> Result<Box<dyn Study>, D::Error>
where
    D: serde::Deserializer<'de>,
{
    let mut table = toml::Table::deserialize(d)?;
    if !table.contains_key("type") {
        table.insert("type".into(), "min_max".into());
    }
    typed(table)
}

/// A recipe with where it came from: the file and its exact text.
#[derive(Debug)]
pub struct LoadedRecipe {
    /// The parsed recipe.
    pub recipe: Recipe,
    /// The file it was read from.
    pub path: PathBuf,
    /// The file's text, embedded in results so they reproduce themselves.
    pub text: String,
}

impl LoadedRecipe {
    /// Reads, parses and validates a recipe file.
    ///
    /// # Errors
    /// If the file cannot be read, does not parse, or any value is invalid;
    /// the error names the file and the field.
    pub fn load(path: &Path) -> Result<Self, RecipeError> {
        let text = std::fs::read_to_string(path).map_err(|source| RecipeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_text(path, text)
    }

    /// The same recipe with its top-level `seed` set to `seed` (`run
    /// --seed`): the text's `seed = …` line is replaced (a `seed` inside a
    /// table, a study's own, is left alone), so that the cases, the
    /// checkpoint and the results' embedded recipe all have the seed the
    /// run used.
    ///
    /// # Errors
    /// As [`LoadedRecipe::from_text`], and if the text has no top-level
    /// `seed = …` line to rewrite.
    pub fn with_seed(&self, seed: u64) -> Result<Self, RecipeError> {
        let mut text = String::with_capacity(self.text.len() + 16);
        let (mut root, mut replaced) = (true, false);
        for line in self.text.split_inclusive('\n') {
            let t = line.trim_start();
            root &= !t.starts_with('[');
            let key = t.strip_prefix("seed").map(str::trim_start);
            if root && !replaced && key.is_some_and(|rest| rest.starts_with('=')) {
                text.push_str(&format!("seed = {seed}\n"));
                replaced = true;
            } else {
                text.push_str(line);
            }
        }
        let loaded = Self::from_text(&self.path, text)?;
        if !replaced || loaded.recipe.seed != seed {
            return Err(RecipeError::Invalid {
                path: self.path.clone(),
                field: "seed".into(),
                message: format!(
                    "could not be set to {seed}: the text has no top-level `seed = …` line"
                ),
            });
        }
        Ok(loaded)
    }

    /// Parses and validates recipe `text` that came from `path`.
    ///
    /// # Errors
    /// As [`LoadedRecipe::load`], without the I/O.
    pub fn from_text(path: &Path, text: String) -> Result<Self, RecipeError> {
        let recipe: Recipe = toml::from_str(&text).map_err(|e| {
            let mut message = crate::locate::describe::<Recipe>(&text, &e);
            if names_an_unknown_type(&message, &text) {
                message.push_str(
                    "\n(this `type` is not registered in this binary: the plugin crate that provides it is not linked. \
                     `equifinal list` shows the registered types; a binary that links a plugin is a crate depending on \
                     `equifinal` and the plugin whose main.rs is `use the_plugin as _; fn main() -> std::process::ExitCode { equifinal::cli::main() }`)",
                );
            }
            RecipeError::Parse {
                path: path.to_path_buf(),
                message,
            }
        })?;
        let loaded = LoadedRecipe {
            recipe,
            path: path.to_path_buf(),
            text,
        };
        loaded.validate()?;
        // Every integer must also be a TOML one (signed 64-bit), as the
        // text is re-read as a table (`plugin_types`, the results' copy):
        // a settings field of type u64 takes larger ones.
        if let Err(e) = toml::from_str::<toml::Table>(&loaded.text) {
            return Err(RecipeError::Parse {
                path: path.to_path_buf(),
                message: e.to_string(),
            });
        }
        Ok(loaded)
    }

    fn invalid(&self, field: impl Into<String>, message: impl Into<String>) -> RecipeError {
        RecipeError::Invalid {
            path: self.path.clone(),
            field: field.into(),
            message: message.into(),
        }
    }

    /// An error from a component's `validate`: its field joins the
    /// section's path (`section.field`).
    fn component(&self, section: &str, e: ValidationError) -> RecipeError {
        self.invalid(e.field_in(section), e.message)
    }

    /// Checks every value and that the study fits the plant.
    ///
    /// # Errors
    /// The first problem found, naming the file and field.
    pub fn validate(&self) -> Result<(), RecipeError> {
        let r = &self.recipe;
        // TOML integers are signed 64-bit: a larger seed would not survive
        // the recipe's text, which the results embed and runs re-read.
        if r.seed > i64::MAX as u64 {
            return Err(self.invalid(
                "seed",
                format!(
                    "{} must be at most {} (TOML integers are signed 64-bit)",
                    r.seed,
                    i64::MAX
                ),
            ));
        }
        if r.name.trim().is_empty() || r.name.contains(['/', '\\']) {
            return Err(self.invalid(
                "name",
                format!("{:?} must be a non-empty file name", r.name),
            ));
        }
        r.task.validate().map_err(|m| self.component("task", m))?;
        r.plant.validate().map_err(|m| self.component("plant", m))?;
        r.actuator
            .validate()
            .map_err(|m| self.component("actuator", m))?;
        r.parameterisation
            .validate()
            .map_err(|m| self.component("parameterisation", m))?;
        if let Some(o) = &r.objective {
            o.validate().map_err(|m| self.component("objective", m))?;
        }
        r.solver
            .validate()
            .map_err(|m| self.component("solver", m))?;
        self.validate_sizes()?;
        self.validate_joints()?;
        self.validate_search()?;
        r.study.validate(self)?;
        self.validate_references()?;
        if r.sweep.is_some() && r.study.min_max().is_none() {
            return Err(self.invalid(
                "sweep",
                "a sweep reruns a min_max study; this study is not one",
            ));
        }
        self.validate_sweep()
    }

    /// Sizes that cannot fit in memory (or in any reasonable time), refused
    /// with the limit and the reason before anything is allocated.
    fn validate_sizes(&self) -> Result<(), RecipeError> {
        let r = &self.recipe;
        let per_joint = r.parameterisation.dim();
        let n = per_joint.saturating_mul(r.task.joints());
        if n > MAX_VARIABLES {
            let bytes = 8.0 * (n as f64).powi(2);
            return Err(self.invalid(
                "parameterisation",
                format!(
                    "{n} decision variables ({per_joint} per joint × {} joint(s)): SQP keeps a dense n × n quasi-Newton matrix per start, 8·n² = {bytes:.2e} bytes; at most {MAX_VARIABLES} variables ({} MiB per start) are allowed",
                    r.task.joints(),
                    8 * MAX_VARIABLES * MAX_VARIABLES / (1 << 20)
                ),
            ));
        }
        let starts = r.search.planned_starts();
        if starts > MAX_STARTS {
            return Err(self.invalid(
                "search.starts",
                format!(
                    "{starts}: every start's report is kept for the results; at most {MAX_STARTS} starts per case are allowed"
                ),
            ));
        }
        if let Some(s) = &r.sweep
            && s.values.len() > MAX_SWEEP_POINTS
        {
            return Err(self.invalid(
                "sweep.values",
                format!(
                    "{} values: each is a whole study; at most {MAX_SWEEP_POINTS} are allowed",
                    s.values.len()
                ),
            ));
        }
        Ok(())
    }

    /// The objective, which a min_max study needs.
    ///
    /// # Errors
    /// If the recipe has none.
    pub fn objective(&self) -> Result<&(dyn Objective + 'static), RecipeError> {
        self.recipe
            .objective
            .as_deref()
            .ok_or_else(|| self.missing_objective())
    }

    fn missing_objective(&self) -> RecipeError {
        self.invalid(
            "objective",
            "missing: a min_max study needs an [objective] (type = \"rms\", say)",
        )
    }

    /// The checks of a [`MinMax`] study: its objective and groups.
    pub(crate) fn validate_min_max(&self, study: &MinMax) -> Result<(), RecipeError> {
        self.objective()?
            .validate_joints(self.recipe.plant.joints().len())
            .map_err(|m| self.component("objective", m))?;
        self.validate_study(study)
    }

    /// The command the plant holds after the stroke, per joint: its holding
    /// command for the nominal model at the goal.
    ///
    /// # Errors
    /// If the plant cannot hold the goal.
    pub fn holding_command(&self) -> Result<equifinal_core::Joints, RecipeError> {
        let r = &self.recipe;
        let nominal: Vec<f64> = r.plant.parameters().iter().map(|p| p.nominal).collect();
        r.plant
            .holding_command(&nominal, r.actuator.as_ref(), &r.task)
            .map_err(|e| self.invalid("task.goal", format!("the plant cannot hold the goal: {e}")))
    }

    /// The task, the objective's per-joint settings and the plant's holding
    /// command against the plant's joints and the actuator's limit.
    fn validate_joints(&self) -> Result<(), RecipeError> {
        let r = &self.recipe;
        let joints = r.plant.joints();
        let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
        for (field, v) in [("task.start", &r.task.start), ("task.goal", &r.task.goal)] {
            if v.len() != joints.len() {
                let form = if joints.len() == 1 {
                    "a number".to_string()
                } else {
                    format!("a list of {} numbers", joints.len())
                };
                return Err(self.invalid(
                    field,
                    format!(
                        "{:?} has {} values; the plant has {} joint(s) ({}), so give {form}",
                        v.as_slice(),
                        v.len(),
                        joints.len(),
                        names.join(", ")
                    ),
                ));
            }
        }
        let nominal: Vec<f64> = r.plant.parameters().iter().map(|p| p.nominal).collect();
        if let Some(bound) = r.plant.travel_bound(&nominal, r.actuator.as_ref(), &r.task) {
            for (j, &b) in bound.iter().enumerate() {
                let travel = r.task.travel(j).abs();
                if travel > b {
                    return Err(self.invalid(
                        "task.goal",
                        format!(
                            "{:?} is {travel} {} from the start on joint `{}`, but in task.stroke_time = {} s the nominal model moves at most {b:.4} {} within actuator.{} = ±{} (the plant's physical bound, e.g. full command the whole stroke and no friction for the arm); no command reaches it",
                            r.task.goal.as_slice(),
                            joints[j].unit,
                            names[j],
                            r.task.stroke_time,
                            joints[j].unit,
                            limit_field(r.actuator.command_name()),
                            r.actuator.limit(),
                        ),
                    ));
                }
            }
        }
        let hold = self.holding_command()?;
        let limit = r.actuator.limit();
        for (j, h) in hold.iter().enumerate() {
            if !(h.is_finite() && h.abs() <= limit) {
                return Err(self.invalid(
                    "task.goal",
                    format!(
                        "{:?} needs a holding {} of {h:.4} {} on joint `{}` after the stroke, beyond actuator.{} = ±{limit}",
                        r.task.goal.as_slice(),
                        r.actuator.command_name(),
                        r.actuator.command_unit(),
                        names[j],
                        limit_field(r.actuator.command_name()),
                    ),
                ));
            }
        }
        Ok(())
    }

    fn validate_search(&self) -> Result<(), RecipeError> {
        let s = &self.recipe.search;
        s.validate().map_err(|m| self.component("search", m))?;
        if let Some(g) = s.initial_guess() {
            let joints = self.recipe.task.joints();
            let n = self.recipe.parameterisation.dim() * joints;
            if g.len() != n {
                return Err(self.invalid(
                    "search.initial_guess",
                    format!(
                        "has {} values; the parameterisation has {n} variables ({} per joint × {joints} joints)",
                        g.len(),
                        self.recipe.parameterisation.dim()
                    ),
                ));
            }
            let limit = self.recipe.actuator.limit();
            if let Some((i, v)) = g
                .iter()
                .enumerate()
                .find(|(_, v)| !(v.is_finite() && v.abs() <= limit))
            {
                return Err(self.invalid(
                    format!("search.initial_guess[{i}]"),
                    format!("{v} must be finite and within ±{limit} (the actuator limit)"),
                ));
            }
        }
        Ok(())
    }

    fn validate_study(&self, study: &MinMax) -> Result<(), RecipeError> {
        if study.parameters.is_empty() {
            return Err(self.invalid("study.parameters", "is empty; name at least one parameter"));
        }
        if study.directions.is_empty() {
            return Err(self.invalid("study.directions", "is empty; use minimise and/or maximise"));
        }
        let params = self.recipe.plant.parameters();
        let known = params
            .iter()
            .map(|p| p.name.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let mut seen = HashSet::new();
        for (i, group) in study.parameters.iter().enumerate() {
            let field = format!("study.parameters[{i}]");
            let names = group.names();
            if names.is_empty() {
                return Err(self.invalid(field, "is an empty group"));
            }
            let mut inner = HashSet::new();
            for name in &names {
                match params.iter().find(|p| p.name == *name) {
                    None => {
                        return Err(self.invalid(
                            field,
                            format!("unknown parameter `{name}`; the plant has: {known}"),
                        ));
                    }
                    Some(p) if !p.may_vary => {
                        return Err(
                            self.invalid(field, format!("parameter `{name}` may not be varied"))
                        );
                    }
                    Some(_) => {}
                }
                if !inner.insert(*name) {
                    return Err(self.invalid(field, format!("names `{name}` twice")));
                }
            }
            if !seen.insert(group.label()) {
                return Err(self.invalid(field, format!("`{}` is studied twice", group.label())));
            }
            if let ParameterGroup::Together(_) = group {
                // The objective decides how a group is sampled; check it accepts it.
                let idx: Vec<usize> = names
                    .iter()
                    .map(|n| params.iter().position(|p| p.name == *n).unwrap_or(0))
                    .collect();
                self.objective()?
                    .variants(&idx, &params)
                    .map_err(|m| self.invalid("objective", m))?;
            }
        }
        let mut dirs = HashSet::new();
        for d in &study.directions {
            if !dirs.insert(*d) {
                return Err(self.invalid("study.directions", format!("lists {d:?} twice")));
            }
        }
        Ok(())
    }

    fn validate_references(&self) -> Result<(), RecipeError> {
        let labels = self.recipe.study.labels();
        for (i, r) in self.recipe.reference.iter().enumerate() {
            if !labels.contains(&r.parameter) {
                return Err(self.invalid(
                    format!("reference[{i}].parameter"),
                    format!(
                        "`{}` is not in study.parameters ({})",
                        r.parameter,
                        labels.join(", ")
                    ),
                ));
            }
            for (name, v) in [("e_min", r.e_min), ("e_max", r.e_max), ("f", r.f)] {
                if let Some(v) = v.filter(|v| !v.is_finite()) {
                    return Err(self.invalid(
                        format!("reference[{i}].{name}"),
                        format!("{v} must be finite"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Builds the problem of one parameter group (components are copied, so
    /// the recipe can build every case).
    ///
    /// # Errors
    /// If the problem cannot be assembled (it can, once `validate` passed).
    pub fn problem(&self, group: &ParameterGroup) -> Result<Problem, RecipeError> {
        let r = &self.recipe;
        Problem::new(
            r.task.clone(),
            r.plant.clone(),
            r.actuator.clone(),
            r.parameterisation.clone(),
            r.objective
                .clone()
                .ok_or_else(|| self.missing_objective())?,
            &group.names(),
        )
        .map_err(|e| {
            self.invalid(
                format!("study.parameters ({})", group.label()),
                e.to_string(),
            )
        })
    }
}

/// Most decision variables a recipe may have: SQP's dense quasi-Newton
/// matrix is then 128 MiB per start.
pub const MAX_VARIABLES: usize = 4096;
/// Most starts per case.
pub const MAX_STARTS: usize = 1_000_000;
/// Most values of a sweep.
pub const MAX_SWEEP_POINTS: usize = 10_000;

/// The recipe field of an actuator's limit, by its command's name.
fn limit_field(command: &str) -> String {
    format!("max_{command}")
}

/// Whether a parse error's `unknown variant `x`` is a component's `type = "x"`
/// (a plugin type this binary does not link) rather than a value of some
/// other choice, such as `study.rig.clock`.
fn names_an_unknown_type(message: &str, text: &str) -> bool {
    let Some(variant) = message
        .split_once("unknown variant `")
        .and_then(|(_, r)| r.split('`').next())
    else {
        return false;
    };
    text.lines().any(|line| {
        line.trim_start()
            .strip_prefix("type")
            .and_then(|r| r.trim_start().strip_prefix('='))
            .map(|r| r.trim_start().trim_start_matches(['"', '\'']))
            .is_some_and(|r| {
                r.strip_prefix(variant)
                    .is_some_and(|r| r.starts_with(['"', '\'']))
            })
    })
}
