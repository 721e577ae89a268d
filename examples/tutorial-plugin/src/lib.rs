//! The equifinal book's tutorial plugin: a sliding mass with Coulomb
//! friction (the plant) and a mean-absolute-error objective.
#![warn(missing_docs)]

pub mod objective;
pub mod plant;

pub use objective::MeanAbsolute;
pub use plant::SlidingMass;
