//! CMA-ES (Hansen's (μ/μ_w, λ) evolution strategy with cumulative step-size
//! adaptation and rank-one plus rank-μ covariance updates), bounds by
//! reflection, inside the augmented-Lagrangian loop.

use equifinal_core::{Control, Nlp, SolveReport, Solver};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr_free::standard_normal;
use serde::{Deserialize, Serialize};

use crate::augmented::{self, AugmentedLagrangian, BoxSearch, SearchResult};
use crate::counted::Counted;
use crate::linalg::product;
use crate::polish::Polish;
use crate::sqp::{open_unit, positive};

/// Derivative-free CMA-ES, written out after Hansen's tutorial
/// (arXiv:1604.00772): weighted recombination, cumulative step-size
/// adaptation, rank-one and rank-μ covariance updates. The search runs in
/// coordinates scaled by each variable's bound range; samples outside the
/// box are reflected back in and enter the update as reflected. Equality
/// constraints go through an augmented-Lagrangian loop and a final
/// feasibility polish.
///
/// All sampling comes from a ChaCha8 generator seeded with `seed`.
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
/// use equifinal_solvers::CmaEs;
/// let r = CmaEs::default().minimise(&Circle, &[0.0, 1.0], 7);
/// assert!(r.max_residual <= 1e-9 && (r.f - f_star).abs() < 1e-6);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CmaEs {
    /// Initial step size σ₀, as a fraction of each variable's bound range
    /// (default `0.2`).
    pub initial_step: f64,
    /// Offspring per generation λ; `0` means `4 + ⌊3 ln n⌋` (default `0`).
    pub population: usize,
    /// Evaluation budget of one inner search (default `8000`).
    pub max_evaluations: usize,
    /// Step `σ·max √C_ii`, relative to the ranges, below which a search has
    /// converged (default `1e-10`).
    pub x_tolerance: f64,
    /// Spread of the best values of the last `10 + 30n/λ` generations,
    /// relative to `1 + |f|`, below which a search has converged (default `1e-14`).
    pub f_tolerance: f64,
    /// The augmented-Lagrangian loop (see [`AugmentedLagrangian`]).
    pub augmented: AugmentedLagrangian,
    /// The feasibility polish of the result (see [`Polish`]).
    pub polish: Polish,
    /// `max |c_i|` at which a point counts as feasible when the best one is
    /// chosen, in the constraints' units (default `1e-11`, within reach of the polish).
    pub feasibility_tolerance: f64,
}

impl Default for CmaEs {
    fn default() -> Self {
        CmaEs {
            initial_step: 0.2,
            population: 0,
            max_evaluations: 8000,
            x_tolerance: 1e-10,
            f_tolerance: 1e-14,
            augmented: AugmentedLagrangian::default(),
            polish: Polish::default(),
            feasibility_tolerance: 1e-11,
        }
    }
}

equifinal_core::register!(solver "cma_es");

#[typetag::serde(name = "cma_es")]
impl Solver for CmaEs {
    fn solve(&self, nlp: &dyn Nlp, z0: &[f64], seed: u64, control: &dyn Control) -> SolveReport {
        let cn = Counted::new(nlp, control);
        augmented::minimise(
            &self.augmented,
            &self.polish,
            self.feasibility_tolerance,
            self,
            &cn,
            z0,
            seed,
        )
    }

    fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        open_unit("initial_step", self.initial_step, 1.0)?;
        positive("x_tolerance", self.x_tolerance)?;
        positive("f_tolerance", self.f_tolerance)?;
        positive("feasibility_tolerance", self.feasibility_tolerance)?;
        if self.population == 1 {
            return Err(equifinal_core::ValidationError::new(
                "population",
                "1 must be 0 (automatic) or at least 2",
            ));
        }
        if self.max_evaluations < 2 {
            return Err(equifinal_core::ValidationError::new(
                "max_evaluations",
                format!("{} must be at least 2", self.max_evaluations),
            ));
        }
        self.augmented
            .validate()
            .map_err(|e| e.within("augmented"))?;
        self.polish.validate().map_err(|e| e.within("polish"))
    }
}

/// Reflects `u` into `[lo, hi]` (repeatedly, for far-out samples).
fn reflect(u: f64, lo: f64, hi: f64) -> f64 {
    if !(lo.is_finite() && hi.is_finite()) {
        return u.max(lo).min(hi);
    }
    let w = hi - lo;
    if w <= 0.0 {
        return lo;
    }
    let t = (u - lo).rem_euclid(2.0 * w);
    if t <= w { lo + t } else { lo + 2.0 * w - t }
}

/// The strategy's constants for dimension `n` and population `lambda`.
struct Constants {
    lambda: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
}

impl Constants {
    fn new(n: usize, population: usize) -> Self {
        let nf = n as f64;
        let lambda = if population == 0 {
            4 + (3.0 * nf.ln()).floor() as usize
        } else {
            population
        };
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Constants {
            lambda,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
        }
    }
}

impl BoxSearch for CmaEs {
    fn search(
        &self,
        f: &mut dyn FnMut(&[f64]) -> f64,
        lb: &[f64],
        ub: &[f64],
        width: &[f64],
        x0: &[f64],
        step: f64,
        rng: &mut ChaCha8Rng,
    ) -> SearchResult {
        let n = x0.len();
        let k = Constants::new(n, self.population);
        // Scaled coordinates u = (x − x0) / width.
        let to_x =
            |u: &DVector<f64>| -> Vec<f64> { (0..n).map(|i| x0[i] + width[i] * u[i]).collect() };
        let lo: Vec<f64> = (0..n).map(|i| (lb[i] - x0[i]) / width[i]).collect();
        let hi: Vec<f64> = (0..n).map(|i| (ub[i] - x0[i]) / width[i]).collect();
        let mut mean = DVector::zeros(n);
        let mut sigma = step;
        let mut c = DMatrix::identity(n, n);
        let mut b = DMatrix::identity(n, n);
        let mut d = DVector::from_element(n, 1.0);
        let mut p_sigma = DVector::zeros(n);
        let mut p_c = DVector::zeros(n);
        let mut best_x = x0.to_vec();
        let mut best_f = f(x0);
        let mut used = 1;
        let mut history: Vec<f64> = Vec::new();
        let window = 10 + (30.0 * n as f64 / k.lambda as f64).ceil() as usize;
        let mut generation = 0;
        let mut converged = false;
        while used + k.lambda <= self.max_evaluations {
            // Sample, reflect into the box, evaluate.
            let mut samples: Vec<(f64, DVector<f64>)> = (0..k.lambda)
                .map(|_| {
                    let z: DVector<f64> = DVector::from_fn(n, |_, _| standard_normal(rng));
                    let y: DVector<f64> = &b * d.component_mul(&z);
                    let u =
                        DVector::from_fn(n, |i, _| reflect(mean[i] + sigma * y[i], lo[i], hi[i]));
                    let x = to_x(&u);
                    let fx = f(&x);
                    if fx < best_f {
                        best_f = fx;
                        best_x = x;
                    }
                    (fx, u)
                })
                .collect();
            used += k.lambda;
            generation += 1;
            samples.sort_by(|a, b| a.0.total_cmp(&b.0));
            // Recombination.
            let old = mean.clone();
            mean = DVector::zeros(n);
            for (w, (_, u)) in k.weights.iter().zip(&samples) {
                mean += *w * u;
            }
            let y_w = (&mean - &old) / sigma;
            // Step-size path and C^(−1/2) y_w = B D⁻¹ Bᵀ y_w.
            let scaled = product(&b, &DMatrix::from_diagonal(&d.map(|v| 1.0 / v)));
            let inv_sqrt = product(&scaled, &b.transpose());
            p_sigma = (1.0 - k.c_sigma) * &p_sigma
                + (k.c_sigma * (2.0 - k.c_sigma) * k.mu_eff).sqrt() * (&inv_sqrt * &y_w);
            let ps_norm = p_sigma.norm();
            let decay = 1.0 - (1.0 - k.c_sigma).powi(2 * generation as i32);
            let h_sigma = ps_norm / decay.sqrt() < (1.4 + 2.0 / (n as f64 + 1.0)) * k.chi_n;
            let h = if h_sigma { 1.0 } else { 0.0 };
            p_c = (1.0 - k.c_c) * &p_c + h * (k.c_c * (2.0 - k.c_c) * k.mu_eff).sqrt() * &y_w;
            // Covariance: rank one plus rank μ.
            let mut rank_mu = DMatrix::zeros(n, n);
            for (w, (_, u)) in k.weights.iter().zip(&samples) {
                let y = (u - &old) / sigma;
                rank_mu += *w * &y * y.transpose();
            }
            let correction = (1.0 - h) * k.c_c * (2.0 - k.c_c);
            c = (1.0 - k.c_1 - k.c_mu) * &c
                + k.c_1 * (&p_c * p_c.transpose() + correction * &c)
                + k.c_mu * rank_mu;
            sigma *= ((k.c_sigma / k.d_sigma) * (ps_norm / k.chi_n - 1.0)).exp();
            // Eigendecomposition C = B D² Bᵀ (n is small: every generation).
            c = 0.5 * (&c + c.transpose());
            let eig = SymmetricEigen::new(c.clone());
            b = eig.eigenvectors;
            d = eig.eigenvalues.map(|v| v.max(1e-300).sqrt());
            // Termination.
            history.push(samples[0].0);
            let recent = &history[history.len().saturating_sub(window)..];
            let spread = recent.iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v))
                - recent.iter().fold(f64::INFINITY, |m, v| m.min(*v));
            let max_sd = sigma * c.diagonal().map(|v| v.max(0.0).sqrt()).max();
            let cond = d.max() / d.min();
            if max_sd <= self.x_tolerance
                || (recent.len() == window && spread <= self.f_tolerance * (1.0 + best_f.abs()))
                || !(cond < 1e7 && sigma.is_finite())
            {
                converged = true;
                break;
            }
        }
        let step = (sigma * d.max()).max(self.x_tolerance);
        SearchResult {
            x: best_x,
            iterations: generation,
            converged,
            step,
        }
    }

    fn initial_step(&self) -> f64 {
        self.initial_step
    }

    fn min_step(&self) -> f64 {
        self.x_tolerance
    }
}

/// Standard normal deviates by the Box–Muller transform (the `rand_distr`
/// crate is not a dependency).
mod rand_distr_free {
    use super::*;

    /// One standard normal deviate from two uniforms.
    pub(super) fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
        let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
        let u2: f64 = rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    #[test]
    fn reflection_stays_in_the_box() {
        assert_eq!(reflect(1.5, 0.0, 1.0), 0.5);
        assert_eq!(reflect(-0.25, 0.0, 1.0), 0.25);
        assert!((reflect(3.2, 0.0, 1.0) - 0.8).abs() < 1e-12);
        assert_eq!(reflect(5.0, 0.0, f64::INFINITY), 5.0);
    }

    #[test]
    fn minimises_rosenbrock_in_a_box() {
        let p = testing::rosenbrock();
        let r = CmaEs::default().minimise(&p, &p.x0, 1);
        assert!(r.f <= 1e-12, "{r:?}");
        assert!((r.z[0] - 1.0).abs() < 1e-5 && (r.z[1] - 1.0).abs() < 1e-5);
        assert_eq!(r.gradient_evaluations, 0);
    }

    #[test]
    fn meets_an_equality_constraint() {
        let p = testing::rosenbrock_circle();
        let r = CmaEs::default().minimise(&p, &[0.5, 0.5], 2);
        assert!(r.max_residual <= 1e-9, "{r:?}");
        assert!((r.f - p.f_star).abs() <= 1e-6 * (1.0 + p.f_star), "{r:?}");
    }

    #[test]
    fn solves_hock_schittkowski_problems() {
        for p in [
            testing::hs28(),
            testing::hs48(),
            testing::hs41(),
            testing::hs60(),
        ] {
            let r = CmaEs::default().minimise(&p, &p.x0, 3);
            assert!(r.max_residual <= 1e-9, "{}: {r:?}", p.name);
            assert!(
                (r.f - p.f_star).abs() <= 1e-6 * (1.0 + p.f_star.abs()),
                "{}: {r:?}",
                p.name
            );
        }
    }

    #[test]
    fn is_deterministic_for_a_seed() {
        let p = testing::rosenbrock_circle();
        let s = CmaEs::default();
        assert_eq!(s.minimise(&p, &p.x0, 7), s.minimise(&p, &p.x0, 7));
        assert_ne!(s.minimise(&p, &p.x0, 7).z, s.minimise(&p, &p.x0, 8).z);
    }

    #[test]
    fn settings_are_validated_by_name() {
        let bad = CmaEs {
            population: 1,
            ..CmaEs::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("population: 1")
        );
        assert!(CmaEs::default().validate().is_ok());
    }

    #[test]
    fn is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<CmaEs>();
    }
}
