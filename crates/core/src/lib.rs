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
//!
//! # Map: the data path of a run
//!
//! ```text
//! recipe ─▶ study ─▶ Problem per case ─▶ Executor ─▶ Search ─▶ Solver ─▶ results ─▶ figures
//!                                                                │ Nlp::eval(_with_gradient), per point
//!                                                                ▼
//! Problem::evaluate: z ─▶ Parameterisation ─▶ Signal ─▶ Plant (via the Actuator's TorqueLaw),
//!                    nominal model, then each Variant ─▶ Ensemble ─▶ Objective ─▶ f(z)
//!                    nominal state at t_f ─▶ Residuals ─▶ c(z)
//! ```
//!
//! 1. **Load.** `equifinal-recipe` parses the TOML recipe and calls
//!    `validate` of every component ([`Task::validate`],
//!    [`Plant::validate`], [`Actuator::validate`],
//!    [`Parameterisation::validate`], [`Objective::validate`],
//!    [`Solver::validate`], [`Search::validate`], then the study's) before
//!    any work, once per loaded recipe (a sweep loads one per point); it
//!    also asks the plant for its
//!    [`Plant::holding_command`] to check it against the actuator's limit.
//! 2. **Study.** The recipe's `[study]` (`min_max` by default, or a
//!    plugin's kind such as the rig's `grid`) decides the cases: for
//!    `min_max`, one per parameter group and [`Direction`].
//! 3. **Problem.** For each case of a `min_max` study the recipe builds a
//!    [`Problem`] with [`Problem::new`] (other kinds build their own), which
//!    validates the components again, asks
//!    [`Objective::variants`] once for the [`Variant`]s and
//!    [`Plant::holding_command`] once for the nominal model.
//! 4. **Execute.** An [`Executor`] (budget, cancellation, [`Observer`]s)
//!    opens a [`CaseRun`] for the case.
//! 5. **Search.** The recipe's [`Search`] runs the recipe's [`Solver`]
//!    ([`Solver::solve`]) on [`Problem::nlp`] (an [`Nlp`]) from each start,
//!    with the [`Control`] the case run gives that start.
//! 6. **Evaluate.** The solver calls [`Nlp::eval`] or
//!    [`Nlp::eval_with_gradient`], which call [`Problem::evaluate`] or
//!    [`Problem::evaluate_with_gradient`]: the [`Parameterisation`] turns `z`
//!    into a [`Signal`]; the [`Plant`] simulates it for the nominal model
//!    and then each variant ([`Plant::simulate`], or
//!    [`Plant::simulate_one_joint_each`] for one joint, all models in one
//!    call, or the `_with_gradient` forms), turning command into torque through the
//!    [`Actuator`]'s [`TorqueLaw`]; the [`Objective`] scores the
//!    [`Ensemble`] of final-position errors (its derivatives go into an
//!    [`EnsembleGradient`]); the nominal model's state at `t_f`
//!    ([`Outcome::constraint_state`]) gives the [`Residuals`].
//! 7. **Results.** The recipe evaluates the best point once more and
//!    records it (`equifinal-recipe`'s `Results`); `equifinal-plot` draws
//!    the figures, re-simulating with [`Plant::simulate`] and
//!    [`Plant::sample`].
//!
//! Plugins plug in at steps 2 to 6: a plugin crate implements one of these
//! traits (or the recipe crate's `Study`) for its type, marks the impl with
//! `#[typetag::serde(name = "...")]` so a recipe can name it as
//! `type = "..."`, and declares the same name with
//! [`register!`]`(kind "name")` (see [`registry`]).
#![warn(missing_docs)]

pub mod actuator;
pub mod actuators;
pub mod autodiff;
pub mod distribution;
pub mod execute;
pub mod fs;
pub mod joints;
pub mod objective;
pub mod parameter;
pub mod parameterisation;
pub mod plant;
pub mod problem;
pub mod range;
pub mod registry;
pub mod search;
pub mod signal;
pub mod solver;
pub mod speed;
pub mod task;
pub mod validation;

pub use actuator::{Actuator, MotorConstants, TorqueLaw};
pub use actuators::{AfterStroke, Current, Voltage};
pub use execute::{Budget, CaseRun, Executor, Observer, StartControl};
pub use joints::{Joint, Joints};
pub use objective::{
    Effort, EffortPenalty, Ensemble, EnsembleGradient, Expected, Objective, PAPER_VARIATIONS,
    RangeRms, Rms, WorstCase,
};
pub use parameter::{Parameter, Variant};
pub use parameterisation::{Parameterisation, PiecewiseConstant, Spline};
pub use plant::{
    OneJointOutcome, Outcome, OutcomeGradient, Plant, PreparedOneJoint, SimError, State,
    friction_turn_speed, simulate_each_in_turn,
};
pub use problem::{
    Direction, EvalError, Evaluation, Gradients, Problem, ProblemError, ProblemNlp, Residuals,
};
pub use range::{RangeReport, range_reports};
pub use search::{Search, SearchReport, StartRecord};
pub use signal::Signal;
pub use solver::{
    Control, Iterate, Nlp, NlpError, Paused, SolveReport, Solver, Status, Stop, Unlimited,
};
pub use speed::{SpeedReport, speed_report};
pub use task::{Runout, Task};
pub use validation::ValidationError;
