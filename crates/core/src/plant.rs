//! Plants: models that turn a command signal into motion.

use std::fmt::Debug;

use serde::{Deserialize, Serialize};

use crate::{Actuator, Joint, Joints, Parameter, Signal, Task, ValidationError};

/// Positions and speeds of every joint of a plant (rad and rad/s for a
/// revolute joint).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct State {
    /// Position of each joint.
    pub position: Joints,
    /// Speed of each joint.
    pub speed: Joints,
}

impl State {
    /// A one-joint state.
    #[inline]
    pub fn one(position: f64, speed: f64) -> Self {
        State {
            position: Joints::one(position),
            speed: Joints::one(speed),
        }
    }

    /// Every joint at `position`, at rest.
    pub fn at_rest(position: &[f64]) -> Self {
        State {
            position: Joints::from_slice(position),
            speed: Joints::zeros(position.len()),
        }
    }
}

/// What one simulation of a stroke and its run-out produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// State at the end of the stroke, `t = t_f`.
    pub end_of_stroke: State,
    /// State at `t_f` continued on the branch the last piece started on,
    /// ignoring events inside that piece. It equals `end_of_stroke` whenever
    /// the last piece has no event before `t_f`, and is smooth where
    /// `end_of_stroke.speed` has a kink (a stop just before `t_f`), so
    /// constraints use it.
    pub constraint_state: State,
    /// Where each joint comes to rest after the run-out (under the holding
    /// command, [`Signal::hold`]).
    pub rest_position: Joints,
    /// Time at which the plant comes to rest, s (≥ `t_f`).
    pub rest_time: f64,
}

/// A one-joint [`Outcome`] as plain numbers, returned by
/// [`Plant::simulate_one_joint`]: nothing to allocate, move or drop.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OneJointOutcome {
    /// Position and speed at the end of the stroke.
    pub end_of_stroke: (f64, f64),
    /// Position and speed at `t_f` on the constraint branch (see
    /// [`Outcome::constraint_state`]).
    pub constraint_state: (f64, f64),
    /// Where the joint comes to rest after the run-out.
    pub rest_position: f64,
    /// When it comes to rest, s.
    pub rest_time: f64,
}

impl From<OneJointOutcome> for Outcome {
    fn from(o: OneJointOutcome) -> Self {
        Outcome {
            end_of_stroke: State::one(o.end_of_stroke.0, o.end_of_stroke.1),
            constraint_state: State::one(o.constraint_state.0, o.constraint_state.1),
            rest_position: Joints::one(o.rest_position),
            rest_time: o.rest_time,
        }
    }
}

impl OneJointOutcome {
    /// Joint 0 of `outcome`.
    pub fn of(outcome: &Outcome) -> Self {
        OneJointOutcome {
            end_of_stroke: (
                outcome.end_of_stroke.position[0],
                outcome.end_of_stroke.speed[0],
            ),
            constraint_state: (
                outcome.constraint_state.position[0],
                outcome.constraint_state.speed[0],
            ),
            rest_position: outcome.rest_position[0],
            rest_time: outcome.rest_time,
        }
    }
}

/// Derivatives of an [`Outcome`] with respect to the signal's coefficients
/// (in the order of [`Signal::coefficients`]).
///
/// Each field is a joints × coefficients matrix stored joint after joint:
/// entry `j · coefficients.len() + c` is the derivative of joint `j`'s
/// quantity by coefficient `c`. For one joint it is simply the gradient.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OutcomeGradient {
    /// ∂ rest_position / ∂ coefficients.
    pub rest_position: Vec<f64>,
    /// ∂ constraint_state.position / ∂ coefficients.
    pub constraint_position: Vec<f64>,
    /// ∂ constraint_state.speed / ∂ coefficients.
    pub constraint_speed: Vec<f64>,
}

/// The speed at which the friction law `μc + μt·|T| + μv·|ω|` turns
/// negative at the motor torque `torque`: `(μc + μt·|T|)/|μv|` for a
/// negative `μv`, `+∞` otherwise. What plants with the paper's friction
/// law return from [`Plant::trusted_speed`].
pub fn friction_turn_speed(coulomb: f64, viscous: f64, torque_dependent: f64, torque: f64) -> f64 {
    if viscous < 0.0 {
        (coulomb + torque_dependent * torque.abs()) / -viscous
    } else {
        f64::INFINITY
    }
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
    /// Occurs when a plant's exact derivatives do not fit the signal (a
    /// plugin bug): the wrong length, or given for some variants only.
    #[error("the plant `{plant}` gave unusable derivatives: {message}")]
    BadGradient {
        /// The plant's `type` name.
        plant: String,
        /// What was wrong, with the lengths given and expected.
        message: String,
    },
}

/// A plant's parameter values that its `validate` refused, met again in a
/// simulation: `invalid parameter: inertia = -1 must be > 0`.
impl From<ValidationError> for SimError {
    fn from(e: ValidationError) -> Self {
        if e.field.is_empty() {
            SimError::InvalidParameter(e.message)
        } else {
            SimError::InvalidParameter(format!("{} = {}", e.field, e.message))
        }
    }
}

/// A model with named parameters that simulates a command signal.
///
/// `values` always holds one value per entry of [`Plant::parameters`], in
/// that order; a variant is the same plant with other values. Every joint
/// is actuated: the signal has one channel per joint, in the order of
/// [`Plant::joints`].
///
/// An implementation derives `Clone` (which gives the `DynClone`
/// supertrait), so a `Box<dyn Plant>` clones without serialising.
///
/// # Who calls it
///
/// - When a recipe loads, `equifinal-recipe` calls [`Plant::validate`]
///   once, then [`Plant::joints`], [`Plant::parameters`] and
///   [`Plant::holding_command`] (nominal values) to check the task, the
///   study and the actuator's limit against the plant.
/// - [`Problem::new`](crate::Problem::new), once per case, calls
///   [`Plant::validate`], [`Plant::joints`], [`Plant::parameters`], then
///   [`Plant::holding_command`] once for the nominal model; that command
///   becomes the signal's [`Signal::hold`] for every variant.
/// - At its first evaluation a one-joint [`Problem`](crate::Problem) calls
///   [`Plant::prepare_one_joint`] once with every model's values; a
///   prepared simulation it returns is asked first at every evaluation
///   after, and the methods below only where it answers `None`.
/// - Every [`Problem::evaluate`](crate::Problem::evaluate) simulates the
///   nominal model first, then each of
///   [`Problem::variants`](crate::Problem::variants) in order, stopping at
///   the first error: with one [`Plant::simulate_one_joint_each`] call
///   for all the models of a one-joint plant (by default one
///   [`Plant::simulate_one_joint`] call each, in that order) and
///   [`Plant::simulate`] otherwise.
///   [`Problem::evaluate_with_gradient`](crate::Problem::evaluate_with_gradient)
///   does the same with [`Plant::simulate_one_joint_with_gradient`] or
///   [`Plant::simulate_with_gradient`]; if the nominal model gives
///   `Ok(None)` it falls back to central finite differences, `2·dim + 1`
///   calls of `evaluate`.
/// - Plotting (`equifinal-plot`) calls [`Plant::simulate`] and
///   [`Plant::sample`] on the best command to draw trajectories.
///
/// The plant reads the command through the actuator it is given: it asks
/// [`Actuator::torque_law`] (and [`Actuator::runout_torque_law`]) for its
/// motor constants and integrates `T = gain · u − damping · ω`.
///
/// # Example
///
/// A plant needs only `joints`, `parameters`, `simulate`, `sample` and
/// `validate`; this one comes to rest at `gain · T` times the mean command,
/// `T` being the actuator's torque per unit command.
///
/// ```
/// use equifinal_core::*;
/// #[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
/// struct Gain;
///
/// #[typetag::serde(name = "doc_plant_gain")]
/// impl Plant for Gain {
///     fn joints(&self) -> Vec<Joint> {
///         vec![Joint::new("x", "m")]
///     }
///     fn parameters(&self) -> Vec<Parameter> {
///         vec![Parameter::new("gain", "k", 1.0, "m/N", true)]
///     }
///     fn simulate(&self, values: &[f64], actuator: &dyn Actuator, signal: &Signal, task: &Task)
///         -> Result<Outcome, SimError> {
///         let motor = MotorConstants { torque_constant: 1.0, gear_ratio: 1.0 };
///         let law = actuator.torque_law(&motor);
///         let c = &signal.coefficients;
///         let x = task.start[0] + values[0] * law.torque(c.iter().sum::<f64>() / c.len() as f64, 0.0);
///         let at_rest = State::one(x, 0.0);
///         Ok(Outcome { end_of_stroke: at_rest.clone(), constraint_state: at_rest,
///                      rest_position: Joints::one(x), rest_time: task.stroke_time })
///     }
/// #   fn sample(&self, _: &[f64], _: &dyn Actuator, _: &Signal, _: &Task, _: &[f64])
/// #       -> Result<Vec<State>, SimError> { Err(SimError::Unsupported("no samples".into())) }
/// #   fn validate(&self) -> Result<(), ValidationError> { Ok(()) }
/// }
///
/// let signal = Signal::piecewise_constant(1.0, &[0.5, 1.5]);
/// let o = Gain.simulate(&[1.0], &Current::default(), &signal, &Task::default()).unwrap();
/// assert_eq!(o.rest_position[0], 1.0);
/// assert_eq!(Gain.holding_command(&[1.0], &Current::default(), &Task::default()).unwrap()[0], 0.0);
/// ```
#[typetag::serde(tag = "type")]
pub trait Plant: Debug + Send + Sync + dyn_clone::DynClone {
    /// The plant's joints, in the order of states, tasks and signal channels.
    fn joints(&self) -> Vec<Joint>;

    /// The plant's parameters with their nominal values.
    fn parameters(&self) -> Vec<Parameter>;

    /// The constant command, one per joint, that keeps the model with these
    /// parameter `values` at rest at `task.goal`: zero in a horizontal
    /// plane, the gravity compensation for a pendulum. The problem computes
    /// it once for the nominal model and holds it through every variant's
    /// run-out (a feedforward command does not know the variant).
    ///
    /// The default is zero on every joint.
    fn holding_command(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        task: &Task,
    ) -> Result<Joints, SimError> {
        let _ = (values, actuator);
        Ok(Joints::zeros(task.goal.len()))
    }

    /// A cheap physical upper bound, per joint, on how far a stroke of
    /// `task.stroke_time` can move the model with these parameter `values`
    /// from rest within the actuator's limit (`None`: no bound known, the
    /// default). A recipe whose goal lies beyond it is refused when it
    /// loads, naming the bound, instead of running every case to
    /// "infeasible".
    fn travel_bound(&self, values: &[f64], actuator: &dyn Actuator, task: &Task) -> Option<Joints> {
        let _ = (values, actuator, task);
        None
    }

    /// The speed of each joint up to which the model with these parameter
    /// `values` is trusted at this instant, under `command` (one per joint)
    /// through `actuator` (its run-out law where `runout`) with the joints
    /// at `speed` (`None`: no bound, the default). For the paper's friction
    /// law with its negative viscous term (μv < 0, fitted to the speeds the
    /// arm was identified at) it is where the friction `μc + μt·|T| +
    /// μv·|ω|` at the motor torque `T` the command gives turns negative
    /// ([`friction_turn_speed`]): faster, the model's friction pushes the
    /// joint along its motion, which no real joint does, and the model runs
    /// away. Every `min_max` case reports how fast its models move against
    /// it ([`crate::speed_report`]).
    fn trusted_speed(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        runout: bool,
        command: &[f64],
        speed: &[f64],
    ) -> Option<Joints> {
        let _ = (values, actuator, runout, command, speed);
        None
    }

    /// Simulates the stroke from rest at `task.start` and the run-out after
    /// it, under [`Signal::hold`], until every joint rests.
    fn simulate(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Outcome, SimError>;

    /// [`Plant::simulate`] of a one-joint plant, as plain numbers: the
    /// problem's fast path for one joint, where building, moving and dropping
    /// per-joint vectors for every variant would cost a few per cent of a
    /// closed-form simulation. The default converts [`Plant::simulate`]'s
    /// outcome; a plant with a cheap simulation may compute it directly. It
    /// must give exactly the numbers of [`Plant::simulate`].
    fn simulate_one_joint(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<OneJointOutcome, SimError> {
        self.simulate(values, actuator, signal, task)
            .map(|o| OneJointOutcome::of(&o))
    }

    /// [`Plant::simulate_one_joint`] of several parameter sets under one
    /// command: the problem's nominal model and its variants. `values`
    /// holds `out.len()` sets one after another, `values.len() / out.len()`
    /// values each, and set `i`'s outcome goes to `out[i]`.
    ///
    /// The default simulates the sets one after another
    /// ([`simulate_each_in_turn`]). A plant may step them side by side
    /// instead: their motions are independent, so the processor can overlap
    /// them where one motion alone waits on each result before the next. It
    /// must give exactly the numbers of the one-by-one calls.
    ///
    /// # Errors
    /// What the one-by-one calls would give: the index of the first set
    /// whose simulation fails, with its error (`out` then holds the
    /// outcomes of the sets before it).
    fn simulate_one_joint_each(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        out: &mut [OneJointOutcome],
    ) -> Result<(), (usize, SimError)> {
        simulate_each_in_turn(self, values, actuator, signal, task, out)
    }

    /// [`Plant::simulate_with_gradient`] of a one-joint plant, the outcome as
    /// plain numbers: the fast path of [`Plant::simulate_one_joint`] with
    /// derivatives. The default converts [`Plant::simulate_with_gradient`].
    fn simulate_one_joint_with_gradient(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(OneJointOutcome, OutcomeGradient)>, SimError> {
        self.simulate_with_gradient(values, actuator, signal, task)
            .map(|found| found.map(|(o, g)| (OneJointOutcome::of(&o), g)))
    }

    /// [`Plant::simulate_one_joint_with_gradient`] with the derivatives
    /// written into `gradient`, whose vectors the caller keeps from call to
    /// call: a plant that fills them in place (resizing them) allocates
    /// nothing per evaluation. `Ok(None)`, as there, means no derivatives.
    /// The default moves the allocating method's vectors in.
    fn simulate_one_joint_with_gradient_into(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        gradient: &mut OutcomeGradient,
    ) -> Result<Option<OneJointOutcome>, SimError> {
        Ok(self
            .simulate_one_joint_with_gradient(values, actuator, signal, task)?
            .map(|(o, g)| {
                *gradient = g;
                o
            }))
    }

    /// The simulation of a one-joint problem's fixed parameter sets,
    /// prepared once: `values` holds `sets` sets one after another, as in
    /// [`Plant::simulate_one_joint_each`], and `signal` is the problem's
    /// first command. [`Problem`](crate::Problem) prepares it at its first
    /// evaluation and then asks it before the methods above, so that what
    /// depends on the parameters only (a model's coefficients, the
    /// constants of its closed forms) is not rebuilt at every evaluation.
    /// `None`, the default, means nothing to prepare: every call goes to
    /// the methods above.
    fn prepare_one_joint(
        &self,
        values: &[f64],
        sets: usize,
        actuator: &dyn Actuator,
        signal: &Signal,
    ) -> Option<Box<dyn PreparedOneJoint>> {
        let _ = (values, sets, actuator, signal);
        None
    }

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

    /// Exact derivatives of the rest position by parameter values:
    /// `∂ rest_position_j / ∂ values[parameters[i]]`, a joints × parameters
    /// matrix stored joint after joint (entry `j · parameters.len() + i`),
    /// through every event of the stroke and run-out (event times
    /// included). `Ok(None)` means the plant has none for this signal; the
    /// default. Where the rest position is not differentiable (an event tie)
    /// it is the derivative along the branch the simulation took.
    ///
    /// # Errors
    /// As [`Plant::simulate`], and for an index out of range.
    fn rest_sensitivity(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        parameters: &[usize],
    ) -> Result<Option<Vec<f64>>, SimError> {
        let _ = (values, actuator, signal, task, parameters);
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

    /// Like [`Plant::simulate`], plus the exact derivative of the rest
    /// position by the start position: how far the stroke's rest moves when
    /// the plant starts at rest a little elsewhere (`task.start`), the
    /// command unchanged. It is the derivative of one stroke of a repeated
    /// motion's return map. A joints × joints matrix stored row after row:
    /// entry `j · n + k` is `∂ rest_position_j / ∂ start_k`.
    ///
    /// `Ok(None)` (the default) means the plant has none; callers (the
    /// `cycles` study) then take central differences of
    /// [`Plant::simulate`].
    fn rest_position_by_start(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(Outcome, Vec<f64>)>, SimError> {
        let _ = (values, actuator, signal, task);
        Ok(None)
    }

    /// Checks the plant's settings; the error names the field and gives its value.
    fn validate(&self) -> Result<(), ValidationError>;
}

// `Box<dyn Plant>: Clone`, through each type's own `Clone`.
dyn_clone::clone_trait_object!(Plant);

/// A one-joint plant's simulation of fixed parameter sets, built once by
/// [`Plant::prepare_one_joint`].
///
/// Each method answers `None` for a command it was not prepared for (other
/// breaks, another order, an invalid signal) and wherever the simulation
/// fails; the caller then asks the plant's own method, which gives the
/// error. Any answer it does give must be, bit for bit, what the plant's
/// method gives for the same set's values.
pub trait PreparedOneJoint: Send + Sync + std::fmt::Debug {
    /// [`Plant::simulate_one_joint_each`] of every prepared set, into
    /// `out` (one outcome per set); `None` to ask the plant.
    fn simulate_each(
        &self,
        signal: &Signal,
        task: &Task,
        out: &mut [OneJointOutcome],
    ) -> Option<()>;

    /// [`Plant::simulate_one_joint_with_gradient_into`] of set `set`, with
    /// its derivatives written into `gradient`; `None` to ask the plant.
    fn simulate_with_gradient_into(
        &self,
        set: usize,
        signal: &Signal,
        task: &Task,
        gradient: &mut OutcomeGradient,
    ) -> Option<OneJointOutcome>;
}

/// [`Plant::simulate_one_joint_each`] by one [`Plant::simulate_one_joint`]
/// call per set, in order: the trait's default, for plants that override
/// it and fall back to it.
///
/// # Errors
/// The index of the first set whose simulation fails, and its error.
pub fn simulate_each_in_turn<P: Plant + ?Sized>(
    plant: &P,
    values: &[f64],
    actuator: &dyn Actuator,
    signal: &Signal,
    task: &Task,
    out: &mut [OneJointOutcome],
) -> Result<(), (usize, SimError)> {
    if out.is_empty() {
        return Ok(());
    }
    let per_set = values.len() / out.len();
    debug_assert_eq!(per_set * out.len(), values.len());
    for (i, o) in out.iter_mut().enumerate() {
        let v = &values[i * per_set..(i + 1) * per_set];
        *o = plant
            .simulate_one_joint(v, actuator, signal, task)
            .map_err(|e| (i, e))?;
    }
    Ok(())
}
