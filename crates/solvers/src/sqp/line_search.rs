//! The line search on the ℓ1 merit: Armijo backtracking, or a bisection for
//! the weak Wolfe conditions, and the second-order correction.

use crate::counted::{Differentiated, Point};
use crate::linalg::{columns, least_norm};
use crate::qp::Step;

use super::Run;

impl Run<'_, '_> {
    /// Backtracks along `step.d` on the ℓ1 merit (with a second-order
    /// correction of the full step); `None` if no trial is accepted.
    pub(super) fn line_search(
        &mut self,
        at: &Differentiated,
        step: &Step,
    ) -> Option<Differentiated> {
        let (n, m) = (self.cn.n, self.cn.m);
        let z = &at.point.z;
        let d = &step.d;
        let gd: f64 = at.g.iter().zip(d).map(|(g, d)| g * d).sum();
        let lin: f64 = (0..m)
            .map(|r| {
                let jd: f64 = (0..n).map(|j| at.jac[r * n + j] * d[j]).sum();
                self.mu[r] * ((at.point.c[r] + jd).abs() - at.point.c[r].abs())
            })
            .sum();
        let slope = (gd + lin).min(0.0);
        let phi0 = self.phi(&at.point);
        let noise = 8.0 * f64::EPSILON * (at.point.f.abs() + phi0.abs());
        let accept = |phi: f64, alpha: f64| phi <= phi0 + self.s.armijo * alpha * slope + noise;
        if self.s.wolfe > 0.0 {
            return self.bisection(at, step, slope, &accept);
        }
        let mut alpha = 1.0;
        for k in 0..self.s.max_backtracks {
            let trial = self.trial(z, d, alpha, &step.side);
            match self.try_step(trial, k == 0, alpha, &accept) {
                Some(Ok(t)) => return Some(t),
                Some(Err(failed)) => {
                    if k == 0
                        && let Some(Ok(t)) = self.try_correction(at, &failed, &step.side, &accept)
                    {
                        self.cn.recycle_point(failed);
                        return Some(t);
                    }
                    self.cn.recycle_point(failed);
                }
                None => {}
            }
            alpha *= self.s.backtrack;
        }
        None
    }

    /// A line search for the weak Wolfe conditions on the merit (α ≤ 1):
    /// bisects between the longest step known to satisfy the Armijo test
    /// and the shortest known to fail it until the merit's slope at the
    /// trial is at least `wolfe` times the initial one. At a kink this
    /// takes steps across it, so BFGS learns its curvature.
    fn bisection(
        &mut self,
        at: &Differentiated,
        step: &Step,
        slope: f64,
        accept: &dyn Fn(f64, f64) -> bool,
    ) -> Option<Differentiated> {
        let (n, m) = (self.cn.n, self.cn.m);
        let d = &step.d;
        let (mut lo, mut hi) = (0.0, 1.0);
        let mut alpha = 1.0;
        let mut fallback: Option<Differentiated> = None;
        for k in 0..self.s.max_backtracks {
            let trial = self.trial(&at.point.z, d, alpha, &step.side);
            // Differentiated at once: the full step, and the trials
            // between a step that passed the Armijo test and one that
            // failed it (most pass); before then most fail (three in
            // four in Table II), so they are evaluated on values first.
            let at_once = k == 0 || fallback.is_some();
            let Some(tried) = self.try_step(trial, at_once, alpha, accept) else {
                hi = alpha;
                alpha = 0.5 * (lo + hi);
                continue;
            };
            match tried {
                Ok(t) => {
                    let gd: f64 = t.g.iter().zip(d).map(|(g, d)| g * d).sum();
                    let cd: f64 = (0..m)
                        .map(|r| {
                            let jd: f64 = (0..n).map(|j| t.jac[r * n + j] * d[j]).sum();
                            self.mu[r] * t.point.c[r].signum() * jd
                        })
                        .sum();
                    if alpha >= 1.0 || gd + cd >= self.s.wolfe * slope {
                        return Some(t);
                    }
                    lo = alpha;
                    if let Some(old) = fallback.replace(t) {
                        self.cn.recycle_differentiated(old);
                    }
                }
                Err(failed) => {
                    if k == 0
                        && let Some(Ok(c)) = self.try_correction(at, &failed, &step.side, accept)
                    {
                        self.cn.recycle_point(failed);
                        return Some(c);
                    }
                    self.cn.recycle_point(failed);
                    hi = alpha;
                }
            }
            alpha = if fallback.is_some() {
                0.5 * (lo + hi)
            } else {
                alpha * self.s.backtrack
            };
            if hi - lo <= 1e-12 {
                break;
            }
        }
        fallback
    }

    /// Evaluates a trial and offers it as the best point: `Ok` with
    /// derivatives if it passes the Armijo test, `Err` with its values if it
    /// fails, `None` if it cannot be evaluated. A trial that will likely
    /// pass (the full step: three in four in Table II) is differentiated
    /// `at_once`; one that will likely fail is evaluated on values first
    /// and differentiated only once it passes, which saves the derivatives
    /// of every failed trial for the price of one more value evaluation
    /// per passed one (a value evaluation of Table II's costs 0.39 of one
    /// with derivatives, a 20-point spline's 0.69). Either way the search
    /// takes the same path where a value evaluation gives the bits of the
    /// values of one with derivatives, as the plants of this workspace do.
    fn try_step(
        &mut self,
        z: Vec<f64>,
        at_once: bool,
        alpha: f64,
        accept: &dyn Fn(f64, f64) -> bool,
    ) -> Option<Result<Differentiated, Point>> {
        if at_once {
            let t = self.cn.eval_with_gradient_owned(z)?;
            self.offer(&t.point);
            return Some(if accept(self.phi(&t.point), alpha) {
                Ok(t)
            } else {
                self.cn.recycle(t.g);
                self.cn.recycle(t.jac);
                Err(t.point)
            });
        }
        let p = self.cn.eval_owned(z)?;
        self.offer(&p);
        if accept(self.phi(&p), alpha) {
            self.cn.recycle(p.c);
            self.cn.eval_with_gradient_owned(p.z).map(Ok)
        } else {
            Some(Err(p))
        }
    }

    /// `z + α d` in the bounds, exactly on the bound where the QP held `d`
    /// there and the step is full.
    fn trial(&self, z: &[f64], d: &[f64], alpha: f64, side: &[i8]) -> Vec<f64> {
        let cn = &self.cn;
        let mut t = cn.zeros(cn.n);
        for (i, t) in t.iter_mut().enumerate() {
            *t = match side[i] {
                1 if alpha == 1.0 => cn.ub[i],
                -1 if alpha == 1.0 => cn.lb[i],
                _ => z[i] + alpha * d[i],
            };
        }
        cn.clip_in_place(&mut t);
        t
    }

    /// The full step plus a least-norm correction of `c(z + d)` on the free
    /// variables, using the Jacobian at `z` (a second-order correction),
    /// tried as a full step that was not taken: see [`Run::try_step`].
    /// `None` without constraints, without the correction, or if it cannot
    /// be computed or evaluated.
    fn try_correction(
        &mut self,
        at: &Differentiated,
        full: &Point,
        side: &[i8],
        accept: &dyn Fn(f64, f64) -> bool,
    ) -> Option<Result<Differentiated, Point>> {
        let cn = &self.cn;
        if !self.s.second_order_correction || cn.m == 0 {
            return None;
        }
        let free: Vec<usize> = (0..cn.n).filter(|&i| side[i] == 0).collect();
        let neg: Vec<f64> = full.c.iter().map(|c| -c).collect();
        let x = least_norm(&columns(&at.jac, cn.m, cn.n, &free), &neg)?;
        let mut z = full.z.clone();
        for (k, &i) in free.iter().enumerate() {
            z[i] += x[k];
        }
        cn.clip_in_place(&mut z);
        self.try_step(z, false, 1.0, accept)
    }
}
