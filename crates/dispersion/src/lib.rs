//! Monte Carlo dispersion (`[study] type = "monte_carlo"`): stored command
//! profiles, each run on the same `K` seeded draws of a parameter
//! distribution (every drawn parameter wrong at once), and the statistics
//! of their final-position errors.
//!
//! The recipe's plant, actuator and task are the truth model the draws
//! perturb; every profile must have been optimised for exactly that plant,
//! actuator and task (the study checks each profile's embedded recipe).
//! A profile is a case of a results file, by name, or the smallest-effort
//! command that meets the nominal constraints (no robustness), which the
//! study solves itself with the recipe's parameterisation, solver and search.
//!
//! ```toml
//! [study]
//! type = "monte_carlo"
//! draws = 1000                 # the default
//! allowable = 0.025            # rad, counted and drawn (optional)
//! [study.distribution]
//! coulomb_friction = { law = "uniform", low = -0.2, high = 0.2 }
//! inertia = { law = "normal", sd = 0.1 }
//! [[study.profiles]]
//! label = "nominal only"
//! smallest_effort = true
//! [[study.profiles]]
//! results = "table2.json"   # in the run's output directory (--out)
//! case = "coulomb_friction/minimise"
//! ```
//!
//! Every statistic carries its sampling error: a bootstrap standard error
//! from [`RESAMPLES`] seeded resamples of the draws, and every pair of
//! profiles is compared on the same resampled draws (paired), its RMS and
//! 95th-percentile differences holding when they exceed twice their
//! standard error (module [`bootstrap`](mod@bootstrap)).
#![warn(missing_docs)]

pub mod bootstrap;

use std::path::{Path, PathBuf};
use std::time::Instant;

use equifinal_core::distribution::Distribution;
use equifinal_core::{Direction, Effort, Executor, Joint, Problem, Signal, Variant};
use equifinal_plot::{DispersionData, DispersionSeries, Format};
use equifinal_recipe::{
    Checkpoint, LoadedRecipe, Progress, RecipeError, Results, Study, StudyOutput, case_seed,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use bootstrap::{
    Bootstrap, Comparison, HOLDS_BEYOND, Paired, RESAMPLES, StandardErrors, bootstrap,
};

/// Version of the Monte Carlo results format.
///
/// Format 2 adds the bootstrap: each summary's `standard_errors`, the
/// file's `resamples` and `comparisons`. Format 1 files are still read,
/// without them (their table shows no `±` and no comparisons).
pub const FORMAT: u32 = 2;

/// The value of `study` in a Monte Carlo results file: how readers tell it
/// from other results.
pub const KIND: &str = "monte_carlo";

/// Most draws a study may ask for.
pub const MAX_DRAWS: usize = 1_000_000;

/// The Monte Carlo study: profiles judged on seeded parameter draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarlo {
    /// The law of each drawn parameter's relative change; all are drawn at
    /// once, independently.
    pub distribution: Distribution,
    /// Number of draws `K` (default `1000`).
    #[serde(default = "thousand")]
    pub draws: usize,
    /// Seed of the draws (default: the recipe's `seed`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// An allowable error, rad: the share of draws within it is reported
    /// and the figure marks it (optional).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub allowable: Option<f64>,
    /// The profiles, in the order of the table and the figure.
    pub profiles: Vec<ProfileSource>,
}

fn thousand() -> usize {
    1000
}

/// Where one profile comes from: a stored case, or the smallest-effort
/// command solved by the study.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileSource {
    /// Name in the table and the legend (default: the case's name, or
    /// `smallest effort`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
    /// A results file of a `min_max` run. A relative path is in the
    /// directory this run writes its results into (`--out`, default
    /// `results`), where a run of the recipe that made it with the same
    /// `--out` put it: `table2.json`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub results: Option<PathBuf>,
    /// The case of `results`, e.g. `coulomb_friction/minimise`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub case: Option<String>,
    /// Instead of a stored case: the smallest-effort command `min Σ∫u² dt`
    /// meeting the nominal constraints, solved with the recipe's
    /// parameterisation, solver and search.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub smallest_effort: bool,
}

impl ProfileSource {
    /// The profile's label.
    pub fn label(&self) -> String {
        self.label.clone().unwrap_or_else(|| match &self.case {
            Some(c) if !self.smallest_effort => c.clone(),
            _ => "smallest effort".into(),
        })
    }
}

/// Statistics of one profile's errors over the draws (every joint's error
/// combined as `|ε| = sqrt(Σ_j ε_j²)`), over the draws that came to rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// `sqrt(mean |ε|²)`, rad: eq. 5's E over the draws.
    pub rms: f64,
    /// Mean `|ε|`, rad.
    pub mean: f64,
    /// The 95th percentile of `|ε|` (nearest rank), rad.
    pub p95: f64,
    /// The largest `|ε|`, rad.
    pub max: f64,
    /// Share of draws with `|ε| ≤ allowable`, if an allowable error is set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub within_allowable: Option<f64>,
    /// Draws whose simulation failed (a run-out that never ends); they are
    /// left out of the other statistics.
    pub failures: usize,
    /// Bootstrap standard errors of the RMS, mean, 95th percentile and
    /// share (none in format 1 files, nor from [`Summary::of`] alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standard_errors: Option<StandardErrors>,
}

impl Summary {
    /// The statistics of `errors` (`None` for a failed draw).
    pub fn of(errors: &[Option<f64>], allowable: Option<f64>) -> Summary {
        let mut e: Vec<f64> = errors.iter().flatten().map(|e| e.abs()).collect();
        e.sort_by(f64::total_cmp);
        let n = e.len();
        let failures = errors.len() - n;
        if n == 0 {
            return Summary {
                rms: f64::NAN,
                mean: f64::NAN,
                p95: f64::NAN,
                max: f64::NAN,
                within_allowable: allowable.map(|_| 0.0),
                failures,
                standard_errors: None,
            };
        }
        let rank = ((0.95 * n as f64).ceil() as usize).clamp(1, n);
        Summary {
            rms: (e.iter().map(|x| x * x).sum::<f64>() / n as f64).sqrt(),
            mean: e.iter().sum::<f64>() / n as f64,
            p95: e[rank - 1],
            max: e[n - 1],
            within_allowable: allowable
                .map(|a| e.iter().filter(|&&x| x <= a).count() as f64 / errors.len() as f64),
            failures,
            standard_errors: None,
        }
    }
}

/// One profile's outcome on every draw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileResult {
    /// Its label.
    pub label: String,
    /// The results file it came from (none for the smallest-effort command).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub results: Option<String>,
    /// Its case in that file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub case: Option<String>,
    /// The decision vector.
    pub z: Vec<f64>,
    /// Whether it meets the nominal constraints (as stored, or as solved).
    pub feasible: bool,
    /// The error statistics.
    pub summary: Summary,
    /// Rest position of every joint on each draw, in draw order (`null`
    /// where the simulation failed).
    pub rest_positions: Vec<Option<Vec<f64>>>,
}

impl ProfileResult {
    /// `|ε|` on each draw (`None` where it failed), for a goal `goal`.
    pub fn errors(&self, goal: &[f64]) -> Vec<Option<f64>> {
        errors(&self.rest_positions, goal)
    }
}

/// `|ε| = sqrt(Σ_j (rest_j − goal_j)²)` of each draw's rest positions
/// (`None` where the draw failed).
fn errors(rest_positions: &[Option<Vec<f64>>], goal: &[f64]) -> Vec<Option<f64>> {
    rest_positions
        .iter()
        .map(|r| {
            r.as_ref().map(|r| {
                r.iter()
                    .zip(goal)
                    .map(|(x, g)| (x - g) * (x - g))
                    .sum::<f64>()
                    .sqrt()
            })
        })
        .collect()
}

/// A Monte Carlo study's results file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MonteCarloResults {
    /// `monte_carlo` ([`KIND`]).
    pub study: String,
    /// Format version ([`FORMAT`]).
    pub format: u32,
    /// Version of equifinal that wrote it.
    pub equifinal_version: String,
    /// The recipe's name.
    pub recipe_name: String,
    /// The recipe file as given.
    pub recipe_file: String,
    /// The recipe's text, verbatim.
    pub recipe_text: String,
    /// Seed of the draws.
    pub seed: u64,
    /// The plant's joints.
    pub joints: Vec<Joint>,
    /// The task's goal, per joint.
    pub goal: Vec<f64>,
    /// The drawn parameters, in the order of each draw's changes.
    pub parameters: Vec<String>,
    /// Relative change of each drawn parameter, draw after draw.
    pub draws: Vec<Vec<f64>>,
    /// The allowable error, rad, if set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub allowable: Option<f64>,
    /// Every profile, in the recipe's order.
    pub profiles: Vec<ProfileResult>,
    /// Bootstrap resamples of the draws behind the standard errors
    /// ([`RESAMPLES`]; 0 in format 1 files, which have none).
    #[serde(default)]
    pub resamples: usize,
    /// Every pair of profiles compared on the same draws: the first is the
    /// earlier in the recipe, pairs in the order `(1, 2), (1, 3), …,
    /// (2, 3), …` (empty in format 1 files).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub comparisons: Vec<Comparison>,
    /// Wall time of the study, s (varies run to run).
    pub wall_time_s: f64,
}

impl MonteCarloResults {
    /// Reads a Monte Carlo results file.
    ///
    /// # Errors
    /// If it cannot be read or is not one.
    pub fn read(path: &Path) -> Result<Self, RecipeError> {
        let text = std::fs::read_to_string(path).map_err(|source| RecipeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let bad = |message: String| RecipeError::Results {
            path: path.to_path_buf(),
            message,
        };
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| bad(format!("not JSON: {e}")))?;
        if !is_monte_carlo(&v) {
            return Err(bad("not the results of a monte_carlo study".into()));
        }
        match v.get("format").and_then(serde_json::Value::as_u64) {
            Some(1 | 2) => {}
            Some(f) => {
                return Err(bad(format!(
                    "Monte Carlo results format {f} is not one this equifinal ({}) reads (1 and {FORMAT}); a newer equifinal wrote it",
                    env!("CARGO_PKG_VERSION")
                )));
            }
            None => return Err(bad("it has no `format`".into())),
        }
        serde_json::from_value(v).map_err(|e| bad(e.to_string()))
    }

    /// Writes the file atomically.
    ///
    /// # Errors
    /// If it cannot be written.
    pub fn write_atomic(&self, path: &Path) -> Result<(), RecipeError> {
        let text = serde_json::to_string_pretty(self).expect("results serialise") + "\n";
        equifinal_core::fs::write_atomic(path, text.as_bytes()).map_err(|source| RecipeError::Io {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The results as a text table: one row per numbered profile, each
    /// statistic as `value ± bootstrap standard error`, then every pair of
    /// profiles compared on the same draws.
    pub fn render(&self) -> String {
        let mut out = format!(
            "{} draws of {} (seed {}), every drawn parameter wrong at once\n",
            self.draws.len(),
            self.parameters.join(", "),
            self.seed
        );
        if self.resamples > 0 {
            out += &format!(
                "± one standard error: bootstrap, {} seeded resamples of the draws\n",
                self.resamples
            );
        }
        let within = self
            .allowable
            .map(|a| format!("  {:>16}", format!("≤{a} rad")));
        out += &format!(
            "{:<47} {:>20} {:>20} {:>20} {:>9}{}  feasible\n",
            "   profile",
            "RMS/rad",
            "mean/rad",
            "p95/rad",
            "max/rad",
            within.as_deref().unwrap_or("")
        );
        let pm = |value: f64, se: Option<f64>| match se {
            Some(se) => format!("{value:.6} ± {se:.6}"),
            None => format!("{value:.6}"),
        };
        for (i, p) in self.profiles.iter().enumerate() {
            let s = &p.summary;
            let se = s.standard_errors.as_ref();
            let share = s
                .within_allowable
                .map(|w| {
                    let text = match se.and_then(|se| se.within_allowable) {
                        Some(e) => format!("{:.2} ± {:.2} %", 100.0 * w, 100.0 * e),
                        None => format!("{:.2} %", 100.0 * w),
                    };
                    format!("  {text:>16}")
                })
                .unwrap_or_default();
            let failed = if s.failures > 0 {
                format!("  ({} draws failed)", s.failures)
            } else {
                String::new()
            };
            out += &format!(
                "{:<47} {:>20} {:>20} {:>20} {:>9.6}{share}  {}{failed}\n",
                format!("{:>2} {}", i + 1, p.label),
                pm(s.rms, se.map(|e| e.rms)),
                pm(s.mean, se.map(|e| e.mean)),
                pm(s.p95, se.map(|e| e.p95)),
                s.max,
                if p.feasible { "yes" } else { "NO" }
            );
        }
        if !self.comparisons.is_empty() {
            out += &format!(
                "\npaired on the same draws: B − A ± its bootstrap standard error; holds: |B − A| > {HOLDS_BEYOND} SE\n"
            );
            out += &format!(
                "{:>7}  {:>22} {:>5}  {:>22} {:>5}\n",
                "B − A", "RMS/rad", "holds", "p95/rad", "holds"
            );
            let number = |label: &str| {
                self.profiles
                    .iter()
                    .position(|p| p.label == label)
                    .map_or_else(|| "?".to_string(), |i| (i + 1).to_string())
            };
            let cell = |d: &Paired| {
                format!(
                    "{:>22} {:>5}",
                    format!("{:+.6} ± {:.6}", d.difference, d.se),
                    if d.holds { "yes" } else { "no" }
                )
            };
            for c in &self.comparisons {
                out += &format!(
                    "{:>7}  {}  {}\n",
                    format!("{} − {}", number(&c.second), number(&c.first)),
                    cell(&c.rms),
                    cell(&c.p95)
                );
            }
        }
        out
    }

    /// Draws the error distributions of every profile (empirical CDFs on one
    /// logarithmic axis) into `out` as `NAME-dispersion` in each format.
    ///
    /// # Errors
    /// If a figure cannot be drawn.
    pub fn figures(&self, out: &Path, formats: &[Format]) -> Result<Vec<PathBuf>, RecipeError> {
        let data = DispersionData {
            title: format!(
                "{}: final-position error on {} draws, {} parameters wrong at once",
                self.recipe_name,
                self.draws.len(),
                self.parameters.len()
            ),
            series: self
                .profiles
                .iter()
                .map(|p| DispersionSeries {
                    label: p.label.clone(),
                    errors: p
                        .errors(&self.goal)
                        .into_iter()
                        .map(|e| e.unwrap_or(f64::INFINITY))
                        .collect(),
                })
                .collect(),
            allowable: self.allowable,
        };
        formats
            .iter()
            .map(|&f| {
                equifinal_plot::dispersion(
                    &data,
                    &out.join(format!("{}-dispersion", self.recipe_name)),
                    f,
                )
                .map_err(|e| RecipeError::Study {
                    path: PathBuf::from(&self.recipe_file),
                    message: e.to_string(),
                })
            })
            .collect()
    }
}

/// Whether a parsed results file is a Monte Carlo study's.
pub fn is_monte_carlo(v: &serde_json::Value) -> bool {
    v.get("study").and_then(|s| s.as_str()) == Some(KIND)
}

equifinal_core::register!(study "monte_carlo");

#[typetag::serde(name = "monte_carlo")]
impl Study for MonteCarlo {
    fn validate(&self, recipe: &LoadedRecipe) -> Result<(), RecipeError> {
        let invalid = |field: String, message: String| RecipeError::Invalid {
            path: recipe.path.clone(),
            field,
            message,
        };
        let params = recipe.recipe.plant.parameters();
        self.distribution
            .validate()
            .and_then(|()| self.distribution.indices(&params).map(|_| ()))
            .map_err(|e| {
                let e = e.within("study.distribution");
                invalid(e.field, e.message)
            })?;
        if self.draws == 0 || self.draws > MAX_DRAWS {
            return Err(invalid(
                "study.draws".into(),
                format!("{} must be in 1..={MAX_DRAWS}", self.draws),
            ));
        }
        if let Some(a) = self.allowable.filter(|a| !(a.is_finite() && *a > 0.0)) {
            return Err(invalid(
                "study.allowable".into(),
                format!("{a} must be finite and > 0"),
            ));
        }
        if self.profiles.is_empty() {
            return Err(invalid(
                "study.profiles".into(),
                "must list at least one profile".into(),
            ));
        }
        let mut labels = std::collections::HashSet::new();
        for (i, p) in self.profiles.iter().enumerate() {
            let field = |f: &str| format!("study.profiles[{i}]{f}");
            match (p.smallest_effort, &p.results, &p.case) {
                (true, None, None) | (false, Some(_), Some(_)) => {}
                (true, _, _) => {
                    return Err(invalid(
                        field(""),
                        "smallest_effort = true takes no results or case".into(),
                    ));
                }
                (false, None, _) => {
                    return Err(invalid(
                        field(".results"),
                        "missing: give a results file and a case, or smallest_effort = true".into(),
                    ));
                }
                (false, Some(_), None) => {
                    return Err(invalid(
                        field(".case"),
                        "missing: which case of the results file".into(),
                    ));
                }
            }
            if !labels.insert(p.label()) {
                return Err(invalid(
                    field(".label"),
                    format!("{:?} is used by an earlier profile", p.label()),
                ));
            }
        }
        Ok(())
    }

    fn labels(&self) -> Vec<String> {
        self.profiles.iter().map(ProfileSource::label).collect()
    }

    fn summary(&self, _recipe: &LoadedRecipe) -> Result<String, RecipeError> {
        Ok(format!(
            "{} profiles × {} draws of {}",
            self.profiles.len(),
            self.draws,
            self.distribution
                .laws
                .keys()
                .cloned()
                .collect::<Vec<_>>()
                .join(", ")
        ))
    }

    fn run(
        &self,
        recipe: &LoadedRecipe,
        exec: &Executor<'_>,
        threads: usize,
        progress: &dyn Progress,
        _checkpoint: Option<&Checkpoint>,
        out: &Path,
    ) -> Result<Box<dyn StudyOutput>, RecipeError> {
        // The simulations and the bootstrap on `threads` threads (the
        // results are the same bits on any number).
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| RecipeError::Invalid {
                path: recipe.path.clone(),
                field: "threads".into(),
                message: e.to_string(),
            })?;
        pool.install(|| run(self, recipe, exec, progress, out))
            .map(|r| Box::new(r) as Box<dyn StudyOutput>)
    }
}

/// Runs the study (what `equifinal run` does for a `monte_carlo` recipe);
/// relative results files are in `out`.
///
/// # Errors
/// A profile that cannot be read, does not exist, was optimised for another
/// model, or cannot be solved; [`RecipeError::Interrupted`] if cancelled.
pub fn run(
    study: &MonteCarlo,
    recipe: &LoadedRecipe,
    exec: &Executor<'_>,
    progress: &dyn Progress,
    out: &Path,
) -> Result<MonteCarloResults, RecipeError> {
    let started = Instant::now();
    let r = &recipe.recipe;
    let params = r.plant.parameters();
    let seed = study.seed.unwrap_or(r.seed);
    let field_error = |e: equifinal_core::ValidationError| {
        let e = e.within("study.distribution");
        RecipeError::Invalid {
            path: recipe.path.clone(),
            field: e.field,
            message: e.message,
        }
    };
    let draws = study
        .distribution
        .draw(&params, study.draws, seed)
        .map_err(field_error)?;
    let indices = study.distribution.indices(&params).map_err(field_error)?;
    let nominal: Vec<f64> = params.iter().map(|p| p.nominal).collect();
    let total = study.profiles.len();
    let mut profiles = Vec::with_capacity(total);
    for (i, source) in study.profiles.iter().enumerate() {
        let label = source.label();
        if exec.cancelled() {
            return Err(RecipeError::Interrupted {
                path: recipe.path.clone(),
                done: i,
                total,
                unit: "profiles",
                current: format!("profile {label}"),
            });
        }
        let (z, signal, feasible) = profile(recipe, i, source, exec, out)?;
        let rest_positions: Vec<Option<Vec<f64>>> = draws
            .par_iter()
            .map(|v| {
                let mut values = nominal.clone();
                v.apply(&nominal, &mut values);
                r.plant
                    .simulate(&values, r.actuator.as_ref(), &signal, &r.task)
                    .ok()
                    .map(|o| o.rest_position.to_vec())
            })
            .collect();
        let summary = Summary::of(&errors(&rest_positions, &r.task.goal), study.allowable);
        profiles.push(ProfileResult {
            label: label.clone(),
            results: source
                .results
                .as_ref()
                .map(|p| out.join(p).display().to_string()),
            case: source.case.clone(),
            z,
            feasible,
            summary,
            rest_positions,
        });
        progress.step(i + 1, total, &format!("profile {label}"));
    }
    let labels: Vec<String> = profiles.iter().map(|p| p.label.clone()).collect();
    let all_errors: Vec<Vec<Option<f64>>> = profiles
        .iter()
        .map(|p| errors(&p.rest_positions, &r.task.goal))
        .collect();
    let boot = bootstrap(&labels, &all_errors, study.allowable, seed, RESAMPLES);
    for (p, se) in profiles.iter_mut().zip(boot.standard_errors) {
        p.summary.standard_errors = Some(se);
    }
    Ok(MonteCarloResults {
        study: KIND.into(),
        format: FORMAT,
        equifinal_version: env!("CARGO_PKG_VERSION").into(),
        recipe_name: r.name.clone(),
        recipe_file: recipe.path.display().to_string(),
        recipe_text: recipe.text.clone(),
        seed,
        joints: r.plant.joints(),
        goal: r.task.goal.to_vec(),
        parameters: indices.iter().map(|&i| params[i].name.clone()).collect(),
        draws: draws
            .iter()
            .map(|v: &Variant| v.changes.iter().map(|&(_, c)| c).collect())
            .collect(),
        allowable: study.allowable,
        profiles,
        resamples: RESAMPLES,
        comparisons: boot.comparisons,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

/// Profile `i`'s decision vector, its command and whether it is feasible.
fn profile(
    recipe: &LoadedRecipe,
    i: usize,
    source: &ProfileSource,
    exec: &Executor<'_>,
    out: &Path,
) -> Result<(Vec<f64>, Signal, bool), RecipeError> {
    let r = &recipe.recipe;
    let field = |f: &str| format!("study.profiles[{i}]{f}");
    let invalid = |f: &str, message: String| RecipeError::Invalid {
        path: recipe.path.clone(),
        field: field(f),
        message,
    };
    if source.smallest_effort {
        let problem = Problem::new(
            r.task.clone(),
            r.plant.clone(),
            r.actuator.clone(),
            r.parameterisation.clone(),
            Box::new(Effort {}),
            &[],
        )
        .map_err(|e| invalid("", e.to_string()))?;
        let name = "smallest_effort";
        let report = r.search.run(
            &problem.nlp(Direction::Minimise),
            &*r.solver,
            &recipe.initial_guess(),
            case_seed(r.seed, name),
            &exec.case(name),
        );
        if exec.cancelled() || report.interrupted() {
            return Err(RecipeError::Interrupted {
                path: recipe.path.clone(),
                done: i,
                total: 0,
                unit: "profiles",
                current: "the smallest-effort solve".into(),
            });
        }
        let z = report.best.z;
        let eval = problem
            .evaluate(&z)
            .map_err(|e| invalid("", format!("the smallest-effort command: {e}")))?;
        let feasible = eval.max_stroke_residual(problem.task()) <= r.search.feasibility_tolerance();
        let signal = problem.signal(&z);
        return Ok((z, signal, feasible));
    }
    let (file, case) = match (&source.results, &source.case) {
        (Some(f), Some(c)) => (f, c),
        _ => unreachable!("validated: results and case, or smallest_effort"),
    };
    let file = &out.join(file);
    let stored = Results::read(file).map_err(|e| {
        invalid(
            ".results",
            format!("{e} (run the recipe that writes it first, with the same --out)"),
        )
    })?;
    let found = stored.case(case).ok_or_else(|| {
        let names: Vec<&str> = stored.cases.iter().map(|c| c.name.as_str()).collect();
        invalid(
            ".case",
            format!(
                "{} has no case `{case}`; it has: {}",
                file.display(),
                names.join(", ")
            ),
        )
    })?;
    let plan = LoadedRecipe::from_text(Path::new(&stored.recipe_file), stored.recipe_text.clone())
        .and_then(|l| l.plan())
        .map_err(|e| invalid(".results", format!("its embedded recipe: {e}")))?;
    let planned = plan
        .cases
        .iter()
        .find(|c| c.case.name == *case)
        .ok_or_else(|| {
            invalid(
                ".case",
                format!("`{case}` is not in the plan of {}'s recipe", file.display()),
            )
        })?;
    let their = &plan.recipes[planned.recipe];
    let json = |v: Result<serde_json::Value, serde_json::Error>| {
        v.map(|v| v.to_string()).unwrap_or_default()
    };
    for (what, ours, others) in [
        (
            "plant",
            json(serde_json::to_value(&r.plant)),
            json(serde_json::to_value(&their.recipe.plant)),
        ),
        (
            "actuator",
            json(serde_json::to_value(&r.actuator)),
            json(serde_json::to_value(&their.recipe.actuator)),
        ),
        (
            "task",
            json(serde_json::to_value(&r.task)),
            json(serde_json::to_value(&their.recipe.task)),
        ),
    ] {
        if ours != others {
            return Err(invalid(
                "",
                format!(
                    "{} case `{case}` was optimised for another {what} ({others}) than this recipe's ({ours}); \
                     the draws perturb this recipe's model, so every profile must share it",
                    file.display()
                ),
            ));
        }
    }
    let problem = their
        .problem(&planned.case.group)
        .map_err(|e| invalid(".case", e.to_string()))?;
    if found.z.len() != problem.dim() {
        return Err(invalid(
            ".case",
            format!(
                "`{case}` stores {} decision variables; its recipe has {}",
                found.z.len(),
                problem.dim()
            ),
        ));
    }
    Ok((found.z.clone(), problem.signal(&found.z), found.feasible))
}

impl StudyOutput for MonteCarloResults {
    fn write(&self, dir: &Path) -> Result<PathBuf, RecipeError> {
        std::fs::create_dir_all(dir).map_err(|source| RecipeError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = dir.join(format!("{}.json", self.recipe_name));
        self.write_atomic(&path)?;
        Ok(path)
    }

    fn render(&self) -> String {
        MonteCarloResults::render(self)
    }

    fn figures(&self, _dir: &Path, figures: &Path) -> Result<Vec<PathBuf>, RecipeError> {
        MonteCarloResults::figures(self, figures, &Format::ALL)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_statistics_by_hand() {
        let e: Vec<Option<f64>> = (1..=20).map(|k| Some(-(k as f64) / 100.0)).collect();
        let s = Summary::of(&e, Some(0.05));
        assert!((s.max - 0.20).abs() < 1e-15);
        assert!((s.p95 - 0.19).abs() < 1e-15, "{}", s.p95); // rank 19 of 20
        assert!((s.mean - 0.105).abs() < 1e-15);
        let ms: f64 = (1..=20).map(|k| (k as f64 / 100.0).powi(2)).sum::<f64>() / 20.0;
        assert!((s.rms - ms.sqrt()).abs() < 1e-15);
        assert_eq!(s.within_allowable, Some(0.25));
        assert_eq!(s.failures, 0);
        let failed = Summary::of(&[Some(0.1), None], Some(0.2));
        assert_eq!(failed.failures, 1);
        assert_eq!(failed.within_allowable, Some(0.5)); // a failure is not within
        assert!(Summary::of(&[None], None).rms.is_nan());
    }

    /// A format 1 file: no standard errors, no `resamples`, no comparisons.
    const FORMAT1: &str = r#"{
      "study": "monte_carlo", "format": 1, "equifinal_version": "0.1.0",
      "recipe_name": "old", "recipe_file": "old.toml", "recipe_text": "",
      "seed": 7, "joints": [], "goal": [1.0], "parameters": ["inertia"],
      "draws": [[0.1], [-0.1]], "allowable": 0.025,
      "profiles": [{"label": "a", "z": [0.0], "feasible": true,
        "summary": {"rms": 0.02, "mean": 0.02, "p95": 0.03, "max": 0.03,
                    "within_allowable": 0.5, "failures": 0},
        "rest_positions": [[1.01], [0.97]]}],
      "wall_time_s": 0.1
    }"#;

    #[test]
    fn a_format_1_file_loads_without_standard_errors_and_a_newer_one_is_refused() {
        let dir = std::env::temp_dir().join(format!("mc-format-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let old = dir.join("old.json");
        std::fs::write(&old, FORMAT1).unwrap();
        let r = MonteCarloResults::read(&old).unwrap();
        assert_eq!((r.format, r.resamples), (1, 0));
        assert!(r.comparisons.is_empty() && r.profiles[0].summary.standard_errors.is_none());
        let table = r.render();
        assert!(
            table.contains("0.020000") && !table.contains('±'),
            "{table}"
        );
        // Its draws can still be bootstrapped.
        let b = bootstrap(
            &["a".into()],
            &[r.profiles[0].errors(&r.goal)],
            r.allowable,
            r.seed,
            50,
        );
        assert!(b.standard_errors[0].rms > 0.0 && b.comparisons.is_empty());
        let newer = dir.join("newer.json");
        std::fs::write(&newer, FORMAT1.replace("\"format\": 1", "\"format\": 3")).unwrap();
        let e = MonteCarloResults::read(&newer).unwrap_err().to_string();
        assert!(
            e.contains("format 3") && e.contains("a newer equifinal"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_profile_takes_a_case_or_the_smallest_effort_command() {
        let t: MonteCarlo = toml::from_str(
            r#"
            [distribution]
            inertia = { law = "uniform", low = -0.1, high = 0.1 }
            [[profiles]]
            smallest_effort = true
            [[profiles]]
            results = "r.json"
            case = "inertia/minimise"
            "#,
        )
        .unwrap();
        assert_eq!(t.draws, 1000);
        assert_eq!(t.profiles[0].label(), "smallest effort");
        assert_eq!(t.profiles[1].label(), "inertia/minimise");
        assert!(
            toml::from_str::<MonteCarlo>(
                "profiles = []\n[distribution]\ninertia = { law = \"uniform\", low = 0.0, high = 0.1, sd = 1.0 }"
            )
            .is_err()
        );
    }
}
