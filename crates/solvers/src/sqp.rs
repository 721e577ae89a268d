//! Sequential quadratic programming with a damped-BFGS Hessian, QP steps by
//! clarabel, an ℓ1 merit line search and a KKT stopping test.

use equifinal_core::{Control, Nlp, Paused, SolveReport, Solver, Status};
use serde::{Deserialize, Serialize};

use crate::counted::{Best, Counted, Differentiated, Point, max_abs, merit, merit_of};
use crate::polish::Polish;
use crate::qp::{QpOptions, Step, Subproblem};

mod bfgs;
mod kkt;
mod line_search;

use bfgs::identity;
use kkt::{qp_stationarity, stationary};

/// Damped-BFGS SQP (Powell damping) for `min f(z)` s.t. `c(z) = 0`, `lb ≤ z ≤ ub`.
///
/// Each iteration solves the QP `min ½dᵀBd + ∇fᵀd` s.t. `J d = −c`,
/// `lb − z ≤ d ≤ ub − z`: first by a few dense primal-dual active-set
/// solves warm-started from the previous QP's active set (kept only when the
/// QP's KKT conditions hold, so the step is the QP's exact solution), else by
/// clarabel (then refined exactly on the active set it identifies), and by
/// clarabel on the elastic QP with ℓ1 slacks if the QP is infeasible. The
/// step is searched on the merit `f + Σ μ_i |c_i|` with `μ` following the
/// multipliers (Powell's rule): a bisection for the weak Wolfe conditions
/// by default (at a kink of a piecewise-smooth `f` it steps across, so BFGS
/// learns the kink's curvature), or Armijo backtracking; a rejected full
/// step gets a second-order correction, and a point that cannot be
/// evaluated counts as `+∞`. A trial that will likely fail the Armijo test
/// (a backtrack before any trial passed, a correction) is evaluated on
/// values first and differentiated only once it passes. The run stops when the projected Lagrangian
/// gradient and `max |c_i|` are both below tolerance ([`Status::Converged`]),
/// when the merit stops falling ([`Status::Stalled`]), or at the iteration
/// limit. A converged run returns its KKT point; any other returns the best
/// point seen, polished onto `c = 0` if it is not feasible enough.
///
/// `seed` is unused: a run is deterministic.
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
/// use equifinal_solvers::Sqp;
/// let r = Sqp::default().minimise(&Circle, &[0.0, 1.0], 0);
/// assert!(r.converged() && r.max_residual <= 1e-10);
/// assert!((r.f - f_star).abs() < 1e-10);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sqp {
    /// Largest number of iterations (default `200`).
    pub max_iterations: usize,
    /// Stationarity tolerance: largest component of the projected gradient of
    /// the Lagrangian, relative to `max(1, ‖∇f‖∞)` (default `1e-10`).
    pub optimality_tolerance: f64,
    /// Feasibility tolerance on `max |c_i|`, in the constraints' units
    /// (default `1e-10`); a run that does not converge returns the point
    /// with the smallest `f` among those within it (see [`Sqp`]).
    pub feasibility_tolerance: f64,
    /// Armijo sufficient-decrease constant, in (0, 0.5) (default `1e-4`).
    pub armijo: f64,
    /// Step shrink factor per backtrack, in (0, 1) (default `0.5`).
    pub backtrack: f64,
    /// Largest number of trial steps per line search (default `40`).
    pub max_backtracks: usize,
    /// Smallest ℓ1 weight on the elastic slacks of an infeasible QP, in the
    /// objective's units per constraint unit (default `1e4`).
    pub elastic_penalty: f64,
    /// clarabel's gap and feasibility tolerances (default `1e-10`).
    pub qp_tolerance: f64,
    /// clarabel's iteration limit per QP (default `100`).
    pub qp_max_iterations: u32,
    /// Whether a rejected full step gets a second-order correction (default `true`).
    pub second_order_correction: bool,
    /// Powell's damping threshold σ in (0, 1): `y` is blended with `Bs` so
    /// that `sᵀy ≥ σ sᵀBs` (default `0.2`, Powell's value).
    pub damping: f64,
    /// Smallest ℓ1 merit weight on each constraint, in the objective's
    /// units per constraint unit (default `0`: the weights follow the
    /// multipliers alone).
    pub min_merit_weight: f64,
    /// Weak Wolfe curvature constant c₂ in [armijo, 1) for a bisection line
    /// search with derivatives at every trial; `0` backtracks on the
    /// Armijo test alone (default `0.9`).
    pub wolfe: f64,
    /// Iterations over which too little progress stops a run as
    /// [`Status::Stalled`] (default `10`; `0` never stops for that).
    pub stall_iterations: usize,
    /// Least decrease of the merit over `stall_iterations` iterations,
    /// relative to `|f|`, that keeps a run going (default `1e-6`).
    pub stall_tolerance: f64,
    /// Largest number of dense active-set solves each QP tries first,
    /// warm-started from the previous QP's active set (a solve's step is
    /// kept only if the QP's KKT conditions hold; clarabel solves the QP
    /// otherwise). `0` sends every QP to clarabel (default `10`).
    pub active_set_iterations: usize,
    /// Points tried halfway closer each to the centre of the box when the
    /// start cannot be evaluated (default `5`).
    pub start_retries: usize,
    /// The feasibility polish of the returned point (see [`Polish`]).
    pub polish: Polish,
    /// Iterates in the bundle test for a minimum on a kink (default `0`:
    /// no such test). Where the objective has kinks (a stick-slip event
    /// appearing or vanishing as the command changes) no gradient vanishes
    /// at the minimum and the smooth test above never holds: BFGS creeps
    /// along the kink until `max_iterations`. With `bundle_size = k > 0`,
    /// a feasible iterate whose last `k` accepted iterates (itself
    /// included) all lie within `bundle_radius` of it also converges when
    /// some convex combination of their gradients has a projected
    /// Lagrangian gradient (multipliers fitted at the iterate) of at most
    /// `bundle_tolerance` relative to `max(1, ‖∇f‖∞)`: no direction within
    /// the radius decreases `f` to first order (the termination test of
    /// BFGS on nonsmooth functions, after Lewis and Overton).
    pub bundle_size: usize,
    /// Largest condition number of the BFGS approximation (default `0`:
    /// unbounded); past it the approximation restarts from a scaled
    /// identity.
    pub max_condition: f64,
    /// The bundle's radius, relative to each variable's bound range (default
    /// `1e-4`).
    pub bundle_radius: f64,
    /// The bundle test's tolerance (default `1e-6`).
    pub bundle_tolerance: f64,
}

impl Default for Sqp {
    fn default() -> Self {
        Sqp {
            max_iterations: 200,
            optimality_tolerance: 1e-10,
            feasibility_tolerance: 1e-10,
            armijo: 1e-4,
            backtrack: 0.5,
            max_backtracks: 40,
            elastic_penalty: 1e4,
            qp_tolerance: 1e-10,
            qp_max_iterations: 100,
            second_order_correction: true,
            damping: 0.2,
            min_merit_weight: 0.0,
            wolfe: 0.9,
            stall_iterations: 10,
            stall_tolerance: 1e-6,
            active_set_iterations: 10,
            start_retries: 5,
            bundle_size: 0,
            max_condition: 0.0,
            bundle_radius: 1e-4,
            bundle_tolerance: 1e-6,
            polish: Polish::default(),
        }
    }
}

pub(crate) fn positive(name: &str, v: f64) -> Result<(), equifinal_core::ValidationError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(equifinal_core::ValidationError::new(
            name,
            format!("{v} must be finite and > 0"),
        ))
    }
}

pub(crate) fn open_unit(
    name: &str,
    v: f64,
    hi: f64,
) -> Result<(), equifinal_core::ValidationError> {
    if v > 0.0 && v < hi {
        Ok(())
    } else {
        Err(equifinal_core::ValidationError::new(
            name,
            format!("{v} must be in (0, {hi})"),
        ))
    }
}

equifinal_core::register!(solver "sqp");

#[typetag::serde(name = "sqp")]
impl Solver for Sqp {
    fn solve(&self, nlp: &dyn Nlp, z0: &[f64], _seed: u64, control: &dyn Control) -> SolveReport {
        let mut run = SqpRun::new(self, nlp, z0, control);
        run.advance(self.max_iterations);
        run.finish()
    }

    fn begin<'a>(
        &'a self,
        nlp: &'a dyn Nlp,
        z0: &[f64],
        _seed: u64,
        control: &'a dyn Control,
    ) -> Option<Box<dyn Paused + 'a>> {
        Some(Box::new(SqpRun::new(self, nlp, z0, control)))
    }

    fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        if self.max_iterations == 0 {
            return Err(equifinal_core::ValidationError::new(
                "max_iterations",
                "0 must be at least 1",
            ));
        }
        positive("optimality_tolerance", self.optimality_tolerance)?;
        positive("feasibility_tolerance", self.feasibility_tolerance)?;
        open_unit("armijo", self.armijo, 0.5)?;
        open_unit("backtrack", self.backtrack, 1.0)?;
        open_unit("damping", self.damping, 1.0)?;
        if !(self.wolfe == 0.0 || (self.wolfe >= self.armijo && self.wolfe < 1.0)) {
            return Err(equifinal_core::ValidationError::new(
                "wolfe",
                format!(
                    "{} must be 0 or in [armijo = {}, 1)",
                    self.wolfe, self.armijo
                ),
            ));
        }
        if !(self.min_merit_weight >= 0.0 && self.min_merit_weight.is_finite()) {
            return Err(equifinal_core::ValidationError::new(
                "min_merit_weight",
                format!("{} must be finite and ≥ 0", self.min_merit_weight),
            ));
        }
        if !(self.stall_tolerance >= 0.0 && self.stall_tolerance.is_finite()) {
            return Err(equifinal_core::ValidationError::new(
                "stall_tolerance",
                format!("{} must be finite and ≥ 0", self.stall_tolerance),
            ));
        }
        if self.max_backtracks == 0 {
            return Err(equifinal_core::ValidationError::new(
                "max_backtracks",
                "0 must be at least 1",
            ));
        }
        positive("elastic_penalty", self.elastic_penalty)?;
        if !(self.max_condition >= 0.0 && self.max_condition.is_finite()) {
            return Err(equifinal_core::ValidationError::new(
                "max_condition",
                format!("{} must be finite and ≥ 0", self.max_condition),
            ));
        }
        positive("bundle_radius", self.bundle_radius)?;
        positive("bundle_tolerance", self.bundle_tolerance)?;
        positive("qp_tolerance", self.qp_tolerance)?;
        if self.qp_max_iterations == 0 {
            return Err(equifinal_core::ValidationError::new(
                "qp_max_iterations",
                "0 must be at least 1",
            ));
        }
        self.polish.validate().map_err(|e| e.within("polish"))
    }
}

/// An SQP run that can pause between iterations (see [`Solver::begin`]).
struct SqpRun<'a> {
    run: Run<'a, 'a>,
    z0: Vec<f64>,
    state: State,
}

/// Where an [`SqpRun`] is.
enum State {
    /// At `at`, with `iteration` iterations done.
    Going {
        at: Differentiated,
        iteration: usize,
    },
    /// Ended after `iterations` iterations, at `last` (none if even the
    /// start could not be evaluated).
    Ended {
        status: Status,
        iterations: usize,
        last: Option<Point>,
    },
}

impl<'a> SqpRun<'a> {
    fn new(s: &'a Sqp, nlp: &'a dyn Nlp, z0: &[f64], control: &'a dyn Control) -> Self {
        let mut run = Run::new(s, Counted::new(nlp, control));
        let state = match run.start(z0) {
            Some(at) => {
                run.offer(&at.point);
                State::Going { at, iteration: 0 }
            }
            None => State::Ended {
                status: Status::EvaluationFailed,
                iterations: 0,
                last: None,
            },
        };
        SqpRun {
            run,
            z0: z0.to_vec(),
            state,
        }
    }

    /// The report of the run as it stands (see [`Paused::report`]).
    fn finish(self) -> SolveReport {
        let SqpRun { run, z0, state } = self;
        let (status, iterations, last) = match state {
            State::Going { iteration, .. } => {
                return run
                    .cn
                    .report(run.best.get(), &z0, Status::Pruned, iteration);
            }
            State::Ended {
                status,
                iterations,
                last,
            } => (status, iterations, last),
        };
        if status == Status::Converged {
            // The KKT point itself, not a nearby trial with a lower f.
            let last = last.expect("a converged run has a point");
            return run.cn.report(Some(&last), &z0, status, iterations);
        }
        if matches!(status, Status::Interrupted | Status::BudgetExhausted) {
            return run.cn.report(run.best.get(), &z0, status, iterations);
        }
        let mut best = run.best;
        if let Some(p) = best
            .get()
            .filter(|p| p.residual() > run.s.feasibility_tolerance)
        {
            let polished = run.s.polish.run(&run.cn, &p.clone());
            best.offer(&polished, &run.mu);
        }
        run.cn.report(best.get(), &z0, status, iterations)
    }
}

impl Paused for SqpRun<'_> {
    fn advance(&mut self, iterations: usize) -> bool {
        let SqpRun { run, state, .. } = self;
        while let State::Going { at, iteration } = state {
            let k = *iteration;
            let end = if k >= run.s.max_iterations {
                Some((Status::MaxIterations, run.s.max_iterations))
            } else if k >= iterations {
                return true;
            } else {
                *iteration += 1;
                run.iteration(at, k)
            };
            if let Some((status, iterations)) = end {
                let ended = State::Ended {
                    status,
                    iterations,
                    last: None,
                };
                if let State::Going { at, .. } = std::mem::replace(state, ended) {
                    if let State::Ended { last, .. } = state {
                        *last = Some(at.point);
                    }
                }
            }
        }
        false
    }

    fn current(&self) -> f64 {
        match &self.state {
            State::Going { at, .. } => at.point.f,
            State::Ended { last: Some(p), .. } => p.f,
            State::Ended { last: None, .. } => f64::INFINITY,
        }
    }

    fn report(self: Box<Self>) -> SolveReport {
        self.finish()
    }
}

/// The state of one SQP run.
struct Run<'s, 'a> {
    s: &'s Sqp,
    cn: Counted<'a>,
    /// The BFGS approximation of the Lagrangian's Hessian, row-major.
    hessian: Vec<f64>,
    /// Whether `hessian` is still the identity (the first update rescales it).
    fresh: bool,
    /// ℓ1 merit weights.
    mu: Vec<f64>,
    /// The last QP's active set (empty before the first).
    side: Vec<i8>,
    /// `f` and `c` of the accepted iterates, one after the other
    /// (`1 + m` numbers each): what the stall test's merit needs of them.
    history: Vec<f64>,
    best: Best,
    /// A buffer the BFGS update writes the next Hessian into.
    spare: Vec<f64>,
    /// `z` and `∇f` of the last `bundle_size` accepted iterates, oldest
    /// first (empty without the bundle test).
    bundle: std::collections::VecDeque<(Vec<f64>, Vec<f64>)>,
    /// Buffers reused from iteration to iteration: with these and the
    /// points' vectors [`Counted`] recycles, an iteration whose QP the
    /// active set solves allocates next to nothing.
    scratch: Scratch,
}

/// The vectors of one iteration, kept between iterations (empty until the
/// first).
#[derive(Default)]
struct Scratch {
    /// The QP's step.
    step: Step,
    /// The QP's bounds on the step, `lb − z` and `ub − z`.
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// The BFGS update's `s`, `y`, `Bs` and `r`.
    s: Vec<f64>,
    y: Vec<f64>,
    bs: Vec<f64>,
    r: Vec<f64>,
}

impl<'s, 'a> Run<'s, 'a> {
    fn new(s: &'s Sqp, cn: Counted<'a>) -> Self {
        Run {
            s,
            hessian: identity(cn.n),
            fresh: true,
            mu: vec![0.0; cn.m],
            best: Best::new(s.feasibility_tolerance),
            side: Vec::new(),
            history: Vec::new(),
            spare: Vec::new(),
            bundle: std::collections::VecDeque::new(),
            scratch: Scratch::default(),
            cn,
        }
    }

    /// Adds `at` to the bundle and says whether the bundle test holds there
    /// (see [`Sqp::bundle_size`]).
    fn bundle_stationary(&mut self, at: &Differentiated, scale: f64) -> bool {
        let k = self.s.bundle_size;
        if k == 0 {
            return false;
        }
        if self.bundle.len() == k {
            self.bundle.pop_front();
        }
        self.bundle.push_back((at.point.z.clone(), at.g.clone()));
        let (lb, ub) = (&self.cn.lb, &self.cn.ub);
        let z = &at.point.z;
        let near = |y: &[f64]| {
            (0..z.len()).all(|i| (y[i] - z[i]).abs() <= self.s.bundle_radius * (ub[i] - lb[i]))
        };
        if self.bundle.len() < k || !self.bundle.iter().all(|(y, _)| near(y)) {
            return false;
        }
        if at.point.residual() > self.s.feasibility_tolerance {
            return false;
        }
        // The current gradient first: the measure is never above its own.
        let gradients: Vec<Vec<f64>> = self.bundle.iter().rev().map(|(_, g)| g.clone()).collect();
        let measure = crate::certificate::hull_measure(&gradients, z, (lb, ub), &at.jac, self.cn.m);
        measure <= self.s.bundle_tolerance * scale
    }

    /// The first point that can be evaluated among `z0` (clipped) and up
    /// to `start_retries` points halfway closer each to the box's centre.
    fn start(&self, z0: &[f64]) -> Option<Differentiated> {
        self.cn
            .start_points(z0, self.s.start_retries)
            .iter()
            .find_map(|z| self.cn.eval_with_gradient(z))
    }

    /// Records an accepted iterate; true when the merit (with today's
    /// weights) fell by at most `stall_tolerance · |f|` over the last
    /// `stall_iterations` iterates.
    fn stalled(&mut self, p: &Point) -> bool {
        let k = self.s.stall_iterations;
        let stride = 1 + self.cn.m;
        self.history.push(p.f);
        self.history.extend_from_slice(&p.c);
        let len = self.history.len() / stride;
        if k == 0 || len <= k {
            return false;
        }
        let old = &self.history[(len - 1 - k) * stride..(len - k) * stride];
        let progress = merit_of(old[0], &old[1..], &self.mu) - self.phi(p);
        progress <= self.s.stall_tolerance * p.f.abs()
    }

    /// Forgets the curvature learnt so far.
    fn reset(&mut self) {
        self.hessian = identity(self.cn.n);
        self.fresh = true;
        self.side.clear();
    }

    fn offer(&mut self, p: &Point) {
        self.best.offer(p, &self.mu);
    }

    /// One iteration of the main loop from `at`, the `iteration`-th:
    /// `Some` of how the run ended and its iteration count, `None` to go on.
    fn iteration(&mut self, at: &mut Differentiated, iteration: usize) -> Option<(Status, usize)> {
        // Termination test at the current point (the multipliers'
        // least-squares fit only where the point is feasible enough).
        let scale = max_abs(&at.g).max(1.0);
        if at.point.residual() <= self.s.feasibility_tolerance
            && stationary(&self.cn, at, self.s.optimality_tolerance * scale)
        {
            return Some((Status::Converged, iteration));
        }
        if self.bundle_stationary(at, scale) {
            return Some((Status::Converged, iteration));
        }
        if let Some(stop) = self.cn.iteration(iteration, &at.point) {
            return Some((stop, iteration));
        }
        // The QP step.
        let mut step = std::mem::take(&mut self.scratch.step);
        match self.subproblem(at, &mut step) {
            Ok(()) => {}
            Err(_) if !self.fresh => {
                // An ill-conditioned B (after a kink, say): start it afresh.
                self.reset();
                return None;
            }
            Err(e) => return Some((Status::NumericalError(e), iteration)),
        };
        self.side.clone_from(&step.side);
        self.update_weights(&step.lambda);
        let dnorm = max_abs(&step.d);
        if dnorm <= 1e-15 * (1.0 + max_abs(&at.point.z)) {
            let qp_kkt = qp_stationarity(&self.cn, at, &step);
            let done = at.point.residual() <= self.s.feasibility_tolerance
                && qp_kkt <= self.s.optimality_tolerance * scale;
            let status = if done {
                Status::Converged
            } else {
                Status::Stalled
            };
            return Some((status, iteration + 1));
        }
        // The line search; on failure retry once from a reset Hessian.
        match self.line_search(at, &step) {
            Some(next) => {
                self.bfgs(at, &next, &step.lambda);
                let done = std::mem::replace(at, next);
                self.cn.recycle_differentiated(done);
                if self.stalled(&at.point) {
                    return Some((Status::Stalled, iteration + 1));
                }
            }
            None if !self.fresh => self.reset(),
            None => return Some((Status::Stalled, iteration + 1)),
        }
        self.scratch.step = step;
        None
    }

    /// The QP at `at`, solved into `step`.
    fn subproblem(&mut self, at: &Differentiated, step: &mut Step) -> Result<(), String> {
        let (cn, scratch) = (&self.cn, &mut self.scratch);
        scratch.lower.clear();
        scratch
            .lower
            .extend(cn.lb.iter().zip(&at.point.z).map(|(l, z)| l - z));
        scratch.upper.clear();
        scratch
            .upper
            .extend(cn.ub.iter().zip(&at.point.z).map(|(u, z)| u - z));
        let (cn, lower, upper) = (&self.cn, &self.scratch.lower, &self.scratch.upper);
        let sp = Subproblem {
            n: cn.n,
            m: cn.m,
            hessian: &self.hessian,
            g: &at.g,
            jac: &at.jac,
            c: &at.point.c,
            lower,
            upper,
        };
        let opts = QpOptions {
            tolerance: self.s.qp_tolerance,
            max_iterations: self.s.qp_max_iterations,
            penalty: self
                .s
                .elastic_penalty
                .max(10.0 * self.mu.iter().fold(0.0, |a: f64, b| a.max(*b))),
            active_set_iterations: self.s.active_set_iterations,
        };
        // Before the first QP the guess is the set of bounds z sits on.
        let first: Vec<i8>;
        let guess = if self.side.is_empty() {
            first = (0..cn.n)
                .map(|i| {
                    if upper[i] <= 0.0 {
                        1
                    } else if lower[i] >= 0.0 {
                        -1
                    } else {
                        0
                    }
                })
                .collect();
            &first
        } else {
            &self.side
        };
        sp.solve_into(
            &opts,
            (self.s.active_set_iterations > 0).then_some(guess.as_slice()),
            step,
        )
    }

    /// Powell's rule: `μ_i ← max(1.01 |λ_i|, ½(μ_i + |λ_i|))`.
    fn update_weights(&mut self, lambda: &[f64]) {
        for (mu, l) in self.mu.iter_mut().zip(lambda) {
            *mu = (1.01 * l.abs() + 1e-12)
                .max(0.5 * (*mu + l.abs()))
                .max(self.s.min_merit_weight);
        }
    }

    fn phi(&self, p: &Point) -> f64 {
        merit(p, &self.mu)
    }
}

#[cfg(test)]
mod tests;
