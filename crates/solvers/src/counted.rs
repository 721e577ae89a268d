//! Counted access to an [`Nlp`], evaluated points, and the best point seen.

use std::cell::{Cell, RefCell};

use std::ops::ControlFlow;

use equifinal_core::{Control, Iterate, Nlp, SolveReport, Status};

/// An [`Nlp`] behind counters, with its sizes and bounds cached.
///
/// Failed evaluations (an `Err`, or a non-finite `f` or `c`) come back as
/// `None`: solvers treat them as infinitely bad points.
pub(crate) struct Counted<'a> {
    nlp: &'a dyn Nlp,
    control: &'a dyn Control,
    /// Number of variables.
    pub n: usize,
    /// Number of equality constraints.
    pub m: usize,
    /// Lower bounds.
    pub lb: Vec<f64>,
    /// Upper bounds.
    pub ub: Vec<f64>,
    evaluations: Cell<usize>,
    gradient_evaluations: Cell<usize>,
    /// Vectors of points the solver is done with (see [`Counted::recycle`]),
    /// which the next evaluations fill instead of new ones.
    spare: RefCell<Vec<Vec<f64>>>,
}

/// Most vectors [`Counted`] keeps for reuse: a line search holds a few
/// points at a time.
const SPARE: usize = 16;

/// A point with its objective and constraint values.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Point {
    /// The decision vector.
    pub z: Vec<f64>,
    /// `f(z)`.
    pub f: f64,
    /// `c(z)`.
    pub c: Vec<f64>,
}

/// A point with first derivatives.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Differentiated {
    /// Values at the point.
    pub point: Point,
    /// `∇f(z)`.
    pub g: Vec<f64>,
    /// Jacobian of `c`, row-major `m × n`.
    pub jac: Vec<f64>,
}

impl Point {
    /// `max |c_i|` (0 without constraints).
    pub fn residual(&self) -> f64 {
        max_abs(&self.c)
    }
}

/// `max |x_i|`, 0 for an empty slice.
pub(crate) fn max_abs(x: &[f64]) -> f64 {
    x.iter().fold(0.0, |m, v| m.max(v.abs()))
}

impl<'a> Counted<'a> {
    /// Wraps `nlp`, run under `control`; panics if the bounds do not have
    /// length `dim()`.
    pub fn new(nlp: &'a dyn Nlp, control: &'a dyn Control) -> Self {
        let (lb, ub) = nlp.bounds();
        let n = nlp.dim();
        assert!(
            lb.len() == n && ub.len() == n,
            "bounds must have length dim()"
        );
        Counted {
            nlp,
            control,
            n,
            m: nlp.constraint_count(),
            lb,
            ub,
            evaluations: Cell::new(0),
            gradient_evaluations: Cell::new(0),
            spare: RefCell::new(Vec::new()),
        }
    }

    /// A vector of `len` zeros, reusing a recycled one when there is one.
    pub fn zeros(&self, len: usize) -> Vec<f64> {
        let mut spare = self.spare.borrow_mut();
        match spare.iter().position(|v| v.capacity() >= len) {
            Some(k) => {
                let mut v = spare.swap_remove(k);
                v.clear();
                v.resize(len, 0.0);
                v
            }
            None => zeros(len),
        }
    }

    /// Keeps `v` for a later [`Counted::zeros`].
    pub fn recycle(&self, v: Vec<f64>) {
        let mut spare = self.spare.borrow_mut();
        if spare.len() < SPARE && v.capacity() > 0 {
            spare.push(v);
        }
    }

    /// Keeps the vectors of a point the solver is done with.
    pub fn recycle_point(&self, p: Point) {
        self.recycle(p.z);
        self.recycle(p.c);
    }

    /// Keeps the vectors of a differentiated point the solver is done with.
    pub fn recycle_differentiated(&self, d: Differentiated) {
        self.recycle_point(d.point);
        self.recycle(d.g);
        self.recycle(d.jac);
    }

    /// `z` clipped to the bounds (NaN entries go to the nearest finite bound or 0).
    pub fn clip(&self, z: &[f64]) -> Vec<f64> {
        let mut z = z.to_vec();
        self.clip_in_place(&mut z);
        z
    }

    /// [`Counted::clip`] without a new vector.
    pub fn clip_in_place(&self, z: &mut [f64]) {
        for (v, (&l, &u)) in z.iter_mut().zip(self.lb.iter().zip(&self.ub)) {
            let x = if v.is_nan() { 0.0 } else { *v };
            *v = x.max(l).min(u);
        }
    }

    /// `z0` clipped, then `retries` points each halfway closer to the centre
    /// of the box (the finite bound where only one is finite, else 0): the
    /// candidates tried when a start cannot be evaluated.
    pub fn start_points(&self, z0: &[f64], retries: usize) -> Vec<Vec<f64>> {
        let centre: Vec<f64> = (0..self.n)
            .map(|i| match (self.lb[i].is_finite(), self.ub[i].is_finite()) {
                (true, true) => 0.5 * (self.lb[i] + self.ub[i]),
                (true, false) => self.lb[i],
                (false, true) => self.ub[i],
                (false, false) => 0.0,
            })
            .collect();
        let mut z = self.clip(z0);
        let mut points = Vec::with_capacity(retries + 1);
        for _ in 0..=retries {
            let next = z.iter().zip(&centre).map(|(z, c)| 0.5 * (z + c)).collect();
            points.push(std::mem::replace(&mut z, next));
        }
        points
    }

    /// Evaluates `f` and `c` at `z`.
    pub fn eval(&self, z: &[f64]) -> Option<Point> {
        self.eval_owned(z.to_vec())
    }

    /// [`Counted::eval`] at a vector the point then keeps (no copy).
    pub fn eval_owned(&self, z: Vec<f64>) -> Option<Point> {
        self.evaluations.set(self.evaluations.get() + 1);
        let mut c = self.zeros(self.m);
        let f = self.nlp.eval(&z, &mut c).ok()?;
        finite(f, &c).then_some(Point { z, f, c })
    }

    /// Evaluates `f`, `c` and their derivatives at `z`.
    pub fn eval_with_gradient(&self, z: &[f64]) -> Option<Differentiated> {
        self.eval_with_gradient_owned(z.to_vec())
    }

    /// [`Counted::eval_with_gradient`] at a vector the point then keeps
    /// (no copy).
    pub fn eval_with_gradient_owned(&self, z: Vec<f64>) -> Option<Differentiated> {
        self.gradient_evaluations
            .set(self.gradient_evaluations.get() + 1);
        let (mut c, mut g, mut jac) = (
            self.zeros(self.m),
            self.zeros(self.n),
            self.zeros(self.m * self.n),
        );
        let f = self
            .nlp
            .eval_with_gradient(&z, &mut c, &mut g, &mut jac)
            .ok()?;
        let ok = finite(f, &c) && g.iter().chain(&jac).all(|v| v.is_finite());
        ok.then_some(Differentiated {
            point: Point { z, f, c },
            g,
            jac,
        })
    }

    /// Tells the control that `iteration` iterations are done at `p`; the
    /// status to return with if it says stop.
    pub fn iteration(&self, iteration: usize, p: &Point) -> Option<Status> {
        let (evaluations, gradient_evaluations) = self.counts();
        let it = Iterate {
            iteration,
            z: &p.z,
            f: p.f,
            max_residual: p.residual(),
            evaluations,
            gradient_evaluations,
        };
        match self.control.iteration(&it) {
            ControlFlow::Continue(()) => None,
            ControlFlow::Break(stop) => Some(stop.into()),
        }
    }

    /// Asks the control, between evaluations, whether to stop (no observer
    /// is told); the status to return with if so.
    pub fn poll(&self) -> Option<Status> {
        let (e, g) = self.counts();
        match self.control.poll(e + g) {
            ControlFlow::Continue(()) => None,
            ControlFlow::Break(stop) => Some(stop.into()),
        }
    }

    /// Calls of `eval` and of `eval_with_gradient` so far.
    pub fn counts(&self) -> (usize, usize) {
        (self.evaluations.get(), self.gradient_evaluations.get())
    }

    /// The report for `best` (or for the clipped `z0` if nothing could be
    /// evaluated, with status [`Status::EvaluationFailed`]).
    pub fn report(
        &self,
        best: Option<&Point>,
        z0: &[f64],
        status: Status,
        iterations: usize,
    ) -> SolveReport {
        let (evaluations, gradient_evaluations) = self.counts();
        match best {
            Some(p) => SolveReport {
                z: p.z.clone(),
                f: p.f,
                max_residual: p.residual(),
                status,
                iterations,
                evaluations,
                gradient_evaluations,
            },
            None => SolveReport {
                z: self.clip(z0),
                f: f64::INFINITY,
                max_residual: f64::INFINITY,
                status: Status::EvaluationFailed,
                iterations,
                evaluations,
                gradient_evaluations,
            },
        }
    }
}

fn finite(f: f64, c: &[f64]) -> bool {
    f.is_finite() && c.iter().all(|v| v.is_finite())
}

/// The best point seen: among points with `max |c_i| ≤ tolerance` the one
/// with the smallest `f`; a feasible point beats an infeasible one; two
/// infeasible points compare by the ℓ1 merit `f + Σ w_i |c_i|` with the
/// weights given at the time of the comparison.
#[derive(Debug, Clone)]
pub(crate) struct Best {
    tolerance: f64,
    point: Option<Point>,
}

impl Best {
    /// No point yet; `tolerance` decides which points count as feasible.
    pub fn new(tolerance: f64) -> Self {
        Best {
            tolerance,
            point: None,
        }
    }

    /// Keeps `p` if it beats the current best under `weights`.
    pub fn offer(&mut self, p: &Point, weights: &[f64]) {
        let better = match &self.point {
            None => true,
            Some(b) => {
                let (fa, fb) = (
                    p.residual() <= self.tolerance,
                    b.residual() <= self.tolerance,
                );
                match (fa, fb) {
                    (true, true) => p.f < b.f,
                    (true, false) => true,
                    (false, true) => false,
                    (false, false) => merit(p, weights) < merit(b, weights),
                }
            }
        };
        if better {
            match &mut self.point {
                // The vectors of the point it replaces are reused.
                Some(b) => {
                    b.z.clone_from(&p.z);
                    b.f = p.f;
                    b.c.clone_from(&p.c);
                }
                None => self.point = Some(p.clone()),
            }
        }
    }

    /// The best point, if any was offered.
    pub fn get(&self) -> Option<&Point> {
        self.point.as_ref()
    }
}

/// `f + Σ w_i |c_i|`; a missing weight counts as 1.
pub(crate) fn merit(p: &Point, weights: &[f64]) -> f64 {
    merit_of(p.f, &p.c, weights)
}

/// [`merit`] of the values `f` and `c`.
pub(crate) fn merit_of(f: f64, c: &[f64], weights: &[f64]) -> f64 {
    f + c
        .iter()
        .enumerate()
        .map(|(i, c)| weights.get(i).copied().unwrap_or(1.0) * c.abs())
        .sum::<f64>()
}

/// `n` zeros, allocated by `malloc` and then written: `vec![0.0; n]` asks
/// for zeroed memory, and the `calloc` that serves it cost ≈ 280
/// instructions a call for an evaluation's few words (callgrind of Table
/// II, glibc 2.36), several times `malloc` and the writes.
fn zeros(n: usize) -> Vec<f64> {
    let mut v = Vec::with_capacity(n);
    v.resize(n, 0.0);
    v
}
