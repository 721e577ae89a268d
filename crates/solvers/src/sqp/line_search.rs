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
            if k == 0 {
                // The full step usually succeeds: evaluate it with derivatives.
                let Some(t) = self.cn.eval_with_gradient(&trial) else {
                    alpha *= self.s.backtrack;
                    continue;
                };
                self.offer(&t.point);
                if accept(self.phi(&t.point), 1.0) {
                    return Some(t);
                }
                if let Some(t) = self.corrected(at, &t.point, &step.side) {
                    self.offer(&t.point);
                    if accept(self.phi(&t.point), 1.0) {
                        return Some(t);
                    }
                }
            } else if let Some(p) = self.cn.eval(&trial) {
                self.offer(&p);
                if accept(self.phi(&p), alpha) {
                    let t = self.cn.eval_with_gradient(&p.z)?;
                    return Some(t);
                }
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
            let evaluated = self.cn.eval_with_gradient(&trial);
            let Some(t) = evaluated else {
                hi = alpha;
                alpha = 0.5 * (lo + hi);
                continue;
            };
            self.offer(&t.point);
            if accept(self.phi(&t.point), alpha) {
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
                fallback = Some(t);
            } else {
                let corrected = if k == 0 {
                    self.corrected(at, &t.point, &step.side)
                } else {
                    None
                };
                if let Some(c) = corrected {
                    self.offer(&c.point);
                    if accept(self.phi(&c.point), 1.0) {
                        return Some(c);
                    }
                }
                hi = alpha;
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

    /// `z + α d` in the bounds, exactly on the bound where the QP held `d`
    /// there and the step is full.
    fn trial(&self, z: &[f64], d: &[f64], alpha: f64, side: &[i8]) -> Vec<f64> {
        let cn = self.cn;
        let t: Vec<f64> = (0..cn.n)
            .map(|i| match side[i] {
                1 if alpha == 1.0 => cn.ub[i],
                -1 if alpha == 1.0 => cn.lb[i],
                _ => z[i] + alpha * d[i],
            })
            .collect();
        cn.clip(&t)
    }

    /// The full step plus a least-norm correction of `c(z + d)` on the free
    /// variables, using the Jacobian at `z` (a second-order correction).
    fn corrected(&self, at: &Differentiated, full: &Point, side: &[i8]) -> Option<Differentiated> {
        let cn = self.cn;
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
        cn.eval_with_gradient(&cn.clip(&z))
    }
}
