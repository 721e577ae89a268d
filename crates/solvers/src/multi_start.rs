//! Seeded multi-start: the recipe's solver from many starts, in parallel.

use equifinal_core::{
    CaseRun, Nlp, Paused, Search, SearchReport, SolveReport, Solver, StartRecord,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::sqp::positive;

/// A search that runs the solver from `starts` start points in parallel and
/// keeps the best (`[search] type = "multi_start"`).
///
/// Start 0 is the caller's `z0`; start `k ≥ 1` is uniform in the bounds,
/// drawn from a ChaCha8 generator seeded with `seed` on stream `k`, which
/// then also draws that start's inner seed. Starts are independent and
/// collected in start order, so the result is bit-identical on any number
/// of threads. The best start has the smallest `f` among those with
/// `max |c_i| ≤ feasibility_tolerance` (the smallest residual if none
/// has), ties going to the lower start index.
///
/// With [`MultiStart::prune`] the starts race: see [`Prune`].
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
/// use equifinal_solvers::{MultiStart, Sqp};
/// let report = MultiStart { starts: 4, ..MultiStart::default() }.run(&Circle, &Sqp::default(), &[-1.0, -0.5], 7);
/// assert_eq!(report.starts.len(), 4);
/// assert!((report.best.f - f_star).abs() < 1e-8);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MultiStart {
    /// Number of starts, including the caller's (default `16`).
    pub starts: usize,
    /// Start 0, one value per decision variable (default: the
    /// parameterisation's own deterministic guess).
    pub initial_guess: Option<Vec<f64>>,
    /// `max |c_i|` for a start to count as feasible, in the constraints'
    /// units (default `1e-9`).
    pub feasibility_tolerance: f64,
    /// Race the starts: end the ones behind at given iterations (default:
    /// no race).
    pub prune: Vec<Prune>,
}

impl Default for MultiStart {
    fn default() -> Self {
        MultiStart {
            starts: 16,
            initial_guess: None,
            feasibility_tolerance: 1e-9,
            prune: Vec::new(),
        }
    }
}

/// One round of racing the starts (`[search] prune = [{ after = 80, keep
/// = 75 }]`): once every start still in the race has done `after`
/// iterations or ended, only the `keep` whose current iterate has the
/// lowest `f` (ties to the lower start index) go on; the others end with
/// status `pruned` and the best point each had reached. Rounds follow one
/// another, `after` growing and `keep` shrinking; a round that keeps at
/// least as many starts as are left prunes none.
///
/// The starts that go on run exactly as they would have without pruning,
/// so the result is the same whenever the starts that would have won are
/// among them. The ranking is deterministic, on any number of threads.
/// Only a solver that can pause between iterations ([`Solver::begin`]:
/// `sqp`) is raced; the starts of any other run to their end.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Prune {
    /// The iteration at which the starts are ranked (at least 1).
    pub after: usize,
    /// How many go on (at least 1; as many as are left or more prunes
    /// none).
    pub keep: usize,
}

impl Prune {
    /// Checks the rounds of a race: `after` at least 1 and growing, `keep`
    /// at least 1 and shrinking. A round that keeps at least as many
    /// starts as are left (a recipe cut to few starts) prunes none.
    pub(crate) fn validate(rounds: &[Prune]) -> Result<(), equifinal_core::ValidationError> {
        let (mut after, mut keep) = (0, usize::MAX);
        for (i, round) in rounds.iter().enumerate() {
            if round.after <= after {
                return Err(equifinal_core::ValidationError::new(
                    format!("prune[{i}].after"),
                    format!("{} must be at least {}", round.after, after + 1),
                ));
            }
            if round.keep == 0 || round.keep >= keep {
                return Err(equifinal_core::ValidationError::new(
                    format!("prune[{i}].keep"),
                    if i == 0 {
                        "0 must be at least 1".to_string()
                    } else {
                        format!(
                            "{} must be at least 1 and fewer than the round before's {keep}",
                            round.keep
                        )
                    },
                ));
            }
            (after, keep) = (round.after, round.keep);
        }
        Ok(())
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

    /// Runs `solver` from every start, unwatched, and reports them all.
    ///
    /// # Panics
    /// If `starts ≥ 2` and a bound is infinite.
    pub fn run(&self, nlp: &dyn Nlp, solver: &dyn Solver, z0: &[f64], seed: u64) -> SearchReport {
        Search::run(self, nlp, solver, z0, seed, &CaseRun::unwatched())
    }

    /// Every start's full report, in start order. A start that would begin
    /// after the case run says stop is not run: its report is the start
    /// point with the stop's status.
    pub(crate) fn reports(
        &self,
        nlp: &dyn Nlp,
        solver: &dyn Solver,
        z0: &[f64],
        seed: u64,
        case: &CaseRun<'_>,
    ) -> Vec<SolveReport> {
        if !self.prune.is_empty() {
            return self.raced(nlp, solver, z0, seed, case);
        }
        (0..self.starts.max(1))
            .into_par_iter()
            .map(|k| {
                let (z, inner_seed) = self.start(nlp, z0, seed, k);
                let r = match case.stopped() {
                    Some(stop) => not_run(z, stop.into()),
                    None => solver.solve(nlp, &z, inner_seed, &case.control(k)),
                };
                case.finished(k, &r);
                r
            })
            .collect()
    }

    /// [`Self::reports`] with the starts raced (see [`Prune`]): the
    /// starts still in the race are run to each round's `after`, then only
    /// its `keep` best stay in.
    fn raced(
        &self,
        nlp: &dyn Nlp,
        solver: &dyn Solver,
        z0: &[f64],
        seed: u64,
        case: &CaseRun<'_>,
    ) -> Vec<SolveReport> {
        let n = self.starts.max(1);
        let controls: Vec<_> = (0..n).map(|k| case.control(k)).collect();
        // A start that cannot pause (or is not run) is done at once.
        let mut slots: Vec<Slot<'_>> = (0..n)
            .into_par_iter()
            .map(|k| {
                let (z, inner_seed) = self.start(nlp, z0, seed, k);
                let report = match case.stopped() {
                    Some(stop) => not_run(z, stop.into()),
                    None => match solver.begin(nlp, &z, inner_seed, &controls[k]) {
                        Some(run) => return Slot::Running(run),
                        None => solver.solve(nlp, &z, inner_seed, &controls[k]),
                    },
                };
                case.finished(k, &report);
                Slot::Done {
                    f: report.f,
                    report,
                }
            })
            .collect();
        let mut racing = vec![true; n];
        for round in &self.prune {
            slots
                .par_iter_mut()
                .enumerate()
                .filter(|(k, _)| racing[*k])
                .for_each(|(k, slot)| {
                    if let Slot::Running(run) = slot {
                        if !run.advance(round.after) {
                            slot.finish(k, case);
                        }
                    }
                });
            let mut order: Vec<usize> = (0..n).filter(|&k| racing[k]).collect();
            order.sort_by(|&a, &b| slots[a].f().total_cmp(&slots[b].f()).then(a.cmp(&b)));
            for &k in order.iter().skip(round.keep) {
                racing[k] = false;
            }
            slots
                .par_iter_mut()
                .enumerate()
                .filter(|(k, _)| !racing[*k])
                .for_each(|(k, slot)| slot.finish(k, case));
        }
        slots
            .into_par_iter()
            .enumerate()
            .map(|(k, mut slot)| {
                if let Slot::Running(run) = &mut slot {
                    run.advance(usize::MAX);
                }
                slot.finish(k, case);
                match slot {
                    Slot::Done { report, .. } => report,
                    Slot::Running(_) => unreachable!("finished above"),
                }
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

/// A start in a race: its run, or once done its report and the `f` it is
/// ranked by (its current iterate's when it ended, as for a running start).
enum Slot<'a> {
    Running(Box<dyn Paused + 'a>),
    Done { report: SolveReport, f: f64 },
}

impl Slot<'_> {
    fn f(&self) -> f64 {
        match self {
            Slot::Running(run) => run.current(),
            Slot::Done { f, .. } => *f,
        }
    }

    /// Ends a running start here (pruned, if its run had not ended) and
    /// tells the case it finished; a start already done stays as it is.
    fn finish(&mut self, start: usize, case: &CaseRun<'_>) {
        if !matches!(self, Slot::Running(_)) {
            return;
        }
        let placeholder = Slot::Done {
            report: not_run(Vec::new(), equifinal_core::Status::Pruned),
            f: f64::INFINITY,
        };
        let Slot::Running(run) = std::mem::replace(self, placeholder) else {
            unreachable!("checked above");
        };
        let f = run.current();
        let report = run.report();
        case.finished(start, &report);
        *self = Slot::Done { report, f };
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

pub(crate) fn not_run(z: Vec<f64>, status: equifinal_core::Status) -> SolveReport {
    SolveReport {
        z,
        f: f64::INFINITY,
        max_residual: f64::INFINITY,
        status,
        iterations: 0,
        evaluations: 0,
        gradient_evaluations: 0,
    }
}

/// Checks the settings every search shares.
pub(crate) fn validate_common(
    initial_guess: Option<&[f64]>,
    feasibility_tolerance: f64,
) -> Result<(), equifinal_core::ValidationError> {
    positive("feasibility_tolerance", feasibility_tolerance)?;
    if let Some((i, v)) = initial_guess
        .unwrap_or_default()
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
    {
        return Err(equifinal_core::ValidationError::new(
            format!("initial_guess[{i}]"),
            format!("{v} must be finite"),
        ));
    }
    Ok(())
}

equifinal_core::register!(search "multi_start");

#[typetag::serde(name = "multi_start")]
impl Search for MultiStart {
    fn run(
        &self,
        nlp: &dyn Nlp,
        solver: &dyn Solver,
        z0: &[f64],
        seed: u64,
        case: &CaseRun<'_>,
    ) -> SearchReport {
        let reports = self.reports(nlp, solver, z0, seed, case);
        let best_start = self.pick(&reports);
        let starts = reports
            .iter()
            .enumerate()
            .map(|(start, r)| StartRecord::of(start, r, None))
            .collect();
        SearchReport {
            best: reports[best_start].clone(),
            best_start,
            starts,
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
        validate_common(self.initial_guess.as_deref(), self.feasibility_tolerance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{self, on_threads};
    use crate::{CmaEs, NelderMead, Sqp};
    use equifinal_core::{Budget, Executor, Status};

    #[test]
    fn finds_the_global_optimum_a_single_start_misses() {
        // From (−1.2, 1) SQP alone lands on the local optimum (f ≈ 3.19).
        let p = testing::rosenbrock_circle();
        let ms = MultiStart {
            starts: 8,
            ..MultiStart::default()
        };
        let r = ms.run(&p, &Sqp::default(), &p.x0, 42);
        assert!((r.best.f - p.f_star).abs() <= 1e-8, "{r:?}");
        assert!(r.best.max_residual <= 1e-9);
        assert_eq!(r.starts.len(), 8);
        assert!((r.starts[0].f - 3.186_378_995_5).abs() < 1e-6);
        assert_ne!(r.best_start, 0);
        assert!(r.gradient_evaluations() > r.best.gradient_evaluations);
    }

    #[test]
    fn is_bit_identical_on_one_and_two_threads() {
        let p = testing::rosenbrock_circle();
        for solver in [
            Box::new(Sqp::default()) as Box<dyn Solver>,
            Box::new(NelderMead::default()),
            Box::new(CmaEs::default()),
        ] {
            let ms = MultiStart {
                starts: 6,
                ..MultiStart::default()
            };
            let one = on_threads(1, || ms.run(&p, &*solver, &p.x0, 9));
            let two = on_threads(2, || ms.run(&p, &*solver, &p.x0, 9));
            assert_eq!(one, two);
            let bits = |r: &SearchReport| r.best.z.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&one), bits(&two));
        }
    }

    /// Racing the starts ends the ones behind at `after` and leaves every
    /// other start's report as it was; the same bits on one and two threads.
    #[test]
    fn a_race_prunes_the_starts_behind_and_changes_no_other() {
        let p = testing::rosenbrock_circle();
        let plain = MultiStart {
            starts: 12,
            ..MultiStart::default()
        };
        let raced = MultiStart {
            prune: vec![Prune { after: 3, keep: 4 }],
            ..plain.clone()
        };
        let all = plain.run(&p, &Sqp::default(), &p.x0, 5);
        let one = on_threads(1, || raced.run(&p, &Sqp::default(), &p.x0, 5));
        let two = on_threads(2, || raced.run(&p, &Sqp::default(), &p.x0, 5));
        assert_eq!(one, two);
        let mut pruned = 0;
        for (a, r) in all.starts.iter().zip(&one.starts) {
            if r.status == Status::Pruned {
                pruned += 1;
                assert_eq!(r.iterations, 3);
                assert!(a.iterations > 3);
            } else {
                assert_eq!(a, r);
            }
        }
        assert!(pruned >= 1, "{:?}", one.starts);
        assert!(one.starts.iter().filter(|r| r.iterations > 3).count() <= 4);
        // A solver that cannot pause runs every start to its end.
        let nm = raced.run(&p, &NelderMead::default(), &p.x0, 5);
        assert_eq!(nm, plain.run(&p, &NelderMead::default(), &p.x0, 5));
    }

    #[test]
    fn a_race_is_checked() {
        let at = |rounds: &[(usize, usize)]| {
            MultiStart {
                starts: 10,
                prune: rounds
                    .iter()
                    .map(|&(after, keep)| Prune { after, keep })
                    .collect(),
                ..MultiStart::default()
            }
            .validate()
            .map_err(|e| e.to_string())
        };
        assert!(at(&[(5, 3)]).is_ok());
        assert!(at(&[(2, 8), (5, 3)]).is_ok());
        // More kept than there are starts: a round that prunes none.
        assert!(at(&[(5, 75)]).is_ok());
        assert!(at(&[(0, 3)]).unwrap_err().contains("prune[0].after"));
        assert!(at(&[(5, 0)]).unwrap_err().contains("prune[0].keep"));
        let e = at(&[(5, 6), (5, 3)]).unwrap_err();
        assert!(
            e.contains("prune[1].after") && e.contains("at least 6"),
            "{e}"
        );
        let e = at(&[(5, 6), (9, 6)]).unwrap_err();
        assert!(
            e.contains("prune[1].keep") && e.contains("the round before's 6"),
            "{e}"
        );
    }

    #[test]
    fn an_unspent_budget_and_observers_change_nothing() {
        struct Quiet;
        impl equifinal_core::Observer for Quiet {}
        let p = testing::rosenbrock_circle();
        let ms = MultiStart {
            starts: 5,
            ..MultiStart::default()
        };
        let plain = ms.run(&p, &Sqp::default(), &p.x0, 3);
        let exec = Executor::new()
            .with_budget(Budget {
                evaluations_per_start: Some(1_000_000),
                wall_time: Some(std::time::Duration::from_secs(3600)),
            })
            .with_observer(&Quiet);
        let watched = Search::run(&ms, &p, &Sqp::default(), &p.x0, 3, &exec.case("c"));
        assert_eq!(plain, watched);
    }

    #[test]
    fn a_spent_budget_stops_every_start_with_its_best_point_so_far() {
        let p = testing::rosenbrock_circle();
        let ms = MultiStart {
            starts: 4,
            ..MultiStart::default()
        };
        let exec = Executor::new().with_budget(Budget {
            evaluations_per_start: Some(3),
            wall_time: None,
        });
        let r = Search::run(&ms, &p, &Sqp::default(), &p.x0, 3, &exec.case("c"));
        for s in &r.starts {
            assert_eq!(s.status, Status::BudgetExhausted, "{s:?}");
            // Checked once per iteration: at most one iteration's worth over.
            assert!(s.iterations <= 1, "{s:?}");
            assert!(s.f.is_finite());
        }
    }

    #[test]
    fn a_cancelled_case_runs_no_start() {
        use std::sync::Arc;
        use std::sync::atomic::AtomicBool;
        let p = testing::rosenbrock_circle();
        let ms = MultiStart::default();
        let exec = Executor::new().with_cancel(Arc::new(AtomicBool::new(true)));
        let r = Search::run(&ms, &p, &Sqp::default(), &p.x0, 3, &exec.case("c"));
        assert!(r.interrupted());
        assert_eq!(r.evaluations() + r.gradient_evaluations(), 0);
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
    fn round_trips_through_serde_as_a_boxed_search() {
        let text = r#"{"type":"multi_start","starts":8}"#;
        let s: Box<dyn Search> = serde_json::from_str(text).unwrap();
        assert!(s.validate().is_ok());
        let json = serde_json::to_string(&s).unwrap();
        let back: Box<dyn Search> = serde_json::from_str(&json).unwrap();
        assert_eq!(serde_json::to_string(&back).unwrap(), json);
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
        let unknown =
            serde_json::from_str::<Box<dyn Search>>(r#"{"type":"multi_start","inner":3}"#);
        assert!(unknown.unwrap_err().to_string().contains("inner"));
    }

    #[test]
    fn validation_names_the_field() {
        let ms = MultiStart {
            starts: 0,
            ..MultiStart::default()
        };
        assert!(ms.validate().unwrap_err().to_string().contains("starts: 0"));
        let ms = MultiStart {
            initial_guess: Some(vec![0.0, f64::NAN]),
            ..MultiStart::default()
        };
        assert!(
            ms.validate()
                .unwrap_err()
                .to_string()
                .contains("initial_guess[1]")
        );
    }

    #[test]
    fn is_send_and_sync() {
        fn check<T: Send + Sync>() {}
        check::<MultiStart>();
        check::<Box<dyn Search>>();
    }
}
