//! The plant: a mass sliding on a rough rail, pushed by a linear motor.
//!
//! `m·v' = F − F_c·sign(v) − d·v` while sliding, and the mass sticks while
//! `|F| ≤ F_c`. With a piecewise-constant command the motion between events
//! has a closed form, so the simulation is exact; it provides no
//! derivatives, so solvers fall back to finite differences.

use equifinal::core::autodiff::{phi1, phi2};
use equifinal::core::{
    Actuator, Joint, Joints, MotorConstants, Outcome, Parameter, Plant, Signal, SimError, State,
    Task, ValidationError,
};
use serde::{Deserialize, Serialize};

/// A mass on a rough rail, pushed by a linear motor (force constant in N/A).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SlidingMass {
    /// Moving mass in kg (default `2.0`).
    pub mass: f64,
    /// Coulomb friction force in N (default `1.5`).
    pub friction_force: f64,
    /// Motor force constant in N/A (default `5.0`).
    pub force_constant: f64,
}

impl Default for SlidingMass {
    fn default() -> Self {
        SlidingMass {
            mass: 2.0,
            friction_force: 1.5,
            force_constant: 5.0,
        }
    }
}

/// The state of the mass: position (m), speed (m/s), stuck or sliding.
#[derive(Debug, Clone, Copy)]
struct Mass {
    x: f64,
    v: f64,
    stuck: bool,
}

/// One parameter variant: `F = gain·u − damping·v`.
struct Model {
    mass: f64,
    friction: f64,
    gain: f64,
    damping: f64,
}

impl Model {
    /// Advances by `duration` (may be infinite) under command `u`; returns
    /// the time into the step at which the mass came to rest, if it did.
    fn advance(&self, s: &mut Mass, u: f64, duration: f64) -> Option<f64> {
        let force = self.gain * u;
        let mut elapsed = 0.0;
        loop {
            if s.stuck {
                if force.abs() <= self.friction {
                    return Some(elapsed); // static friction holds it
                }
                s.stuck = false; // breakaway
            }
            let remaining = duration - elapsed;
            if remaining <= 0.0 {
                return None;
            }
            // v' = a + b·v on this branch (direction fixed).
            let dir = if s.v != 0.0 {
                s.v.signum()
            } else {
                force.signum()
            };
            let a = (force - dir * self.friction) / self.mass;
            let b = -self.damping / self.mass;
            let accel = a + b * s.v;
            // Time to reach v = 0, if the mass is decelerating towards it.
            let stop = if s.v != 0.0 && accel * s.v < 0.0 {
                let delta = -s.v / accel;
                Some(if b == 0.0 {
                    delta
                } else {
                    (b * delta).ln_1p() / b
                })
            } else {
                None
            };
            let t = match stop {
                Some(t) if t < remaining => t,
                _ if remaining.is_infinite() => return None, // never stops
                _ => remaining,
            };
            s.x += s.v * t + accel * t * t * phi2(b * t);
            s.v += accel * t * phi1(b * t);
            elapsed += t;
            if stop.is_some_and(|ts| ts == t) {
                s.v = 0.0;
                s.stuck = true; // the stick test runs at the top of the loop
            }
        }
    }
}

impl SlidingMass {
    /// The model during the stroke or, with `after_stroke`, during the
    /// run-out (a drive may change its torque law then, e.g. switch off).
    fn model(
        values: &[f64],
        actuator: &dyn Actuator,
        after_stroke: bool,
    ) -> Result<Model, SimError> {
        if values.len() != 3 || values.iter().any(|v| !v.is_finite()) || values[0] <= 0.0 {
            return Err(SimError::InvalidParameter(format!("bad values {values:?}")));
        }
        let motor = MotorConstants {
            torque_constant: values[2],
            gear_ratio: 1.0,
        };
        let law = if after_stroke {
            actuator.runout_torque_law(&motor)
        } else {
            actuator.torque_law(&motor)
        };
        Ok(Model {
            mass: values[0],
            friction: values[1],
            gain: law.gain,
            damping: law.damping,
        })
    }
}

fn check(signal: &Signal) -> Result<(), SimError> {
    if signal.degree() > 0 || signal.channels != 1 || !signal.is_consistent() {
        return Err(SimError::Unsupported(
            "the sliding mass takes a one-channel, piecewise-constant command".into(),
        ));
    }
    Ok(())
}

equifinal::core::register!(plant "sliding_mass");

#[typetag::serde(name = "sliding_mass")]
impl Plant for SlidingMass {
    fn joints(&self) -> Vec<Joint> {
        vec![Joint::new("slide", "m")]
    }

    fn parameters(&self) -> Vec<Parameter> {
        let p = |name: &str, symbol: &str, nominal, unit: &str| Parameter {
            name: name.into(),
            symbol: symbol.into(),
            nominal,
            unit: unit.into(),
            may_vary: true,
        };
        vec![
            p("mass", "m", self.mass, "kg"),
            p("friction_force", "F_c", self.friction_force, "N"),
            p("force_constant", "k_f", self.force_constant, "N/A"),
        ]
    }

    fn simulate(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Outcome, SimError> {
        check(signal)?;
        let model = Self::model(values, actuator, false)?;
        let mut s = Mass {
            x: task.start[0],
            v: 0.0,
            stuck: true,
        };
        for k in 0..signal.pieces() {
            let h = signal.breaks[k + 1] - signal.breaks[k];
            model.advance(&mut s, signal.coefficients[k], h);
        }
        let end = State::one(s.x, s.v);
        let rest = Self::model(values, actuator, true)?
            // After the stroke the command is the holding command (zero here:
            // nothing pushes a mass at rest on a level rail).
            .advance(&mut s, signal.hold[0], f64::INFINITY)
            .filter(|&t| t <= task.runout.max_duration)
            .ok_or(SimError::NoRest {
                max_duration: task.runout.max_duration,
            })?;
        Ok(Outcome {
            end_of_stroke: end.clone(),
            // No stop-branch continuation here: constraints see the true state.
            constraint_state: end,
            rest_position: Joints::one(s.x),
            rest_time: signal.duration() + rest,
        })
    }

    fn sample(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        times: &[f64],
    ) -> Result<Vec<State>, SimError> {
        check(signal)?;
        let (model, runout) = (
            Self::model(values, actuator, false)?,
            Self::model(values, actuator, true)?,
        );
        let mut s = Mass {
            x: task.start[0],
            v: 0.0,
            stuck: true,
        };
        let mut t = 0.0;
        let mut out = vec![];
        for &ts in times {
            while t < ts {
                let k = signal.breaks.partition_point(|&b| b <= t).saturating_sub(1);
                let (u, end, m) = if t < signal.duration() {
                    (signal.coefficients[k], signal.breaks[k + 1], &model)
                } else {
                    (signal.hold[0], f64::INFINITY, &runout)
                };
                let to = ts.min(end);
                m.advance(&mut s, u, to - t);
                t = to;
            }
            out.push(State::one(s.x, s.v));
        }
        Ok(out)
    }

    fn validate(&self) -> Result<(), ValidationError> {
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return Err(ValidationError::new(
                "mass",
                format!("{} must be finite and > 0", self.mass),
            ));
        }
        if !(self.friction_force.is_finite() && self.friction_force >= 0.0) {
            return Err(ValidationError::new(
                "friction_force",
                format!("{} must be finite and ≥ 0", self.friction_force),
            ));
        }
        if !self.force_constant.is_finite() || self.force_constant <= 0.0 {
            return Err(ValidationError::new(
                "force_constant",
                format!("{} must be finite and > 0", self.force_constant),
            ));
        }
        Ok(())
    }
}
