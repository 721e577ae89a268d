//! Optimisers for equifinal: every one implements
//! [`Solver`](equifinal_core::Solver) and sees the problem only as an
//! [`Nlp`](equifinal_core::Nlp) (`f(z)`, `c(z) = 0`, box bounds, gradients).
//!
//! - [`Sqp`]: damped-BFGS sequential quadratic programming; each step is a
//!   convex QP, solved by a dense active-set method warm-started from the
//!   previous step's active set when that verifies, else by clarabel.
//! - [`NelderMead`] and [`CmaEs`]: derivative-free direct searches inside an
//!   augmented-Lagrangian loop, finished by a Gauss–Newton feasibility polish.
//! - [`Newton`]: Newton's method for square systems `c(z) = 0` (the
//!   Table IV grid's nominal solve).
//! - [`BasinHopping`]: any of them restarted from perturbations of its best
//!   point, for landscapes of many nearby local minima.
//!
//! and the search strategies ([`Search`](equifinal_core::Search)) that run a
//! solver from several starts:
//!
//! - [`MultiStart`]: many seeded starts, in parallel with rayon,
//!   bit-identical on any thread count.
//! - [`Elite`]: a multi-start whose best few starts are continued by a
//!   second solver (basin hopping, by default).
//! - [`SingleRun`] (`none`): one run from the initial guess.
//!
//! Every solver and search is registered with typetag, so a recipe names it:
//!
//! ```
//! use equifinal_core::{Search, Solver};
//! let s: Box<dyn Solver> =
//!     serde_json::from_str(r#"{"type":"basin_hopping","hops":3,"inner":{"type":"sqp"}}"#).unwrap();
//! assert!(s.validate().is_ok());
//! let s: Box<dyn Search> = serde_json::from_str(r#"{"type":"elite","starts":8,"keep":2}"#).unwrap();
//! assert!(s.validate().is_ok());
//! ```
//!
//! and every run is a pure function of `(nlp, z0, seed)`:
//!
//! ```
//! use equifinal_core::{Nlp, NlpError, Solver};
//! use equifinal_solvers::Sqp;
//!
//! /// Minimise (z0 − 1)² + (z1 − 2)² subject to z0 + z1 = 1.
//! struct Example;
//! impl Nlp for Example {
//!     fn dim(&self) -> usize { 2 }
//!     fn constraint_count(&self) -> usize { 1 }
//!     fn bounds(&self) -> (Vec<f64>, Vec<f64>) { (vec![-10.0; 2], vec![10.0; 2]) }
//!     fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
//!         c[0] = z[0] + z[1] - 1.0;
//!         Ok((z[0] - 1.0).powi(2) + (z[1] - 2.0).powi(2))
//!     }
//!     fn eval_with_gradient(&self, z: &[f64], c: &mut [f64], g: &mut [f64], j: &mut [f64])
//!         -> Result<f64, NlpError> {
//!         g[0] = 2.0 * (z[0] - 1.0);
//!         g[1] = 2.0 * (z[1] - 2.0);
//!         j.copy_from_slice(&[1.0, 1.0]);
//!         self.eval(z, c)
//!     }
//! }
//!
//! let r = Sqp::default().minimise(&Example, &[0.0, 0.0], 0);
//! assert!(r.converged());
//! assert!((r.z[0] - 0.0).abs() < 1e-8 && (r.z[1] - 1.0).abs() < 1e-8);
//! ```
#![warn(missing_docs)]

mod augmented;
mod basin_hopping;
mod certificate;
mod cma_es;
mod counted;
mod elite;
mod linalg;
mod multi_start;
mod nelder_mead;
mod newton;
mod polish;
mod qp;
mod single;
mod sqp;

#[cfg(test)]
mod testing;

pub use augmented::AugmentedLagrangian;
pub use basin_hopping::BasinHopping;
pub use certificate::{FirstOrder, SAMPLE_RADIUS, first_order, sampled_first_order};
pub use cma_es::CmaEs;
pub use elite::Elite;
pub use multi_start::{MultiStart, Prune};
pub use nelder_mead::NelderMead;
pub use newton::Newton;
pub use polish::Polish;
pub use single::SingleRun;
pub use sqp::Sqp;
