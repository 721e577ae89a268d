//! The fixed commands and problems of `benches/simulate.rs`, shared with
//! `examples/evaluation_cost.rs` (which counts their instructions), so that
//! both measure the same evaluation.

use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::arm2dof::Arm2Dof;
use equifinal::core::{Parameterisation, PiecewiseConstant, Problem, Rms, Spline, Task};

/// A feasible-looking profile with a reversal and a stop in it.
pub const PROFILE: [f64; 10] = [1.5, 0.8, -0.3, 0.5, 1.0, -1.2, 0.4, -0.6, 0.2, -0.1];

/// Shoulder then elbow, 10 set points each: pushes, reversals and stops.
pub const TWO_LINK_PROFILE: [f64; 20] = [
    1.2, 0.8, 0.3, -0.2, -0.6, -0.9, 0.4, -0.3, 0.2, -0.1, //
    0.6, 0.4, -0.2, 0.3, -0.5, 0.2, -0.3, 0.1, 0.0, -0.1,
];

/// Ten control points of a clamped cubic B-spline (7 intervals, the
/// parameterisation of `experiments/table2-spline.toml`): a push, a
/// reversal and a stop, as in `PROFILE`.
pub const SPLINE_PROFILE: [f64; 10] = [1.5, 1.2, -0.4, 0.6, 1.1, -1.3, 0.5, -0.7, 0.3, -0.1];

/// Twenty control points (17 intervals, `experiments/table2-spline-fine.toml`).
pub const SPLINE_FINE_PROFILE: [f64; 20] = [
    1.5, 1.4, 0.9, -0.3, -0.5, 0.4, 0.9, 1.0, -0.6, -1.3, //
    -0.8, 0.5, 0.4, -0.2, -0.7, 0.2, 0.3, -0.1, 0.05, -0.1,
];

/// The two-link arm, 10 set points per joint, the shoulder's Coulomb
/// friction varied.
pub fn two_link() -> Problem {
    Problem::new(
        Arm2Dof::default_task(),
        Box::new(Arm2Dof::default()),
        Box::new(Current::default()),
        Box::new(PiecewiseConstant { segments: 10 }),
        Box::new(Rms::default()),
        &["coulomb_friction_1"],
    )
    .expect("valid problem")
}

/// The one-joint arm under `parameterisation`, its Coulomb friction varied.
fn one_joint(parameterisation: Box<dyn Parameterisation>) -> Problem {
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current::default()),
        parameterisation,
        Box::new(Rms::default()),
        &["coulomb_friction"],
    )
    .expect("valid problem")
}

/// The one-joint arm with 10 set points.
pub fn problem() -> Problem {
    one_joint(Box::new(PiecewiseConstant { segments: 10 }))
}

/// The one-joint arm with a cubic spline of `knots` intervals.
pub fn spline_problem(knots: usize) -> Problem {
    one_joint(Box::new(Spline { knots, degree: 3 }))
}
