//! equifinal: robust feedforward control. Finds command signals whose final
//! position stays on target when the model's friction, inertia or motor
//! constant is wrong.
//!
//! This facade re-exports the framework's crates:
//!
//! - [`core`]: the traits (plant, actuator, parameterisation, objective,
//!   solver) and the problem they assemble;
//! - [`arm1dof`]: the paper's one-DOF arm with its exact simulation.
#![warn(missing_docs)]

pub use equifinal_arm1dof as arm1dof;
pub use equifinal_core as core;
