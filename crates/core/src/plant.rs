//! Plants: models that turn a command signal into motion.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

use crate::{Actuator, Parameter, Signal, Task};

/// Position (rad) and speed (rad/s) of a one-DOF plant.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct State {
    /// Position in rad.
    pub position: f64,
    /// Speed in rad/s.
    pub speed: f64,
}

/// What one simulation of a stroke and its run-out produced.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// State at the end of the stroke, `t = t_f`.
    pub end_of_stroke: State,
    /// State at `t_f` continued on the branch the last piece started on,
    /// ignoring events inside that piece. It equals `end_of_stroke` whenever
    /// the last piece has no event before `t_f`, and is smooth where
    /// `end_of_stroke.speed` has a kink (a stop just before `t_f`), so
    /// constraints use it.
    pub constraint_state: State,
    /// Position where the plant comes to rest after the run-out, rad.
    pub rest_position: f64,
    /// Time at which the plant comes to rest, s (≥ `t_f`).
    pub rest_time: f64,
}

/// Derivatives of an [`Outcome`] with respect to the signal's coefficients
/// (in the order of [`Signal::coefficients`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OutcomeGradient {
    /// ∂ rest_position / ∂ coefficients.
    pub rest_position: Vec<f64>,
    /// ∂ constraint_state.position / ∂ coefficients.
    pub constraint_position: Vec<f64>,
    /// ∂ constraint_state.speed / ∂ coefficients.
    pub constraint_speed: Vec<f64>,
}

/// Why a simulation did not produce an outcome.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// Occurs when total friction turns negative at high speed, so the
    /// run-out never ends.
    #[error(
        "runaway: at t = {time:.6} s the speed {speed:.6} rad/s is above the speed where friction vanishes; the run-out never ends"
    )]
    Runaway {
        /// Time the runaway was detected, s.
        time: f64,
        /// Speed at that time, rad/s.
        speed: f64,
    },
    /// Occurs when the plant has not come to rest within the task's run-out limit.
    #[error("the plant did not come to rest within runout.max_duration = {max_duration} s")]
    NoRest {
        /// The limit that was reached, s.
        max_duration: f64,
    },
    /// Occurs when more events than the limit happen in one piece (a chattering model).
    #[error("more than {limit} events in one piece at t = {time:.6} s")]
    TooManyEvents {
        /// Event limit per piece.
        limit: usize,
        /// Time of the last event, s.
        time: f64,
    },
    /// Occurs when the plant cannot simulate this kind of signal.
    #[error("unsupported signal: {0}")]
    Unsupported(String),
    /// Occurs when parameter values are not physical (negative inertia, say).
    #[error("invalid parameter: {0}")]
    InvalidParameter(String),
}

/// A model with named parameters that simulates a command signal.
///
/// `values` always holds one value per entry of [`Plant::parameters`], in
/// that order; a variant is the same plant with other values.
#[typetag::serde(tag = "type")]
pub trait Plant: Debug + Send + Sync {
    /// The plant's parameters with their nominal values.
    fn parameters(&self) -> Vec<Parameter>;

    /// Simulates the stroke from rest at `task.start` and the run-out after it.
    fn simulate(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Outcome, SimError>;

    /// Like [`Plant::simulate`], plus exact derivatives with respect to the
    /// signal coefficients. `Ok(None)` means the plant has no derivatives and
    /// callers fall back to finite differences.
    fn simulate_with_gradient(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(Outcome, OutcomeGradient)>, SimError> {
        let _ = (values, actuator, signal, task);
        Ok(None)
    }

    /// The state at each of `times` (s, increasing; times after `t_f` fall in
    /// the run-out and times after rest give the rest state).
    fn sample(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        times: &[f64],
    ) -> Result<Vec<State>, SimError>;

    /// Checks the plant's settings; the message names the field and its value.
    fn validate(&self) -> Result<(), String>;
}
