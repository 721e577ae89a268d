//! Core concepts of equifinal: the traits a plugin implements and the
//! [`Problem`] that assembles them into a function of a decision vector.
//!
//! The pieces, in the order data flows through them:
//!
//! 1. a [`Parameterisation`] turns a decision vector `z` into a command
//!    [`Signal`] over the stroke;
//! 2. an [`Actuator`] says how a command becomes joint torque
//!    ([`TorqueLaw`]) and bounds the command;
//! 3. a [`Plant`] simulates the signal for one set of parameter values and
//!    returns an [`Outcome`] (state at the end of the stroke and at rest);
//! 4. an [`Objective`] picks the parameter [`Variant`]s to simulate and turns
//!    their final-position errors on every joint (and, if it cares, the
//!    command) into one number;
//! 5. the [`Problem`] runs all of it and hands solvers the objective, the
//!    nominal constraint residuals and the bounds.
//!
//! All trait objects are serialisable with `typetag` under a `type = "..."`
//! tag, so experiment recipes can name them.
#![warn(missing_docs)]

pub mod actuator;
pub mod actuators;
pub mod autodiff;
pub mod execute;
pub mod fs;
pub mod joints;
pub mod objective;
pub mod parameter;
pub mod parameterisation;
pub mod plant;
pub mod problem;
pub mod search;
pub mod registry;
pub mod signal;
pub mod solver;
pub mod task;
pub mod validation;

pub use actuator::{Actuator, MotorConstants, TorqueLaw};
pub use actuators::{AfterStroke, Current, Voltage};
pub use execute::{Budget, CaseRun, Executor, Observer, StartControl};
pub use joints::{Joint, Joints};
pub use objective::{
    EffortPenalty, Ensemble, EnsembleGradient, Objective, PAPER_VARIATIONS, Rms, WorstCase,
};
pub use parameter::{Parameter, Variant};
pub use parameterisation::{Parameterisation, PiecewiseConstant, Spline};
pub use plant::{OneJointOutcome, Outcome, OutcomeGradient, Plant, SimError, State};
pub use problem::{
    Direction, EvalError, Evaluation, Gradients, Problem, ProblemError, ProblemNlp, Residuals,
};
pub use search::{Search, SearchReport, StartRecord};
pub use signal::Signal;
pub use solver::{Control, Iterate, Nlp, NlpError, SolveReport, Solver, Status, Stop, Unlimited};
pub use task::{Runout, Task};
pub use validation::ValidationError;
