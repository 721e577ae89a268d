//! Seeded multi-start: one inner solver from many starts, in parallel.

use equifinal_core::{Nlp, SolveReport, Solver, Status};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::Sqp;
use crate::sqp::positive;

/// Runs `inner` from `starts` start points in parallel and keeps the best.
///
/// Start 0 is the caller's `z0`; start `k ≥ 1` is uniform in the bounds,
/// drawn from a ChaCha8 generator seeded with `seed` on stream `k`, which
/// then also draws that start's inner seed. Starts are independent and
/// collected in start order, so the result is bit-identical on any number
/// of threads. The best start has the smallest `f` among those with
/// `max |c_i| ≤ feasibility_tolerance` (the smallest residual if none
/// has), ties going to the lower start index.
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
/// use equifinal_solvers::MultiStart;
/// let report = MultiStart { starts: 4, ..MultiStart::default() }.run(&Circle, &[-1.0, -0.5], 7);
/// assert_eq!(report.starts.len(), 4);
/// assert!((report.best.f - f_star).abs() < 1e-8);
/// ```
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MultiStart {
    /// Number of starts, including the caller's (default `8`).
    pub starts: usize,
    /// The solver run from each start (default [`Sqp`] with its defaults).
    pub inner: Box<dyn Solver>,
    /// `max |c_i|` for a start to count as feasible, in the constraints'
    /// units (default `1e-9`).
    pub feasibility_tolerance: f64,
}

impl Default for MultiStart {
    fn default() -> Self {
        MultiStart {
            starts: 8,
            inner: Box::new(Sqp::default()),
            feasibility_tolerance: 1e-9,
        }
    }
}

/// What one start of a [`MultiStart`] produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartRecord {
    /// Index of the start (0 is the caller's `z0`).
    pub start: usize,
    /// How the inner run ended.
    pub status: Status,
    /// Its final `f`.
    pub f: f64,
    /// Its final `max |c_i|`.
    pub max_residual: f64,
    /// Its iterations.
    pub iterations: usize,
    /// Its calls of [`Nlp::eval`].
    pub evaluations: usize,
    /// Its calls of [`Nlp::eval_with_gradient`].
    pub gradient_evaluations: usize,
    /// For a refinement run of an [`Elite`](crate::Elite), the start it
    /// continued from (`None` for a start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined_from: Option<usize>,
}

impl StartRecord {
    /// The record of report `r` of start `start`.
    pub(crate) fn of(start: usize, r: &SolveReport, refined_from: Option<usize>) -> Self {
        StartRecord {
            start,
            status: r.status.clone(),
            f: r.f,
            max_residual: r.max_residual,
            iterations: r.iterations,
            evaluations: r.evaluations,
            gradient_evaluations: r.gradient_evaluations,
            refined_from,
        }
    }
}

/// The outcome of a [`MultiStart`] run: the best start's report and a
/// record of every start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultiStartReport {
    /// The best start's report, unchanged.
    pub best: SolveReport,
    /// Index of the best start.
    pub best_start: usize,
    /// Every start, in start order.
    pub starts: Vec<StartRecord>,
}

impl MultiStartReport {
    /// Calls of [`Nlp::eval`] summed over all starts.
    pub fn evaluations(&self) -> usize {
        self.starts.iter().map(|s| s.evaluations).sum()
    }

    /// Calls of [`Nlp::eval_with_gradient`] summed over all starts.
    pub fn gradient_evaluations(&self) -> usize {
        self.starts.iter().map(|s| s.gradient_evaluations).sum()
    }

    /// Inner iterations summed over all starts.
    pub fn iterations(&self) -> usize {
        self.starts.iter().map(|s| s.iterations).sum()
    }
}

impl MultiStart {
    /// The start point and inner seed of start `k` (`k ≥ 1`; start 0 is `z0`
    /// with the inner seed drawn the same way).
    pub fn start(&self, nlp: &dyn Nlp, z0: &[f64], seed: u64, k: usize) -> (Vec<f64>, u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(k as u64);
        let z = if k == 0 {
            z0.to_vec()
        } else {
            let (lb, ub) = nlp.bounds();
            lb.iter()
                .zip(&ub)
                .map(|(&l, &u)| {
                    assert!(
                        l.is_finite() && u.is_finite(),
                        "multi-start draws starts in the bounds, which must be finite"
                    );
                    l + (u - l) * rng.random::<f64>()
                })
                .collect()
        };
        (z, rng.random::<u64>())
    }

    /// Runs every start and reports them all.
    ///
    /// # Panics
    /// If `starts ≥ 2` and a bound is infinite.
    pub fn run(&self, nlp: &dyn Nlp, z0: &[f64], seed: u64) -> MultiStartReport {
        self.run_with_progress(nlp, z0, seed, &|| {})
    }

    /// Like [`MultiStart::run`], calling `done` (from worker threads) as each
    /// start finishes; the result does not depend on it.
    pub fn run_with_progress(
        &self,
        nlp: &dyn Nlp,
        z0: &[f64],
        seed: u64,
        done: &(dyn Fn() + Sync),
    ) -> MultiStartReport {
        let reports = self.reports(nlp, z0, seed, done);
        let best_start = self.pick(&reports);
        let starts = reports
            .iter()
            .enumerate()
            .map(|(start, r)| StartRecord::of(start, r, None))
            .collect();
        MultiStartReport {
            best: reports[best_start].clone(),
            best_start,
            starts,
        }
    }

    /// Every start's full report, in start order.
    pub(crate) fn reports(
        &self,
        nlp: &dyn Nlp,
        z0: &[f64],
        seed: u64,
        done: &(dyn Fn() + Sync),
    ) -> Vec<SolveReport> {
        (0..self.starts.max(1))
            .into_par_iter()
            .map(|k| {
                let (z, inner_seed) = self.start(nlp, z0, seed, k);
                let r = self.inner.minimise(nlp, &z, inner_seed);
                done();
                r
            })
            .collect()
    }

    /// Index of the best report (see [`MultiStart`]).
    pub(crate) fn pick(&self, reports: &[SolveReport]) -> usize {
        let mut best = 0;
        for (k, r) in reports.iter().enumerate().skip(1) {
            if better(r, &reports[best], self.feasibility_tolerance) {
                best = k;
            }
        }
        best
    }
}

/// Whether `a` beats `b`: feasible (`max |c_i| ≤ tolerance`, finite `f`)
/// beats infeasible, then the smaller `f`, or between two infeasible
/// reports the smaller residual; a tie is not better.
pub(crate) fn better(a: &SolveReport, b: &SolveReport, tolerance: f64) -> bool {
    let feasible = |r: &SolveReport| r.max_residual <= tolerance && r.f.is_finite();
    match (feasible(a), feasible(b)) {
        (true, true) => a.f < b.f,
        (true, false) => true,
        (false, true) => false,
        (false, false) => a.max_residual < b.max_residual,
    }
}

equifinal_core::register!(solver "multi_start");

#[typetag::serde(name = "multi_start")]
impl Solver for MultiStart {
    /// The best start's point, with iterations and evaluations summed over all starts.
    fn minimise(&self, nlp: &dyn Nlp, z0: &[f64], seed: u64) -> SolveReport {
        let report = self.run(nlp, z0, seed);
        SolveReport {
            iterations: report.iterations(),
            evaluations: report.evaluations(),
            gradient_evaluations: report.gradient_evaluations(),
            ..report.best
        }
    }

    fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        if self.starts == 0 {
            return Err(equifinal_core::ValidationError::new(
                "starts",
                "0 must be at least 1",
            ));
        }
        positive("feasibility_tolerance", self.feasibility_tolerance)?;
        self.inner.validate().map_err(|e| e.within("inner"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{self, on_threads};
    use crate::{CmaEs, NelderMead};

    #[test]
    fn finds_the_global_optimum_a_single_start_misses() {
        // From (−1.2, 1) SQP alone lands on the local optimum (f ≈ 3.19).
        let p = testing::rosenbrock_circle();
        let ms = MultiStart::default();
        let r = ms.run(&p, &p.x0, 42);
        assert!((r.best.f - p.f_star).abs() <= 1e-8, "{r:?}");
        assert!(r.best.max_residual <= 1e-9);
        assert_eq!(r.starts.len(), 8);
        assert!((r.starts[0].f - 3.186_378_995_5).abs() < 1e-6);
        assert_ne!(r.best_start, 0);
        let s = ms.minimise(&p, &p.x0, 42);
        assert_eq!(s.z, r.best.z);
        assert_eq!(s.evaluations, r.evaluations());
        assert_eq!(s.gradient_evaluations, r.gradient_evaluations());
        assert!(s.gradient_evaluations > r.best.gradient_evaluations);
    }

    #[test]
    fn is_bit_identical_on_one_and_two_threads() {
        let p = testing::rosenbrock_circle();
        for inner in [
            Box::new(Sqp::default()) as Box<dyn Solver>,
            Box::new(NelderMead::default()),
            Box::new(CmaEs::default()),
        ] {
            let ms = MultiStart {
                starts: 6,
                inner,
                ..MultiStart::default()
            };
            let one = on_threads(1, || ms.run(&p, &p.x0, 9));
            let two = on_threads(2, || ms.run(&p, &p.x0, 9));
            assert_eq!(one, two);
            let bits =
                |r: &MultiStartReport| r.best.z.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&one), bits(&two));
        }
    }

    #[test]
    fn starts_depend_on_seed_and_index_only() {
        let p = testing::rosenbrock_circle();
        let ms = MultiStart::default();
        let (a, sa) = ms.start(&p, &p.x0, 5, 3);
        let (b, sb) = ms.start(&p, &p.x0, 5, 3);
        assert_eq!((a.clone(), sa), (b, sb));
        let (c, _) = ms.start(&p, &p.x0, 5, 4);
        let (d, _) = ms.start(&p, &p.x0, 6, 3);
        assert_ne!(a, c);
        assert_ne!(a, d);
        assert!(a.iter().all(|v| (-2.0..=2.0).contains(v)));
        assert_eq!(ms.start(&p, &p.x0, 5, 0).0, p.x0);
    }

    #[test]
    fn ties_go_to_the_lower_start_and_feasibility_comes_first() {
        let ms = MultiStart::default();
        let r = |f: f64, res: f64| SolveReport {
            z: vec![],
            f,
            max_residual: res,
            status: Status::Converged,
            iterations: 0,
            evaluations: 0,
            gradient_evaluations: 0,
        };
        assert_eq!(ms.pick(&[r(1.0, 0.0), r(1.0, 0.0)]), 0);
        assert_eq!(ms.pick(&[r(-5.0, 1e-3), r(1.0, 1e-12)]), 1);
        assert_eq!(ms.pick(&[r(-5.0, 1e-3), r(1.0, 1e-4)]), 1);
    }

    #[test]
    fn round_trips_through_serde_as_a_boxed_solver() {
        let text = r#"{"type":"multi_start","starts":8,"inner":{"type":"sqp"}}"#;
        let s: Box<dyn Solver> = serde_json::from_str(text).unwrap();
        assert!(s.validate().is_ok());
        let json = serde_json::to_string(&s).unwrap();
        let back: Box<dyn Solver> = serde_json::from_str(&json).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), json);
        assert!(json.contains(r#""type":"multi_start""#) && json.contains(r#""type":"sqp""#));
        for text in [
            r#"{"type":"nelder_mead","max_evaluations":100}"#,
            r#"{"type":"cma_es","population":12,"augmented":{"initial_penalty":100.0}}"#,
            r#"{"type":"sqp","polish":{"max_iterations":3}}"#,
        ] {
            let s: Box<dyn Solver> = serde_json::from_str(text).unwrap();
            assert!(s.validate().is_ok(), "{text}");
        }
        let unknown = serde_json::from_str::<Box<dyn Solver>>(r#"{"type":"sqp","max_iter":3}"#);
        assert!(unknown.unwrap_err().to_string().contains("max_iter"));
    }

    #[test]
    fn validation_names_the_inner_field() {
        let ms = MultiStart {
            inner: Box::new(Sqp {
                backtrack: 1.5,
                ..Sqp::default()
            }),
            ..MultiStart::default()
        };
        assert!(
            ms.validate()
                .unwrap_err()
                .to_string()
                .contains("inner.backtrack: 1.5")
        );
        let ms = MultiStart {
            starts: 0,
            ..MultiStart::default()
        };
        assert!(ms.validate().unwrap_err().to_string().contains("starts: 0"));
    }

    #[test]
    fn is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<MultiStart>();
        check::<Box<dyn Solver>>();
    }
}
