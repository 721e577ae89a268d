//! What solvers see: a nonlinear program, and the trait they implement.
//!
//! Solvers never meet plants or actuators; a [`Problem`](crate::Problem)
//! becomes an [`Nlp`] through [`Problem::nlp`](crate::Problem::nlp).

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

use crate::ValidationError;

/// Why a point could not be evaluated (a runaway simulation, say).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct NlpError(pub String);

/// A smooth-enough nonlinear program:
/// minimise `f(z)` subject to `lb ≤ z ≤ ub` and `c(z) = 0`.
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

/// An optimiser: minimises an [`Nlp`] from a start point.
///
/// `seed` drives any randomness, so a run is a pure function of its inputs.
///
/// An implementation derives `Clone` (which gives the `DynClone`
/// supertrait), so a `Box<dyn Solver>` clones without serialising.
#[typetag::serde(tag = "type")]
pub trait Solver: Debug + Send + Sync + dyn_clone::DynClone {
    /// Minimises `nlp` starting from `z0` (clipped to the bounds).
    fn minimise(&self, nlp: &dyn Nlp, z0: &[f64], seed: u64) -> SolveReport;
    /// Checks every setting; the error names the field and gives its value.
    fn validate(&self) -> Result<(), ValidationError>;
}

// `Box<dyn Solver>: Clone`, through each type's own `Clone`.
dyn_clone::clone_trait_object!(Solver);
