//! Multi-start, then a second solver from the best few starts.

use equifinal_core::{CaseRun, Nlp, Search, SearchReport, SolveReport, Solver, StartRecord};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::multi_start::{Prune, better, not_run, validate_common};
use crate::{BasinHopping, MultiStart, Sqp};

/// A search (`[search] type = "elite"`): a [`MultiStart`] whose `keep` best starts (distinct, feasible first,
/// then by `f`) are each continued by `refine`: broad exploration by many
/// cheap starts, then the effort where it pays. The default refinement is
/// [`BasinHopping`] with small hops of two coordinates at a time, which
/// walks a local solver off the kinks of a piecewise-smooth objective.
///
/// Refinement `j` gets its seed from a ChaCha8 generator seeded with `seed`
/// on stream `starts + j`; refinements run in parallel and are collected in
/// order, so the result is bit-identical on any number of threads.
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
/// use equifinal_solvers::{Elite, Sqp};
/// let elite = Elite { starts: 4, keep: 1, ..Elite::default() };
/// let report = elite.run(&Circle, &Sqp::default(), &[-1.0, -0.5], 7);
/// assert_eq!(report.starts.len(), 5);
/// assert!((report.best.f - f_star).abs() < 1e-8);
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Elite {
    /// Starts of the first phase, including the caller's (default `16`).
    pub starts: usize,
    /// How many of the best starts are refined (default `4`).
    pub keep: usize,
    /// The solver run from each kept start's point (default
    /// [`BasinHopping`] with `hops = 10`, `step = max_step = 0.005`,
    /// `coordinates = 2` over [`Sqp`]).
    pub refine: Box<dyn Solver>,
    /// Start 0, one value per decision variable (default: the
    /// parameterisation's own deterministic guess).
    pub initial_guess: Option<Vec<f64>>,
    /// `max |c_i|` for a run to count as feasible (default `1e-9`).
    pub feasibility_tolerance: f64,
    /// Race the first phase's starts (default: no race; see [`Prune`]).
    pub prune: Vec<Prune>,
}

impl Default for Elite {
    fn default() -> Self {
        Elite {
            starts: 16,
            keep: 4,
            refine: Box::new(BasinHopping {
                hops: 10,
                step: 0.005,
                max_step: 0.005,
                coordinates: 2,
                inner: Box::new(Sqp::default()),
                ..BasinHopping::default()
            }),
            initial_guess: None,
            feasibility_tolerance: 1e-9,
            prune: Vec::new(),
        }
    }
}

impl Elite {
    /// Runs both phases, unwatched. The records list the starts in order,
    /// then the refinements (with [`StartRecord::refined_from`] set);
    /// `best_start` indexes that list.
    ///
    /// # Panics
    /// As [`MultiStart::run`].
    pub fn run(&self, nlp: &dyn Nlp, solver: &dyn Solver, z0: &[f64], seed: u64) -> SearchReport {
        Search::run(self, nlp, solver, z0, seed, &CaseRun::unwatched())
    }

    /// The first phase.
    fn first(&self) -> MultiStart {
        MultiStart {
            starts: self.starts,
            initial_guess: None,
            feasibility_tolerance: self.feasibility_tolerance,
            prune: self.prune.clone(),
        }
    }

    /// Indices of the `keep` best reports, skipping repeats of one point.
    fn elite(&self, reports: &[SolveReport]) -> Vec<usize> {
        let tol = self.feasibility_tolerance;
        let mut order: Vec<usize> = (0..reports.len()).collect();
        // Stable, and `better` is a strict order on (feasible, f, residual).
        order.sort_by(|&a, &b| {
            if better(&reports[a], &reports[b], tol) {
                std::cmp::Ordering::Less
            } else if better(&reports[b], &reports[a], tol) {
                std::cmp::Ordering::Greater
            } else {
                std::cmp::Ordering::Equal
            }
        });
        let mut kept: Vec<usize> = Vec::with_capacity(self.keep);
        for k in order {
            if kept.len() == self.keep {
                break;
            }
            let same = |&j: &usize| {
                reports[j]
                    .z
                    .iter()
                    .zip(&reports[k].z)
                    .all(|(a, b)| (a - b).abs() <= 1e-9 * (1.0 + a.abs()))
            };
            if reports[k].f.is_finite() && !kept.iter().any(same) {
                kept.push(k);
            }
        }
        kept
    }
}

equifinal_core::register!(search "elite");

#[typetag::serde(name = "elite")]
impl Search for Elite {
    fn run(
        &self,
        nlp: &dyn Nlp,
        solver: &dyn Solver,
        z0: &[f64],
        seed: u64,
        case: &CaseRun<'_>,
    ) -> SearchReport {
        let first = self.first();
        let mut reports = first.reports(nlp, solver, z0, seed, case);
        let kept = self.elite(&reports);
        let n = reports.len();
        let refined: Vec<SolveReport> = kept
            .par_iter()
            .enumerate()
            .map(|(j, &k)| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream((n + j) as u64);
                let z = &reports[k].z;
                match case.stopped() {
                    Some(stop) => not_run(z.clone(), stop.into()),
                    None => self
                        .refine
                        .solve(nlp, z, rng.random(), &case.control(n + j)),
                }
            })
            .collect();
        let mut records: Vec<StartRecord> = reports
            .iter()
            .enumerate()
            .map(|(k, r)| StartRecord::of(k, r, None))
            .collect();
        for (j, (r, &k)) in refined.iter().zip(&kept).enumerate() {
            records.push(StartRecord::of(n + j, r, Some(k)));
        }
        reports.extend(refined);
        let best_start = first.pick(&reports);
        SearchReport {
            best: reports.swap_remove(best_start),
            best_start,
            starts: records,
        }
    }

    fn planned_starts(&self) -> usize {
        self.starts
    }

    fn initial_guess(&self) -> Option<&[f64]> {
        self.initial_guess.as_deref()
    }

    fn feasibility_tolerance(&self) -> f64 {
        self.feasibility_tolerance
    }

    fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        if self.starts == 0 {
            return Err(equifinal_core::ValidationError::new(
                "starts",
                "0 must be at least 1",
            ));
        }
        Prune::validate(&self.prune)?;
        validate_common(self.initial_guess.as_deref(), self.feasibility_tolerance)?;
        self.refine.validate().map_err(|e| e.within("refine"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{self, on_threads};

    #[test]
    fn refines_the_best_starts_and_keeps_the_best() {
        let p = testing::rosenbrock_circle();
        let e = Elite {
            starts: 6,
            keep: 2,
            ..Elite::default()
        };
        let r = e.run(&p, &Sqp::default(), &p.x0, 3);
        assert_eq!(r.starts.len(), 8);
        assert!(r.starts[..6].iter().all(|s| s.refined_from.is_none()));
        let from: Vec<usize> = r.starts[6..]
            .iter()
            .map(|s| s.refined_from.unwrap())
            .collect();
        assert_eq!(from.len(), 2);
        assert_ne!(from[0], from[1]);
        assert!((r.best.f - p.f_star).abs() < 1e-8, "{r:?}");
        // A refinement never ends worse than the start it continued from.
        for s in &r.starts[6..] {
            assert!(s.f <= r.starts[s.refined_from.unwrap()].f + 1e-12);
        }
    }

    #[test]
    fn is_bit_identical_on_one_and_two_threads() {
        let p = testing::hs60();
        let e = Elite {
            starts: 5,
            keep: 3,
            ..Elite::default()
        };
        let one = on_threads(1, || e.run(&p, &Sqp::default(), &p.x0, 9));
        let two = on_threads(2, || e.run(&p, &Sqp::default(), &p.x0, 9));
        assert_eq!(one, two);
        assert_eq!(
            one.best.z.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            two.best.z.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }

    #[test]
    fn round_trips_through_serde() {
        let text = r#"{"type":"elite","starts":20,"keep":3}"#;
        let s: Box<dyn Search> = serde_json::from_str(text).unwrap();
        assert!(s.validate().is_ok());
        let json = serde_json::to_string(&s).unwrap();
        let back: Box<dyn Search> = serde_json::from_str(&json).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), json);
        assert!(json.contains(r#""type":"basin_hopping""#));
    }

    #[test]
    fn validation_names_the_field() {
        let e = Elite {
            starts: 0,
            ..Elite::default()
        };
        assert!(
            e.validate()
                .unwrap_err()
                .to_string()
                .starts_with("starts: 0")
        );
        let e = Elite {
            refine: Box::new(Sqp {
                backtrack: 1.5,
                ..Sqp::default()
            }),
            ..Elite::default()
        };
        assert!(
            e.validate()
                .unwrap_err()
                .to_string()
                .starts_with("refine.backtrack: 1.5")
        );
    }

    #[test]
    fn is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<Elite>();
    }
}
