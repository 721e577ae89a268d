//! The augmented-Lagrangian outer loop that lets a box-constrained direct
//! search meet equality constraints, finished by the feasibility polish.

use equifinal_core::{SolveReport, Status};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::counted::{Best, Counted, Point};
use crate::polish::Polish;
use crate::sqp::positive;

/// Settings of the augmented-Lagrangian loop around a direct search: each
/// outer iteration minimises `f + λᵀc + ½ρ‖c‖²` over the box, then sets
/// `λ ← λ + ρc` and grows `ρ` when `max |c_i|` did not fall enough.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentedLagrangian {
    /// Largest number of outer iterations (default `15`).
    pub max_outer_iterations: usize,
    /// Initial penalty ρ, in the objective's units per squared constraint
    /// unit (default `10`).
    pub initial_penalty: f64,
    /// Factor on ρ when `max |c_i|` fell by less than `required_decrease` (default `10`).
    pub penalty_growth: f64,
    /// Fraction `max |c_i|` must fall to per outer iteration to keep ρ (default `0.25`).
    pub required_decrease: f64,
    /// Largest penalty ρ (default `1e10`).
    pub max_penalty: f64,
    /// `max |c_i|` at which the outer loop stops and hands over to the
    /// polish, in the constraints' units (default `1e-6`).
    pub tolerance: f64,
    /// Points tried halfway closer each to the centre of the box when the
    /// start cannot be evaluated (default `5`).
    pub start_retries: usize,
}

impl Default for AugmentedLagrangian {
    fn default() -> Self {
        AugmentedLagrangian {
            max_outer_iterations: 15,
            initial_penalty: 10.0,
            penalty_growth: 10.0,
            required_decrease: 0.25,
            max_penalty: 1e10,
            tolerance: 1e-6,
            start_retries: 5,
        }
    }
}

impl AugmentedLagrangian {
    /// Checks every setting; the message names the field and its value.
    pub fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        if self.max_outer_iterations == 0 {
            return Err(equifinal_core::ValidationError::new(
                "max_outer_iterations",
                "0 must be at least 1",
            ));
        }
        positive("initial_penalty", self.initial_penalty)?;
        positive("max_penalty", self.max_penalty)?;
        positive("tolerance", self.tolerance)?;
        if !(self.penalty_growth.is_finite() && self.penalty_growth > 1.0) {
            return Err(equifinal_core::ValidationError::new(
                "penalty_growth",
                format!("{} must be finite and > 1", self.penalty_growth),
            ));
        }
        if !(self.required_decrease > 0.0 && self.required_decrease < 1.0) {
            return Err(equifinal_core::ValidationError::new(
                "required_decrease",
                format!("{} must be in (0, 1)", self.required_decrease),
            ));
        }
        Ok(())
    }
}

/// What one box-constrained direct search returned.
pub(crate) struct SearchResult {
    /// Best point found.
    pub x: Vec<f64>,
    /// Iterations of the search's main loop.
    pub iterations: usize,
    /// Whether its own stopping test (not the budget) ended it.
    pub converged: bool,
    /// Its final step size, relative to each variable's width.
    pub step: f64,
}

/// A derivative-free minimiser of a function over a box.
pub(crate) trait BoxSearch {
    /// Minimises `f` (`+∞` where undefined) over `[lb, ub]` from `x0`, with
    /// initial step `step` relative to `width`, drawing randomness from `rng`.
    #[allow(clippy::too_many_arguments)]
    fn search(
        &self,
        f: &mut dyn FnMut(&[f64]) -> f64,
        lb: &[f64],
        ub: &[f64],
        width: &[f64],
        x0: &[f64],
        step: f64,
        rng: &mut ChaCha8Rng,
    ) -> SearchResult;
    /// The initial step, relative to each variable's width.
    fn initial_step(&self) -> f64;
    /// The step size below which a search counts as converged.
    fn min_step(&self) -> f64;
}

/// Width of each variable for step sizes: the bound range where finite,
/// else `2 (1 + |x0_i|)`.
fn widths(cn: &Counted, x0: &[f64]) -> Vec<f64> {
    (0..cn.n)
        .map(|i| {
            let w = cn.ub[i] - cn.lb[i];
            if w.is_finite() {
                w
            } else {
                2.0 * (1.0 + x0[i].abs())
            }
        })
        .collect()
}

/// Runs `search` inside the augmented-Lagrangian loop, then polishes.
///
/// The returned point is the best seen with `max |c_i| ≤ feasible` (the
/// polished one, normally); status [`Status::Converged`] when the outer
/// loop met its tolerance with a converged search and the polish reached
/// `feasible`.
pub(crate) fn minimise(
    al: &AugmentedLagrangian,
    polish: &Polish,
    feasible: f64,
    search: &dyn BoxSearch,
    cn: &Counted,
    z0: &[f64],
    seed: u64,
) -> SolveReport {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let Some(start) = cn
        .start_points(z0, al.start_retries)
        .iter()
        .find_map(|z| cn.eval(z))
    else {
        return cn.report(None, z0, Status::EvaluationFailed, 0);
    };
    let width = widths(cn, &start.z);
    let mut best = Best::new(feasible);
    let mut lambda = vec![0.0; cn.m];
    let mut rho = al.initial_penalty;
    let mut weights = vec![rho; cn.m];
    best.offer(&start, &weights);
    let mut current = start;
    let mut previous = current.residual();
    let mut step = search.initial_step();
    let mut iterations = 0;
    let mut outer_converged = false;
    let mut stopped = None;
    for _ in 0..al.max_outer_iterations {
        if let Some(stop) = cn.iteration(iterations, &current) {
            stopped = Some(stop);
            break;
        }
        let mut last: Option<Point> = None;
        let result = {
            // Once the control says stop, every further point is infinitely
            // bad, so the search winds down at once without evaluating.
            let mut f = |z: &[f64]| {
                if stopped.is_none() {
                    stopped = cn.poll();
                }
                if stopped.is_some() {
                    return f64::INFINITY;
                }
                match cn.eval(z) {
                    Some(p) => {
                        best.offer(&p, &weights);
                        let v = lagrangian(&p, &lambda, rho);
                        last = Some(p);
                        v
                    }
                    None => f64::INFINITY,
                }
            };
            search.search(&mut f, &cn.lb, &cn.ub, &width, &current.z, step, &mut rng)
        };
        iterations += result.iterations;
        if stopped.is_some() {
            break;
        }
        current = match last.filter(|p| p.z == result.x) {
            Some(p) => p,
            None => match cn.eval(&result.x) {
                Some(p) => p,
                None => break,
            },
        };
        let r = current.residual();
        if r <= al.tolerance && result.converged {
            outer_converged = true;
            break;
        }
        for (l, c) in lambda.iter_mut().zip(&current.c) {
            *l += rho * c;
        }
        if r > al.required_decrease * previous {
            rho = (rho * al.penalty_growth).min(al.max_penalty);
        }
        weights = lambda.iter().map(|l| l.abs() + rho).collect();
        previous = r;
        // Restart the next search wider than where this one ended.
        step = (10.0 * result.step).clamp(100.0 * search.min_step(), search.initial_step());
    }
    if let Some(stop) = stopped {
        return cn.report(best.get(), z0, stop, iterations);
    }
    let polished = polish.run(cn, &current);
    best.offer(&polished, &weights);
    let ok = best.get().is_some_and(|p| p.residual() <= feasible);
    let status = match (outer_converged, ok) {
        (true, true) => Status::Converged,
        (false, true) => Status::MaxIterations,
        (_, false) => Status::Stalled,
    };
    cn.report(best.get(), z0, status, iterations)
}

/// `f + λᵀc + ½ρ‖c‖²`.
fn lagrangian(p: &Point, lambda: &[f64], rho: f64) -> f64 {
    p.f + p
        .c
        .iter()
        .zip(lambda)
        .map(|(c, l)| l * c + 0.5 * rho * c * c)
        .sum::<f64>()
}
