//! Repeated motions (`[study] type = "cycles"`): a there-and-back stroke
//! repeated with the same feedforward, each stroke starting at rest where
//! the previous one ended.
//!
//! For each profile (stored in a results file, or optimised here with or
//! without the contraction term) and each model (the nominal one and each
//! studied parameter off by each variation) the study simulates `cycles`
//! cycles — the forward command, then its negation ([`negated`]), another
//! profile's negation, or a stored back stroke of the reversed task — and
//! records where every stroke came to rest. It computes the cycle's return
//! map `P` (start of a cycle ↦ start of the next) and its derivative `P′`
//! at the task's start and after the last cycle, exactly where the plant
//! provides [`Plant::rest_position_by_start`](equifinal_core::Plant::rest_position_by_start)
//! and checked against central differences, and, for one joint, the fixed
//! point of `P` by Newton's method.
//!
//! The contraction term ([`Contracting`]) adds `w · C(z)` to the recipe's
//! objective's surrogate, `C` the mean over the objective's variants of
//! `‖P′‖²_F` at the start ([`contraction`]); a profile with `contraction =
//! w` is optimised with it by the recipe's search and solver (or one solver
//! run from an earlier profile, `from`).
//!
//! The book's chapter `repeated-motions.md` has the results for the three
//! plants.
#![warn(missing_docs)]

mod contract;
mod cycle;
mod figure;
mod study;

pub use contract::{Contracting, contraction, contraction_of};
pub use cycle::{Cycle, DIFFERENCE_STEP, MapPoint, Run, matmul, negated, spectral_radius};
pub use study::{
    Behaviour, CANCELS, CONVERGING, Cycles, CyclesResults, KIND, MAX_CYCLES, ModelCycles, NEUTRAL,
    Profile, ProfileResult, ProfileSource, SETTLED, SMOOTH,
};
