//! What solvers see: a nonlinear program, and the trait they implement.
//!
//! Solvers never meet plants or actuators; a [`Problem`](crate::Problem)
//! becomes an [`Nlp`] through [`Problem::nlp`](crate::Problem::nlp).

use std::fmt::Debug;
use std::ops::ControlFlow;

use serde::{Deserialize, Serialize};

use crate::ValidationError;

/// Why a point could not be evaluated (a runaway simulation, say).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct NlpError(pub String);

/// A smooth-enough nonlinear program:
/// minimise `f(z)` subject to `lb ≤ z ≤ ub` and `c(z) = 0`.
///
/// The framework's implementation is [`ProblemNlp`](crate::ProblemNlp),
/// made per case by [`Problem::nlp`](crate::Problem::nlp): its `eval` is
/// `±surrogate` of [`Problem::evaluate`](crate::Problem::evaluate) (`+` to
/// minimise, `−` to maximise) with the 2n nominal residuals as `c`, and its
/// `eval_with_gradient` calls
/// [`Problem::evaluate_with_gradient`](crate::Problem::evaluate_with_gradient).
/// A study may wrap it (the rig's `grid` fixes a variable).
///
/// # Who calls it
///
/// A [`Solver`] inside [`Solver::solve`], which the recipe's
/// [`Search`](crate::Search) calls once per start (a study may also call a
/// solver directly). The search reads [`Nlp::bounds`] to draw its starts;
/// the solver reads [`Nlp::dim`], [`Nlp::constraint_count`] and
/// [`Nlp::bounds`] first, then calls [`Nlp::eval`] and
/// [`Nlp::eval_with_gradient`] as its method needs: a gradient-based solver
/// (`sqp`, `newton`) calls `eval_with_gradient` at its iterates and may call
/// `eval` at trial points; a derivative-free one (`nelder_mead`, `cma_es`)
/// calls only `eval`. Starts run in parallel threads, hence `Sync`.
/// [`SolveReport`] counts both kinds of call.
///
/// # Example
///
/// ```
/// use equifinal_core::{Nlp, NlpError};
/// /// Minimise z₀² + z₁² subject to z₀ + z₁ − 1 = 0, within ±2.
/// struct Line;
/// impl Nlp for Line {
///     fn dim(&self) -> usize { 2 }
///     fn constraint_count(&self) -> usize { 1 }
///     fn bounds(&self) -> (Vec<f64>, Vec<f64>) { (vec![-2.0; 2], vec![2.0; 2]) }
///     fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
///         c[0] = z[0] + z[1] - 1.0;
///         Ok(z[0] * z[0] + z[1] * z[1])
///     }
///     fn eval_with_gradient(&self, z: &[f64], c: &mut [f64], grad: &mut [f64],
///                           jacobian: &mut [f64]) -> Result<f64, NlpError> {
///         grad.copy_from_slice(&[2.0 * z[0], 2.0 * z[1]]);
///         jacobian.copy_from_slice(&[1.0, 1.0]); // row-major m × n
///         self.eval(z, c)
///     }
/// }
/// let (mut c, mut g, mut jac) = ([0.0], [0.0; 2], [0.0; 2]);
/// let f = Line.eval_with_gradient(&[0.5, 0.5], &mut c, &mut g, &mut jac).unwrap();
/// assert_eq!((f, c[0], g), (0.5, 0.0, [1.0, 1.0]));
/// ```
pub trait Nlp: Sync {
    /// Number of variables `n`.
    fn dim(&self) -> usize;
    /// Number of equality constraints `m`.
    fn constraint_count(&self) -> usize;
    /// Lower and upper bounds, each of length `n`.
    fn bounds(&self) -> (Vec<f64>, Vec<f64>);
    /// `f(z)`, writing `c(z)` into `c` (length `m`).
    ///
    /// # Errors
    /// If `z` cannot be evaluated; solvers treat it as an infinitely bad point.
    fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError>;
    /// `f(z)`, writing `c(z)`, `∇f(z)` (length `n`) and the Jacobian of `c`
    /// (row-major `m × n`).
    ///
    /// # Errors
    /// As [`Nlp::eval`].
    fn eval_with_gradient(
        &self,
        z: &[f64],
        c: &mut [f64],
        grad: &mut [f64],
        jacobian: &mut [f64],
    ) -> Result<f64, NlpError>;
}

/// How a solver run ended.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// The stopping test held (KKT for SQP, simplex/step size for direct search).
    Converged,
    /// The iteration budget ran out first.
    MaxIterations,
    /// No further progress was possible (line search failed, say).
    Stalled,
    /// The start or every trial point could not be evaluated.
    EvaluationFailed,
    /// An inner solve (a QP, say) failed numerically.
    NumericalError(String),
    /// The run was cancelled (Ctrl-C) through its [`Control`].
    Interrupted,
    /// The executor's budget (evaluations or wall time) ran out.
    BudgetExhausted,
    /// Ended by its search between two iterations, other starts being
    /// further ahead (a search's `prune`): the best point it had reached.
    Pruned,
}

/// What one solver run produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolveReport {
    /// Best point found (within bounds).
    pub z: Vec<f64>,
    /// `f(z)`.
    pub f: f64,
    /// `max |c_i(z)|`.
    pub max_residual: f64,
    /// How the run ended.
    pub status: Status,
    /// Iterations of the solver's main loop.
    pub iterations: usize,
    /// Calls of [`Nlp::eval`].
    pub evaluations: usize,
    /// Calls of [`Nlp::eval_with_gradient`].
    pub gradient_evaluations: usize,
}

impl SolveReport {
    /// Whether the run converged.
    pub fn converged(&self) -> bool {
        self.status == Status::Converged
    }
}

/// Why a [`Control`] ends a run early.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Cancelled (Ctrl-C, SIGTERM): the run should end now.
    Interrupted,
    /// A budget (evaluations per start, or wall time) ran out.
    BudgetExhausted,
}

impl From<Stop> for Status {
    fn from(s: Stop) -> Status {
        match s {
            Stop::Interrupted => Status::Interrupted,
            Stop::BudgetExhausted => Status::BudgetExhausted,
        }
    }
}

/// Where a solver is after one iteration of its main loop, as shown to its
/// [`Control`].
#[derive(Debug, Clone, Copy)]
pub struct Iterate<'a> {
    /// Iterations completed so far (0 before the first).
    pub iteration: usize,
    /// The current iterate.
    pub z: &'a [f64],
    /// `f(z)`.
    pub f: f64,
    /// `max |c_i(z)|`.
    pub max_residual: f64,
    /// Calls of [`Nlp::eval`] so far in this run.
    pub evaluations: usize,
    /// Calls of [`Nlp::eval_with_gradient`] so far in this run.
    pub gradient_evaluations: usize,
}

/// The executor's hand on a running solver: a solver calls
/// [`Control::iteration`] once per iteration of its main loop and returns at
/// once (with its best point so far and the [`Stop`]'s [`Status`]) when told
/// to break. Observers (a progress bar, an iteration log) see every call.
///
/// [`Unlimited`] never stops anything; [`Executor`](crate::Executor) hands
/// out controls with budgets, cancellation and observers.
pub trait Control: Sync {
    /// Told after each iteration; `Break` ends the run.
    fn iteration(&self, it: &Iterate<'_>) -> ControlFlow<Stop>;

    /// Asked between evaluations by a solver whose iterations are long (a
    /// direct search inside an augmented-Lagrangian loop), with the
    /// evaluations made so far; no observer hears it. Default: go on.
    fn poll(&self, evaluations: usize) -> ControlFlow<Stop> {
        let _ = evaluations;
        ControlFlow::Continue(())
    }
}

/// A [`Control`] with no budget, no cancellation and nobody watching.
#[derive(Debug, Clone, Copy, Default)]
pub struct Unlimited;

impl Control for Unlimited {
    fn iteration(&self, _: &Iterate<'_>) -> ControlFlow<Stop> {
        ControlFlow::Continue(())
    }
}

/// An optimiser: minimises an [`Nlp`] from a start point.
///
/// `seed` drives any randomness, so a run is a pure function of its inputs
/// (as long as its [`Control`] lets it finish).
///
/// Who calls it: a [`Search`](crate::Search) (multi-start, elite, none)
/// calls [`Solver::solve`] once per start with the control the
/// [`Executor`](crate::Executor) gives that start; tests and simple uses
/// call [`Solver::minimise`]. A solver sees only the [`Nlp`], never the
/// plant, and must call the control once per main-loop iteration.
///
/// An implementation derives `Clone` (which gives the `DynClone`
/// supertrait), so a `Box<dyn Solver>` clones without serialising.
#[typetag::serde(tag = "type")]
pub trait Solver: Debug + Send + Sync + dyn_clone::DynClone {
    /// Minimises `nlp` starting from `z0` (clipped to the bounds), asking
    /// `control` after every iteration whether to go on.
    fn solve(&self, nlp: &dyn Nlp, z0: &[f64], seed: u64, control: &dyn Control) -> SolveReport;

    /// [`Solver::solve`] without budget, cancellation or observers.
    fn minimise(&self, nlp: &dyn Nlp, z0: &[f64], seed: u64) -> SolveReport {
        self.solve(nlp, z0, seed, &Unlimited)
    }
    /// Checks every setting; the error names the field and gives its value.
    fn validate(&self) -> Result<(), ValidationError>;

    /// [`Solver::solve`] as a run that can stop between two iterations and
    /// go on later, for a search that races its starts; `None` (the
    /// default) if this solver cannot pause, and the search then calls
    /// [`Solver::solve`].
    ///
    /// A run advanced to its end reports what [`Solver::solve`] would, bit
    /// for bit, however its advances were split.
    fn begin<'a>(
        &'a self,
        nlp: &'a dyn Nlp,
        z0: &[f64],
        seed: u64,
        control: &'a dyn Control,
    ) -> Option<Box<dyn Paused + 'a>> {
        let _ = (nlp, z0, seed, control);
        None
    }
}

/// A solver run between two iterations (from [`Solver::begin`]).
pub trait Paused: Send {
    /// Runs on until `iterations` main-loop iterations are done in all or
    /// the run ends; false once it has ended.
    fn advance(&mut self, iterations: usize) -> bool;

    /// `f` of the current iterate (of the last one, once the run has
    /// ended), which a race ranks the runs by.
    fn current(&self) -> f64;

    /// The run's report; a run that has not ended ends here with
    /// [`Status::Pruned`] and the best point it reached.
    fn report(self: Box<Self>) -> SolveReport;
}

// `Box<dyn Solver>: Clone`, through each type's own `Clone`.
dyn_clone::clone_trait_object!(Solver);
