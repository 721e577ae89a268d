//! Actuators: how a command (current, voltage) becomes joint torque.

use std::fmt::Debug;

use crate::ValidationError;

/// The electrical constants of a geared DC motor that an actuator needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorConstants {
    /// Motor torque constant k_t in N·m/A (equal to the back-EMF constant in V·s/rad).
    pub torque_constant: f64,
    /// Gear ratio n from motor to joint (joint torque = n · motor torque).
    pub gear_ratio: f64,
}

/// Joint torque as an affine function of command `u` and joint speed `ω`:
/// `T = gain · u − damping · ω`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TorqueLaw {
    /// Torque per unit command (N·m per A or per V).
    pub gain: f64,
    /// Electrical damping in N·m·s/rad (zero for a current drive).
    pub damping: f64,
}

impl TorqueLaw {
    /// Joint torque for command `u` at joint speed `omega`.
    pub fn torque(&self, u: f64, omega: f64) -> f64 {
        self.gain * u - self.damping * omega
    }
}

/// A drive that turns a command signal into joint torque.
///
/// Its command limit is the solver's box: every command value a
/// parameterisation produces stays within `±limit()`.
///
/// An implementation derives `Clone` (which gives the `DynClone`
/// supertrait), so a `Box<dyn Actuator>` clones without serialising.
#[typetag::serde(tag = "type")]
pub trait Actuator: Debug + Send + Sync + dyn_clone::DynClone {
    /// Largest command magnitude, in [`Actuator::command_unit`]s.
    fn limit(&self) -> f64;
    /// Unit of the command, e.g. `A` or `V`.
    fn command_unit(&self) -> &'static str;
    /// Name of the command quantity, e.g. `current` or `voltage`.
    fn command_name(&self) -> &'static str;
    /// The torque law for a motor with these constants.
    fn torque_law(&self, motor: &MotorConstants) -> TorqueLaw;
    /// The torque law of the run-out after the stroke, when the command is
    /// zero: by default the stroke's (a voltage drive held at 0 V brakes
    /// through the back-EMF); a drive switched off after the stroke has no
    /// electrical damping.
    fn runout_torque_law(&self, motor: &MotorConstants) -> TorqueLaw {
        self.torque_law(motor)
    }
    /// Checks every setting; the error names the field and gives its value.
    fn validate(&self) -> Result<(), ValidationError>;
}

// `Box<dyn Actuator>: Clone`, through each type's own `Clone`.
dyn_clone::clone_trait_object!(Actuator);
