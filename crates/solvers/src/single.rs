//! No search: one run of the solver from the initial guess.

use equifinal_core::{CaseRun, Nlp, Search, SearchReport, Solver, StartRecord};
use serde::{Deserialize, Serialize};

use crate::multi_start::{not_run, validate_common};

/// One run of the solver from the initial guess, nothing else
/// (`[search] type = "none"`): for a global solver (CMA-ES, say) that
/// explores on its own and gains nothing from being restarted.
///
/// ```
/// use equifinal_core::Search;
/// let s: Box<dyn Search> = serde_json::from_str(r#"{"type":"none"}"#).unwrap();
/// assert_eq!(s.planned_starts(), 1);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SingleRun {
    /// The start, one value per decision variable (default: the
    /// parameterisation's own deterministic guess).
    pub initial_guess: Option<Vec<f64>>,
    /// `max |c_i|` for the result to count as feasible (default `1e-9`).
    pub feasibility_tolerance: f64,
}

impl Default for SingleRun {
    fn default() -> Self {
        SingleRun {
            initial_guess: None,
            feasibility_tolerance: 1e-9,
        }
    }
}

equifinal_core::register!(search "none");

#[typetag::serde(name = "none")]
impl Search for SingleRun {
    fn run(
        &self,
        nlp: &dyn Nlp,
        solver: &dyn Solver,
        z0: &[f64],
        seed: u64,
        case: &CaseRun<'_>,
    ) -> SearchReport {
        let best = match case.stopped() {
            Some(stop) => not_run(z0.to_vec(), stop.into()),
            None => solver.solve(nlp, z0, seed, &case.control(0)),
        };
        case.finished(0, &best);
        SearchReport {
            starts: vec![StartRecord::of(0, &best, None)],
            best,
            best_start: 0,
        }
    }

    fn planned_starts(&self) -> usize {
        1
    }

    fn initial_guess(&self) -> Option<&[f64]> {
        self.initial_guess.as_deref()
    }

    fn feasibility_tolerance(&self) -> f64 {
        self.feasibility_tolerance
    }

    fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        validate_common(self.initial_guess.as_deref(), self.feasibility_tolerance)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CmaEs, testing};

    #[test]
    fn is_exactly_one_run_of_the_solver() {
        let p = testing::rosenbrock_circle();
        let r = SingleRun::default().run(&p, &CmaEs::default(), &p.x0, 5, &CaseRun::unwatched());
        assert_eq!(r.starts.len(), 1);
        assert_eq!(r.best, CmaEs::default().minimise(&p, &p.x0, 5));
    }
}
