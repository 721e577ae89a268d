//! The problem: where task, plant, actuator, parameterisation and objective
//! meet, seen by solvers as `f(z)`, `c(z)` and bounds.

use std::cell::RefCell;

use crate::{
    Actuator, Nlp, NlpError, Objective, Outcome, Parameter, Parameterisation, Plant, Signal,
    SimError, Task, Variant,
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
    /// Nominal constraint residuals: `[θ(t_f) − goal, ω(t_f)]` on the
    /// constraint branch (see [`Outcome::constraint_state`]).
    pub residuals: [f64; 2],
    /// Signed final-position errors `θ_rest − goal`, one per variant.
    pub errors: Vec<f64>,
    /// The nominal model's outcome.
    pub nominal: Outcome,
    /// Each variant's outcome, in the order of [`Problem::variants`].
    pub outcomes: Vec<Outcome>,
}

impl Evaluation {
    /// Residuals of the true nominal end-of-stroke state: `[θ(t_f) − goal, ω(t_f)]`.
    pub fn stroke_residuals(&self, task: &Task) -> [f64; 2] {
        let s = self.nominal.end_of_stroke;
        [s.position - task.goal, s.speed]
    }
}

/// Derivatives of an [`Evaluation`] with respect to the decision vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Gradients {
    /// ∂ surrogate / ∂z.
    pub surrogate: Vec<f64>,
    /// ∂ residuals / ∂z, one row per residual.
    pub residuals: [Vec<f64>; 2],
    /// Whether these are exact (plant derivatives) or finite differences.
    pub exact: bool,
}

/// A robust feedforward problem: make the final position of every variant
/// land on the goal while the nominal model ends at the goal at rest.
#[derive(Debug)]
pub struct Problem {
    task: Task,
    plant: Box<dyn Plant>,
    actuator: Box<dyn Actuator>,
    parameterisation: Box<dyn Parameterisation>,
    objective: Box<dyn Objective>,
    parameters: Vec<Parameter>,
    nominal: Vec<f64>,
    studied: Vec<usize>,
    variants: Vec<Variant>,
}

impl Problem {
    /// Assembles a problem in which the parameters named in `studied` are varied.
    ///
    /// # Errors
    /// If a component is invalid, a name is unknown or not variable, or the
    /// objective produces no variants.
    pub fn new(
        task: Task,
        plant: Box<dyn Plant>,
        actuator: Box<dyn Actuator>,
        parameterisation: Box<dyn Parameterisation>,
        objective: Box<dyn Objective>,
        studied: &[&str],
    ) -> Result<Self, ProblemError> {
        let invalid = |component| move |message| ProblemError::Invalid { component, message };
        task.validate().map_err(invalid("task"))?;
        plant.validate().map_err(invalid("plant"))?;
        actuator.validate().map_err(invalid("actuator"))?;
        parameterisation
            .validate()
            .map_err(invalid("parameterisation"))?;
        objective.validate().map_err(invalid("objective"))?;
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
        let nominal = parameters.iter().map(|p| p.nominal).collect();
        Ok(Problem {
            task,
            plant,
            actuator,
            parameterisation,
            objective,
            parameters,
            nominal,
            studied: indices,
            variants,
        })
    }

    /// Length of the decision vector.
    pub fn dim(&self) -> usize {
        self.parameterisation.dim()
    }

    /// Lower and upper bounds on the decision vector.
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.parameterisation.bounds(self.actuator.limit())
    }

    /// The task.
    pub fn task(&self) -> &Task {
        &self.task
    }

    /// The plant.
    pub fn plant(&self) -> &dyn Plant {
        self.plant.as_ref()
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

    /// Parameter values of variant `i`, where `0` is nominal and `i ≥ 1` is
    /// `variants()[i − 1]`.
    pub fn values_of(&self, i: usize) -> Vec<f64> {
        let mut v = self.nominal.clone();
        if i > 0 {
            self.variants[i - 1].apply(&self.nominal, &mut v);
        }
        v
    }

    /// Simulates the nominal model and every variant for decision vector `z`.
    ///
    /// # Errors
    /// The first simulation that fails (a runaway run-out, say).
    pub fn evaluate(&self, z: &[f64]) -> Result<Evaluation, EvalError> {
        Scratch::with(|scratch| {
            let Scratch {
                signal,
                values,
                weights,
                ..
            } = scratch;
            self.parameterisation
                .signal_into(z, self.task.stroke_time, signal);
            values.clear();
            values.extend_from_slice(&self.nominal);
            let run = |i: usize, values: &[f64]| {
                self.plant
                    .simulate(values, self.actuator.as_ref(), signal, &self.task)
                    .map_err(|source| EvalError { variant: i, source })
            };
            let nominal = run(0, values)?;
            let mut outcomes = Vec::with_capacity(self.variants.len());
            for (i, v) in self.variants.iter().enumerate() {
                v.apply(&self.nominal, values);
                outcomes.push(run(i + 1, values)?);
            }
            weights.clear();
            weights.resize(outcomes.len(), 0.0);
            Ok(self.score(nominal, outcomes, weights))
        })
    }

    /// Like [`Problem::evaluate`], plus derivatives: exact where the plant
    /// provides them, central finite differences otherwise.
    ///
    /// # Errors
    /// The first simulation that fails.
    pub fn evaluate_with_gradient(&self, z: &[f64]) -> Result<(Evaluation, Gradients), EvalError> {
        let n = self.dim();
        let t_f = self.task.stroke_time;
        let found = Scratch::with(|scratch| {
            let Scratch {
                signal,
                values,
                weights,
                coeff,
            } = scratch;
            self.parameterisation.signal_into(z, t_f, signal);
            values.clear();
            values.extend_from_slice(&self.nominal);
            let run = |i: usize, values: &[f64]| {
                self.plant
                    .simulate_with_gradient(values, self.actuator.as_ref(), signal, &self.task)
                    .map_err(|source| EvalError { variant: i, source })
            };
            let Some((nominal, nominal_grad)) = run(0, values)? else {
                return Ok(None);
            };
            let mut outcomes = Vec::with_capacity(self.variants.len());
            let mut rest_grads = Vec::with_capacity(self.variants.len());
            for (i, v) in self.variants.iter().enumerate() {
                v.apply(&self.nominal, values);
                let (o, g) = run(i + 1, values)?.expect("plant gave gradients for nominal only");
                outcomes.push(o);
                rest_grads.push(g.rest_position);
            }
            weights.clear();
            weights.resize(outcomes.len(), 0.0);
            let eval = self.score(nominal, outcomes, weights);
            // ∂surrogate/∂coefficients.
            coeff.clear();
            coeff.resize(signal.coefficients.len(), 0.0);
            for (g, w) in rest_grads.iter().zip(weights.iter()) {
                for (c, x) in coeff.iter_mut().zip(g) {
                    *c += w * x;
                }
            }
            let pull = |g: &[f64]| {
                let mut out = vec![0.0; n];
                self.parameterisation.pull_back(g, t_f, &mut out);
                out
            };
            let grads = Gradients {
                surrogate: pull(coeff),
                residuals: [
                    pull(&nominal_grad.constraint_position),
                    pull(&nominal_grad.constraint_speed),
                ],
                exact: true,
            };
            Ok(Some((eval, grads)))
        })?;
        match found {
            Some(found) => Ok(found),
            None => self.finite_differences(z),
        }
    }

    fn score(&self, nominal: Outcome, outcomes: Vec<Outcome>, de: &mut [f64]) -> Evaluation {
        let goal = self.task.goal;
        let errors: Vec<f64> = outcomes.iter().map(|o| o.rest_position - goal).collect();
        let surrogate = self.objective.surrogate(&errors, de);
        let c = nominal.constraint_state;
        Evaluation {
            value: self.objective.value(&errors),
            surrogate,
            residuals: [c.position - goal, c.speed],
            errors,
            nominal,
            outcomes,
        }
    }

    fn finite_differences(&self, z: &[f64]) -> Result<(Evaluation, Gradients), EvalError> {
        let eval = self.evaluate(z)?;
        let n = z.len();
        let limit = self.actuator.limit();
        let mut g = Gradients {
            surrogate: vec![0.0; n],
            residuals: [vec![0.0; n], vec![0.0; n]],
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
            for r in 0..2 {
                g.residuals[r][i] = (up.residuals[r] - dn.residuals[r]) / (2.0 * h);
            }
        }
        Ok((eval, g))
    }
}

/// Buffers [`Problem::evaluate`] reuses from call to call, one set per
/// thread, so that an evaluation allocates only what it returns.
struct Scratch {
    signal: Signal,
    values: Vec<f64>,
    weights: Vec<f64>,
    coeff: Vec<f64>,
}

impl Scratch {
    fn new() -> Self {
        Scratch {
            signal: Signal::empty(),
            values: Vec::new(),
            weights: Vec::new(),
            coeff: Vec::new(),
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
/// to the two nominal residuals.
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
        2
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.problem.bounds()
    }

    fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
        let e = self
            .problem
            .evaluate(z)
            .map_err(|e| NlpError(e.to_string()))?;
        c.copy_from_slice(&e.residuals);
        Ok(self.direction.sign() * e.surrogate)
    }

    fn eval_with_gradient(
        &self,
        z: &[f64],
        c: &mut [f64],
        grad: &mut [f64],
        jacobian: &mut [f64],
    ) -> Result<f64, NlpError> {
        let (e, g) = self
            .problem
            .evaluate_with_gradient(z)
            .map_err(|e| NlpError(e.to_string()))?;
        let n = z.len();
        let s = self.direction.sign();
        c.copy_from_slice(&e.residuals);
        for (gi, x) in grad.iter_mut().zip(&g.surrogate) {
            *gi = s * x;
        }
        jacobian[..n].copy_from_slice(&g.residuals[0]);
        jacobian[n..2 * n].copy_from_slice(&g.residuals[1]);
        Ok(s * e.surrogate)
    }
}
