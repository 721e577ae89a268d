//! equifinal: robust feedforward control. Finds command signals whose final
//! position stays on target when the model's friction, inertia or motor
//! constant is wrong.
//!
//! This facade re-exports the framework's crates:
//!
//! - [`core`]: the traits (plant, actuator, parameterisation, objective,
//!   solver) and the problem they assemble;
//! - [`solvers`]: SQP, Nelder–Mead, CMA-ES and multi-start;
//! - [`recipe`]: TOML recipes, runs and results files;
//! - [`dispersion`]: the `monte_carlo` study, profiles judged on seeded
//!   parameter draws;
//! - [`arm1dof`]: the paper's one-DOF arm with its exact simulation;
//! - [`arm2dof`]: a planar two-link arm with stick-slip friction on both
//!   joints;
//! - [`pendulum`]: one link under gravity, integrated, held at the goal;
//! - [`cli`]: the `equifinal` command line, callable from a plugin author's
//!   own binary.
#![warn(missing_docs)]

pub mod cli;

pub use equifinal_arm1dof as arm1dof;
pub use equifinal_arm2dof as arm2dof;
pub use equifinal_core as core;
pub use equifinal_dispersion as dispersion;
pub use equifinal_pendulum as pendulum;
pub use equifinal_recipe as recipe;
pub use equifinal_solvers as solvers;

/// Names every plugin crate of this repository, so their typetag
/// registrations are linked into any binary that calls [`cli::main`].
fn link_plugins() {
    use equifinal_arm1dof as _;
    use equifinal_arm2dof as _;
    use equifinal_cycles as _;
    use equifinal_dispersion as _;
    use equifinal_pendulum as _;
    use equifinal_rig as _;
    use equifinal_solvers as _;
}
