//! Running a recipe: plan the cases (sweep points × parameter groups ×
//! directions), run this shard's share of them, assemble the results.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use equifinal_core::{Direction, Executor, Nlp, Problem, Status};

use crate::results::{
    AGREE, CaseResult, Certificate, FORMAT, NominalResult, PluginTypes, Results, Shard,
    SolverStats, StartStats, SweepRow, SweepTable, TableRow, Timing, VariantResult,
};
use crate::study::{Case, MinMax, ParameterGroup};
use crate::sweep::SweepPoint;
use crate::{Checkpoint, LoadedRecipe, RecipeError, Reference};

/// Hooks a caller (the CLI's progress bar) is told about case by case as a
/// run proceeds; what happens inside a case (iterations, finished starts)
/// goes to the executor's [`Observer`](equifinal_core::Observer)s. Every method has a no-op default;
/// `()` ignores everything.
pub trait Progress: Sync {
    /// The run has `cases` cases of `starts` starts each.
    fn begin(&self, cases: usize, starts: usize) {
        let _ = (cases, starts);
    }
    /// A case begins.
    fn case_started(&self, case: &Case) {
        let _ = case;
    }
    /// A study that is not made of cases finished step `done` of `total`
    /// (a replay, say), described by `what`.
    fn step(&self, done: usize, total: usize, what: &str) {
        let _ = (done, total, what);
    }
    /// A case was taken from a checkpoint instead of being run.
    fn case_restored(&self, result: &CaseResult) {
        let _ = result;
    }
    /// A case ended.
    fn case_finished(&self, result: &CaseResult) {
        let _ = result;
    }
}

impl Progress for () {}

/// The seed of one case: the recipe's seed mixed with the case name, so a
/// case's result does not depend on which other cases run with it.
pub fn case_seed(seed: u64, case_name: &str) -> u64 {
    // FNV-1a over the name, then SplitMix64 of the mix.
    let mut z = seed ^ crate::checkpoint::fnv1a(case_name.as_bytes());
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Every case a recipe runs, in canonical order, with the recipe each needs.
#[derive(Debug)]
pub struct Plan {
    /// One recipe per sweep point (just the recipe itself without a sweep).
    pub recipes: Vec<LoadedRecipe>,
    /// The cases in canonical order: sweep point, then group, then direction.
    pub cases: Vec<PlannedCase>,
}

/// One case of a plan.
#[derive(Debug, Clone)]
pub struct PlannedCase {
    /// Index into [`Plan::recipes`].
    pub recipe: usize,
    /// The sweep point, if the recipe sweeps.
    pub point: Option<SweepPoint>,
    /// The case; its name starts with the sweep point, e.g.
    /// `task.stroke_time=0.5/inertia/minimise`.
    pub case: Case,
}

impl LoadedRecipe {
    /// Start 0 of every case: the recipe's `search.initial_guess`, or the
    /// parameterisation's deterministic guess for each joint of this task.
    pub fn initial_guess(&self) -> Vec<f64> {
        let r = &self.recipe;
        r.search
            .initial_guess()
            .map(<[f64]>::to_vec)
            .unwrap_or_else(|| {
                (0..r.task.joints())
                    .flat_map(|j| {
                        r.parameterisation
                            .initial_guess(r.actuator.limit(), r.task.travel(j))
                    })
                    .collect()
            })
    }

    /// The recipe's cases in canonical order.
    ///
    /// # Errors
    /// If a sweep point's recipe is invalid.
    pub fn plan(&self) -> Result<Plan, RecipeError> {
        let points = self.sweep_points();
        let recipes = if points.is_empty() {
            vec![LoadedRecipe::from_text(&self.path, self.text.clone())?]
        } else {
            (0..points.len())
                .map(|i| self.at_point(i))
                .collect::<Result<_, _>>()?
        };
        let mut cases = vec![];
        for (ri, recipe) in recipes.iter().enumerate() {
            let point = points.get(ri).cloned();
            let study_cases = recipe
                .recipe
                .study
                .min_max()
                .map(MinMax::cases)
                .unwrap_or_default();
            for mut case in study_cases {
                if let Some(p) = &point {
                    case.name = format!("{p}/{}", case.name);
                }
                cases.push(PlannedCase {
                    recipe: ri,
                    point: point.clone(),
                    case,
                });
            }
        }
        Ok(Plan { recipes, cases })
    }

    /// Runs one case of this (point) recipe through `exec`: the recipe's
    /// search runs its solver on the case's problem.
    ///
    /// # Errors
    /// If the problem cannot be built or its best point cannot be
    /// evaluated, or [`RecipeError::Interrupted`] (with `done = 0`) if the
    /// executor was cancelled while the case ran.
    pub fn run_case(
        &self,
        case: &Case,
        sweep_value: Option<f64>,
        exec: &Executor<'_>,
    ) -> Result<CaseResult, RecipeError> {
        self.run_case_from(case, sweep_value, None, exec)
    }

    /// [`LoadedRecipe::run_case`] with start 0 at `from`'s point instead of
    /// the default guess, where `from` is given: `(the case it comes from,
    /// its decision vector expressed in this recipe's parameterisation)`.
    ///
    /// # Errors
    /// As [`LoadedRecipe::run_case`].
    pub fn run_case_from(
        &self,
        case: &Case,
        sweep_value: Option<f64>,
        from: Option<(String, Vec<f64>)>,
        exec: &Executor<'_>,
    ) -> Result<CaseResult, RecipeError> {
        let started = Instant::now();
        let r = &self.recipe;
        let problem = self.problem(&case.group)?;
        let nlp = problem.nlp(case.direction);
        let (continued_from, z0) = match from {
            Some((name, z)) => (Some(name), z),
            None => (None, self.initial_guess()),
        };
        let seed = case_seed(r.seed, &case.name);
        let report = r
            .search
            .run(&nlp, &*r.solver, &z0, seed, &exec.case(&case.name));
        if exec.cancelled() || report.interrupted() {
            return Err(RecipeError::Interrupted {
                path: self.path.clone(),
                done: 0,
                total: 0,
                unit: "cases",
                current: format!("case {}", case.name),
            });
        }
        let simulations = problem.simulations();
        let mut result = self.describe(case, &problem, &report.best.z)?;
        result.sweep_value = sweep_value;
        result.continued_from = continued_from;
        result.solver = SolverStats {
            best_start: report.best_start,
            value_evaluations: report.evaluations(),
            gradient_evaluations: report.gradient_evaluations(),
            simulations: Some(simulations),
            starts: report
                .starts
                .iter()
                .map(|s| StartStats {
                    status: s.status.clone(),
                    f: s.f,
                    max_residual: s.max_residual,
                    iterations: s.iterations,
                    value_evaluations: s.evaluations,
                    gradient_evaluations: s.gradient_evaluations,
                })
                .collect(),
        };
        result.certificate = Some(certificate(
            &nlp,
            &report.best.z,
            &result.solver,
            self.recipe.search.feasibility_tolerance(),
        ));
        result.wall_time_s = started.elapsed().as_secs_f64();
        Ok(result)
    }

    /// Evaluates `z` for a case and records every variant's final position.
    ///
    /// # Errors
    /// If `z` cannot be simulated.
    pub fn describe(
        &self,
        case: &Case,
        problem: &Problem,
        z: &[f64],
    ) -> Result<CaseResult, RecipeError> {
        let eval = problem.evaluate(z).map_err(|e| RecipeError::Invalid {
            path: self.path.clone(),
            field: format!("case {}", case.name),
            message: format!("the best point cannot be simulated: {e}"),
        })?;
        let params = problem.parameters();
        let variants = problem
            .variants()
            .iter()
            .enumerate()
            .map(|(i, v)| VariantResult {
                changes: v
                    .changes
                    .iter()
                    .map(|&(i, c)| (params[i].name.clone(), c))
                    .collect(),
                final_position: eval.rest_position(i).to_vec(),
                rest_time: eval.rest_time(i),
            })
            .collect();
        let max_residual = eval.max_stroke_residual(problem.task());
        Ok(CaseResult {
            feasible: max_residual <= self.recipe.search.feasibility_tolerance(),
            name: case.name.clone(),
            sweep_value: None,
            parameters: case.group.names().iter().map(|s| s.to_string()).collect(),
            direction: case.direction,
            z: z.to_vec(),
            holding_command: problem.holding_command().to_vec(),
            objective: eval.value,
            variants,
            nominal: NominalResult {
                position: eval.nominal.end_of_stroke.position.to_vec(),
                speed: eval.nominal.end_of_stroke.speed.to_vec(),
                rest_position: Some(eval.nominal.rest_position.to_vec()),
                rest_time: Some(eval.nominal.rest_time),
                max_residual,
            },
            range: equifinal_core::range_reports(problem, z),
            speed: equifinal_core::speed_report(problem, z, &eval),
            continued_from: None,
            solver: SolverStats {
                best_start: 0,
                value_evaluations: 0,
                gradient_evaluations: 0,
                simulations: Some(0),
                starts: vec![],
            },
            certificate: None,
            wall_time_s: 0.0,
        })
    }

    /// Runs this shard's cases (all cases without a shard) on `threads`
    /// worker threads, with no budget and no cancellation.
    ///
    /// # Errors
    /// As [`LoadedRecipe::execute`].
    pub fn run(
        &self,
        threads: usize,
        shard: Option<Shard>,
        progress: &dyn Progress,
    ) -> Result<Results, RecipeError> {
        self.execute(threads, shard, &Executor::new(), progress)
    }

    /// Runs this shard's cases (all cases without a shard) on `threads`
    /// worker threads, each through `exec` (its budget, cancellation and
    /// observers). Cases run side by side and their starts share the
    /// threads; the results come in the plan's order and do not depend on
    /// the thread count or on which case finished first. A case's
    /// `wall_time_s` is its own start to finish, so the cases' times
    /// overlap and add up to more than the run's.
    ///
    /// # Errors
    /// If the plan or a case fails (the first in the plan's order; the
    /// cases running beside it still finish, no other begins), or the
    /// thread pool cannot be built; if
    /// `exec` is cancelled, [`RecipeError::Interrupted`] saying how many
    /// cases had finished (their results are dropped: a results file is
    /// whole or not written) and which it stopped.
    pub fn execute(
        &self,
        threads: usize,
        shard: Option<Shard>,
        exec: &Executor<'_>,
        progress: &dyn Progress,
    ) -> Result<Results, RecipeError> {
        self.execute_resumable(threads, shard, exec, progress, None)
    }

    /// [`LoadedRecipe::execute`] with a checkpoint: cases it holds are taken
    /// from it (and told to [`Progress::case_restored`]), every case run is
    /// saved to it as soon as it finishes.
    ///
    /// # Errors
    /// As [`LoadedRecipe::execute`], or if a case cannot be saved.
    pub fn execute_resumable(
        &self,
        threads: usize,
        shard: Option<Shard>,
        exec: &Executor<'_>,
        progress: &dyn Progress,
        checkpoint: Option<&Checkpoint>,
    ) -> Result<Results, RecipeError> {
        let started = Instant::now();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| RecipeError::Invalid {
                path: self.path.clone(),
                field: "threads".into(),
                message: e.to_string(),
            })?;
        let plan = self.plan()?;
        let mine: Vec<&PlannedCase> = plan
            .cases
            .iter()
            .enumerate()
            .filter(|(i, _)| shard.is_none_or(|s| i % s.count == s.index))
            .map(|(_, c)| c)
            .collect();
        progress.begin(mine.len(), self.recipe.search.planned_starts());
        // Cases run side by side, as many at a time as there are threads,
        // their starts sharing the threads: each case's result depends on
        // its own seed only, so this changes nothing but the idle time at
        // the end of each case (its last few starts). Once a case fails or
        // is interrupted no other case begins, as when they ran one after
        // the other.
        let next = AtomicUsize::new(0);
        let failed = AtomicBool::new(false);
        let outcomes: Vec<Mutex<Option<Result<CaseResult, RecipeError>>>> =
            mine.iter().map(|_| Mutex::new(None)).collect();
        let continued = self.recipe.sweep.as_ref().is_some_and(|s| s.continuation);
        if continued && shard.is_some() {
            return Err(RecipeError::Invalid {
                path: self.path.clone(),
                field: "sweep.continuation".into(),
                message: "a continued sweep cannot be sharded: each case starts from an earlier point's result; run it whole".into(),
            });
        }
        // With continuation, the earlier points' results of the same case,
        // once they are in (an earlier index is always taken first, by a
        // worker that is running it, so waiting for it cannot deadlock; the
        // waiting thread sleeps while the pool's others run its starts).
        let earlier = |index: usize| -> Option<Vec<CaseResult>> {
            let pc = mine[index];
            let fine = &plan.recipes[pc.recipe].recipe;
            // The same case at an earlier point whose commands this one's
            // parameterisation can express (tried on a zero command).
            let same = |other: &PlannedCase| {
                let coarse = &plan.recipes[other.recipe].recipe;
                let zero = vec![0.0; coarse.parameterisation.dim()];
                other.case.direction == pc.case.direction
                    && other.case.group.label() == pc.case.group.label()
                    && fine
                        .parameterisation
                        .express(
                            &coarse
                                .parameterisation
                                .signal(&zero, coarse.task.stroke_time),
                            fine.task.stroke_time,
                        )
                        .is_some()
            };
            let mut found = Vec::new();
            for (j, other) in mine.iter().enumerate().take(index) {
                if !same(other) {
                    continue;
                }
                loop {
                    if let Some(o) = &*outcomes[j].lock().unwrap_or_else(|e| e.into_inner()) {
                        found.push(o.as_ref().ok()?.clone());
                        break;
                    }
                    if failed.load(Ordering::Relaxed) {
                        return None;
                    }
                    // Not `rayon::yield_now`: it could start another case
                    // worker on this thread, which might wait for this one.
                    std::thread::sleep(std::time::Duration::from_millis(2));
                }
            }
            Some(found)
        };
        let run = |index: usize| -> Result<CaseResult, RecipeError> {
            let pc = mine[index];
            if let Some(r) = checkpoint.and_then(|c| c.load(index, &pc.case.name)) {
                progress.case_restored(&r);
                return Ok(r);
            }
            let from = if continued {
                let Some(before) = earlier(index) else {
                    return Err(RecipeError::Interrupted {
                        path: self.path.clone(),
                        done: 0,
                        total: 0,
                        unit: "cases",
                        current: format!("case {} (an earlier point failed)", pc.case.name),
                    });
                };
                let recipe = &plan.recipes[pc.recipe];
                continue_from(recipe, pc.case.direction, &before, |name| {
                    plan.cases
                        .iter()
                        .find(|c| c.case.name == name)
                        .map(|c| &plan.recipes[c.recipe])
                })
            } else {
                None
            };
            progress.case_started(&pc.case);
            let value = pc.point.as_ref().map(|p| p.value);
            let r = plan.recipes[pc.recipe].run_case_from(&pc.case, value, from, exec)?;
            if let Some(c) = checkpoint {
                c.save(index, &r)?;
            }
            progress.case_finished(&r);
            Ok(r)
        };
        pool.scope(|scope| {
            for _ in 0..pool.current_num_threads().min(mine.len()) {
                scope.spawn(|_| {
                    while !failed.load(Ordering::Relaxed) {
                        let index = next.fetch_add(1, Ordering::Relaxed);
                        if index >= mine.len() {
                            break;
                        }
                        let outcome = run(index);
                        if outcome.is_err() {
                            failed.store(true, Ordering::Relaxed);
                        }
                        *outcomes[index].lock().unwrap_or_else(|e| e.into_inner()) = Some(outcome);
                    }
                });
            }
        });
        let outcomes = outcomes
            .into_iter()
            .map(|o| o.into_inner().unwrap_or_else(|e| e.into_inner()))
            .collect();
        let names: Vec<&str> = mine.iter().map(|pc| pc.case.name.as_str()).collect();
        let results = gather(outcomes, &names)?;
        let timing = Timing {
            total_wall_s: started.elapsed().as_secs_f64(),
            threads: pool.current_num_threads(),
        };
        Ok(self.assemble(&plan, results, shard, timing))
    }

    /// Puts case results together with the summary tables.
    pub fn assemble(
        &self,
        plan: &Plan,
        cases: Vec<CaseResult>,
        shard: Option<Shard>,
        timing: Timing,
    ) -> Results {
        let r = &self.recipe;
        let sweep = r.sweep.as_ref().map(|s| SweepTable {
            field: s.field.clone(),
            points: plan
                .recipes
                .iter()
                .zip(self.sweep_points())
                .map(|(pr, p)| SweepRow {
                    value: p.value,
                    text: p.text.clone(),
                    table: table(
                        groups(&*pr.recipe.study),
                        &cases,
                        &r.reference,
                        Some(p.value),
                    ),
                })
                .collect(),
        });
        let table = if sweep.is_some() {
            vec![]
        } else {
            table(groups(&*r.study), &cases, &r.reference, None)
        };
        Results {
            format: FORMAT,
            equifinal_version: env!("CARGO_PKG_VERSION").to_string(),
            recipe_name: r.name.clone(),
            recipe_file: self.path.display().to_string(),
            recipe_text: self.text.clone(),
            seed: r.seed,
            plugins: self.plugin_types(),
            joints: r.plant.joints(),
            shard,
            cases,
            table,
            sweep,
            timing,
        }
    }
}

impl LoadedRecipe {
    /// The plugin `type` names this recipe uses.
    pub fn plugin_types(&self) -> PluginTypes {
        let table: toml::Table = toml::from_str(&self.text).expect("a loaded recipe parses");
        crate::results::plugin_types_of(&table)
    }
}

/// A min/max study's parameter groups (none for another kind).
fn groups(study: &dyn crate::Study) -> &[ParameterGroup] {
    study.min_max().map_or(&[], |m| m.parameters.as_slice())
}

fn table(
    groups: &[ParameterGroup],
    cases: &[CaseResult],
    refs: &[Reference],
    point: Option<f64>,
) -> Vec<TableRow> {
    groups
        .iter()
        .map(|g| {
            let label = g.label();
            let find = |d: Direction| {
                cases.iter().find(|c| {
                    c.direction == d && c.parameters.join("+") == label && c.sweep_value == point
                })
            };
            let (min, max) = (find(Direction::Minimise), find(Direction::Maximise));
            let feasible = min.into_iter().chain(max).all(|c| c.feasible);
            let (e_min, e_max) = (min.map(|c| c.objective), max.map(|c| c.objective));
            TableRow {
                f: e_min
                    .zip(e_max)
                    .filter(|_| feasible)
                    .map(|(a, b)| 1.0 - a / b),
                feasible,
                e_min,
                e_max,
                reference: refs.iter().find(|r| r.parameter == label).cloned(),
                parameter: label,
            }
        })
        .collect()
}

/// Merges the partial results of every shard of one run into the file an
/// unsharded run would write (timing aside: wall times add up, threads is the
/// largest).
///
/// # Errors
/// If the parts are not shards of one recipe, seed and version, if a shard
/// is missing or doubled, or if a case is missing or doubled.
pub fn merge(parts: &[(std::path::PathBuf, Results)]) -> Result<Results, RecipeError> {
    let err = |path: &Path, message: String| RecipeError::Results {
        path: path.to_path_buf(),
        message,
    };
    let (first_path, first) = parts
        .first()
        .ok_or_else(|| err(Path::new("-"), "no parts to merge".into()))?;
    let count = first
        .shard
        .ok_or_else(|| err(first_path, "is not a shard (it has no `shard`)".into()))?
        .count;
    let mut seen = vec![None; count];
    for (path, part) in parts {
        let same = part.recipe_text == first.recipe_text
            && part.seed == first.seed
            && part.equifinal_version == first.equifinal_version
            && part.format == first.format;
        if !same {
            return Err(err(
                path,
                format!(
                    "is not from the same recipe, seed and version as {}",
                    first_path.display()
                ),
            ));
        }
        let s = part
            .shard
            .ok_or_else(|| err(path, "is not a shard".into()))?;
        if s.count != count || s.index >= count {
            return Err(err(
                path,
                format!("is shard {}/{}, expected one of {count}", s.index, s.count),
            ));
        }
        if let Some(other) = &seen[s.index] {
            return Err(err(
                path,
                format!("shard {}/{count} is also in {}", s.index, other),
            ));
        }
        seen[s.index] = Some(path.display().to_string());
    }
    if let Some(missing) = seen.iter().position(Option::is_none) {
        return Err(err(
            first_path,
            format!("shard {missing}/{count} is missing"),
        ));
    }
    let recipe = LoadedRecipe::from_text(Path::new(&first.recipe_file), first.recipe_text.clone())?;
    let plan = recipe.plan()?;
    let mut all: Vec<&CaseResult> = parts.iter().flat_map(|(_, p)| &p.cases).collect();
    let mut cases = Vec::with_capacity(plan.cases.len());
    for pc in &plan.cases {
        let hits: Vec<usize> = (0..all.len())
            .filter(|&i| all[i].name == pc.case.name)
            .collect();
        match hits.as_slice() {
            [i] => cases.push(all.remove(*i).clone()),
            [] => {
                return Err(err(
                    first_path,
                    format!("case {} is missing from every shard", pc.case.name),
                ));
            }
            _ => {
                return Err(err(
                    first_path,
                    format!("case {} is in more than one shard", pc.case.name),
                ));
            }
        }
    }
    if let Some(extra) = all.first() {
        return Err(err(
            first_path,
            format!("case {} is not in the recipe's plan", extra.name),
        ));
    }
    let timing = Timing {
        total_wall_s: parts.iter().map(|(_, p)| p.timing.total_wall_s).sum(),
        threads: parts
            .iter()
            .map(|(_, p)| p.timing.threads)
            .max()
            .unwrap_or(1),
    };
    Ok(recipe.assemble(&plan, cases, None, timing))
}

/// The cases' results in order (`None`: a case that never began, after
/// another failed); else the first case's error in the plan's order that
/// is not an interruption; else, the run having been interrupted,
/// [`RecipeError::Interrupted`] with the number of cases that had finished
/// (and were saved) and the names of those it stopped.
fn gather(
    outcomes: Vec<Option<Result<CaseResult, RecipeError>>>,
    names: &[&str],
) -> Result<Vec<CaseResult>, RecipeError> {
    let total = outcomes.len();
    let done = outcomes.iter().filter(|o| matches!(o, Some(Ok(_)))).count();
    let mut stopped: Vec<&str> = Vec::new();
    let mut interrupted = None;
    let mut results = Vec::with_capacity(total);
    for (outcome, name) in outcomes.into_iter().zip(names) {
        match outcome {
            Some(Ok(r)) => results.push(r),
            Some(Err(RecipeError::Interrupted { path, unit, .. })) => {
                stopped.push(name);
                interrupted.get_or_insert((path, unit));
            }
            Some(Err(other)) => return Err(other),
            None => {}
        }
    }
    match interrupted {
        Some((path, unit)) => Err(RecipeError::Interrupted {
            path,
            done,
            total,
            unit,
            current: match stopped.as_slice() {
                [one] => format!("case {one}"),
                [first @ .., last] => format!("cases {} and {last}", first.join(", ")),
                [] => unreachable!("an interrupted case"),
            },
        }),
        None => Ok(results),
    }
}

/// Start 0 of a continued case: among the earlier points' feasible results
/// of the same case (`before`, each made by the recipe `recipe_of` finds
/// by its name), those whose command `recipe`'s parameterisation expresses
/// exactly, the best for `direction` (the lowest objective when
/// minimising), expressed joint by joint; `None` if there is none.
fn continue_from<'p>(
    recipe: &LoadedRecipe,
    direction: Direction,
    before: &[CaseResult],
    recipe_of: impl Fn(&str) -> Option<&'p LoadedRecipe>,
) -> Option<(String, Vec<f64>)> {
    let fine = &*recipe.recipe.parameterisation;
    let stroke = recipe.recipe.task.stroke_time;
    let joints = recipe.recipe.task.joints();
    let mut best: Option<(f64, String, Vec<f64>)> = None;
    for c in before.iter().filter(|c| c.feasible) {
        let Some(from) = recipe_of(&c.name) else {
            continue;
        };
        let coarse = &*from.recipe.parameterisation;
        let n = coarse.dim();
        if c.z.len() != n * joints || from.recipe.task.stroke_time != stroke {
            continue;
        }
        let mut z = Vec::with_capacity(fine.dim() * joints);
        let expressed = (0..joints).all(|j| {
            let signal = coarse.signal(&c.z[j * n..(j + 1) * n], stroke);
            fine.express(&signal, stroke).map(|w| z.extend(w)).is_some()
        });
        let better = |b: &(f64, String, Vec<f64>)| match direction {
            Direction::Minimise => c.objective < b.0,
            Direction::Maximise => c.objective > b.0,
        };
        if expressed && best.as_ref().is_none_or(better) {
            best = Some((c.objective, c.name.clone(), z));
        }
    }
    best.map(|(_, name, z)| (name, z))
}

/// The certificate of the point `z` a search returned: its first-order
/// optimality measured afresh, its best start's status, and how many
/// feasible starts reached the best value within [`AGREE`].
fn certificate(nlp: &dyn Nlp, z: &[f64], stats: &SolverStats, feasibility: f64) -> Certificate {
    let measured = equifinal_solvers::first_order(nlp, z);
    let best = stats.starts.get(stats.best_start);
    let agreeing_starts = best.map_or(0, |best| {
        stats
            .starts
            .iter()
            .filter(|s| {
                s.max_residual <= feasibility && (s.f - best.f).abs() <= AGREE * best.f.abs()
            })
            .count()
    });
    let sampled = equifinal_solvers::sampled_first_order(
        nlp,
        z,
        equifinal_solvers::SAMPLE_RADIUS,
        2 * z.len(),
        0,
    )
    .unwrap_or(f64::NAN);
    Certificate {
        stationarity: measured.as_ref().map_or(f64::NAN, |m| m.stationarity),
        sampled_stationarity: sampled,
        bounds_held: measured.as_ref().map_or(0, |m| m.bounds_held),
        status: best.map_or(Status::EvaluationFailed, |b| b.status.clone()),
        agreeing_starts,
        starts: stats.starts.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn interrupted() -> Option<Result<CaseResult, RecipeError>> {
        Some(Err(RecipeError::Interrupted {
            path: "r.toml".into(),
            done: 0,
            total: 0,
            unit: "cases",
            current: String::new(),
        }))
    }

    fn message(outcomes: Vec<Option<Result<CaseResult, RecipeError>>>) -> String {
        let names = ["a/minimise", "a/maximise", "b/minimise"];
        gather(outcomes, &names[..3]).unwrap_err().to_string()
    }

    #[test]
    fn an_interrupted_run_names_the_cases_it_stopped() {
        assert_eq!(
            message(vec![interrupted(), None, None]),
            "r.toml: interrupted during case a/minimise, after 0 of 3 cases had finished; \
             no results written"
        );
        assert_eq!(
            message(vec![interrupted(), interrupted(), None]),
            "r.toml: interrupted during cases a/minimise and a/maximise, after 0 of 3 cases \
             had finished; no results written"
        );
    }

    #[test]
    fn a_failed_case_comes_before_an_interruption() {
        let failed = Some(Err(RecipeError::Invalid {
            path: "r.toml".into(),
            field: "case b/minimise".into(),
            message: "cannot be simulated".into(),
        }));
        assert_eq!(
            message(vec![interrupted(), None, failed]),
            "r.toml: case b/minimise: cannot be simulated"
        );
    }
}
