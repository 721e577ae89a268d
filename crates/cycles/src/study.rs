//! The `cycles` study kind: its recipe section, its run and its results.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use equifinal_core::{
    Direction, Executor, Objective, PAPER_VARIATIONS, Problem, Rms, SimError, Status, Task, Variant,
};
use equifinal_recipe::{
    Checkpoint, LoadedRecipe, ParameterGroup, Progress, RecipeError, Results, Study, StudyOutput,
    case_seed,
};
use serde::{Deserialize, Serialize};

use crate::contract::{Contracting, contraction_of};
use crate::cycle::{Cycle, negated, spectral_radius};

/// Most cycles a study may ask for.
pub const MAX_CYCLES: usize = 100_000;

/// `|ρ(P′) − 1|` below which the return map counts as neutral.
pub const NEUTRAL: f64 = 1e-6;

/// Largest `|drift|` (rad) a run may reach and still count as cancelling.
pub const CANCELS: f64 = 1e-9;

/// Largest ratio of the last step `|P^K(s) − P^{K−1}(s)|` to the first
/// `|P(s) − s|` of a run that counts as settled on a fixed point.
pub const SETTLED: f64 = 1e-6;

/// Largest ratio of the last step to the first of a run that counts as
/// settling when `ρ(P′) < 1` where it ended (a slow but contracting
/// approach to the fixed point).
pub const CONVERGING: f64 = 1e-3;

/// Relative gap between the exact `P′` and central differences beyond
/// which the return map counts as not smooth at the start (a stick-slip
/// event within the difference step).
pub const SMOOTH: f64 = 1e-4;

/// The recipe's `[study]` of `type = "cycles"`.
///
/// ```toml
/// [study]
/// type = "cycles"
/// cycles = 50
/// parameters = ["inertia", "coulomb_friction"]
/// variations = [-0.2, 0.2]
///
/// [[study.profile]]
/// label = "robust"
/// optimise = "inertia"         # min of the recipe's objective
///
/// [[study.profile]]
/// label = "contracting"
/// optimise = "inertia"
/// contraction = 0.01           # plus 0.01 · C(z)
///
/// [[study.profile]]
/// label = "contracting from robust"
/// optimise = "inertia"
/// contraction = 0.01
/// from = "robust"              # one solver run from that profile's z
///
/// [[study.profile]]
/// label = "robust there, contracting back"
/// forward = "robust"           # an earlier profile's command…
/// back = "contracting"         # …and another's, negated, as the back stroke
///
/// [[study.profile]]
/// label = "table2"
/// results = "table2.json"   # in the run's output directory (--out)
/// case = "inertia/minimise"
///
/// [[study.profile]]
/// label = "stored both ways"
/// results = "table2.json"
/// case = "inertia/minimise"
/// back_results = "table2-back.json"  # the reversed task's
/// back_case = "inertia/minimise"                # case, used as it is
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cycles {
    /// Cycles to simulate per model (default 50).
    #[serde(default = "default_cycles")]
    pub cycles: usize,
    /// The parameters varied, one at a time, to make the models cycled
    /// beside the nominal one.
    pub parameters: Vec<String>,
    /// Their relative variations (default the paper's −20, −10, +10, +20 %).
    #[serde(default = "default_variations")]
    pub variations: Vec<f64>,
    /// The profiles to cycle.
    pub profile: Vec<Profile>,
}

fn default_cycles() -> usize {
    50
}

fn default_variations() -> Vec<f64> {
    PAPER_VARIATIONS.to_vec()
}

/// One `[[study.profile]]`: a stored case, or one optimised here.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Name in tables and figures.
    pub label: String,
    /// A results file of a `min_max` study with the same plant, drive, task
    /// and parameterisation (a relative path is in the run's output
    /// directory, `--out`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub results: Option<PathBuf>,
    /// The case of `results` to take, e.g. `inertia/minimise`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub case: Option<String>,
    /// Instead: optimise here, minimising the recipe's objective with these
    /// parameters varied (one name, or a list varied together).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub optimise: Option<ParameterGroup>,
    /// Weight `w` of the contraction term `w · C(z)` ([`contraction`](crate::contraction))
    /// added to the objective's surrogate (default 0; only with `optimise`).
    #[serde(default)]
    pub contraction: f64,
    /// With `optimise`: instead of the recipe's search, one run of its
    /// solver from the decision vector of this earlier profile.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
    /// Instead of `results` or `optimise`: the command of this earlier
    /// profile.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub forward: Option<String>,
    /// The profile (this one, the default, or an earlier one) whose command,
    /// negated, is the back stroke.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub back: Option<String>,
    /// Instead of a negated command: a results file of the reversed task
    /// (start and goal swapped, all else as this recipe's), whose case
    /// `back_case` is the back stroke as it is, with its own holding
    /// command — for a task the negation does not bring back (the pendulum
    /// from 0 to 1 rad, say).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub back_results: Option<PathBuf>,
    /// The case of `back_results`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub back_case: Option<String>,
}

/// Where a profile came from, as the results record it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ProfileSource {
    /// A case of a results file.
    Stored {
        /// The results file, as the recipe gives it.
        results: PathBuf,
        /// The case.
        case: String,
    },
    /// Optimised by this study.
    Optimised {
        /// The parameters the objective varied.
        parameters: Vec<String>,
        /// The contraction term's weight.
        contraction: f64,
        /// The profile whose decision vector started the one solver run, if
        /// not the recipe's search.
        warm_start: Option<String>,
        /// Whether the best point met the search's feasibility tolerance.
        feasible: bool,
    },
    /// An earlier profile's command.
    Reused {
        /// That profile's label.
        forward: String,
    },
}

/// How a model's drift behaves over the cycles, from the run itself and the
/// spectral radius `ρ` of `P′` where it ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Behaviour {
    /// The drift never exceeds [`CANCELS`]: each cycle undoes its error.
    Cancels,
    /// Not that, and the last cycle moved less than [`SETTLED`] times the
    /// first (or less than [`CONVERGING`] times, with `ρ < 1 −` [`NEUTRAL`]
    /// where it ended): the run has come, or is coming, to a fixed point of
    /// `P`, away from the start by the final drift.
    Settles,
    /// Neither, and `|ρ − 1| ≤` [`NEUTRAL`]: a neutral map keeps what each
    /// cycle adds, so the drift keeps growing.
    Accumulates,
    /// None of these: the run moves about without settling (a fixed point
    /// with `|P′| > 1` repels it; stick-slip keeps it bounded).
    Wanders,
}

impl Behaviour {
    /// The word tables print.
    pub fn word(self) -> &'static str {
        match self {
            Behaviour::Cancels => "cancels",
            Behaviour::Settles => "settles",
            Behaviour::Accumulates => "accumulates",
            Behaviour::Wanders => "wanders",
        }
    }
}

/// One model's run of cycles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelCycles {
    /// `nominal`, or e.g. `inertia +20%`.
    pub label: String,
    /// `(parameter, relative change)`; empty for the nominal model.
    pub changes: Vec<(String, f64)>,
    /// Rest position minus goal after each forward stroke, per joint.
    pub arrival_errors: Vec<Vec<f64>>,
    /// Rest position minus start after each back stroke (`P^k(s) − s`).
    pub drift: Vec<Vec<f64>>,
    /// `P′(s)` at the task's start, joints × joints row after row.
    pub p_prime_start: Vec<f64>,
    /// The same by central differences of `P` (step
    /// [`DIFFERENCE_STEP`](crate::DIFFERENCE_STEP)).
    pub p_prime_start_differenced: Vec<f64>,
    /// `P′` where the last cycle ended.
    pub p_prime_end: Vec<f64>,
    /// Whether the `P′` are exact (the plant's derivative by the start).
    pub exact: bool,
    /// Whether `p_prime_start` and `p_prime_start_differenced` agree within
    /// [`SMOOTH`] (relative): false where a stick-slip event falls within
    /// the difference step, and the exact value is one side's.
    pub smooth: bool,
    /// `|P^K(s) − P^{K−1}(s)|`, the largest joint's: how far the last
    /// cycle moved (the first cycle's step is `|drift[0]|`).
    pub last_step: f64,
    /// Spectral radius of `p_prime_start`.
    pub radius_start: f64,
    /// Spectral radius of `p_prime_end`.
    pub radius_end: f64,
    /// For one joint: the fixed point of `P` minus the start, if Newton's
    /// method found one (none when `P′ = 1`).
    pub fixed_point_offset: Option<Vec<f64>>,
    /// `P′` at that fixed point.
    pub p_prime_fixed: Option<Vec<f64>>,
    /// The classification.
    pub behaviour: Behaviour,
}

impl ModelCycles {
    /// The largest `|drift|` over every cycle and joint.
    pub fn max_drift(&self) -> f64 {
        self.drift
            .iter()
            .flatten()
            .fold(0.0, |m: f64, d| m.max(d.abs()))
    }
}

/// One profile's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProfileResult {
    /// The recipe's label.
    pub label: String,
    /// Where it came from.
    pub source: ProfileSource,
    /// The decision vector.
    pub z: Vec<f64>,
    /// The parameters the recipe's objective varies to score `z`.
    pub parameters: Vec<String>,
    /// The recipe's objective (E for RMS) of `z`, those parameters varied.
    pub objective: f64,
    /// The back stroke: the label of the profile whose negated command it
    /// is, or the stored case of the reversed task.
    pub back: String,
    /// Whether the back stroke is a negated command (else a stored one, as
    /// it is).
    pub back_negated: bool,
    /// The back stroke's command as the study simulated it (its pieces and
    /// its holding command), so that the file alone re-simulates every
    /// cycle (absent in files written before it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub back_command: Option<equifinal_core::Signal>,
    /// `C` of this cycle (forward command and back stroke, see
    /// [`contraction`](crate::contraction)): the contraction term without
    /// its weight.
    pub contraction_term: f64,
    /// Largest nominal end-of-stroke residual of the forward stroke.
    pub max_residual: f64,
    /// Every model: the nominal one first, then each parameter × variation.
    pub models: Vec<ModelCycles>,
    /// Wall time of this profile (optimisation included), s.
    pub wall_time_s: f64,
}

/// The value of `study` in a cycles results file.
pub const KIND: &str = "cycles";

fn kind() -> String {
    KIND.into()
}

/// What a `cycles` study writes (`NAME.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CyclesResults {
    /// `cycles` ([`KIND`]): how readers tell these results from others.
    #[serde(default = "kind")]
    pub study: String,
    /// This layout's version (1).
    pub format: u32,
    /// The framework's version.
    pub equifinal_version: String,
    /// The recipe's name.
    pub recipe_name: String,
    /// The recipe file.
    pub recipe_file: String,
    /// The recipe's text, so the results reproduce themselves.
    pub recipe_text: String,
    /// The plant's joint names.
    pub joints: Vec<String>,
    /// The forward stroke's start.
    pub start: Vec<f64>,
    /// The forward stroke's goal.
    pub goal: Vec<f64>,
    /// Cycles per model.
    pub cycles: usize,
    /// Every profile.
    pub profiles: Vec<ProfileResult>,
    /// Wall time of the whole study, s.
    pub total_wall_s: f64,
}

fn invalid(
    recipe: &LoadedRecipe,
    field: impl Into<String>,
    message: impl Into<String>,
) -> RecipeError {
    RecipeError::Invalid {
        path: recipe.path.clone(),
        field: field.into(),
        message: message.into(),
    }
}

fn failed(recipe: &LoadedRecipe, what: &str, e: impl std::fmt::Display) -> RecipeError {
    RecipeError::Study {
        path: recipe.path.clone(),
        message: format!("{what}: {e}"),
    }
}

impl Cycles {
    /// The models cycled: the nominal one, then each parameter at each
    /// variation, with their labels.
    fn models(&self, recipe: &LoadedRecipe) -> Result<Vec<(String, Variant)>, RecipeError> {
        let params = recipe.recipe.plant.parameters();
        let mut out = vec![("nominal".to_string(), Variant::nominal())];
        for (i, name) in self.parameters.iter().enumerate() {
            let p = params.iter().position(|p| &p.name == name).ok_or_else(|| {
                invalid(
                    recipe,
                    format!("study.parameters[{i}]"),
                    format!(
                        "`{name}` is not a parameter of the plant; it has: {}",
                        params
                            .iter()
                            .map(|p| p.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
            if !params[p].may_vary {
                return Err(invalid(
                    recipe,
                    format!("study.parameters[{i}]"),
                    format!("`{name}` may not be varied"),
                ));
            }
            for &c in &self.variations {
                out.push((
                    format!("{name} {:+}%", (c * 100.0 * 1e6).round() / 1e6),
                    Variant::single(p, c),
                ));
            }
        }
        Ok(out)
    }

    fn objective(&self, recipe: &LoadedRecipe) -> Box<dyn Objective> {
        recipe.recipe.objective.clone().unwrap_or_else(|| {
            Box::new(Rms {
                variations: self.variations.clone(),
                ..Rms::default()
            })
        })
    }

    /// The recipe's problem with the parameters `names` varied.
    fn problem(
        &self,
        recipe: &LoadedRecipe,
        names: &[&str],
        field: &str,
    ) -> Result<Problem, RecipeError> {
        let r = &recipe.recipe;
        Problem::new(
            r.task.clone(),
            r.plant.clone(),
            r.actuator.clone(),
            r.parameterisation.clone(),
            self.objective(recipe),
            names,
        )
        .map_err(|e| invalid(recipe, field, e.to_string()))
    }

    /// The recipe's task with start and goal swapped.
    fn reversed(&self, recipe: &LoadedRecipe) -> Task {
        let t = &recipe.recipe.task;
        Task {
            start: t.goal.clone(),
            goal: t.start.clone(),
            ..t.clone()
        }
    }

    /// The stored case's decision vector and parameters, checked against
    /// this recipe's plant, drive and parameterisation and against `task`;
    /// `fields` name the recipe's fields of the file and the case.
    fn stored(
        &self,
        recipe: &LoadedRecipe,
        file: &Path,
        case: &str,
        task: &Task,
        fields: (&str, &str),
        out: &Path,
    ) -> Result<(Vec<f64>, Vec<String>), RecipeError> {
        // A relative path is in the run's output directory, as for the
        // monte_carlo study: where a run of its recipe with the same --out
        // wrote it.
        let path = out.join(file);
        let results = Results::read(&path)?;
        let found = results.case(case).ok_or_else(|| RecipeError::Results {
            path: path.clone(),
            message: format!(
                "{}: no case `{case}`; the file has: {}",
                fields.1,
                results
                    .cases
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        })?;
        let theirs =
            LoadedRecipe::from_text(Path::new(&results.recipe_file), results.recipe_text.clone())?;
        let (a, b) = (&recipe.recipe, &theirs.recipe);
        let json = |v: Result<serde_json::Value, serde_json::Error>| v.unwrap_or_default();
        let pairs = [
            (
                "plant",
                json(serde_json::to_value(&a.plant)),
                json(serde_json::to_value(&b.plant)),
            ),
            (
                "actuator",
                json(serde_json::to_value(&a.actuator)),
                json(serde_json::to_value(&b.actuator)),
            ),
            (
                "task",
                json(serde_json::to_value(task)),
                json(serde_json::to_value(&b.task)),
            ),
            (
                "parameterisation",
                json(serde_json::to_value(&a.parameterisation)),
                json(serde_json::to_value(&b.parameterisation)),
            ),
        ];
        for (field, ours, stored) in pairs {
            if ours != stored {
                return Err(RecipeError::Results {
                    path,
                    message: format!(
                        "{}: the stored recipe's [{field}] is {stored}, where this study needs {ours}: the profile would be replayed on another setup",
                        fields.0
                    ),
                });
            }
        }
        Ok((found.z.clone(), found.parameters.clone()))
    }

    /// Runs one profile: its decision vector, then every model's cycles;
    /// `done` holds the earlier profiles' results.
    fn profile(
        &self,
        recipe: &LoadedRecipe,
        i: usize,
        done: &[ProfileResult],
        exec: &Executor<'_>,
        out: &Path,
    ) -> Result<ProfileResult, RecipeError> {
        let started = Instant::now();
        let p = &self.profile[i];
        let field = format!("study.profile[{i}]");
        let earlier = |label: &str, what: &str| {
            done.iter().find(|d| d.label == label).ok_or_else(|| {
                invalid(
                    recipe,
                    format!("{field}.{what}"),
                    format!("`{label}` is not the label of an earlier profile"),
                )
            })
        };
        let interrupted = |current: String| RecipeError::Interrupted {
            path: recipe.path.clone(),
            done: i,
            total: self.profile.len(),
            unit: "profiles",
            current,
        };
        let (z, problem, source, parameters) = match (&p.results, &p.case, &p.optimise, &p.forward)
        {
            (Some(file), Some(case), None, None) => {
                let (z, parameters) = self.stored(
                    recipe,
                    file,
                    case,
                    &recipe.recipe.task,
                    (&format!("{field}.results"), &format!("{field}.case")),
                    out,
                )?;
                let names: Vec<&str> = parameters.iter().map(String::as_str).collect();
                let problem = self.problem(recipe, &names, &format!("{field}.case"))?;
                if z.len() != problem.dim() {
                    return Err(invalid(
                        recipe,
                        format!("{field}.case"),
                        format!(
                            "the stored z has {} values; this recipe's problem has {}",
                            z.len(),
                            problem.dim()
                        ),
                    ));
                }
                let source = ProfileSource::Stored {
                    results: file.clone(),
                    case: case.clone(),
                };
                (z, problem, source, parameters)
            }
            (None, None, None, Some(forward)) => {
                let reused = earlier(forward, "forward")?;
                let names: Vec<&str> = reused.parameters.iter().map(String::as_str).collect();
                let problem = self.problem(recipe, &names, &format!("{field}.forward"))?;
                let source = ProfileSource::Reused {
                    forward: forward.clone(),
                };
                (reused.z.clone(), problem, source, reused.parameters.clone())
            }
            (None, None, Some(group), None) => {
                let problem = self.problem(recipe, &group.names(), &format!("{field}.optimise"))?;
                let r = &recipe.recipe;
                let nlp = Contracting {
                    problem: &problem,
                    direction: Direction::Minimise,
                    weight: p.contraction,
                };
                let name = format!("cycles/{}", p.label);
                let seed = case_seed(r.seed, &name);
                let case = exec.case(&name);
                let best = match &p.from {
                    Some(from) => {
                        let z0 = earlier(from, "from")?.z.clone();
                        let best = r.solver.solve(&nlp, &z0, seed, &case.control(0));
                        case.finished(0, &best);
                        if best.status == Status::Interrupted {
                            return Err(interrupted(format!("profile {}", p.label)));
                        }
                        best
                    }
                    None => {
                        let z0 = r
                            .search
                            .initial_guess()
                            .map(<[f64]>::to_vec)
                            .unwrap_or_else(|| problem.initial_guess());
                        let report = r.search.run(&nlp, &*r.solver, &z0, seed, &case);
                        if report.interrupted() {
                            return Err(interrupted(format!("profile {}", p.label)));
                        }
                        report.best
                    }
                };
                if exec.cancelled() {
                    return Err(interrupted(format!("profile {}", p.label)));
                }
                let feasible = best.max_residual <= r.search.feasibility_tolerance();
                let parameters: Vec<String> = group.names().iter().map(|s| s.to_string()).collect();
                let source = ProfileSource::Optimised {
                    parameters: parameters.clone(),
                    contraction: p.contraction,
                    warm_start: p.from.clone(),
                    feasible,
                };
                (best.z, problem, source, parameters)
            }
            _ => unreachable!("validate checks the profile's fields"),
        };
        let eval = problem
            .evaluate(&z)
            .map_err(|e| failed(recipe, &format!("profile {}", p.label), e))?;
        let forward = problem.signal(&z);
        let (back_label, back_negated, back) = match (&p.back_results, &p.back_case) {
            (Some(file), Some(case)) => {
                // A case of the reversed task, used as it is: its holding
                // command is the one at this task's start.
                let reversed = self.reversed(recipe);
                let (zb, names) = self.stored(
                    recipe,
                    file,
                    case,
                    &reversed,
                    (
                        &format!("{field}.back_results"),
                        &format!("{field}.back_case"),
                    ),
                    out,
                )?;
                let names: Vec<&str> = names.iter().map(String::as_str).collect();
                let r = &recipe.recipe;
                let back_problem = Problem::new(
                    reversed,
                    r.plant.clone(),
                    r.actuator.clone(),
                    r.parameterisation.clone(),
                    self.objective(recipe),
                    &names,
                )
                .map_err(|e| invalid(recipe, format!("{field}.back_case"), e.to_string()))?;
                if zb.len() != back_problem.dim() {
                    return Err(invalid(
                        recipe,
                        format!("{field}.back_case"),
                        format!(
                            "the stored z has {} values; the problem has {}",
                            zb.len(),
                            back_problem.dim()
                        ),
                    ));
                }
                (
                    format!("case {case} of {}", file.display()),
                    false,
                    back_problem.signal(&zb),
                )
            }
            _ => {
                let label = p.back.clone().unwrap_or_else(|| p.label.clone());
                let zb = if label == p.label {
                    z.clone()
                } else {
                    earlier(&label, "back")?.z.clone()
                };
                (label, true, negated(&problem.signal(&zb)))
            }
        };
        let r = &recipe.recipe;
        let cycle = Cycle {
            plant: r.plant.as_ref(),
            actuator: r.actuator.as_ref(),
            task: &r.task,
            forward: &forward,
            back: &back,
        };
        let nominal = problem.nominal_values().to_vec();
        let mut models = Vec::new();
        for (label, variant) in self.models(recipe)? {
            let mut values = nominal.clone();
            variant.apply(&nominal, &mut values);
            let what = format!("profile {}, model {label}", p.label);
            let m = self
                .model(&cycle, &values, label, &variant, recipe)
                .map_err(|e| failed(recipe, &what, e))?;
            models.push(m);
            if exec.cancelled() {
                return Err(interrupted(what));
            }
        }
        let contraction_term = contraction_of(&problem, &forward, &back)
            .map_err(|e| failed(recipe, &format!("profile {}", p.label), e.0))?;
        Ok(ProfileResult {
            label: p.label.clone(),
            source,
            z,
            parameters,
            objective: eval.value,
            back: back_label,
            back_negated,
            back_command: Some(back.clone()),
            contraction_term,
            max_residual: eval.max_stroke_residual(&r.task),
            models,
            wall_time_s: started.elapsed().as_secs_f64(),
        })
    }

    /// One model's cycles, return-map derivatives and fixed point.
    fn model(
        &self,
        cycle: &Cycle<'_>,
        values: &[f64],
        label: String,
        variant: &Variant,
        recipe: &LoadedRecipe,
    ) -> Result<ModelCycles, SimError> {
        let task = cycle.task;
        let n = task.joints();
        let start = task.start.to_vec();
        let run = cycle.run(values, &start, self.cycles)?;
        let at_start = cycle.map_derivative(values, &start)?;
        let differenced = cycle.map_differenced(values, &start)?;
        let last = run.returns.last().cloned().unwrap_or_else(|| start.clone());
        let at_end = cycle.map_derivative(values, &last)?;
        let fixed = cycle.fixed_point(values, &last)?;
        let params = recipe.recipe.plant.parameters();
        let sub = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x - y).collect::<Vec<f64>>();
        let radius_end = spectral_radius(&at_end.derivative, n);
        let drift: Vec<Vec<f64>> = run.returns.iter().map(|x| sub(x, &start)).collect();
        let max_drift = drift.iter().flatten().fold(0.0, |m: f64, d| m.max(d.abs()));
        let last_step = match run.returns.len() {
            0 => 0.0,
            1 => size(&drift[0]),
            k => size(&sub(&run.returns[k - 1], &run.returns[k - 2])),
        };
        let first_step = drift.first().map_or(0.0, |d| size(d));
        let behaviour = if max_drift <= CANCELS {
            Behaviour::Cancels
        } else if last_step <= SETTLED * first_step
            || (radius_end < 1.0 - NEUTRAL && last_step <= CONVERGING * first_step)
        {
            Behaviour::Settles
        } else if (radius_end - 1.0).abs() <= NEUTRAL {
            Behaviour::Accumulates
        } else {
            Behaviour::Wanders
        };
        let smooth = at_start
            .derivative
            .iter()
            .zip(&differenced)
            .all(|(e, d)| (e - d).abs() <= SMOOTH * (1.0 + d.abs()));
        Ok(ModelCycles {
            label,
            changes: variant
                .changes
                .iter()
                .map(|&(i, c)| (params[i].name.clone(), c))
                .collect(),
            arrival_errors: run.arrivals.iter().map(|x| sub(x, &task.goal)).collect(),
            drift,
            radius_start: spectral_radius(&at_start.derivative, n),
            radius_end,
            exact: at_start.exact && at_end.exact,
            smooth,
            last_step,
            p_prime_start: at_start.derivative,
            p_prime_start_differenced: differenced,
            p_prime_end: at_end.derivative,
            fixed_point_offset: fixed.as_ref().map(|m| sub(&m.end, &start)),
            p_prime_fixed: fixed.map(|m| m.derivative),
            behaviour,
        })
    }
}

equifinal_core::register!(study "cycles");

#[typetag::serde(name = "cycles")]
impl Study for Cycles {
    fn validate(&self, recipe: &LoadedRecipe) -> Result<(), RecipeError> {
        if self.cycles == 0 || self.cycles > MAX_CYCLES {
            return Err(invalid(
                recipe,
                "study.cycles",
                format!("{} must be in 1..={MAX_CYCLES}", self.cycles),
            ));
        }
        if self.parameters.is_empty() {
            return Err(invalid(
                recipe,
                "study.parameters",
                "must name at least one parameter",
            ));
        }
        if self.variations.is_empty() {
            return Err(invalid(recipe, "study.variations", "must not be empty"));
        }
        for (i, &v) in self.variations.iter().enumerate() {
            if !(v.is_finite() && v > -1.0 && v != 0.0) {
                return Err(invalid(
                    recipe,
                    format!("study.variations[{i}]"),
                    format!("{v} must be finite, > -1 and not 0"),
                ));
            }
        }
        self.models(recipe)?;
        if self.profile.is_empty() {
            return Err(invalid(
                recipe,
                "study.profile",
                "must list at least one [[study.profile]]",
            ));
        }
        for (i, p) in self.profile.iter().enumerate() {
            let field = format!("study.profile[{i}]");
            if p.label.trim().is_empty() {
                return Err(invalid(
                    recipe,
                    format!("{field}.label"),
                    "must not be empty",
                ));
            }
            if self.profile[..i].iter().any(|q| q.label == p.label) {
                return Err(invalid(
                    recipe,
                    format!("{field}.label"),
                    format!("`{}` is used by an earlier profile", p.label),
                ));
            }
            if !(p.contraction.is_finite() && p.contraction >= 0.0) {
                return Err(invalid(
                    recipe,
                    format!("{field}.contraction"),
                    format!("{} must be finite and ≥ 0", p.contraction),
                ));
            }
            let before = |label: &str, what: &str, own: bool| {
                if (own && label == p.label) || self.profile[..i].iter().any(|q| q.label == label) {
                    Ok(())
                } else {
                    Err(invalid(
                        recipe,
                        format!("{field}.{what}"),
                        format!("`{label}` is not the label of an earlier profile"),
                    ))
                }
            };
            if let Some(back) = &p.back {
                before(back, "back", true)?;
            }
            match (&p.back_results, &p.back_case) {
                (None, None) => {}
                (Some(_), Some(_)) if p.back.is_none() => {}
                (Some(_), Some(_)) => {
                    return Err(invalid(
                        recipe,
                        format!("{field}.back"),
                        "give `back` (a negated profile) or `back_results` and `back_case` (a stored back stroke), not both",
                    ));
                }
                _ => {
                    return Err(invalid(
                        recipe,
                        format!("{field}.back_results"),
                        "`back_results` and `back_case` go together",
                    ));
                }
            }
            if p.from.is_some() && p.optimise.is_none() {
                return Err(invalid(
                    recipe,
                    format!("{field}.from"),
                    "warm-starts an optimised profile (`optimise`)",
                ));
            }
            if p.contraction != 0.0 && p.optimise.is_none() {
                return Err(invalid(
                    recipe,
                    format!("{field}.contraction"),
                    "applies to an optimised profile (`optimise`)",
                ));
            }
            match (&p.results, &p.case, &p.optimise, &p.forward) {
                (Some(_), Some(_), None, None) => {}
                (None, None, None, Some(forward)) => before(forward, "forward", false)?,
                (None, None, Some(group), None) => {
                    if recipe.recipe.objective.is_none() {
                        return Err(invalid(
                            recipe,
                            "objective",
                            format!(
                                "missing: {field}.optimise needs an [objective] (type = \"rms\", say)"
                            ),
                        ));
                    }
                    if let Some(from) = &p.from {
                        before(from, "from", false)?;
                    }
                    self.problem(recipe, &group.names(), &format!("{field}.optimise"))?;
                }
                _ => {
                    return Err(invalid(
                        recipe,
                        field,
                        "give one source: `results` and `case` (a stored profile), `optimise` (a parameter group) or `forward` (an earlier profile)",
                    ));
                }
            }
        }
        Ok(())
    }

    fn labels(&self) -> Vec<String> {
        self.profile.iter().map(|p| p.label.clone()).collect()
    }

    fn summary(&self, _recipe: &LoadedRecipe) -> Result<String, RecipeError> {
        let optimised = self.profile.iter().filter(|p| p.optimise.is_some()).count();
        Ok(format!(
            "{} profiles ({optimised} optimised here) × {} models × {} cycles",
            self.profile.len(),
            1 + self.parameters.len() * self.variations.len(),
            self.cycles
        ))
    }

    fn run(
        &self,
        recipe: &LoadedRecipe,
        exec: &Executor<'_>,
        _threads: usize,
        progress: &dyn Progress,
        checkpoint: Option<&Checkpoint>,
        out: &Path,
    ) -> Result<Box<dyn StudyOutput>, RecipeError> {
        let started = Instant::now();
        let total = self.profile.len();
        let mut profiles = Vec::with_capacity(total);
        for i in 0..total {
            let label = &self.profile[i].label;
            let kept = checkpoint.and_then(|c| c.load_value::<ProfileResult>(i, label));
            let result = match kept {
                Some(r) => r,
                None => {
                    progress.step(i, total, &format!("profile {label}"));
                    let r = self.profile(recipe, i, &profiles, exec, out)?;
                    if let Some(c) = checkpoint {
                        c.save_value(i, label, &r)?;
                    }
                    r
                }
            };
            profiles.push(result);
        }
        progress.step(total, total, "done");
        let r = &recipe.recipe;
        Ok(Box::new(CyclesResults {
            study: KIND.into(),
            format: 1,
            equifinal_version: env!("CARGO_PKG_VERSION").to_string(),
            recipe_name: r.name.clone(),
            recipe_file: recipe.path.display().to_string(),
            recipe_text: recipe.text.clone(),
            joints: r.plant.joints().iter().map(|j| j.name.clone()).collect(),
            start: r.task.start.to_vec(),
            goal: r.task.goal.to_vec(),
            cycles: self.cycles,
            profiles,
            total_wall_s: started.elapsed().as_secs_f64(),
        }))
    }
}

impl CyclesResults {
    /// Reads a results file written by [`StudyOutput::write`].
    ///
    /// # Errors
    /// If the file cannot be read or is not a `cycles` results file.
    pub fn read(path: &Path) -> Result<Self, RecipeError> {
        let text = std::fs::read_to_string(path).map_err(|source| RecipeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| RecipeError::Results {
            path: path.to_path_buf(),
            message: format!("not a cycles results file: {e}"),
        })
    }

    /// Draws the drift figure (`NAME.svg`) into `out`; the files drawn.
    ///
    /// # Errors
    /// If the figure cannot be drawn.
    pub fn figures(&self, out: &Path) -> Result<Vec<PathBuf>, RecipeError> {
        crate::figure::drift(self, out).map(|p| vec![p])
    }

    /// Whether a parsed results file is a cycles study's (files written
    /// before `study` was recorded have its `cycles` and `profiles`).
    pub fn is_cycles(v: &serde_json::Value) -> bool {
        match v.get("study") {
            Some(s) => s.as_str() == Some(KIND),
            None => v.get("cycles").is_some() && v.get("profiles").is_some(),
        }
    }

    /// The profile labelled `label`.
    pub fn profile(&self, label: &str) -> Option<&ProfileResult> {
        self.profiles.iter().find(|p| p.label == label)
    }
}

/// `P′` for a table: one number, or a matrix `[a b; c d]`.
fn matrix(m: &[f64], n: usize) -> String {
    if n == 1 {
        return format!("{:+.6}", m[0]);
    }
    let rows: Vec<String> = m
        .chunks(n)
        .map(|r| {
            r.iter()
                .map(|x| format!("{x:+.4}"))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    format!("[{}]", rows.join("; "))
}

/// The largest joint magnitude of a drift entry.
fn size(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |m: f64, x| m.max(x.abs()))
}

impl StudyOutput for CyclesResults {
    fn write(&self, dir: &Path) -> Result<PathBuf, RecipeError> {
        let path = dir.join(format!("{}.json", self.recipe_name));
        std::fs::create_dir_all(dir).map_err(|source| RecipeError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let text = serde_json::to_string_pretty(self).map_err(|e| RecipeError::Results {
            path: path.clone(),
            message: e.to_string(),
        })?;
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text + "\n")
            .and_then(|()| std::fs::rename(&tmp, &path))
            .map_err(|source| RecipeError::Io {
                path: path.clone(),
                source,
            })?;
        Ok(path)
    }

    fn render(&self) -> String {
        let n = self.joints.len();
        let k = self.cycles;
        let mut s = String::new();
        for p in &self.profiles {
            let how = match &p.source {
                ProfileSource::Stored { results, case } => {
                    format!("stored case {case} of {}", results.display())
                }
                ProfileSource::Optimised {
                    parameters,
                    contraction,
                    warm_start,
                    feasible,
                } => format!(
                    "optimised for {} with contraction weight {contraction}{}{}",
                    parameters.join("+"),
                    warm_start
                        .as_ref()
                        .map_or(String::new(), |w| format!(", one solver run from {w}")),
                    if *feasible { "" } else { " (INFEASIBLE)" }
                ),
                ProfileSource::Reused { forward } => format!("the command of {forward}"),
            };
            let back = if !p.back_negated {
                format!("the stored {}", p.back)
            } else if p.back == p.label {
                "its negation".to_string()
            } else {
                format!("the negation of {}", p.back)
            };
            let _ = writeln!(
                s,
                "profile {}: {how}, back by {back}; E = {:.6} ({}), C = mean ‖P′_v‖² = {:.6}, residual {:.1e}",
                p.label,
                p.objective,
                p.parameters.join("+"),
                p.contraction_term,
                p.max_residual
            );
            let _ = writeln!(
                s,
                "  {:<24} {:>28} {:>9} {:>11} {:>11} {:>11} {:>11} {:>12}  behaviour",
                "model",
                "P′(start)",
                "ρ(end)",
                "|drift| 1",
                "|drift| 10",
                format!("|drift| {k}"),
                "last step",
                "fixed point"
            );
            for m in &p.models {
                let at = |c: usize| m.drift.get(c - 1).map_or(f64::NAN, |d| size(d));
                let _ = writeln!(
                    s,
                    "  {:<24} {:>28} {:>9.6} {:>11.3e} {:>11.3e} {:>11.3e} {:>11.3e} {:>12}  {}{}",
                    m.label,
                    matrix(&m.p_prime_start, n),
                    m.radius_end,
                    at(1),
                    at(10.min(k)),
                    at(k),
                    m.last_step,
                    m.fixed_point_offset
                        .as_ref()
                        .map_or("–".to_string(), |x| format!("{:+.3e}", x[0])),
                    m.behaviour.word(),
                    if m.smooth {
                        String::new()
                    } else {
                        format!(
                            " (not smooth at the start: differenced P′ = {})",
                            matrix(&m.p_prime_start_differenced, n)
                        )
                    }
                );
            }
        }
        s
    }

    fn figures(&self, _dir: &Path, figures: &Path) -> Result<Vec<PathBuf>, RecipeError> {
        crate::figure::drift(self, figures).map(|p| vec![p])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_study_section_parses_with_defaults() {
        let text = r#"
            type = "cycles"
            parameters = ["inertia"]
            [[profile]]
            label = "a"
            optimise = "inertia"
            [[profile]]
            label = "b"
            results = "x.json"
            case = "inertia/minimise"
        "#;
        let table: toml::Table = toml::from_str(text).unwrap();
        let s: Box<dyn Study> = table.try_into().unwrap();
        assert_eq!(s.labels(), ["a", "b"]);
        let bad = text.replace("label = \"a\"", "label = \"a\"\nbogus = 1");
        let table: toml::Table = toml::from_str(&bad).unwrap();
        assert!(table.try_into::<Box<dyn Study>>().is_err());
    }

    #[test]
    fn matrices_print_row_after_row() {
        assert_eq!(matrix(&[0.5], 1), "+0.500000");
        assert_eq!(
            matrix(&[1.0, 0.0, 0.25, -0.5], 2),
            "[+1.0000 +0.0000; +0.2500 -0.5000]"
        );
    }
}
