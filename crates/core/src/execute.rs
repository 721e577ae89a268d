//! The executor: owns every run's budget, cancellation and observers.
//!
//! Solvers iterate; after every iteration they ask their [`Control`], and a
//! control handed out by an [`Executor`] answers from the executor's state:
//! a raised cancellation flag (Ctrl-C) or an exhausted budget breaks the
//! run, which then returns its best point so far. Observers see every
//! iteration and every finished start; they cannot change a result, so a run
//! that is not stopped is bit-identical with or without them.
//!
//! ```
//! use std::sync::Arc;
//! use std::sync::atomic::{AtomicBool, Ordering};
//! use equifinal_core::{Budget, Executor, Observer, SolveReport};
//!
//! struct Count(std::sync::atomic::AtomicUsize);
//! impl Observer for Count {
//!     fn start_finished(&self, _case: &str, _start: usize, _r: &SolveReport) {
//!         self.0.fetch_add(1, Ordering::Relaxed);
//!     }
//! }
//! let count = Count(Default::default());
//! let cancel = Arc::new(AtomicBool::new(false));
//! let exec = Executor::new()
//!     .with_budget(Budget { evaluations_per_start: Some(1000), ..Budget::default() })
//!     .with_cancel(cancel.clone())
//!     .with_observer(&count);
//! let case = exec.case("inertia/minimise");
//! assert!(case.stopped().is_none());
//! cancel.store(true, Ordering::Relaxed);
//! assert!(case.stopped().is_some());
//! ```

use std::ops::ControlFlow;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::solver::{Control, Iterate, SolveReport, Stop};

/// Limits on a run. A per-start evaluation budget keeps results
/// deterministic (each start stops after the same work on any machine); a
/// wall-time budget does not, and is meant for exploration.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Budget {
    /// Largest number of objective plus gradient evaluations one solver run
    /// may make (`None`: no limit). Checked once per iteration, so a run may
    /// overshoot by one iteration's evaluations; the inner runs of a nested
    /// solver (basin hopping) each count their own.
    pub evaluations_per_start: Option<usize>,
    /// Wall time for everything the executor runs, from its creation
    /// (`None`: no limit).
    pub wall_time: Option<Duration>,
}

/// Hears what runs do. Called from worker threads; every method has a no-op
/// default.
pub trait Observer: Sync {
    /// Start `start` of case `case` finished an iteration.
    fn iteration(&self, case: &str, start: usize, it: &Iterate<'_>) {
        let _ = (case, start, it);
    }
    /// Start `start` of case `case` ended with `report`.
    fn start_finished(&self, case: &str, start: usize, report: &SolveReport) {
        let _ = (case, start, report);
    }
}

impl Observer for () {}

/// Owns the budget, the cancellation flag and the observers of every run
/// it hands a [`Control`] to.
///
/// Who calls it: the recipe's run loop makes one executor per run, opens a
/// [`CaseRun`] per case with [`Executor::case`] and passes it to the
/// recipe's [`Search`](crate::Search).
#[derive(Default)]
pub struct Executor<'o> {
    budget: Budget,
    deadline: Option<Instant>,
    cancel: Option<Arc<AtomicBool>>,
    observers: Vec<&'o dyn Observer>,
}

impl std::fmt::Debug for Executor<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Executor")
            .field("budget", &self.budget)
            .field("cancelled", &self.cancelled())
            .field("observers", &self.observers.len())
            .finish()
    }
}

/// An executor with no budget, no cancellation and no observers.
static UNWATCHED: Executor<'static> = Executor {
    budget: Budget {
        evaluations_per_start: None,
        wall_time: None,
    },
    deadline: None,
    cancel: None,
    observers: Vec::new(),
};

impl<'o> Executor<'o> {
    /// No budget, no cancellation, no observers.
    pub fn new() -> Self {
        Executor::default()
    }

    /// Sets the budget; a wall-time budget counts from now.
    pub fn with_budget(mut self, budget: Budget) -> Self {
        self.deadline = budget.wall_time.map(|d| Instant::now() + d);
        self.budget = budget;
        self
    }

    /// Runs stop with [`Stop::Interrupted`] once `flag` is raised (a
    /// signal handler raises it on Ctrl-C).
    pub fn with_cancel(mut self, flag: Arc<AtomicBool>) -> Self {
        self.cancel = Some(flag);
        self
    }

    /// Adds an observer.
    pub fn with_observer(mut self, observer: &'o dyn Observer) -> Self {
        self.observers.push(observer);
        self
    }

    /// The budget.
    pub fn budget(&self) -> Budget {
        self.budget
    }

    /// The cancellation flag, for work that checks it itself (a replay on
    /// a rig, say).
    pub fn cancel_flag(&self) -> Option<Arc<AtomicBool>> {
        self.cancel.clone()
    }

    /// Whether the cancellation flag is raised.
    pub fn cancelled(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|f| f.load(Ordering::Relaxed))
    }

    /// Why everything should stop now, if it should (cancellation first,
    /// then the wall-time budget).
    pub fn stopped(&self) -> Option<Stop> {
        if self.cancelled() {
            Some(Stop::Interrupted)
        } else if self.deadline.is_some_and(|d| Instant::now() >= d) {
            Some(Stop::BudgetExhausted)
        } else {
            None
        }
    }

    /// Opens case `name`: the handle a search runs its starts through.
    pub fn case<'e>(&'e self, name: &'e str) -> CaseRun<'e> {
        CaseRun {
            executor: self,
            name,
        }
    }
}

/// One case being run by an [`Executor`]: hands each start its
/// [`Control`] and tells the observers when a start ends.
#[derive(Debug, Clone, Copy)]
pub struct CaseRun<'e> {
    executor: &'e Executor<'e>,
    name: &'e str,
}

impl CaseRun<'static> {
    /// A case run with no budget, no cancellation and nobody watching, for
    /// running a search directly.
    pub fn unwatched() -> Self {
        CaseRun {
            executor: &UNWATCHED,
            name: "",
        }
    }
}

impl<'e> CaseRun<'e> {
    /// The case's name.
    pub fn name(&self) -> &str {
        self.name
    }

    /// Why no new start should begin, if none should.
    pub fn stopped(&self) -> Option<Stop> {
        self.executor.stopped()
    }

    /// The control for start `start` (starts and refinements are numbered
    /// as in the search's report).
    pub fn control(&self, start: usize) -> StartControl<'e> {
        StartControl { case: *self, start }
    }

    /// Start `start` ended with `report`.
    pub fn finished(&self, start: usize, report: &SolveReport) {
        for o in &self.executor.observers {
            o.start_finished(self.name, start, report);
        }
    }
}

/// The [`Control`] of one start of one case.
#[derive(Debug, Clone, Copy)]
pub struct StartControl<'e> {
    case: CaseRun<'e>,
    start: usize,
}

impl Control for StartControl<'_> {
    fn iteration(&self, it: &Iterate<'_>) -> ControlFlow<Stop> {
        let exec = self.case.executor;
        for o in &exec.observers {
            o.iteration(self.case.name, self.start, it);
        }
        self.poll(it.evaluations + it.gradient_evaluations)
    }

    fn poll(&self, evaluations: usize) -> ControlFlow<Stop> {
        let exec = self.case.executor;
        if let Some(stop) = exec.stopped() {
            return ControlFlow::Break(stop);
        }
        match exec.budget.evaluations_per_start {
            Some(max) if evaluations >= max => ControlFlow::Break(Stop::BudgetExhausted),
            _ => ControlFlow::Continue(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(evaluations: usize) -> Iterate<'static> {
        Iterate {
            iteration: 1,
            z: &[],
            f: 0.0,
            max_residual: 0.0,
            evaluations,
            gradient_evaluations: 0,
        }
    }

    #[test]
    fn an_evaluation_budget_stops_a_start_once_spent() {
        let exec = Executor::new().with_budget(Budget {
            evaluations_per_start: Some(10),
            wall_time: None,
        });
        let c = exec.case("c").control(0);
        assert_eq!(c.iteration(&at(9)), ControlFlow::Continue(()));
        assert_eq!(
            c.iteration(&at(10)),
            ControlFlow::Break(Stop::BudgetExhausted)
        );
    }

    #[test]
    fn cancellation_stops_every_start_and_wins_over_the_budget() {
        let flag = Arc::new(AtomicBool::new(false));
        let exec = Executor::new()
            .with_budget(Budget {
                evaluations_per_start: Some(10),
                wall_time: Some(Duration::ZERO),
            })
            .with_cancel(flag.clone());
        let c = exec.case("c").control(3);
        assert_eq!(
            c.iteration(&at(0)),
            ControlFlow::Break(Stop::BudgetExhausted)
        );
        flag.store(true, Ordering::Relaxed);
        assert_eq!(c.iteration(&at(0)), ControlFlow::Break(Stop::Interrupted));
        assert_eq!(exec.case("d").stopped(), Some(Stop::Interrupted));
    }

    #[test]
    fn observers_see_iterations_and_finished_starts_with_their_case() {
        use std::sync::Mutex;
        #[derive(Default)]
        struct Log(Mutex<Vec<String>>);
        impl Observer for Log {
            fn iteration(&self, case: &str, start: usize, it: &Iterate<'_>) {
                self.0
                    .lock()
                    .unwrap()
                    .push(format!("{case}#{start} it {}", it.iteration));
            }
            fn start_finished(&self, case: &str, start: usize, _: &SolveReport) {
                self.0.lock().unwrap().push(format!("{case}#{start} done"));
            }
        }
        let log = Log::default();
        let exec = Executor::new().with_observer(&log);
        let case = exec.case("mu/minimise");
        let _ = case.control(2).iteration(&at(0));
        case.finished(
            2,
            &SolveReport {
                z: vec![],
                f: 0.0,
                max_residual: 0.0,
                status: crate::Status::Converged,
                iterations: 1,
                evaluations: 1,
                gradient_evaluations: 0,
            },
        );
        assert_eq!(
            *log.0.lock().unwrap(),
            ["mu/minimise#2 it 1", "mu/minimise#2 done"]
        );
    }

    #[test]
    fn the_unwatched_case_never_stops() {
        let case = CaseRun::unwatched();
        assert_eq!(case.stopped(), None);
        assert_eq!(
            case.control(0).iteration(&at(usize::MAX)),
            ControlFlow::Continue(())
        );
    }
}
