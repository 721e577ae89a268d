//! One link in the vertical plane under gravity, driven by the paper's
//! geared DC motor and slowed by the paper's friction law (eq. 2–4), with
//! θ = 0 hanging down:
//!
//! ```text
//! J θ̈ = τ_m − m g l_c sin θ − τ_f,   τ_f = sign(ω)(μc + μt |τ_m|) + μv ω   (slipping)
//! ```
//!
//! At `ω = 0` the link stays stuck while the torque needed to stay put,
//! `|τ_m − m g l_c sin θ|`, is at most the breakaway torque `μc + μt |τ_m|`
//! (a tie sticks, as eq. 3); otherwise it breaks away in the direction of
//! that net torque. After the stroke the drive holds the plant's holding
//! command, `m g l_c sin(goal) / gain` for the nominal model, until the link
//! sticks — a variant may swing and settle away from the goal.
//!
//! There is no closed form: every command piece and friction mode is
//! integrated by Dormand–Prince 5(4) (`equifinal-ode`) with event location
//! (the speed reaching zero, breakaway while stuck under a polynomial
//! command, the motor torque changing sign). Exact derivatives come from
//! dual numbers seeded per piece and chained across pieces, the event-time
//! corrections included.
#![warn(missing_docs)]

mod model;
mod simulate;

use equifinal_core::{
    Actuator, Joint, Joints, MotorConstants, Outcome, OutcomeGradient, Parameter, Plant, Signal,
    SimError, State, Task, TorqueLaw, ValidationError,
};
use equifinal_ode::Settings;
use serde::{Deserialize, Serialize};

use crate::model::Model;

/// A link hanging under gravity, with Coulomb, viscous and torque-dependent
/// friction, driven through a gearbox.
///
/// Defaults are the paper's Table I motor and friction (its inertia includes
/// the link) with a 0.5 kg link whose centre of mass is 0.2 m from the
/// joint. Parameter names (for studies) are the field names, except
/// `tolerance`, which is a setting of the integrator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Pendulum {
    /// Coulomb friction μc in N·m (default `0.19`).
    pub coulomb_friction: f64,
    /// Viscous friction μv in N·m·s/rad (default `-0.05`; negative, as identified).
    pub viscous_friction: f64,
    /// Torque-dependent friction μt, a fraction of |τ_m| (default `0.22`).
    pub torque_friction: f64,
    /// Inertia about the joint J in kg·m², link included (default `0.17`).
    pub inertia: f64,
    /// Mass of the link m in kg (default `0.5`).
    pub mass: f64,
    /// Distance l_c from the joint to the link's centre of mass in m (default `0.2`).
    pub com_distance: f64,
    /// Gravitational acceleration g in m/s² (default `9.81`; not varied).
    pub gravity: f64,
    /// Motor torque constant kt in N·m/A (default `0.0267`).
    pub torque_constant: f64,
    /// Gear ratio n (default `54`; not varied).
    pub gear_ratio: f64,
    /// Relative and absolute local error tolerance of the integrator
    /// (default `1e-11`; final positions are then good to about 1e-10 rad).
    pub tolerance: f64,
}

impl Default for Pendulum {
    fn default() -> Self {
        Pendulum {
            coulomb_friction: 0.19,
            viscous_friction: -0.05,
            torque_friction: 0.22,
            inertia: 0.17,
            mass: 0.5,
            com_distance: 0.2,
            gravity: 9.81,
            torque_constant: 0.0267,
            gear_ratio: 54.0,
            tolerance: 1e-11,
        }
    }
}

/// Indices of the pendulum's parameters in `values`.
mod index {
    pub const MU_C: usize = 0;
    pub const MU_V: usize = 1;
    pub const MU_T: usize = 2;
    pub const J: usize = 3;
    pub const M: usize = 4;
    pub const LC: usize = 5;
    pub const G: usize = 6;
    pub const KT: usize = 7;
    pub const N: usize = 8;
}

const NAMES: [&str; 9] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "mass",
    "com_distance",
    "gravity",
    "torque_constant",
    "gear_ratio",
];

fn check_values(values: &[f64]) -> Result<(), ValidationError> {
    use index::*;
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
    for i in [MU_C, M, LC, G] {
        if values[i] < 0.0 {
            return Err(ValidationError::new(
                NAMES[i],
                format!("{} must be ≥ 0", values[i]),
            ));
        }
    }
    if !(0.0..1.0).contains(&values[MU_T]) {
        return Err(ValidationError::new(
            "torque_friction",
            format!("{} must be in [0, 1)", values[MU_T]),
        ));
    }
    Ok(())
}

impl Pendulum {
    fn values(&self) -> [f64; 9] {
        [
            self.coulomb_friction,
            self.viscous_friction,
            self.torque_friction,
            self.inertia,
            self.mass,
            self.com_distance,
            self.gravity,
            self.torque_constant,
            self.gear_ratio,
        ]
    }

    fn settings(&self) -> Settings {
        Settings {
            // A link that spins for the whole run-out limit needs many steps;
            // it ends in `NoRest`, not in a step limit.
            max_steps: 5_000_000,
            ..Settings::default().with_tolerance(self.tolerance)
        }
    }

    /// The motor constants for these parameter `values`, checked.
    fn motor(values: &[f64]) -> Result<MotorConstants, SimError> {
        if values.len() != NAMES.len() {
            return Err(SimError::InvalidParameter(format!(
                "the pendulum has {} parameters, got {} values",
                NAMES.len(),
                values.len()
            )));
        }
        check_values(values)?;
        Ok(MotorConstants {
            torque_constant: values[index::KT],
            gear_ratio: values[index::N],
        })
    }

    /// The models of the stroke and of the run-out.
    fn models(&self, values: &[f64], actuator: &dyn Actuator) -> Result<(Model, Model), SimError> {
        use index::*;
        let motor = Self::motor(values)?;
        let model = |law: TorqueLaw| Model {
            mu_c: values[MU_C],
            mu_v: values[MU_V],
            mu_t: values[MU_T],
            inertia: values[J],
            mgl: values[M] * values[G] * values[LC],
            gain: law.gain,
            damping: law.damping,
            settings: self.settings(),
        };
        Ok((
            model(actuator.torque_law(&motor)),
            model(actuator.runout_torque_law(&motor)),
        ))
    }
}

equifinal_core::register!(plant "pendulum");

#[typetag::serde(name = "pendulum")]
impl Plant for Pendulum {
    fn joints(&self) -> Vec<Joint> {
        vec![Joint::new("link", "rad")]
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
            Parameter::new("mass", "m", self.mass, "kg", true),
            Parameter::new("com_distance", "l_c", self.com_distance, "m", true),
            Parameter::new("gravity", "g", self.gravity, "m/s²", false),
            Parameter::new("torque_constant", "kt", self.torque_constant, "N·m/A", true),
            Parameter::new("gear_ratio", "n", self.gear_ratio, "1", false),
        ]
    }

    /// `m g l_c sin(goal) / gain`, with the gain of the run-out's torque law.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] if the values are not physical or the
    /// gain is zero.
    /// `(μc + μt·|T|)/|μv|` at the motor torque `T` the command gives:
    /// faster, the friction (μv is negative, as the one-joint arm's) pushes
    /// the link along.
    fn trusted_speed(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        runout: bool,
        command: &[f64],
        speed: &[f64],
    ) -> Option<Joints> {
        use index::*;
        let motor = Self::motor(values).ok()?;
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

    /// Full torque the whole stroke, gravity at its strongest and no
    /// friction: `J·θ̈ ≤ gain·limit + m·g·l_c`, so the travel is at most
    /// `½·(gain·limit + m·g·l_c)/J·t_f²`.
    fn travel_bound(&self, values: &[f64], actuator: &dyn Actuator, task: &Task) -> Option<Joints> {
        use index::*;
        let motor = Self::motor(values).ok()?;
        let torque = actuator.torque_law(&motor).gain * actuator.limit()
            + (values[M] * values[G] * values[LC]).abs();
        let accel = torque / values[J];
        let t = task.stroke_time;
        (accel.is_finite() && accel > 0.0).then(|| Joints::one(0.5 * accel * t * t))
    }

    fn holding_command(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        task: &Task,
    ) -> Result<Joints, SimError> {
        use index::*;
        let motor = Self::motor(values)?;
        let gain = actuator.runout_torque_law(&motor).gain;
        if gain == 0.0 || !gain.is_finite() {
            return Err(SimError::InvalidParameter(format!(
                "the run-out torque law's gain is {gain}: no command can hold the link"
            )));
        }
        let goal = task.goal.first().copied().unwrap_or(0.0);
        Ok(Joints::one(
            values[M] * values[G] * values[LC] * goal.sin() / gain,
        ))
    }

    fn simulate(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Outcome, SimError> {
        simulate::check(signal, task)?;
        let (stroke, runout) = self.models(values, actuator)?;
        simulate::outcome(&stroke, &runout, signal, task)
    }

    fn simulate_with_gradient(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(Outcome, OutcomeGradient)>, SimError> {
        simulate::check(signal, task)?;
        let (stroke, runout) = self.models(values, actuator)?;
        simulate::outcome_with_gradient(&stroke, &runout, signal, task).map(Some)
    }

    fn sample(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        times: &[f64],
    ) -> Result<Vec<State>, SimError> {
        simulate::check(signal, task)?;
        let (stroke, runout) = self.models(values, actuator)?;
        simulate::sample(&stroke, &runout, signal, task, times)
    }

    /// Exact, by dual numbers through every piece, event and the run-out.
    fn rest_position_by_start(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(Outcome, Vec<f64>)>, SimError> {
        simulate::check(signal, task)?;
        let (stroke, runout) = self.models(values, actuator)?;
        let (outcome, d) = simulate::outcome_by_start(&stroke, &runout, signal, task)?;
        Ok(Some((outcome, vec![d])))
    }

    fn validate(&self) -> Result<(), ValidationError> {
        check_values(&self.values())?;
        if !(self.tolerance.is_finite() && self.tolerance >= 1e-14 && self.tolerance <= 1e-3) {
            return Err(ValidationError::new(
                "tolerance",
                format!("{} must be in [1e-14, 1e-3]", self.tolerance),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A drive whose torque does not depend on its command.
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct Dead;

    equifinal_core::register!(actuator "pendulum_test_dead");

    #[typetag::serde(name = "pendulum_test_dead")]
    impl Actuator for Dead {
        fn limit(&self) -> f64 {
            1.0
        }
        fn command_unit(&self) -> &'static str {
            "A"
        }
        fn command_name(&self) -> &'static str {
            "current"
        }
        fn torque_law(&self, _motor: &MotorConstants) -> TorqueLaw {
            TorqueLaw {
                gain: 0.0,
                damping: 0.0,
            }
        }
        fn validate(&self) -> Result<(), ValidationError> {
            Ok(())
        }
    }

    #[test]
    fn no_holding_command_without_gain() {
        let p = Pendulum::default();
        let values = p.values();
        let err = p
            .holding_command(&values, &Dead, &Task::default())
            .unwrap_err();
        assert!(matches!(err, SimError::InvalidParameter(m) if m.contains("gain is 0")));
    }

    #[test]
    fn parameters_are_the_fields_in_order() {
        let p = Pendulum::default();
        let params = p.parameters();
        let names: Vec<&str> = params.iter().map(|q| q.name.as_str()).collect();
        assert_eq!(names, NAMES);
        let nominal: Vec<f64> = params.iter().map(|q| q.nominal).collect();
        assert_eq!(nominal, p.values());
        let text = r#"{"type":"pendulum","mass":0.7}"#;
        let plant: Box<dyn Plant> = serde_json::from_str(text).unwrap();
        assert_eq!(plant.parameters()[index::M].nominal, 0.7);
        assert!(
            serde_json::from_str::<Box<dyn Plant>>(r#"{"type":"pendulum","masss":1}"#).is_err()
        );
    }

    #[test]
    fn runaway_speed_is_where_the_energy_rate_turns_positive() {
        let (_, m) = Pendulum::default()
            .models(
                &Pendulum::default().values(),
                &equifinal_core::Current::default(),
            )
            .unwrap();
        // Zero command: friction −μc − μv v turns positive at μc/|μv|.
        let v = m.runaway_speed(1.0, 0.0).unwrap();
        assert!((v - 0.19 / 0.05).abs() < 1e-12, "{v}");
        // Pushed along: positive from standstill.
        assert_eq!(m.runaway_speed(1.0, 1.0), Some(0.0));
        // Positive viscous friction: bounded speed, no runaway.
        let damped = Model { mu_v: 0.05, ..m };
        assert_eq!(damped.runaway_speed(1.0, 0.0), None);
    }

    /// The default tolerance gives final positions within about 1e-10 rad
    /// of a 100 times tighter integration, over random profiles.
    #[test]
    fn default_tolerance_gives_final_positions_to_1e_10() {
        let loose = Pendulum::default();
        let tight = Pendulum {
            tolerance: 1e-13,
            ..loose.clone()
        };
        let values = loose.values();
        let drive = equifinal_core::Current::default();
        let task = Task::default();
        let hold = loose.holding_command(&values, &drive, &task).unwrap();
        let mut worst = 0.0f64;
        let mut x = 0.37f64;
        let mut compared = 0;
        for case in 0..40 {
            let levels: Vec<f64> = (0..10)
                .map(|_| {
                    x = (x * 3.9 * (1.0 - x)).clamp(1e-6, 1.0 - 1e-6); // logistic map
                    2.0 * x - 1.0 + if case % 2 == 0 { 0.6 } else { 0.0 }
                })
                .collect();
            let mut signal = Signal::piecewise_constant(1.0, &levels);
            signal.hold = hold.clone();
            let (Ok(a), Ok(b)) = (
                loose.simulate(&values, &drive, &signal, &task),
                tight.simulate(&values, &drive, &signal, &task),
            ) else {
                continue;
            };
            compared += 1;
            worst = worst.max((a.rest_position[0] - b.rest_position[0]).abs());
        }
        assert!(compared > 20, "{compared} compared");
        assert!(worst < 2e-10, "worst {worst:e}");
    }

    /// A link that comes to rest exactly at the end of the stroke, slipping
    /// mode and all, is judged by eq. 3 when the run-out starts: under the
    /// holding command at the goal it sticks there, as it would after a
    /// stop inside a piece (it used to slip on and rest at 0.26 rad).
    #[test]
    fn a_stop_at_the_end_of_the_stroke_sticks_under_the_holding_command() {
        let p = Pendulum::default();
        let values = p.values();
        let drive = equifinal_core::Current::default();
        let task = Task {
            start: Joints::one(-0.5),
            goal: Joints::one(0.5),
            ..Task::default()
        };
        // Found by the cycles study's search: its nominal motion ends at
        // the goal with ω = 0 exactly at t_f.
        let levels = [
            2.0,
            2.0,
            -0.5423017230620653,
            -2.0,
            0.33140752119914657,
            0.47556590162674195,
            0.6467377419573396,
            2.0,
            -0.5633720801315131,
            -0.21036071580521037,
        ];
        let mut signal = Signal::piecewise_constant(1.0, &levels);
        signal.hold = p.holding_command(&values, &drive, &task).unwrap();
        let o = p.simulate(&values, &drive, &signal, &task).unwrap();
        assert_eq!(o.end_of_stroke.speed[0], 0.0);
        assert!((o.end_of_stroke.position[0] - 0.5).abs() < 1e-12);
        assert_eq!(o.rest_position[0], o.end_of_stroke.position[0]);
        assert_eq!(o.rest_time, 1.0);
    }

    /// The exact derivative of the rest angle by the start angle matches
    /// central differences of the simulation (h = 1e-4 rad), for the
    /// nominal model and a heavier link, on several profiles.
    #[test]
    fn rest_by_start_matches_central_differences() {
        let p = Pendulum::default();
        let drive = equifinal_core::Current::default();
        let task = Task {
            start: Joints::one(-0.5),
            goal: Joints::one(0.5),
            ..Task::default()
        };
        let hold = p.holding_command(&p.values(), &drive, &task).unwrap();
        let mut checked = 0;
        for (case, levels) in [
            vec![1.5, 1.2, 0.8, 0.5, 0.3, 0.2, 0.3, 0.5, 0.6, 0.6],
            vec![1.0, 1.0, 0.2, -0.4, 0.9, 0.6],
            vec![0.7, 0.1, -0.6, 0.4],
        ]
        .into_iter()
        .enumerate()
        {
            let mut signal = Signal::piecewise_constant(1.0, &levels);
            signal.hold = hold.clone();
            for inertia in [0.17, 0.204] {
                let mut values = p.values();
                values[index::J] = inertia;
                let rest = |start: f64| {
                    let t = Task {
                        start: Joints::one(start),
                        ..task.clone()
                    };
                    p.simulate(&values, &drive, &signal, &t)
                        .unwrap()
                        .rest_position[0]
                };
                let (o, d) = p
                    .rest_position_by_start(&values, &drive, &signal, &task)
                    .unwrap()
                    .unwrap();
                assert_eq!(o, p.simulate(&values, &drive, &signal, &task).unwrap());
                let h = 1e-4;
                let fd = (rest(-0.5 + h) - rest(-0.5 - h)) / (2.0 * h);
                assert!(
                    (d[0] - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                    "case {case}, J = {inertia}: exact {} vs differences {fd}",
                    d[0]
                );
                checked += 1;
            }
        }
        assert_eq!(checked, 6);
    }
}
