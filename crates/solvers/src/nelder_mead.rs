//! Nelder–Mead simplex search with dimension-adaptive coefficients, bounds
//! by projection, inside the augmented-Lagrangian loop.

use equifinal_core::{Control, Nlp, SolveReport, Solver};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::augmented::{self, AugmentedLagrangian, BoxSearch, SearchResult};
use crate::counted::Counted;
use crate::polish::Polish;
use crate::sqp::{open_unit, positive};

/// Derivative-free Nelder–Mead search (Gao–Han adaptive coefficients:
/// reflection 1, expansion 1 + 2/n, contraction 3/4 − 1/(2n), shrink
/// 1 − 1/n), trial points projected onto the bounds, equality constraints
/// by an augmented-Lagrangian loop and a final feasibility polish.
///
/// `seed` picks the orientation of each initial simplex (the sign of each
/// edge), so a run is deterministic given it.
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
/// use equifinal_solvers::NelderMead;
/// let r = NelderMead::default().minimise(&Circle, &[0.0, 1.0], 7);
/// assert!(r.max_residual <= 1e-9 && (r.f - f_star).abs() < 1e-6);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NelderMead {
    /// Initial simplex edge, as a fraction of each variable's bound range
    /// (default `0.1`).
    pub initial_step: f64,
    /// Simplex size, relative to each variable's range, below which a
    /// search has converged (default `1e-9`).
    pub x_tolerance: f64,
    /// Spread of `f` over the simplex, relative to `1 + |f_best|`, below
    /// which a search has converged (default `1e-13`).
    pub f_tolerance: f64,
    /// Evaluation budget of one inner search (default `6000`).
    pub max_evaluations: usize,
    /// Fresh simplices around the best point after a search converges; the
    /// search ends when one brings no gain (default `3`).
    pub restarts: usize,
    /// The augmented-Lagrangian loop (see [`AugmentedLagrangian`]).
    pub augmented: AugmentedLagrangian,
    /// The feasibility polish of the result (see [`Polish`]).
    pub polish: Polish,
    /// `max |c_i|` at which a point counts as feasible when the best one is
    /// chosen, in the constraints' units (default `1e-11`, within reach of the polish).
    pub feasibility_tolerance: f64,
}

impl Default for NelderMead {
    fn default() -> Self {
        NelderMead {
            initial_step: 0.1,
            x_tolerance: 1e-9,
            f_tolerance: 1e-13,
            max_evaluations: 6000,
            restarts: 3,
            augmented: AugmentedLagrangian::default(),
            polish: Polish::default(),
            feasibility_tolerance: 1e-11,
        }
    }
}

equifinal_core::register!(solver "nelder_mead");

#[typetag::serde(name = "nelder_mead")]
impl Solver for NelderMead {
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

/// The simplex: vertices and their values, kept sorted best first.
struct Simplex {
    x: Vec<Vec<f64>>,
    f: Vec<f64>,
}

impl Simplex {
    fn sort(&mut self) {
        let mut order: Vec<usize> = (0..self.f.len()).collect();
        order.sort_by(|&a, &b| self.f[a].total_cmp(&self.f[b]).then(a.cmp(&b)));
        self.x = order.iter().map(|&i| self.x[i].clone()).collect();
        self.f = order.iter().map(|&i| self.f[i]).collect();
    }

    /// Largest vertex distance from the best, relative to `width`, per coordinate.
    fn size(&self, width: &[f64]) -> f64 {
        self.x[1..]
            .iter()
            .flat_map(|v| {
                v.iter()
                    .zip(&self.x[0])
                    .zip(width)
                    .map(|((a, b), w)| (a - b).abs() / w)
            })
            .fold(0.0, f64::max)
    }
}

fn project(x: Vec<f64>, lb: &[f64], ub: &[f64]) -> Vec<f64> {
    x.into_iter()
        .zip(lb.iter().zip(ub))
        .map(|(v, (&l, &u))| v.max(l).min(u))
        .collect()
}

/// `a + t (b − a)`.
fn along(a: &[f64], b: &[f64], t: f64) -> Vec<f64> {
    a.iter().zip(b).map(|(a, b)| a + t * (b - a)).collect()
}

impl NelderMead {
    /// One simplex search from `x0`; returns the final simplex and the
    /// number of iterations and evaluations.
    #[allow(clippy::too_many_arguments)]
    fn simplex_search(
        &self,
        f: &mut dyn FnMut(&[f64]) -> f64,
        lb: &[f64],
        ub: &[f64],
        width: &[f64],
        x0: &[f64],
        f0: f64,
        step: f64,
        budget: usize,
        rng: &mut ChaCha8Rng,
    ) -> (Simplex, usize, usize, bool) {
        let n = x0.len();
        let nf = n as f64;
        let (expand, contract, shrink) = (1.0 + 2.0 / nf, 0.75 - 0.5 / nf, 1.0 - 1.0 / nf);
        let mut s = Simplex {
            x: vec![x0.to_vec()],
            f: vec![f0],
        };
        let mut evals = 0;
        for i in 0..n {
            let mut v = x0.to_vec();
            let mut h = step * width[i];
            if rng.random::<bool>() {
                h = -h;
            }
            if v[i] + h > ub[i] || v[i] + h < lb[i] {
                h = -h;
            }
            v[i] += h;
            let v = project(v, lb, ub);
            s.f.push(f(&v));
            s.x.push(v);
            evals += 1;
        }
        let mut iterations = 0;
        let mut converged = false;
        while evals + 2 <= budget {
            s.sort();
            let spread = s.f[n] - s.f[0];
            if s.size(width) <= self.x_tolerance
                || (spread.is_finite() && spread <= self.f_tolerance * (1.0 + s.f[0].abs()))
            {
                converged = true;
                break;
            }
            iterations += 1;
            let centroid: Vec<f64> = (0..n)
                .map(|j| s.x[..n].iter().map(|v| v[j]).sum::<f64>() / nf)
                .collect();
            let worst = s.x[n].clone();
            let xr = project(along(&centroid, &worst, -1.0), lb, ub);
            let fr = f(&xr);
            evals += 1;
            if fr < s.f[0] {
                let xe = project(along(&centroid, &worst, -expand), lb, ub);
                let fe = f(&xe);
                evals += 1;
                (s.x[n], s.f[n]) = if fe < fr { (xe, fe) } else { (xr, fr) };
            } else if fr < s.f[n - 1] {
                (s.x[n], s.f[n]) = (xr, fr);
            } else {
                let (xc, fc) = if fr < s.f[n] {
                    let xc = project(along(&centroid, &worst, -contract), lb, ub);
                    let fc = f(&xc);
                    (xc, fc)
                } else {
                    let xc = project(along(&centroid, &worst, contract), lb, ub);
                    let fc = f(&xc);
                    (xc, fc)
                };
                evals += 1;
                if fc < fr.min(s.f[n]) {
                    (s.x[n], s.f[n]) = (xc, fc);
                } else {
                    for k in 1..=n {
                        s.x[k] = along(&s.x[0], &s.x[k], shrink);
                        s.f[k] = f(&s.x[k]);
                    }
                    evals += n;
                }
            }
        }
        s.sort();
        (s, iterations, evals, converged)
    }
}

impl BoxSearch for NelderMead {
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
        let mut x = x0.to_vec();
        let mut fx = f(&x);
        let mut used = 1;
        let mut iterations = 0;
        let mut converged = false;
        let mut last_step = step;
        for round in 0..=self.restarts {
            if used + 2 > self.max_evaluations {
                break;
            }
            let (s, it, ev, conv) = self.simplex_search(
                f,
                lb,
                ub,
                width,
                &x,
                fx,
                step,
                self.max_evaluations - used,
                rng,
            );
            used += ev;
            iterations += it;
            last_step = s.size(width).max(self.x_tolerance);
            let gain = fx - s.f[0];
            let improved = s.f[0] < fx;
            if improved {
                x = s.x[0].clone();
                fx = s.f[0];
            }
            converged = conv;
            let gained = gain > self.f_tolerance * (1.0 + fx.abs());
            if !conv || (round > 0 && !gained) {
                break;
            }
        }
        SearchResult {
            x,
            iterations,
            converged,
            step: last_step,
        }
    }

    fn initial_step(&self) -> f64 {
        self.initial_step
    }

    fn min_step(&self) -> f64 {
        self.x_tolerance
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    #[test]
    fn minimises_rosenbrock_in_a_box() {
        let p = testing::rosenbrock();
        let r = NelderMead::default().minimise(&p, &p.x0, 1);
        assert!(r.f <= 1e-10, "{r:?}");
        assert!((r.z[0] - 1.0).abs() < 1e-4 && (r.z[1] - 1.0).abs() < 1e-4);
        assert!(r.converged(), "{:?}", r.status);
        assert_eq!(r.gradient_evaluations, 0);
    }

    #[test]
    fn meets_an_equality_constraint() {
        let p = testing::rosenbrock_circle();
        let r = NelderMead::default().minimise(&p, &[0.5, 0.5], 1);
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
            let r = NelderMead::default().minimise(&p, &p.x0, 3);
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
        let nm = NelderMead::default();
        assert_eq!(nm.minimise(&p, &p.x0, 7), nm.minimise(&p, &p.x0, 7));
    }

    #[test]
    fn settings_are_validated_by_name() {
        let bad = NelderMead {
            initial_step: 2.0,
            ..NelderMead::default()
        };
        assert!(
            bad.validate()
                .unwrap_err()
                .to_string()
                .contains("initial_step: 2")
        );
        assert!(NelderMead::default().validate().is_ok());
    }

    #[test]
    fn is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<NelderMead>();
    }
}
