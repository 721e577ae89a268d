//! DC-motor drives: a current drive and a voltage drive. They suit any
//! plant driven by a geared DC motor, so they live here, not in a plant's crate.

use crate::{Actuator, MotorConstants, TorqueLaw, ValidationError};
use serde::{Deserialize, Serialize};

fn positive(name: &str, v: f64) -> Result<(), ValidationError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ValidationError::new(
            name,
            format!("{v} must be finite and > 0"),
        ))
    }
}

/// A current drive (the paper's): joint torque `T = n·kt·I`, `|I| ≤ max_current`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Current {
    /// Current limit in A (default `2.0`, the paper's I_max).
    pub max_current: f64,
}

impl Default for Current {
    fn default() -> Self {
        Current { max_current: 2.0 }
    }
}

crate::register!(actuator "current");

#[typetag::serde(name = "current")]
impl Actuator for Current {
    fn limit(&self) -> f64 {
        self.max_current
    }
    fn command_unit(&self) -> &'static str {
        "A"
    }
    fn command_name(&self) -> &'static str {
        "current"
    }
    fn torque_law(&self, motor: &MotorConstants) -> TorqueLaw {
        TorqueLaw {
            gain: motor.gear_ratio * motor.torque_constant,
            damping: 0.0,
        }
    }
    fn validate(&self) -> Result<(), ValidationError> {
        positive("max_current", self.max_current)
    }
}

/// A voltage drive: a DC motor with terminal resistance R and back-EMF
/// constant equal to kt (SI), so `T = n·kt·(V − n·kt·ω)/R`, `|V| ≤ max_voltage`.
///
/// The defaults are the Maxon RE30 60 W motor with the 24 V winding, the
/// motor class of the paper's arm: terminal resistance 0.611 Ω and nominal
/// voltage 24 V (its torque constant, 25.9 mN·m/A, is the nearest catalogue
/// winding to the paper's identified 26.7 mN·m/A). Inductance is neglected:
/// its time constant (about 0.1 ms) is far below the 0.1 s set-point spacing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Voltage {
    /// Terminal resistance in Ω (default `0.611`).
    pub resistance: f64,
    /// Voltage limit in V (default `24.0`).
    pub max_voltage: f64,
    /// What the drive does after the stroke (default `brake`).
    pub runout: AfterStroke,
}

/// What a voltage drive does after the stroke, while the arm runs out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterStroke {
    /// Holds 0 V across the motor: the back-EMF drives a braking current,
    /// `T = −(n·kt)²/R · ω`.
    #[default]
    Brake,
    /// Switches the bridge off: no current flows (the back-EMF stays below
    /// the supply, so the free-wheeling diodes never conduct) and the arm
    /// coasts on friction alone.
    Coast,
}

impl Default for Voltage {
    fn default() -> Self {
        Voltage {
            resistance: 0.611,
            max_voltage: 24.0,
            runout: AfterStroke::Brake,
        }
    }
}

crate::register!(actuator "voltage");

#[typetag::serde(name = "voltage")]
impl Actuator for Voltage {
    fn limit(&self) -> f64 {
        self.max_voltage
    }
    fn command_unit(&self) -> &'static str {
        "V"
    }
    fn command_name(&self) -> &'static str {
        "voltage"
    }
    fn torque_law(&self, motor: &MotorConstants) -> TorqueLaw {
        let k = motor.gear_ratio * motor.torque_constant;
        TorqueLaw {
            gain: k / self.resistance,
            damping: k * k / self.resistance,
        }
    }
    fn runout_torque_law(&self, motor: &MotorConstants) -> TorqueLaw {
        let law = self.torque_law(motor);
        match self.runout {
            AfterStroke::Brake => law,
            AfterStroke::Coast => TorqueLaw {
                damping: 0.0,
                ..law
            },
        }
    }
    fn validate(&self) -> Result<(), ValidationError> {
        positive("resistance", self.resistance)?;
        positive("max_voltage", self.max_voltage)
    }
}
