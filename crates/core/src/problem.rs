//! The problem: where task, plant, actuator, parameterisation and objective
//! meet, seen by solvers as `f(z)`, `c(z)` and bounds.

use std::cell::RefCell;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::objective::{Ensemble, EnsembleGradient};
use crate::{
    Actuator, Joint, Joints, Nlp, NlpError, Objective, OneJointOutcome, Outcome, OutcomeGradient,
    Parameter, Parameterisation, Plant, PreparedOneJoint, Signal, SimError, Task, ValidationError,
    Variant,
};

/// Why a [`Problem`] could not be assembled.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ProblemError {
    /// Occurs when a studied parameter is not one of the plant's.
    #[error("unknown parameter `{name}`; the plant has: {known}")]
    UnknownParameter {
        /// The name asked for.
        name: String,
        /// The plant's parameter names, comma separated.
        known: String,
    },
    /// Occurs when a studied parameter is marked as not variable.
    #[error("parameter `{0}` may not be varied")]
    FixedParameter(String),
    /// Occurs when a component's settings are invalid.
    #[error("{component}: {message}")]
    Invalid {
        /// Which component (`task`, `plant`, ...).
        component: &'static str,
        /// What is wrong, naming the field.
        message: String,
    },
}

/// Why one evaluation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("variant {variant}: {source}")]
pub struct EvalError {
    /// Index of the failing variant; `0` is the nominal model, `i ≥ 1` is
    /// `Problem::variants()[i − 1]`.
    pub variant: usize,
    /// What the simulation reported.
    pub source: SimError,
}

/// Everything one evaluation of a decision vector produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// The objective as reported (e.g. eq. 5's E).
    pub value: f64,
    /// The smooth surrogate the solvers minimise or maximise.
    pub surrogate: f64,
    /// Nominal constraint residuals on the constraint branch (see
    /// [`Outcome::constraint_state`]): `θ_j(t_f) − goal_j` for every joint,
    /// then `ω_j(t_f)` for every joint (2n values).
    pub residuals: Residuals,
    /// Signed final-position errors `θ_rest − goal`, variant after variant
    /// and joint after joint (as [`crate::objective::Ensemble::errors`]).
    pub errors: Vec<f64>,
    /// The nominal model's outcome.
    pub nominal: Outcome,
    /// Each variant's rest positions (n) and rest time, variant after
    /// variant; read with [`Evaluation::rest_position`] and
    /// [`Evaluation::rest_time`].
    rests: Vec<f64>,
}

impl Evaluation {
    /// Number of variants (nominal excluded).
    pub fn variants(&self) -> usize {
        self.rests.len() / (self.nominal.rest_position.len() + 1)
    }

    /// Where each joint of variant `v` (in the order of
    /// [`Problem::variants`]) comes to rest.
    pub fn rest_position(&self, v: usize) -> &[f64] {
        let n = self.nominal.rest_position.len();
        &self.rests[v * (n + 1)..v * (n + 1) + n]
    }

    /// When variant `v` comes to rest, s.
    pub fn rest_time(&self, v: usize) -> f64 {
        let n = self.nominal.rest_position.len();
        self.rests[v * (n + 1) + n]
    }

    /// Residuals of the true nominal end-of-stroke state, laid out as
    /// [`Evaluation::residuals`].
    pub fn stroke_residuals(&self, task: &Task) -> Vec<f64> {
        let s = &self.nominal.end_of_stroke;
        let mut r: Vec<f64> = s
            .position
            .iter()
            .zip(task.goal.iter())
            .map(|(p, g)| p - g)
            .collect();
        r.extend_from_slice(&s.speed);
        r
    }

    /// The largest magnitude of [`Evaluation::stroke_residuals`].
    pub fn max_stroke_residual(&self, task: &Task) -> f64 {
        self.stroke_residuals(task)
            .iter()
            .fold(0.0, |m, r| m.max(r.abs()))
    }
}

/// The 2n nominal constraint residuals: `θ_j(t_f) − goal_j` for every joint,
/// then `ω_j(t_f)` for every joint. Indexing runs over all 2n in that order.
#[derive(Debug, Clone, PartialEq)]
pub struct Residuals {
    /// `θ_j(t_f) − goal_j`, one per joint.
    pub position: Joints,
    /// `ω_j(t_f)`, one per joint.
    pub speed: Joints,
}

impl Residuals {
    /// Number of residuals, 2n.
    pub fn len(&self) -> usize {
        self.position.len() + self.speed.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// All 2n residuals in order.
    pub fn iter(&self) -> impl Iterator<Item = f64> + '_ {
        self.position.iter().chain(self.speed.iter()).copied()
    }

    /// Writes all 2n residuals into `out`.
    ///
    /// # Panics
    /// If `out` has another length.
    pub fn copy_to(&self, out: &mut [f64]) {
        let n = self.position.len();
        out[..n].copy_from_slice(&self.position);
        out[n..].copy_from_slice(&self.speed);
    }
}

impl std::ops::Index<usize> for Residuals {
    type Output = f64;
    fn index(&self, r: usize) -> &f64 {
        let n = self.position.len();
        if r < n {
            &self.position[r]
        } else {
            &self.speed[r - n]
        }
    }
}

/// Derivatives of an [`Evaluation`] with respect to the decision vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Gradients {
    /// ∂ surrogate / ∂z.
    pub surrogate: Vec<f64>,
    /// ∂ residuals / ∂z, one row per residual (2n rows).
    pub residuals: Vec<Vec<f64>>,
    /// Whether these are exact (plant derivatives) or finite differences.
    pub exact: bool,
}

impl Gradients {
    /// Row `r` of the residuals' Jacobian: `∂ residuals[r] / ∂z`.
    pub fn residual_row(&self, r: usize) -> &[f64] {
        &self.residuals[r]
    }
}

/// A robust feedforward problem: make the final position of every variant
/// land on the goal while the nominal model ends at the goal at rest.
///
/// The decision vector holds one parameterisation's variables per joint,
/// joint after joint; joint `j` drives channel `j` of the signal.
///
/// # Who builds it
///
/// `equifinal-recipe` builds one per case of a `min_max` study
/// (`LoadedRecipe::problem`, from copies of the recipe's components and the
/// case's parameter group), then hands [`Problem::nlp`] to the recipe's
/// [`Search`](crate::Search) and evaluates the best point once more with
/// [`Problem::evaluate`] for the results; plotting re-simulates through
/// [`Problem::signal`], [`Problem::values_of`] and the accessors. Other
/// studies (the rig's `grid`) and tests call [`Problem::new`] directly.
///
/// [`Problem::new`] validates every component, checks the task against the
/// plant's joints, resolves the studied names, asks
/// [`Objective::variants`] once and [`Plant::holding_command`] once (for the
/// nominal values) and checks that command against [`Actuator::limit`].
///
/// # What an evaluation does, in order
///
/// [`Problem::evaluate`]`(z)`:
/// 1. the [`Parameterisation`] turns `z` into the [`Signal`] (one channel
///    per joint), which holds the holding command after the stroke;
/// 2. the [`Plant`] simulates the nominal model, then each variant in the
///    order of [`Problem::variants`] (all in one
///    [`Plant::simulate_one_joint_each`] call for one joint,
///    [`Plant::simulate`] otherwise); the first failure is the
///    [`EvalError`];
/// 3. the variants' rest positions minus the goal form the [`Ensemble`]
///    (with, only for an objective whose [`Objective::sensitivities`] is
///    true, the nominal model's [`Plant::rest_sensitivity`] for the studied
///    parameters, each times its nominal value; `Ok(None)` is an error);
///    the [`Objective`] gives [`Objective::surrogate`], then
///    [`Objective::value`];
/// 4. the nominal [`Outcome::constraint_state`] gives the [`Residuals`].
///
/// [`Problem::evaluate_with_gradient`] does the same with the plants'
/// `_with_gradient` methods and pulls the derivatives back to `z`
/// ([`Parameterisation::pull_back`]), or, when the plant has none, takes
/// central finite differences of [`Problem::evaluate`]. With sensitivities,
/// their part of the surrogate's gradient is central finite differences by
/// each signal coefficient of the surrogate, the sensitivities recomputed
/// exactly at each step (plants give no second derivatives).
/// [`Problem::simulations`] counts the simulations either way (a
/// sensitivity call counts one).
///
/// # Example
///
/// ```
/// use equifinal_core::*;
/// # #[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
/// # struct Gain; // comes to rest at `gain` times the mean command
/// # #[typetag::serde(name = "doc_problem_gain")]
/// # impl Plant for Gain {
/// #   fn joints(&self) -> Vec<Joint> { vec![Joint::new("x", "m")] }
/// #   fn parameters(&self) -> Vec<Parameter> { vec![Parameter::new("gain", "k", 1.0, "m/A", true)] }
/// #   fn simulate(&self, v: &[f64], _: &dyn Actuator, s: &Signal, t: &Task) -> Result<Outcome, SimError> {
/// #       let x = v[0] * s.coefficients.iter().sum::<f64>() / s.coefficients.len() as f64;
/// #       Ok(Outcome { end_of_stroke: State::one(x, 0.0), constraint_state: State::one(x, 0.0),
/// #                    rest_position: Joints::one(x), rest_time: t.stroke_time })
/// #   }
/// #   fn sample(&self, _: &[f64], _: &dyn Actuator, _: &Signal, _: &Task, _: &[f64])
/// #       -> Result<Vec<State>, SimError> { Err(SimError::Unsupported("no samples".into())) }
/// #   fn validate(&self) -> Result<(), ValidationError> { Ok(()) }
/// # }
/// let problem = Problem::new(
///     Task::default(), // from 0 to 1 in 1 s
///     Box::new(Gain),
///     Box::new(Current::default()),
///     Box::new(PiecewiseConstant { segments: 4 }),
///     Box::new(Rms::default()), // gain −20 %, −10 %, +10 %, +20 %
///     &["gain"],
/// )
/// .unwrap();
/// assert_eq!((problem.dim(), problem.variants().len()), (4, 4));
/// let e = problem.evaluate(&[1.0; 4]).unwrap();
/// assert_eq!(e.residuals.iter().collect::<Vec<_>>(), [0.0, 0.0]); // nominal lands at rest
/// assert!((e.value - 0.025_f64.sqrt()).abs() < 1e-12); // RMS of ±0.1, ±0.2
/// assert_eq!(problem.simulations(), 5);
///
/// let (_, g) = problem.evaluate_with_gradient(&[1.0; 4]).unwrap();
/// assert!(!g.exact); // the plant gives no derivatives: finite differences
/// let nlp = problem.nlp(Direction::Maximise);
/// let mut c = [0.0; 2];
/// assert!((nlp.eval(&[1.0; 4], &mut c).unwrap() + e.surrogate).abs() < 1e-15);
/// ```
#[derive(Debug)]
pub struct Problem {
    task: Task,
    plant: Box<dyn Plant>,
    actuator: Box<dyn Actuator>,
    parameterisation: Box<dyn Parameterisation>,
    objective: Box<dyn Objective>,
    joints: Vec<Joint>,
    parameters: Vec<Parameter>,
    nominal: Vec<f64>,
    studied: Vec<usize>,
    variants: Vec<Variant>,
    hold: Joints,
    simulations: AtomicU64,
    /// Whether the objective scores parameter sensitivities
    /// ([`Objective::sensitivities`]).
    sensitive: bool,
    /// A one-joint plant's simulation of the nominal model and every
    /// variant, prepared at the first evaluation
    /// ([`Plant::prepare_one_joint`]).
    prepared: OnceLock<Option<Box<dyn PreparedOneJoint>>>,
}

impl Problem {
    /// Assembles a problem in which the parameters named in `studied` are varied.
    ///
    /// # Errors
    /// If a component is invalid, the task does not fit the plant's joints,
    /// a name is unknown or not variable, the objective produces no
    /// variants, or the plant's holding command exceeds the actuator's limit.
    pub fn new(
        task: Task,
        plant: Box<dyn Plant>,
        actuator: Box<dyn Actuator>,
        parameterisation: Box<dyn Parameterisation>,
        objective: Box<dyn Objective>,
        studied: &[&str],
    ) -> Result<Self, ProblemError> {
        let invalid = |component| move |message| ProblemError::Invalid { component, message };
        let refused = |component| {
            move |e: ValidationError| ProblemError::Invalid {
                component,
                message: e.to_string(),
            }
        };
        task.validate().map_err(refused("task"))?;
        plant.validate().map_err(refused("plant"))?;
        actuator.validate().map_err(refused("actuator"))?;
        parameterisation
            .validate()
            .map_err(refused("parameterisation"))?;
        objective.validate().map_err(refused("objective"))?;
        let joints = plant.joints();
        if task.joints() != joints.len() {
            let names: Vec<&str> = joints.iter().map(|j| j.name.as_str()).collect();
            return Err(invalid("task")(format!(
                "goal = {:?} must have one value per joint of the plant ({}: {})",
                task.goal.as_slice(),
                joints.len(),
                names.join(", ")
            )));
        }
        objective
            .validate_joints(joints.len())
            .map_err(refused("objective"))?;
        let parameters = plant.parameters();
        let mut indices = Vec::with_capacity(studied.len());
        for name in studied {
            let i = parameters
                .iter()
                .position(|p| p.name == *name)
                .ok_or_else(|| ProblemError::UnknownParameter {
                    name: name.to_string(),
                    known: parameters
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", "),
                })?;
            if !parameters[i].may_vary {
                return Err(ProblemError::FixedParameter(name.to_string()));
            }
            indices.push(i);
        }
        let variants = objective
            .variants(&indices, &parameters)
            .map_err(invalid("objective"))?;
        if variants.is_empty() {
            return Err(invalid("objective")("produces no variants".into()));
        }
        let nominal: Vec<f64> = parameters.iter().map(|p| p.nominal).collect();
        let hold = plant
            .holding_command(&nominal, actuator.as_ref(), &task)
            .map_err(|e| invalid("plant")(format!("no holding command at the goal: {e}")))?;
        if hold.len() != joints.len() {
            return Err(invalid("plant")(format!(
                "holding_command gave {} values for {} joints",
                hold.len(),
                joints.len()
            )));
        }
        let limit = actuator.limit();
        for (j, h) in hold.iter().enumerate() {
            if !(h.is_finite() && h.abs() <= limit) {
                return Err(invalid("task")(format!(
                    "goal = {:?} needs a holding {} of {h:.6} {} on joint `{}`, beyond the actuator's limit ±{limit} {}",
                    task.goal.as_slice(),
                    actuator.command_name(),
                    actuator.command_unit(),
                    joints[j].name,
                    actuator.command_unit()
                )));
            }
        }
        let sensitive = objective.sensitivities();
        Ok(Problem {
            task,
            plant,
            actuator,
            parameterisation,
            objective,
            joints,
            parameters,
            nominal,
            studied: indices,
            variants,
            hold,
            simulations: AtomicU64::new(0),
            sensitive,
            prepared: OnceLock::new(),
        })
    }

    /// The plant's prepared simulation of the nominal model and every
    /// variant (one-joint plants only), prepared with the first `signal`
    /// asked for.
    fn prepared(&self, signal: &Signal) -> Option<&dyn PreparedOneJoint> {
        self.prepared
            .get_or_init(|| {
                if self.joints.len() != 1 {
                    return None;
                }
                let mut values = Vec::new();
                self.every_set_into(&mut values);
                let sets = 1 + self.variants.len();
                self.plant
                    .prepare_one_joint(&values, sets, self.actuator.as_ref(), signal)
            })
            .as_deref()
    }

    /// The nominal model's values, then each variant's, one set after
    /// another (as [`Plant::simulate_one_joint_each`] takes them).
    fn every_set_into(&self, values: &mut Vec<f64>) {
        let p = self.nominal.len();
        values.clear();
        values.resize(p * (1 + self.variants.len()), 0.0);
        let (nominal, sets) = values.split_at_mut(p);
        nominal.copy_from_slice(&self.nominal);
        for (v, set) in self.variants.iter().zip(sets.chunks_exact_mut(p.max(1))) {
            v.apply(&self.nominal, set);
        }
    }

    /// Length of the decision vector: the parameterisation's per joint.
    pub fn dim(&self) -> usize {
        self.parameterisation.dim() * self.joints.len()
    }

    /// Lower and upper bounds on the decision vector, joint after joint.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let (lo, hi) = self.parameterisation.bounds(self.actuator.limit());
        (lo.repeat(self.joints.len()), hi.repeat(self.joints.len()))
    }

    /// The deterministic first guess: the parameterisation's, per joint, for
    /// that joint's direction of travel.
    pub fn initial_guess(&self) -> Vec<f64> {
        let limit = self.actuator.limit();
        (0..self.joints.len())
            .flat_map(|j| {
                self.parameterisation
                    .initial_guess(limit, self.task.travel(j))
            })
            .collect()
    }

    /// The task.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The plant.
    pub fn plant(&self) -> &dyn Plant {
        self.plant.as_ref()
    }

    /// The plant's joints.
    pub fn joints(&self) -> &[Joint] {
        &self.joints
    }

    /// The actuator.
    pub fn actuator(&self) -> &dyn Actuator {
        self.actuator.as_ref()
    }

    /// The parameterisation.
    pub fn parameterisation(&self) -> &dyn Parameterisation {
        self.parameterisation.as_ref()
    }

    /// The objective.
    pub fn objective(&self) -> &dyn Objective {
        self.objective.as_ref()
    }

    /// The plant's parameters.
    pub fn parameters(&self) -> &[Parameter] {
        &self.parameters
    }

    /// Indices of the studied parameters.
    pub fn studied(&self) -> &[usize] {
        &self.studied
    }

    /// Nominal parameter values.
    pub fn nominal_values(&self) -> &[f64] {
        &self.nominal
    }

    /// The deviating variants the objective scores (nominal excluded).
    pub fn variants(&self) -> &[Variant] {
        &self.variants
    }

    /// The command held after the stroke, per joint: the plant's holding
    /// command for the nominal model at the goal.
    pub fn holding_command(&self) -> &Joints {
        &self.hold
    }

    /// Plant simulations run so far by this problem's evaluations, finite
    /// differences included (each variant of each evaluation counts one).
    pub fn simulations(&self) -> u64 {
        self.simulations.load(Ordering::Relaxed)
    }

    /// Parameter values of variant `i`, where `0` is nominal and `i ≥ 1` is
    /// `variants()[i − 1]`.
    pub fn values_of(&self, i: usize) -> Vec<f64> {
        let mut v = self.nominal.clone();
        if i > 0 {
            self.variants[i - 1].apply(&self.nominal, &mut v);
        }
        v
    }

    /// The command signal for decision vector `z`: one channel per joint,
    /// holding the nominal holding command after the stroke.
    pub fn signal(&self, z: &[f64]) -> Signal {
        let mut s = Signal::empty();
        self.signal_into(z, &mut s);
        s
    }

    fn signal_into(&self, z: &[f64], out: &mut Signal) {
        let t_f = self.task.stroke_time;
        let n = self.joints.len();
        if n == 1 {
            self.parameterisation.signal_into(z, t_f, out);
            out.hold[0] = self.hold[0];
            return;
        }
        let d = self.parameterisation.dim();
        assert_eq!(z.len(), n * d, "decision vector length");
        let channels: Vec<Signal> = z
            .chunks(d)
            .map(|zj| self.parameterisation.signal(zj, t_f))
            .collect();
        *out = Signal::stack(&channels, self.hold.clone());
    }

    /// Pulls a gradient by the signal's coefficients back to one by `z`,
    /// written into `out` (of length [`Problem::dim`]).
    fn pull_back_into(&self, coefficients: &[f64], out: &mut [f64]) {
        let t_f = self.task.stroke_time;
        let n = self.joints.len();
        if n == 1 {
            self.parameterisation.pull_back(coefficients, t_f, out);
            return;
        }
        let (d, c) = (self.parameterisation.dim(), coefficients.len() / n);
        for (o, g) in out.chunks_mut(d).zip(coefficients.chunks(c)) {
            self.parameterisation.pull_back(g, t_f, o);
        }
    }

    /// Simulates the nominal model and every variant for decision vector `z`.
    ///
    /// # Errors
    /// The first simulation that fails (a runaway run-out, say).
    pub fn evaluate(&self, z: &[f64]) -> Result<Evaluation, EvalError> {
        Scratch::with(|scratch| {
            let exact = self.values_into(z, scratch)?;
            Ok(Evaluation {
                value: exact.value,
                surrogate: exact.surrogate,
                residuals: self.residuals(&exact.nominal),
                errors: scratch.errors.clone(),
                nominal: exact.nominal,
                rests: scratch.rests.clone(),
            })
        })
    }

    /// Simulates the nominal model and every variant into `scratch` (the
    /// variants' rests and errors), values only.
    fn values_into(&self, z: &[f64], scratch: &mut Scratch) -> Result<Scored, EvalError> {
        let Scratch {
            signal,
            values,
            weights,
            direct,
            rests,
            errors,
            sens,
            outcomes,
            ..
        } = scratch;
        self.signal_into(z, signal);
        values.clear();
        values.extend_from_slice(&self.nominal);
        let run = |i: usize, values: &[f64]| {
            self.plant
                .simulate(values, self.actuator.as_ref(), signal, &self.task)
                .map_err(|source| {
                    self.simulations.fetch_add(i as u64 + 1, Ordering::Relaxed);
                    EvalError { variant: i, source }
                })
        };
        let n = self.joints.len();
        rests.clear();
        let nominal = if n == 1 {
            // The fast path: plain numbers, no per-joint vectors per variant,
            // and every model in one call, which the plant may step side by
            // side (the values of every set are needed only if the plant
            // has no prepared simulation that answers).
            outcomes.clear();
            outcomes.resize(1 + self.variants.len(), OneJointOutcome::default());
            let prepared = self.prepared(signal);
            if prepared
                .and_then(|p| p.simulate_each(signal, &self.task, outcomes))
                .is_none()
            {
                self.every_set_into(values);
                self.plant
                    .simulate_one_joint_each(
                        values,
                        self.actuator.as_ref(),
                        signal,
                        &self.task,
                        outcomes,
                    )
                    .map_err(|(i, source)| {
                        self.simulations.fetch_add(i as u64 + 1, Ordering::Relaxed);
                        EvalError { variant: i, source }
                    })?;
            }
            for o in &outcomes[1..] {
                rests.extend_from_slice(&[o.rest_position, o.rest_time]);
            }
            Outcome::from(outcomes[0])
        } else {
            let nominal = run(0, values)?;
            for (i, v) in self.variants.iter().enumerate() {
                v.apply(&self.nominal, values);
                let o = run(i + 1, values)?;
                rests.extend_from_slice(&o.rest_position);
                rests.push(o.rest_time);
            }
            nominal
        };
        self.simulations
            .fetch_add(1 + self.variants.len() as u64, Ordering::Relaxed);
        let sens = self.sensitivities_if_scored(signal, sens)?;
        let (value, surrogate) = self.score_into(z, signal, rests, errors, weights, direct, sens);
        Ok(Scored {
            value,
            surrogate,
            nominal,
        })
    }

    /// [`ProblemNlp::eval`]: the surrogate times `sign`, the residuals
    /// written into `c`, nothing allocated.
    fn evaluate_value_into(&self, z: &[f64], sign: f64, c: &mut [f64]) -> Result<f64, EvalError> {
        Scratch::with(|scratch| {
            let exact = self.values_into(z, scratch)?;
            self.residuals(&exact.nominal).copy_to(c);
            Ok(sign * exact.surrogate)
        })
    }

    /// Like [`Problem::evaluate`], plus derivatives: exact where the plant
    /// provides them, central finite differences otherwise.
    ///
    /// # Errors
    /// The first simulation that fails, or a plant that gives exact
    /// derivatives for some variants and not for others.
    pub fn evaluate_with_gradient(&self, z: &[f64]) -> Result<(Evaluation, Gradients), EvalError> {
        let n = self.joints.len();
        let found = Scratch::with(|scratch| {
            let Some(exact) = self.exact_into(z, scratch)? else {
                return Ok(None);
            };
            let dim = self.dim();
            let c = scratch.signal.coefficients.len();
            let nominal_grad = &scratch.grads[0];
            let rows = [
                &nominal_grad.constraint_position,
                &nominal_grad.constraint_speed,
            ];
            let residuals: Vec<Vec<f64>> = (0..2 * n)
                .map(|r| {
                    let (row, j) = (rows[r / n], r % n);
                    let mut out = vec![0.0; dim];
                    self.pull_back_into(&row[j * c..(j + 1) * c], &mut out);
                    out
                })
                .collect();
            let mut surrogate = vec![0.0; dim];
            self.pull_back_into(&scratch.coeff, &mut surrogate);
            let eval = Evaluation {
                value: exact.value,
                surrogate: exact.surrogate,
                residuals: self.residuals(&exact.nominal),
                errors: scratch.errors.clone(),
                nominal: exact.nominal,
                rests: scratch.rests.clone(),
            };
            let grads = Gradients {
                surrogate,
                residuals,
                exact: true,
            };
            Ok(Some((eval, grads)))
        })?;
        match found {
            Some(found) => Ok(found),
            None => self.finite_differences(z),
        }
    }

    /// [`ProblemNlp::eval_with_gradient`]: [`Problem::evaluate_with_gradient`]
    /// written straight into the solver's slices, the surrogate and its
    /// gradient times `sign`, with nothing allocated on the exact path.
    fn evaluate_into(
        &self,
        z: &[f64],
        sign: f64,
        c: &mut [f64],
        grad: &mut [f64],
        jacobian: &mut [f64],
    ) -> Result<f64, EvalError> {
        let found = Scratch::with(|scratch| {
            let Some(exact) = self.exact_into(z, scratch)? else {
                return Ok(None);
            };
            let n = self.joints.len();
            let dim = z.len();
            let k = scratch.signal.coefficients.len();
            self.residuals(&exact.nominal).copy_to(c);
            self.pull_back_into(&scratch.coeff, grad);
            for g in grad.iter_mut() {
                *g *= sign;
            }
            let nominal_grad = &scratch.grads[0];
            let rows = [
                &nominal_grad.constraint_position,
                &nominal_grad.constraint_speed,
            ];
            for (r, out) in jacobian.chunks_mut(dim).enumerate().take(2 * n) {
                let (row, j) = (rows[r / n], r % n);
                self.pull_back_into(&row[j * k..(j + 1) * k], out);
            }
            Ok(Some(sign * exact.surrogate))
        })?;
        if let Some(f) = found {
            return Ok(f);
        }
        let (e, g) = self.finite_differences(z)?;
        e.residuals.copy_to(c);
        for (gi, x) in grad.iter_mut().zip(&g.surrogate) {
            *gi = sign * x;
        }
        for (row, r) in jacobian.chunks_mut(z.len()).zip(&g.residuals) {
            row.copy_from_slice(r);
        }
        Ok(sign * e.surrogate)
    }

    /// Simulates every model with exact derivatives into `scratch`: the
    /// variants' rests and errors, `coeff` = ∂surrogate/∂coefficients, and
    /// `grads[0]` the nominal model's derivatives. `Ok(None)` if the plant
    /// has none.
    fn exact_into(&self, z: &[f64], scratch: &mut Scratch) -> Result<Option<Scored>, EvalError> {
        let n = self.joints.len();
        let Scratch {
            signal,
            values,
            weights,
            coeff,
            direct,
            grads,
            rests,
            errors,
            sens,
            ..
        } = scratch;
        self.signal_into(z, signal);
        values.clear();
        values.extend_from_slice(&self.nominal);
        grads.resize_with(self.variants.len() + 1, OutcomeGradient::default);
        let count = |runs: usize| {
            self.simulations.fetch_add(runs as u64, Ordering::Relaxed);
        };
        // A plant's derivatives that do not fit: an error, not a panic.
        let expected = n * signal.coefficients.len();
        let bad = |variant: usize, message: String| {
            count(variant + 1);
            EvalError {
                variant,
                source: SimError::BadGradient {
                    plant: self.plant_name(),
                    message,
                },
            }
        };
        let fits = |variant: usize, what: &str, got: &[f64]| {
            if got.len() == expected {
                return Ok(());
            }
            Err(bad(
                variant,
                format!(
                    "∂{what} has {} values; expected {expected} ({n} joint(s) × {} signal coefficients)",
                    got.len(),
                    expected / n.max(1)
                ),
            ))
        };
        let prepared = if n == 1 { self.prepared(signal) } else { None };
        let run = |i: usize, values: &[f64], gradient: &mut OutcomeGradient| {
            let (plant, actuator, task) = (&self.plant, self.actuator.as_ref(), &self.task);
            if let Some(o) =
                prepared.and_then(|p| p.simulate_with_gradient_into(i, signal, task, gradient))
            {
                Ok(Some(Simulated::One(o)))
            } else if n == 1 {
                plant
                    .simulate_one_joint_with_gradient_into(values, actuator, signal, task, gradient)
                    .map(|found| found.map(Simulated::One))
            } else {
                plant
                    .simulate_with_gradient(values, actuator, signal, task)
                    .map(|found| {
                        found.map(|(o, g)| {
                            *gradient = g;
                            Simulated::Many(o)
                        })
                    })
            }
            .map_err(|source| {
                count(i + 1);
                EvalError { variant: i, source }
            })
        };
        let Some(nominal) = run(0, values, &mut grads[0])? else {
            count(1);
            return Ok(None);
        };
        fits(0, "constraint_position", &grads[0].constraint_position)?;
        fits(0, "constraint_speed", &grads[0].constraint_speed)?;
        rests.clear();
        for (i, v) in self.variants.iter().enumerate() {
            v.apply(&self.nominal, values);
            let Some(o) = run(i + 1, values, &mut grads[i + 1])? else {
                return Err(bad(
                    i + 1,
                    "exact derivatives for the nominal model but none for this variant".into(),
                ));
            };
            fits(i + 1, "rest_position", &grads[i + 1].rest_position)?;
            o.push_rest(rests);
        }
        count(1 + self.variants.len());
        let nominal = nominal.into_outcome();
        let sens = self.sensitivities_if_scored(signal, sens)?;
        let (value, surrogate) = self.score_into(z, signal, rests, errors, weights, direct, sens);
        // ∂surrogate/∂coefficients: the objective's own part, then each
        // variant's rest positions weighted by ∂surrogate/∂errors.
        let c = signal.coefficients.len();
        coeff.clear();
        coeff.extend_from_slice(direct);
        for (v, g) in grads[1..].iter().enumerate() {
            for j in 0..n {
                let w = weights[v * n + j];
                for (c, x) in coeff.iter_mut().zip(&g.rest_position[j * c..(j + 1) * c]) {
                    *c += w * x;
                }
            }
        }
        if self.sensitive {
            self.add_sensitivity_gradient(z, signal, errors, coeff)?;
        }
        Ok(Some(Scored {
            value,
            surrogate,
            nominal,
        }))
    }

    /// The sensitivities the objective scores, in `buffer`, or none if it
    /// does not ask: the buffer is per thread, shared with other problems,
    /// so an objective that does not ask must not see another's.
    fn sensitivities_if_scored<'a>(
        &self,
        signal: &Signal,
        buffer: &'a mut Vec<f64>,
    ) -> Result<&'a [f64], EvalError> {
        if !self.sensitive {
            return Ok(&[]);
        }
        self.sensitivities_into(signal, buffer)?;
        Ok(buffer)
    }

    /// The objective's relative sensitivities for `signal`: the plant's
    /// `∂θ_rest/∂p` of the nominal model for the studied parameters, each
    /// times its nominal value, written into `out` (joints × studied).
    /// Counts one simulation.
    ///
    /// # Errors
    /// The plant's error, or, as variant 0's, a plant that has no
    /// sensitivities or gives the wrong number of them.
    fn sensitivities_into(&self, signal: &Signal, out: &mut Vec<f64>) -> Result<(), EvalError> {
        self.simulations.fetch_add(1, Ordering::Relaxed);
        let failed = |source| EvalError { variant: 0, source };
        let found = self
            .plant
            .rest_sensitivity(
                &self.nominal,
                self.actuator.as_ref(),
                signal,
                &self.task,
                &self.studied,
            )
            .map_err(failed)?;
        let Some(found) = found else {
            return Err(failed(SimError::Unsupported(format!(
                "the objective scores parameter sensitivities (∂θ_rest/∂p) and the plant `{}` \
                 gives none (Plant::rest_sensitivity) for this signal",
                self.plant_name()
            ))));
        };
        let (n, k) = (self.joints.len(), self.studied.len());
        if found.len() != n * k {
            return Err(failed(SimError::BadGradient {
                plant: self.plant_name(),
                message: format!(
                    "rest_sensitivity gave {} values; expected {} ({n} joint(s) × {k} studied parameter(s))",
                    found.len(),
                    n * k
                ),
            }));
        }
        out.clear();
        out.extend(
            found
                .iter()
                .enumerate()
                .map(|(e, d)| d * self.nominal[self.studied[e % k]]),
        );
        Ok(())
    }

    /// Adds to `coeff` (∂surrogate/∂coefficients) the part that comes
    /// through the sensitivities: central finite differences of the
    /// surrogate by each signal coefficient, the sensitivities recomputed
    /// exactly at each step and the errors held (their part is exact and
    /// already in `coeff`). Costs two sensitivity calls per coefficient.
    fn add_sensitivity_gradient(
        &self,
        z: &[f64],
        signal: &mut Signal,
        errors: &[f64],
        coeff: &mut [f64],
    ) -> Result<(), EvalError> {
        let n = self.joints.len();
        let limit = self.actuator.limit();
        let mut de = vec![0.0; errors.len()];
        let mut dc = vec![0.0; signal.coefficients.len()];
        let mut moved = Vec::new();
        let mut surrogate_at = |signal: &Signal| -> Result<f64, EvalError> {
            self.sensitivities_into(signal, &mut moved)?;
            de.fill(0.0);
            dc.fill(0.0);
            let ensemble = Ensemble {
                errors,
                joints: n,
                z,
                signal,
                sensitivities: &moved,
            };
            Ok(self.objective.surrogate(
                &ensemble,
                &mut EnsembleGradient {
                    errors: &mut de,
                    coefficients: &mut dc,
                },
            ))
        };
        for (k, g) in coeff.iter_mut().enumerate() {
            let c = signal.coefficients[k];
            let h = f64::EPSILON.cbrt() * c.abs().max(limit);
            signal.coefficients[k] = c + h;
            let up = surrogate_at(signal);
            signal.coefficients[k] = c - h;
            let dn = surrogate_at(signal);
            signal.coefficients[k] = c;
            *g += (up? - dn?) / (2.0 * h);
        }
        Ok(())
    }

    /// The plant's `type` name, for messages.
    fn plant_name(&self) -> String {
        serde_json::to_value(&self.plant)
            .ok()
            .and_then(|v| v.get("type").and_then(|t| t.as_str()).map(str::to_string))
            .unwrap_or_else(|| {
                let debug = format!("{:?}", self.plant);
                debug
                    .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .next()
                    .unwrap_or_default()
                    .to_string()
            })
    }

    /// The objective's value and surrogate from the variants' `rests`, with
    /// their errors written into `errors`, ∂surrogate/∂errors into `de` and
    /// the objective's own ∂surrogate/∂coefficients into `direct`.
    #[allow(clippy::too_many_arguments)]
    fn score_into(
        &self,
        z: &[f64],
        signal: &Signal,
        rests: &[f64],
        errors: &mut Vec<f64>,
        de: &mut Vec<f64>,
        direct: &mut Vec<f64>,
        sensitivities: &[f64],
    ) -> (f64, f64) {
        let goal = &self.task.goal;
        let n = goal.len();
        errors.clear();
        if let [g] = goal.as_slice() {
            errors.extend(rests.chunks_exact(2).map(|r| r[0] - g));
        } else {
            for r in rests.chunks_exact(n + 1) {
                errors.extend(r.iter().zip(goal.iter()).map(|(p, g)| p - g));
            }
        }
        de.clear();
        de.resize(errors.len(), 0.0);
        direct.clear();
        direct.resize(signal.coefficients.len(), 0.0);
        let ensemble = Ensemble {
            errors,
            joints: n,
            z,
            signal,
            sensitivities,
        };
        let surrogate = self.objective.surrogate(
            &ensemble,
            &mut EnsembleGradient {
                errors: de,
                coefficients: direct,
            },
        );
        let value = self.objective.value(&ensemble);
        (value, surrogate)
    }

    /// The nominal constraint residuals of `nominal`.
    fn residuals(&self, nominal: &Outcome) -> Residuals {
        let goal = &self.task.goal;
        let c = &nominal.constraint_state;
        Residuals {
            position: if let [g] = goal.as_slice() {
                Joints::one(c.position[0] - g)
            } else {
                c.position
                    .iter()
                    .zip(goal.iter())
                    .map(|(p, g)| p - g)
                    .collect()
            },
            speed: c.speed.clone(),
        }
    }

    fn finite_differences(&self, z: &[f64]) -> Result<(Evaluation, Gradients), EvalError> {
        let eval = self.evaluate(z)?;
        let n = z.len();
        let m = eval.residuals.len();
        let limit = self.actuator.limit();
        let mut g = Gradients {
            surrogate: vec![0.0; n],
            residuals: vec![vec![0.0; n]; m],
            exact: false,
        };
        let mut zp = z.to_vec();
        for i in 0..n {
            let h = f64::EPSILON.cbrt() * z[i].abs().max(limit);
            zp[i] = z[i] + h;
            let up = self.evaluate(&zp)?;
            zp[i] = z[i] - h;
            let dn = self.evaluate(&zp)?;
            zp[i] = z[i];
            g.surrogate[i] = (up.surrogate - dn.surrogate) / (2.0 * h);
            for r in 0..m {
                g.residuals[r][i] = (up.residuals[r] - dn.residuals[r]) / (2.0 * h);
            }
        }
        Ok((eval, g))
    }
}

/// A simulation's outcome: plain numbers on the one-joint fast path, a
/// whole [`Outcome`] otherwise.
enum Simulated {
    One(OneJointOutcome),
    Many(Outcome),
}

impl Simulated {
    fn into_outcome(self) -> Outcome {
        match self {
            Simulated::One(o) => o.into(),
            Simulated::Many(o) => o,
        }
    }

    /// Appends the rest positions and the rest time to `rests`.
    fn push_rest(&self, rests: &mut Vec<f64>) {
        match self {
            Simulated::One(o) => rests.extend_from_slice(&[o.rest_position, o.rest_time]),
            Simulated::Many(o) => {
                rests.extend_from_slice(&o.rest_position);
                rests.push(o.rest_time);
            }
        }
    }
}

/// Buffers [`Problem::evaluate`] reuses from call to call, one set per
/// thread, so that an evaluation allocates only what it returns.
struct Scratch {
    signal: Signal,
    values: Vec<f64>,
    weights: Vec<f64>,
    coeff: Vec<f64>,
    direct: Vec<f64>,
    /// Each model's derivatives, the nominal first.
    grads: Vec<OutcomeGradient>,
    rests: Vec<f64>,
    errors: Vec<f64>,
    /// The objective's relative sensitivities, if it scores them.
    sens: Vec<f64>,
    /// A one-joint plant's outcomes, the nominal model's first.
    outcomes: Vec<OneJointOutcome>,
}

/// What [`Problem::exact_into`] and [`Problem::values_into`] return beside
/// the buffers they fill.
struct Scored {
    value: f64,
    surrogate: f64,
    nominal: Outcome,
}

impl Scratch {
    fn new() -> Self {
        Scratch {
            signal: Signal::empty(),
            values: Vec::new(),
            weights: Vec::new(),
            coeff: Vec::new(),
            direct: Vec::new(),
            grads: Vec::new(),
            rests: Vec::new(),
            errors: Vec::new(),
            sens: Vec::new(),
            outcomes: Vec::new(),
        }
    }

    /// Runs `f` on this thread's buffers (on fresh ones if they are in use,
    /// as when a plant evaluates another problem inside its simulation).
    fn with<R>(f: impl FnOnce(&mut Scratch) -> R) -> R {
        thread_local! {
            static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::new());
        }
        SCRATCH.with(|cell| match cell.try_borrow_mut() {
            Ok(mut scratch) => f(&mut scratch),
            Err(_) => f(&mut Scratch::new()),
        })
    }
}

/// Which way a study drives the objective.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Find the command with the smallest objective (the robust one).
    Minimise,
    /// Find the command with the largest objective (the paper's comparison).
    Maximise,
}

impl Direction {
    /// `+1` for minimise, `−1` for maximise: the factor on the surrogate.
    pub fn sign(self) -> f64 {
        match self {
            Direction::Minimise => 1.0,
            Direction::Maximise => -1.0,
        }
    }
}

/// A [`Problem`] seen as a nonlinear program: minimise `±surrogate` subject
/// to the 2n nominal residuals.
#[derive(Debug)]
pub struct ProblemNlp<'a> {
    problem: &'a Problem,
    direction: Direction,
}

impl Problem {
    /// The program a solver minimises to drive the objective in `direction`.
    pub fn nlp(&self, direction: Direction) -> ProblemNlp<'_> {
        ProblemNlp {
            problem: self,
            direction,
        }
    }
}

impl Nlp for ProblemNlp<'_> {
    fn dim(&self) -> usize {
        self.problem.dim()
    }

    fn constraint_count(&self) -> usize {
        2 * self.problem.joints.len()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.problem.bounds()
    }

    fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
        self.problem
            .evaluate_value_into(z, self.direction.sign(), c)
            .map_err(|e| NlpError(e.to_string()))
    }

    fn eval_with_gradient(
        &self,
        z: &[f64],
        c: &mut [f64],
        grad: &mut [f64],
        jacobian: &mut [f64],
    ) -> Result<f64, NlpError> {
        self.problem
            .evaluate_into(z, self.direction.sign(), c, grad, jacobian)
            .map_err(|e| NlpError(e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    use super::*;
    use crate::{Current, OutcomeGradient, PiecewiseConstant, Rms, State, ValidationError};

    /// A one-joint plant that comes to rest at the sum of its command's
    /// coefficients times its `gain`, with derivatives that may be broken.
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct Broken {
        /// Drop this many entries from every gradient.
        short_by: usize,
        /// Give derivatives for the nominal model only.
        nominal_only: bool,
    }

    impl Broken {
        fn outcome(values: &[f64], signal: &Signal) -> Outcome {
            let x: f64 = values[0] * signal.coefficients.iter().sum::<f64>();
            Outcome {
                end_of_stroke: State::one(x, 0.0),
                constraint_state: State::one(x, 0.0),
                rest_position: Joints::one(x),
                rest_time: 1.0,
            }
        }
    }

    #[typetag::serde(name = "problem_test_broken")]
    impl Plant for Broken {
        fn joints(&self) -> Vec<Joint> {
            vec![Joint::new("joint", "rad")]
        }
        fn parameters(&self) -> Vec<Parameter> {
            vec![Parameter::new("gain", "k", 1.0, "1", true)]
        }
        fn simulate(
            &self,
            values: &[f64],
            _: &dyn Actuator,
            signal: &Signal,
            _: &Task,
        ) -> Result<Outcome, SimError> {
            Ok(Self::outcome(values, signal))
        }
        fn simulate_with_gradient(
            &self,
            values: &[f64],
            _: &dyn Actuator,
            signal: &Signal,
            _: &Task,
        ) -> Result<Option<(Outcome, OutcomeGradient)>, SimError> {
            if self.nominal_only && values[0] != 1.0 {
                return Ok(None);
            }
            let len = signal.coefficients.len() - self.short_by;
            let g = vec![values[0]; len];
            let gradient = OutcomeGradient {
                rest_position: g.clone(),
                constraint_position: g,
                constraint_speed: vec![0.0; len],
            };
            Ok(Some((Self::outcome(values, signal), gradient)))
        }
        fn sample(
            &self,
            _: &[f64],
            _: &dyn Actuator,
            _: &Signal,
            _: &Task,
            _: &[f64],
        ) -> Result<Vec<State>, SimError> {
            Err(SimError::Unsupported("no samples".into()))
        }
        fn validate(&self) -> Result<(), ValidationError> {
            Ok(())
        }
    }

    fn problem(plant: Broken) -> Problem {
        Problem::new(
            Task::default(),
            Box::new(plant),
            Box::new(Current::default()),
            Box::new(PiecewiseConstant { segments: 4 }),
            Box::new(Rms::default()),
            &["gain"],
        )
        .unwrap()
    }

    #[test]
    fn sound_derivatives_are_exact() {
        let p = problem(Broken {
            short_by: 0,
            nominal_only: false,
        });
        let (_, g) = p.evaluate_with_gradient(&[0.1, 0.2, 0.3, 0.4]).unwrap();
        assert!(g.exact);
    }

    #[test]
    fn derivatives_of_the_wrong_length_are_an_error() {
        let p = problem(Broken {
            short_by: 1,
            nominal_only: false,
        });
        let e = p.evaluate_with_gradient(&[0.1, 0.2, 0.3, 0.4]).unwrap_err();
        assert_eq!(e.variant, 0);
        assert_eq!(
            e.to_string(),
            "variant 0: the plant `problem_test_broken` gave unusable derivatives: \
             ∂constraint_position has 3 values; expected 4 (1 joint(s) × 4 signal coefficients)"
        );
    }

    #[test]
    fn derivatives_for_some_variants_only_are_an_error() {
        let p = problem(Broken {
            short_by: 0,
            nominal_only: true,
        });
        let e = p.evaluate_with_gradient(&[0.1, 0.2, 0.3, 0.4]).unwrap_err();
        assert_eq!(e.variant, 1);
        let m = e.to_string();
        assert!(m.contains("`problem_test_broken`"), "{m}");
        assert!(m.contains("none for this variant"), "{m}");
    }
}
