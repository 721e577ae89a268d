//! Monotonic basin hopping: an inner solver restarted from random
//! perturbations of the best point so far.

use equifinal_core::{Control, Nlp, SolveReport, Solver, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::Sqp;
use crate::multi_start::better;
use crate::sqp::{open_unit, positive};

/// Runs `inner` from `z0`, then `hops` more times, each from the best point
/// so far moved by a uniform perturbation of half-width `step` (a fraction
/// of each variable's bound range) and clipped to the bounds; a hop's
/// result replaces the best when it is better by the rule of
/// [`MultiStart`](crate::MultiStart). Suited to landscapes of many local
/// minima that are close to one another (funnels), which independent
/// starts sample poorly.
///
/// Perturbations and the inner seeds come from a ChaCha8 generator seeded
/// with `seed`, so a run is deterministic.
///
/// ```
/// # use equifinal_core::{Nlp, NlpError, Solver};
/// # struct Circle;
/// # impl Nlp for Circle {
/// #     fn dim(&self) -> usize { 2 }
/// #     fn constraint_count(&self) -> usize { 1 }
/// #     fn bounds(&self) -> (Vec<f64>, Vec<f64>) { (vec![-2.0; 2], vec![2.0; 2]) }
/// #     fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
/// #         c[0] = z[0] * z[0] + z[1] * z[1] - 1.0;
/// #         Ok((z[0] - 2.0).powi(2) + (z[1] - 1.0).powi(2))
/// #     }
/// #     fn eval_with_gradient(
/// #         &self, z: &[f64], c: &mut [f64], g: &mut [f64], j: &mut [f64],
/// #     ) -> Result<f64, NlpError> {
/// #         g.copy_from_slice(&[2.0 * (z[0] - 2.0), 2.0 * (z[1] - 1.0)]);
/// #         j.copy_from_slice(&[2.0 * z[0], 2.0 * z[1]]);
/// #         self.eval(z, c)
/// #     }
/// # }
/// // Minimise (x − 2)² + (y − 1)² on the unit circle: the optimum is (2, 1)/√5.
/// let f_star = (5f64.sqrt() - 1.0).powi(2);
/// use equifinal_solvers::BasinHopping;
/// let r = BasinHopping { hops: 3, ..BasinHopping::default() }.minimise(&Circle, &[-1.0, -0.5], 7);
/// assert!(r.max_residual <= 1e-9 && (r.f - f_star).abs() < 1e-8);
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BasinHopping {
    /// Perturbed restarts after the first run (default `10`).
    pub hops: usize,
    /// Half-width of each perturbation, as a fraction of each variable's
    /// bound range, in (0, 1] (default `0.2`).
    pub step: f64,
    /// Largest perturbation half-width, as a fraction of each variable's
    /// bound range (default `0.2`); a hop that brings no improvement
    /// multiplies the half-width by `growth` up to it, an improving hop
    /// resets it to `step`.
    pub max_step: f64,
    /// Factor on the half-width after a hop without improvement, ≥ 1
    /// (default `1`: a fixed half-width).
    pub growth: f64,
    /// How many coordinates (drawn with replacement) each hop moves; `0`
    /// moves all of them (default `0`).
    pub coordinates: usize,
    /// The local solver (default [`Sqp`] with its defaults).
    pub inner: Box<dyn Solver>,
    /// `max |c_i|` for a result to count as feasible, in the constraints'
    /// units (default `1e-9`).
    pub feasibility_tolerance: f64,
}

impl Default for BasinHopping {
    fn default() -> Self {
        BasinHopping {
            hops: 10,
            step: 0.2,
            max_step: 0.2,
            growth: 1.0,
            coordinates: 0,
            inner: Box::new(Sqp::default()),
            feasibility_tolerance: 1e-9,
        }
    }
}

/// `status` if it says the control stopped the run.
fn stop_status(status: &Status) -> Option<Status> {
    matches!(status, Status::Interrupted | Status::BudgetExhausted).then(|| status.clone())
}
equifinal_core::register!(solver "basin_hopping");

#[typetag::serde(name = "basin_hopping")]
impl Solver for BasinHopping {
    /// The best point of all runs, with iterations and evaluations summed over them.
    fn solve(&self, nlp: &dyn Nlp, z0: &[f64], seed: u64, control: &dyn Control) -> SolveReport {
        let (lb, ub) = nlp.bounds();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut best = self.inner.solve(nlp, z0, rng.random(), control);
        let (mut iterations, mut evaluations, mut gradient_evaluations) =
            (best.iterations, best.evaluations, best.gradient_evaluations);
        let mut step = self.step;
        let mut stopped = stop_status(&best.status);
        for _ in 0..self.hops {
            if stopped.is_some() {
                break;
            }
            let n = lb.len();
            // Which coordinates move: all, or `coordinates` of them at random.
            let mut moved = vec![self.coordinates == 0 || self.coordinates >= n; n];
            for _ in 0..self.coordinates.min(n) {
                moved[rng.random_range(0..n)] = true;
            }
            let z: Vec<f64> = (0..n)
                .map(|i| {
                    let w = ub[i] - lb[i];
                    let w = if w.is_finite() {
                        w
                    } else {
                        2.0 * (1.0 + best.z[i].abs())
                    };
                    let u: f64 = rng.random();
                    if moved[i] {
                        (best.z[i] + step * w * (2.0 * u - 1.0)).clamp(lb[i], ub[i])
                    } else {
                        best.z[i]
                    }
                })
                .collect();
            let r = self.inner.solve(nlp, &z, rng.random(), control);
            stopped = stop_status(&r.status);
            iterations += r.iterations;
            evaluations += r.evaluations;
            gradient_evaluations += r.gradient_evaluations;
            if better(&r, &best, self.feasibility_tolerance) {
                best = r;
                step = self.step;
            } else {
                step = (step * self.growth).min(self.max_step.max(self.step));
            }
        }
        SolveReport {
            iterations,
            evaluations,
            gradient_evaluations,
            status: stopped.unwrap_or(best.status),
            ..best
        }
    }

    fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        open_unit("step", self.step, 1.0 + f64::EPSILON)?;
        open_unit("max_step", self.max_step, 1.0 + f64::EPSILON)?;
        if !(self.growth >= 1.0 && self.growth.is_finite()) {
            return Err(equifinal_core::ValidationError::new(
                "growth",
                format!("{} must be finite and ≥ 1", self.growth),
            ));
        }
        positive("feasibility_tolerance", self.feasibility_tolerance)?;
        self.inner.validate().map_err(|e| e.within("inner"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    /// A rippled bowl: many local minima, the global one at the origin.
    struct Rastrigin;

    impl Nlp for Rastrigin {
        fn dim(&self) -> usize {
            2
        }
        fn constraint_count(&self) -> usize {
            0
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-5.12; 2], vec![5.12; 2])
        }
        fn eval(&self, z: &[f64], _: &mut [f64]) -> Result<f64, equifinal_core::NlpError> {
            let tau = 2.0 * std::f64::consts::PI;
            Ok(z.iter()
                .map(|x| x * x + 10.0 - 10.0 * (tau * x).cos())
                .sum())
        }
        fn eval_with_gradient(
            &self,
            z: &[f64],
            c: &mut [f64],
            g: &mut [f64],
            _: &mut [f64],
        ) -> Result<f64, equifinal_core::NlpError> {
            let tau = 2.0 * std::f64::consts::PI;
            for (g, x) in g.iter_mut().zip(z) {
                *g = 2.0 * x + 10.0 * tau * (tau * x).sin();
            }
            self.eval(z, c)
        }
    }

    #[test]
    fn hops_down_a_funnel_that_one_local_run_misses() {
        let start = [3.9, -4.1];
        let single = Sqp::default().minimise(&Rastrigin, &start, 0);
        assert!(single.f > 10.0, "{single:?}");
        let bh = BasinHopping {
            hops: 60,
            step: 0.1,
            ..BasinHopping::default()
        };
        let r = bh.minimise(&Rastrigin, &start, 4);
        assert!(r.f < 1e-10, "{r:?}");
        assert!(r.gradient_evaluations > single.gradient_evaluations);
    }

    #[test]
    fn never_gets_worse_than_its_first_run_and_is_deterministic() {
        let p = testing::hs60();
        let bh = BasinHopping::default();
        let r = bh.minimise(&p, &p.x0, 1);
        assert!((r.f - p.f_star).abs() <= 1e-6 * p.f_star, "{r:?}");
        assert!(r.max_residual <= 1e-9);
        assert_eq!(r, bh.minimise(&p, &p.x0, 1));
    }

    #[test]
    fn settings_are_validated_by_name() {
        let bad = BasinHopping {
            step: 0.0,
            ..BasinHopping::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .starts_with("step: 0")
        );
        assert!(BasinHopping::default().validate().is_ok());
    }

    #[test]
    fn is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<BasinHopping>();
    }
}
