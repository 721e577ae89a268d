//! The search strategy around a solver: from which starts it runs and what
//! is done with the best of them.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

use crate::execute::CaseRun;
use crate::solver::{Nlp, SolveReport, Solver, Status};

/// A search strategy: runs a [`Solver`] from one or more starts and picks
/// the best result.
///
/// Who calls it: a study (through the recipe's `run_case`) calls
/// [`Search::run`] once per case with the recipe's solver and the
/// [`CaseRun`] its [`Executor`](crate::Executor) opened for the case. A
/// search asks the case run for each start's control
/// ([`CaseRun::control`]), passes it to [`Solver::solve`], and reports each
/// finished start ([`CaseRun::finished`]); it does not start new work once
/// [`CaseRun::stopped`] says so.
///
/// The strategies of `equifinal-solvers`: `multi_start` (seeded starts in
/// the bounds, in parallel), `elite` (a multi-start whose best few starts
/// are refined by a second solver) and `none` (one run from the initial
/// guess, for a global solver).
///
/// A search that runs the solver once from `z0` (as `none` does):
///
/// ```
/// use equifinal_core::{
///     CaseRun, Nlp, Search, SearchReport, Solver, StartRecord, ValidationError,
/// };
///
/// #[derive(Debug, serde::Serialize, serde::Deserialize)]
/// struct Once;
///
/// #[typetag::serde(name = "once")]
/// impl Search for Once {
///     fn run(&self, nlp: &dyn Nlp, solver: &dyn Solver, z0: &[f64], seed: u64,
///            case: &CaseRun<'_>) -> SearchReport {
///         let best = solver.solve(nlp, z0, seed, &case.control(0));
///         case.finished(0, &best);
///         SearchReport { starts: vec![StartRecord::of(0, &best, None)], best, best_start: 0 }
///     }
///     fn planned_starts(&self) -> usize { 1 }
///     fn feasibility_tolerance(&self) -> f64 { 1e-9 }
///     fn validate(&self) -> Result<(), ValidationError> { Ok(()) }
/// }
/// let s: Box<dyn Search> = serde_json::from_str(r#"{"type":"once"}"#).unwrap();
/// assert_eq!(s.planned_starts(), 1);
/// ```
#[typetag::serde(tag = "type")]
pub trait Search: Debug + Send + Sync {
    /// Runs `solver` on `nlp` from `z0` (start 0) and any further starts the
    /// strategy draws from `seed`.
    fn run(
        &self,
        nlp: &dyn Nlp,
        solver: &dyn Solver,
        z0: &[f64],
        seed: u64,
        case: &CaseRun<'_>,
    ) -> SearchReport;

    /// How many starts [`Search::run`] reports as finished through
    /// [`CaseRun::finished`] (for a progress bar's length).
    fn planned_starts(&self) -> usize;

    /// Start 0, one value per decision variable, if the recipe gives it
    /// (else the parameterisation's own guess).
    fn initial_guess(&self) -> Option<&[f64]> {
        None
    }

    /// Largest `max |c_i|` a result may have and count as feasible.
    fn feasibility_tolerance(&self) -> f64;

    /// Checks every setting; the message names the field and its value.
    fn validate(&self) -> Result<(), crate::ValidationError>;
}

/// What one start (or refinement) of a search produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartRecord {
    /// Index of the start (0 is the caller's `z0`).
    pub start: usize,
    /// How the solver's run ended.
    pub status: Status,
    /// Its final `f`.
    pub f: f64,
    /// Its final `max |c_i|`.
    pub max_residual: f64,
    /// Its iterations.
    pub iterations: usize,
    /// Its calls of [`Nlp::eval`].
    pub evaluations: usize,
    /// Its calls of [`Nlp::eval_with_gradient`].
    pub gradient_evaluations: usize,
    /// For a refinement, the start it continued from (`None` for a start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined_from: Option<usize>,
}

impl StartRecord {
    /// The record of report `r` of start `start`.
    pub fn of(start: usize, r: &SolveReport, refined_from: Option<usize>) -> Self {
        StartRecord {
            start,
            status: r.status.clone(),
            f: r.f,
            max_residual: r.max_residual,
            iterations: r.iterations,
            evaluations: r.evaluations,
            gradient_evaluations: r.gradient_evaluations,
            refined_from,
        }
    }
}

/// The outcome of a search: the best run's report and a record of every run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchReport {
    /// The best run's report, unchanged.
    pub best: SolveReport,
    /// Index of the best run in `starts`.
    pub best_start: usize,
    /// Every run, in order (starts, then refinements).
    pub starts: Vec<StartRecord>,
}

impl SearchReport {
    /// Calls of [`Nlp::eval`] summed over all runs.
    pub fn evaluations(&self) -> usize {
        self.starts.iter().map(|s| s.evaluations).sum()
    }

    /// Calls of [`Nlp::eval_with_gradient`] summed over all runs.
    pub fn gradient_evaluations(&self) -> usize {
        self.starts.iter().map(|s| s.gradient_evaluations).sum()
    }

    /// Solver iterations summed over all runs.
    pub fn iterations(&self) -> usize {
        self.starts.iter().map(|s| s.iterations).sum()
    }

    /// Whether any run was interrupted.
    pub fn interrupted(&self) -> bool {
        self.starts.iter().any(|s| s.status == Status::Interrupted)
    }
}
