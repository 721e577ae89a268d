//! Running a recipe: every case's multi-start, then the summary table.

use std::time::Instant;

use equifinal_core::{Direction, Problem};
use equifinal_solvers::MultiStart;

use crate::results::{
    CaseResult, FORMAT, NominalResult, Results, SolverStats, StartStats, TableRow, Timing,
    VariantResult,
};
use crate::study::{Case, ParameterGroup};
use crate::{LoadedRecipe, RecipeError, copy};

/// Hooks a caller (the CLI's progress bar) is told about as a run proceeds.
/// Every method has a no-op default; `()` ignores everything.
pub trait Progress: Sync {
    /// The run has `cases` cases of `starts` starts each.
    fn begin(&self, cases: usize, starts: usize) {
        let _ = (cases, starts);
    }
    /// A case begins.
    fn case_started(&self, case: &Case) {
        let _ = case;
    }
    /// One start of the current case finished (called from worker threads).
    fn start_finished(&self) {}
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
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in case_name.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    let mut z = seed ^ h;
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl LoadedRecipe {
    /// Start 0 of every case: the recipe's `search.initial_guess`, or the
    /// parameterisation's deterministic guess for this task.
    pub fn initial_guess(&self) -> Vec<f64> {
        let r = &self.recipe;
        r.search.initial_guess.clone().unwrap_or_else(|| {
            r.parameterisation
                .initial_guess(r.actuator.limit(), &r.task)
        })
    }

    /// Runs one case.
    ///
    /// # Errors
    /// If the problem cannot be built or its best point cannot be evaluated.
    pub fn run_case(
        &self,
        case: &Case,
        progress: &dyn Progress,
    ) -> Result<CaseResult, RecipeError> {
        let started = Instant::now();
        let r = &self.recipe;
        let problem = self.problem(&case.group)?;
        let nlp = problem.nlp(case.direction);
        let search = MultiStart {
            starts: r.search.starts,
            inner: copy(&r.solver),
            feasibility_tolerance: r.search.feasibility_tolerance,
        };
        let report = search.run(&nlp, &self.initial_guess(), case_seed(r.seed, &case.name));
        for _ in 0..r.search.starts {
            progress.start_finished();
        }
        let result = self.describe(case, &problem, &report.best.z, started)?;
        Ok(CaseResult {
            solver: SolverStats {
                best_start: report.best_start,
                evaluations: report.starts.iter().map(|s| s.evaluations).sum(),
                gradient_evaluations: report.starts.iter().map(|s| s.gradient_evaluations).sum(),
                starts: report
                    .starts
                    .iter()
                    .map(|s| StartStats {
                        status: s.status.clone(),
                        f: s.f,
                        max_residual: s.max_residual,
                        iterations: s.iterations,
                        evaluations: s.evaluations,
                        gradient_evaluations: s.gradient_evaluations,
                    })
                    .collect(),
            },
            wall_time_s: started.elapsed().as_secs_f64(),
            ..result
        })
    }

    /// Evaluates `z` for a case and records every variant's final position.
    fn describe(
        &self,
        case: &Case,
        problem: &Problem,
        z: &[f64],
        started: Instant,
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
            .zip(&eval.outcomes)
            .map(|(v, o)| VariantResult {
                changes: v
                    .changes
                    .iter()
                    .map(|&(i, c)| (params[i].name.clone(), c))
                    .collect(),
                final_position: o.rest_position,
                rest_time: o.rest_time,
            })
            .collect();
        let [dp, dw] = eval.stroke_residuals(problem.task());
        Ok(CaseResult {
            name: case.name.clone(),
            parameters: case.group.names().iter().map(|s| s.to_string()).collect(),
            direction: case.direction,
            z: z.to_vec(),
            objective: eval.value,
            variants,
            nominal: NominalResult {
                position: eval.nominal.end_of_stroke.position,
                speed: eval.nominal.end_of_stroke.speed,
                max_residual: dp.abs().max(dw.abs()),
            },
            solver: SolverStats {
                best_start: 0,
                evaluations: 0,
                gradient_evaluations: 0,
                starts: vec![],
            },
            wall_time_s: started.elapsed().as_secs_f64(),
        })
    }

    /// Runs every case of the study on `threads` worker threads.
    ///
    /// # Errors
    /// If a case fails (see [`LoadedRecipe::run_case`]) or the thread pool
    /// cannot be built.
    pub fn run(&self, threads: usize, progress: &dyn Progress) -> Result<Results, RecipeError> {
        let started = Instant::now();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| RecipeError::Invalid {
                path: self.path.clone(),
                field: "threads".into(),
                message: e.to_string(),
            })?;
        let cases = self.recipe.study.cases();
        progress.begin(cases.len(), self.recipe.search.starts);
        let results = pool.install(|| {
            cases
                .iter()
                .map(|case| {
                    progress.case_started(case);
                    let r = self.run_case(case, progress)?;
                    progress.case_finished(&r);
                    Ok(r)
                })
                .collect::<Result<Vec<_>, RecipeError>>()
        })?;
        Ok(self.assemble(
            results,
            pool.current_num_threads(),
            started.elapsed().as_secs_f64(),
        ))
    }

    /// Puts case results together with the summary table.
    pub fn assemble(&self, cases: Vec<CaseResult>, threads: usize, total_wall_s: f64) -> Results {
        let r = &self.recipe;
        let table = r
            .study
            .parameters
            .iter()
            .map(|g| table_row(g, &cases, &r.reference))
            .collect();
        Results {
            format: FORMAT,
            equifinal_version: env!("CARGO_PKG_VERSION").to_string(),
            recipe_name: r.name.clone(),
            recipe_file: self.path.display().to_string(),
            recipe_text: self.text.clone(),
            seed: r.seed,
            cases,
            table,
            timing: Timing {
                total_wall_s,
                threads,
            },
        }
    }
}

fn table_row(group: &ParameterGroup, cases: &[CaseResult], refs: &[crate::Reference]) -> TableRow {
    let label = group.label();
    let find = |d: Direction| {
        cases
            .iter()
            .find(|c| c.direction == d && c.parameters.join("+") == label)
            .map(|c| c.objective)
    };
    let (e_min, e_max) = (find(Direction::Minimise), find(Direction::Maximise));
    TableRow {
        f: e_min.zip(e_max).map(|(a, b)| 1.0 - a / b),
        e_min,
        e_max,
        reference: refs.iter().find(|r| r.parameter == label).cloned(),
        parameter: label,
    }
}
