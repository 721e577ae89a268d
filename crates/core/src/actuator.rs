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
///
/// Not a trait: the plain value an [`Actuator`] hands a [`Plant`](crate::Plant)
/// from [`Actuator::torque_law`] (during the stroke) and
/// [`Actuator::runout_torque_law`] (after it). A plant asks for it with its
/// own motor constants (which may be varied parameters) inside each
/// simulation and builds its equations of motion from `gain` and `damping`.
///
/// ```
/// use equifinal_core::TorqueLaw;
/// let law = TorqueLaw { gain: 2.0, damping: 0.5 };
/// assert_eq!(law.torque(1.0, 2.0), 1.0); // 2·1 − 0.5·2
/// ```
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
///
/// # Who calls it
///
/// - [`Actuator::validate`] is called once when a recipe loads and again by
///   [`Problem::new`](crate::Problem::new) for each case.
/// - The [`Problem`](crate::Problem) reads [`Actuator::limit`]: when it is
///   built (the holding command must lie within it; the error message names
///   [`Actuator::command_name`] and [`Actuator::command_unit`]), for
///   [`Problem::bounds`](crate::Problem::bounds) and
///   [`Problem::initial_guess`](crate::Problem::initial_guess) (through
///   [`Parameterisation::bounds`](crate::Parameterisation::bounds) and
///   [`Parameterisation::initial_guess`](crate::Parameterisation::initial_guess)),
///   and for the step of finite differences.
/// - The [`Plant`](crate::Plant) receives the actuator in every call
///   ([`Plant::holding_command`](crate::Plant::holding_command),
///   [`Plant::simulate`](crate::Plant::simulate), ...) and asks it for
///   [`Actuator::torque_law`] and [`Actuator::runout_torque_law`] with the
///   motor constants of the parameter values it simulates. The actuator
///   never sees the signal.
///
/// # Example
///
/// ```
/// use equifinal_core::{Actuator, AfterStroke, Current, MotorConstants, Voltage};
/// let motor = MotorConstants { torque_constant: 0.03, gear_ratio: 10.0 };
/// let current = Current::default();
/// assert_eq!((current.limit(), current.command_unit()), (2.0, "A"));
/// assert_eq!(current.torque_law(&motor).damping, 0.0);
/// let coast = Voltage { runout: AfterStroke::Coast, ..Voltage::default() };
/// assert!(coast.torque_law(&motor).damping > 0.0); // back-EMF brakes the stroke
/// assert_eq!(coast.runout_torque_law(&motor).damping, 0.0); // and not the run-out
/// ```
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
