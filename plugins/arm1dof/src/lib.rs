//! The paper's one-DOF arm (eq. 2–4, Table I) with an exact, event-driven
//! simulation, and the DC-motor drives that move it.
//!
//! Between events the dynamics are linear in ω and solved in closed form
//! (the book's chapter *The exact simulation* gives the formulas); the
//! events are the speed reaching zero (then the arm sticks or reverses, by
//! eq. 3's tie rule `|T| ≤ μc + μt|T|` sticks), breakaway from rest, and —
//! with the voltage drive — the torque crossing zero. Sticking is a state
//! with ω exactly 0.
//!
//! Piecewise-constant signals take that path; under the current drive (no
//! electrical damping, so the torque's sign is the command's) values take a
//! leaner copy of the event loop that a test holds bit for bit against it.
//! Piecewise-polynomial signals (splines, degree ≤ 5, any drive) take an
//! equally exact one: the forcing is a polynomial, the closed form uses
//! `φ_k`, and the events become a polynomial root (breakaway, and the
//! torque sign with a current drive) or a zero of the closed form bracketed
//! between roots of a polynomial (the speed reaching zero, the torque sign
//! with a voltage drive), refined to machine precision (that chapter's
//! section on polynomial commands). Both paths give exact derivatives from
//! dual numbers, event times included.
#![warn(missing_docs)]

mod cycles;
mod dynamics;
mod polynomial;
mod prepared;
mod sensitivity;
mod simulate;
#[cfg(test)]
mod testing;

/// The DC-motor drives, re-exported from `equifinal-core` where they live.
pub use equifinal_core::{AfterStroke, Current, Voltage};

use equifinal_core::{
    Actuator, Joint, Joints, MotorConstants, OneJointOutcome, Outcome, OutcomeGradient, Parameter,
    Plant, PreparedOneJoint, Signal, SimError, State, Task, TorqueLaw, ValidationError,
    simulate_each_in_turn,
};
use serde::{Deserialize, Serialize};

use crate::dynamics::Model;

/// A rotating inertia in the horizontal plane with Coulomb, viscous and
/// torque-dependent friction, driven through a gearbox (paper eq. 2–4).
///
/// Defaults are the paper's Table I. Parameter names (for studies) are the
/// field names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Arm1Dof {
    /// Coulomb friction μc in N·m (default `0.19`).
    pub coulomb_friction: f64,
    /// Viscous friction μv in N·m·s/rad (default `-0.05`; negative, as identified).
    pub viscous_friction: f64,
    /// Torque-dependent friction μt, a fraction of |T| (default `0.22`).
    pub torque_friction: f64,
    /// Inertia about the joint J in kg·m² (default `0.17`).
    pub inertia: f64,
    /// Motor torque constant kt in N·m/A (default `0.0267`).
    pub torque_constant: f64,
    /// Gear ratio n (default `54`; not varied).
    pub gear_ratio: f64,
}

impl Default for Arm1Dof {
    fn default() -> Self {
        Arm1Dof {
            coulomb_friction: 0.19,
            viscous_friction: -0.05,
            torque_friction: 0.22,
            inertia: 0.17,
            torque_constant: 0.0267,
            gear_ratio: 54.0,
        }
    }
}

/// Indices of the arm's parameters in `values`.
mod index {
    pub const MU_C: usize = 0;
    pub const MU_V: usize = 1;
    pub const MU_T: usize = 2;
    pub const J: usize = 3;
    pub const KT: usize = 4;
    pub const N: usize = 5;
}

impl Arm1Dof {
    fn values(&self) -> [f64; 6] {
        [
            self.coulomb_friction,
            self.viscous_friction,
            self.torque_friction,
            self.inertia,
            self.torque_constant,
            self.gear_ratio,
        ]
    }

    /// The models of the stroke and, if the drive's torque law changes after
    /// it, of the run-out.
    #[inline(always)]
    fn models(
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
    ) -> Result<(Model, Option<Model>), SimError> {
        use index::*;
        if values.len() != 6 {
            return Err(SimError::InvalidParameter(format!(
                "the arm has 6 parameters, got {} values",
                values.len()
            )));
        }
        check_values(values)?;
        let motor = MotorConstants {
            torque_constant: values[KT],
            gear_ratio: values[N],
        };
        let piece = signal.breaks.get(1).copied().unwrap_or(0.0);
        let model = |law: TorqueLaw| {
            Model::new(
                values[MU_C],
                values[MU_V],
                values[MU_T],
                values[J],
                law.gain,
                law.damping,
                piece,
            )
        };
        let (stroke, runout) = (
            actuator.torque_law(&motor),
            actuator.runout_torque_law(&motor),
        );
        Ok((model(stroke), (runout != stroke).then(|| model(runout))))
    }

    /// [`Plant::simulate_one_joint_with_gradient_into`] for a
    /// piecewise-polynomial signal, out of line so that the constant
    /// commands' path stays as it is.
    #[inline(never)]
    fn poly_outcome_with_gradient_into(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        gradient: &mut OutcomeGradient,
    ) -> Result<Option<OneJointOutcome>, SimError> {
        simulate::check_signal(signal)?;
        let (model, runout) = Self::models(values, actuator, signal)?;
        let runout = runout.as_ref().unwrap_or(&model);
        simulate::outcome_with_gradient_poly_into(&model, runout, signal, task, gradient).map(Some)
    }
}

const NAMES: [&str; 6] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "torque_constant",
    "gear_ratio",
];

fn check_values(values: &[f64]) -> Result<(), ValidationError> {
    use index::*;
    let ok = values.iter().all(|v| v.is_finite())
        && values[J] > 0.0
        && values[KT] > 0.0
        && values[N] > 0.0
        && values[MU_C] >= 0.0
        && (0.0..1.0).contains(&values[MU_T]);
    if ok {
        return Ok(());
    }
    for (name, v) in NAMES.iter().zip(values) {
        if !v.is_finite() {
            return Err(ValidationError::new(*name, format!("{v} must be finite")));
        }
    }
    for i in [J, KT, N] {
        if values[i] <= 0.0 {
            return Err(ValidationError::new(
                NAMES[i],
                format!("{} must be > 0", values[i]),
            ));
        }
    }
    if values[MU_C] < 0.0 {
        return Err(ValidationError::new(
            "coulomb_friction",
            format!("{} must be ≥ 0", values[MU_C]),
        ));
    }
    Err(ValidationError::new(
        "torque_friction",
        format!("{} must be in [0, 1)", values[MU_T]),
    ))
}

equifinal_core::register!(plant "arm1dof");

#[typetag::serde(name = "arm1dof")]
impl Plant for Arm1Dof {
    fn joints(&self) -> Vec<Joint> {
        vec![Joint::new("joint", "rad")]
    }

    /// `(μc + μt·|T|)/|μv|` at the torque `T` the command gives: faster,
    /// Table I's friction (its μv is negative) pushes the arm along.
    fn trusted_speed(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        runout: bool,
        command: &[f64],
        speed: &[f64],
    ) -> Option<Joints> {
        use index::*;
        let motor = MotorConstants {
            torque_constant: *values.get(KT)?,
            gear_ratio: *values.get(N)?,
        };
        let law = if runout {
            actuator.runout_torque_law(&motor)
        } else {
            actuator.torque_law(&motor)
        };
        let torque = law.torque(*command.first()?, *speed.first()?);
        let v = equifinal_core::friction_turn_speed(
            *values.get(MU_C)?,
            *values.get(MU_V)?,
            *values.get(MU_T)?,
            torque,
        );
        v.is_finite().then(|| Joints::one(v))
    }

    /// Full torque the whole stroke and no friction: the speed is at most
    /// `(gain·limit/J)·t` (back-EMF and friction only slow the arm), so the
    /// travel is at most `½·(gain·limit/J)·t_f²`.
    fn travel_bound(&self, values: &[f64], actuator: &dyn Actuator, task: &Task) -> Option<Joints> {
        use index::*;
        let motor = MotorConstants {
            torque_constant: *values.get(KT)?,
            gear_ratio: *values.get(N)?,
        };
        let accel = actuator.torque_law(&motor).gain * actuator.limit() / values.get(J)?;
        let t = task.stroke_time;
        (accel.is_finite() && accel > 0.0).then(|| Joints::one(0.5 * accel * t * t))
    }

    fn parameters(&self) -> Vec<Parameter> {
        vec![
            Parameter::new("coulomb_friction", "μc", self.coulomb_friction, "N·m", true),
            Parameter::new(
                "viscous_friction",
                "μv",
                self.viscous_friction,
                "N·m·s/rad",
                true,
            ),
            Parameter::new("torque_friction", "μt", self.torque_friction, "1", true),
            Parameter::new("inertia", "J", self.inertia, "kg·m²", true),
            Parameter::new("torque_constant", "kt", self.torque_constant, "N·m/A", true),
            Parameter::new("gear_ratio", "n", self.gear_ratio, "1", false),
        ]
    }

    fn simulate(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Outcome, SimError> {
        self.simulate_one_joint(values, actuator, signal, task)
            .map(Outcome::from)
    }

    fn simulate_one_joint(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<OneJointOutcome, SimError> {
        simulate::check_signal(signal)?;
        let (model, runout) = Self::models(values, actuator, signal)?;
        let runout = runout.as_ref().unwrap_or(&model);
        if signal.order == 1 {
            simulate::outcome(&model, runout, signal, task)
        } else {
            simulate::outcome_poly(&model, runout, signal, task)
        }
    }

    /// The models' strokes side by side (their pieces but the last, piece
    /// after piece across the models; see `simulate::outcomes_side_by_side`)
    /// for set-point commands under a drive without electrical damping,
    /// with the bits of the one-by-one calls; any other case, or any
    /// failure, one by one.
    fn simulate_one_joint_each(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        out: &mut [OneJointOutcome],
    ) -> Result<(), (usize, SimError)> {
        let sets = out.len();
        let in_turn = |out: &mut [OneJointOutcome]| {
            simulate_each_in_turn(self, values, actuator, signal, task, out)
        };
        if signal.order != 1
            || !(2..=simulate::LANES).contains(&sets)
            || values.len() != NAMES.len() * sets
            || simulate::check_signal(signal).is_err()
        {
            return in_turn(out);
        }
        let mut models: [Option<(Model, Option<Model>)>; simulate::LANES] = Default::default();
        for (i, slot) in models.iter_mut().take(sets).enumerate() {
            let v = &values[i * NAMES.len()..(i + 1) * NAMES.len()];
            match Self::models(v, actuator, signal) {
                Ok(m) if m.0.damping == 0.0 => *slot = Some(m),
                _ => return in_turn(out),
            }
        }
        let lanes: [(&Model, &Model); simulate::LANES] = std::array::from_fn(|i| {
            let (model, runout) = models[i.min(sets - 1)].as_ref().expect("built above");
            (model, runout.as_ref().unwrap_or(model))
        });
        match simulate::outcomes_side_by_side(&lanes[..sets], signal, task, out) {
            Ok(()) => Ok(()),
            Err(()) => in_turn(out),
        }
    }

    fn simulate_with_gradient(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(Outcome, OutcomeGradient)>, SimError> {
        self.simulate_one_joint_with_gradient(values, actuator, signal, task)
            .map(|found| found.map(|(o, g)| (Outcome::from(o), g)))
    }

    fn simulate_one_joint_with_gradient(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(OneJointOutcome, OutcomeGradient)>, SimError> {
        simulate::check_signal(signal)?;
        let (model, runout) = Self::models(values, actuator, signal)?;
        let runout = runout.as_ref().unwrap_or(&model);
        if signal.order == 1 {
            simulate::outcome_with_gradient(&model, runout, signal, task).map(Some)
        } else {
            simulate::outcome_with_gradient_poly(&model, runout, signal, task).map(Some)
        }
    }

    /// The stroke's and run-out's models of every set, built once
    /// (`prepared.rs`): the same steps as the methods above with the
    /// models they would build.
    fn prepare_one_joint(
        &self,
        values: &[f64],
        sets: usize,
        actuator: &dyn Actuator,
        signal: &Signal,
    ) -> Option<Box<dyn PreparedOneJoint>> {
        prepared::Prepared::new(values, sets, actuator, signal)
            .map(|p| Box::new(p) as Box<dyn PreparedOneJoint>)
    }

    fn simulate_one_joint_with_gradient_into(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        gradient: &mut OutcomeGradient,
    ) -> Result<Option<OneJointOutcome>, SimError> {
        if signal.order != 1 {
            return self.poly_outcome_with_gradient_into(values, actuator, signal, task, gradient);
        }
        simulate::check_signal(signal)?;
        let (model, runout) = Self::models(values, actuator, signal)?;
        let runout = runout.as_ref().unwrap_or(&model);
        simulate::outcome_with_gradient_into(&model, runout, signal, task, gradient).map(Some)
    }

    /// Exact for piecewise-constant commands under the current and voltage
    /// drives (any torque law with gain ∝ n·kt and damping ∝ (n·kt)²): the
    /// model's coefficients become dual numbers seeded on the parameters
    /// and the event loop carries the event times' derivatives (see the
    /// crate's `sensitivity` module). `Ok(None)` for piecewise-polynomial
    /// commands (no parameter derivatives there yet).
    fn rest_sensitivity(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        parameters: &[usize],
    ) -> Result<Option<Vec<f64>>, SimError> {
        simulate::check_signal(signal)?;
        // The values' checks, as a simulation makes them.
        Self::models(values, actuator, signal)?;
        if let Some(&i) = parameters.iter().find(|&&i| i >= NAMES.len()) {
            return Err(SimError::InvalidParameter(format!(
                "parameters = {parameters:?}: index {i} is beyond the arm's {} parameters",
                NAMES.len()
            )));
        }
        if signal.order != 1 {
            return Ok(None);
        }
        let rest = sensitivity::rest(values, actuator, signal, task)?;
        Ok(Some(parameters.iter().map(|&i| rest.theta.d[i]).collect()))
    }

    fn sample(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        times: &[f64],
    ) -> Result<Vec<State>, SimError> {
        simulate::check_signal(signal)?;
        let (model, runout) = Self::models(values, actuator, signal)?;
        let runout = runout.as_ref().unwrap_or(&model);
        if signal.order == 1 {
            simulate::sample(&model, runout, signal, task, times)
        } else {
            simulate::sample_poly(&model, runout, signal, task, times)
        }
    }

    /// Exactly 1: the arm's dynamics do not depend on its angle (see `cycles.rs`).
    fn rest_position_by_start(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(Outcome, Vec<f64>)>, SimError> {
        cycles::rest_position_by_start(self, values, actuator, signal, task).map(Some)
    }

    fn validate(&self) -> Result<(), ValidationError> {
        check_values(&self.values())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::outcome_bits;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// One call for several models gives the bits of one call per model,
    /// and the one-by-one calls' error where one fails: random set-point
    /// commands (stops, reversals, breakaway) for 1–10 models, under the
    /// current drive (stepped side by side up to 8 models) and the voltage
    /// drive (one by one), some sets with an invalid inertia.
    #[test]
    fn each_gives_the_bits_and_errors_of_one_call_per_set() {
        let plant = Arm1Dof::default();
        let nominal: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
        let task = Task::default();
        let mut rng = ChaCha8Rng::seed_from_u64(31);
        let (mut side_by_side, mut failed) = (0, 0);
        for case in 0..3000 {
            let voltage = case % 4 == 0;
            let actuator: Box<dyn Actuator> = if voltage {
                Box::new(Voltage::default())
            } else {
                Box::new(Current::default())
            };
            let sets = rng.random_range(1..=10);
            let segments = rng.random_range(1..=12);
            let levels: Vec<f64> = (0..segments)
                .map(|_| match rng.random_range(0..4) {
                    0 => 0.0,
                    1 => rng.random_range(-0.2..0.2),
                    _ => rng.random_range(-2.0..2.0),
                })
                .collect();
            let stroke = if case % 3 == 0 { 0.37 } else { 1.0 };
            let signal = Signal::piecewise_constant(stroke, &levels);
            let mut values = Vec::new();
            let mut invalid = false;
            for _ in 0..sets {
                let mut v: Vec<f64> = nominal
                    .iter()
                    .map(|x| x * rng.random_range(0.5..1.5))
                    .collect();
                if rng.random_range(0..40) == 0 {
                    v[index::J] = -v[index::J];
                    invalid = true;
                }
                values.extend(v);
            }
            let mut each = vec![OneJointOutcome::default(); sets];
            let got = plant.simulate_one_joint_each(
                &values,
                actuator.as_ref(),
                &signal,
                &task,
                &mut each,
            );
            let mut want = Ok(());
            let mut one = vec![OneJointOutcome::default(); sets];
            for (i, o) in one.iter_mut().enumerate() {
                let v = &values[i * NAMES.len()..(i + 1) * NAMES.len()];
                match plant.simulate_one_joint(v, actuator.as_ref(), &signal, &task) {
                    Ok(x) => *o = x,
                    Err(e) => {
                        want = Err((i, e));
                        break;
                    }
                }
            }
            assert_eq!(got, want, "case {case}");
            let done = want.as_ref().err().map_or(sets, |(i, _)| *i);
            for i in 0..done {
                assert_eq!(
                    outcome_bits(&each[i]),
                    outcome_bits(&one[i]),
                    "case {case}, set {i}"
                );
            }
            failed += usize::from(want.is_err());
            side_by_side += usize::from(!voltage && (2..=8).contains(&sets) && !invalid);
        }
        assert!(
            side_by_side > 1000 && failed > 100,
            "{side_by_side} side by side, {failed} failed"
        );
    }
}
