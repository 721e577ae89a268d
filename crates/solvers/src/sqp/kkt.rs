//! First-order optimality measures: the projected gradient of the Lagrangian.

use crate::counted::{Counted, Differentiated};
use crate::linalg::{columns, least_squares_multipliers};
use crate::qp::Step;

/// The largest component of the projected Lagrangian gradient at `at`, with
/// least-squares multipliers on the variables not at a bound: free
/// components count in full, held ones only where the sign is wrong.
pub(super) fn stationarity(cn: &Counted, at: &Differentiated) -> f64 {
    let (n, m) = (cn.n, cn.m);
    let z = &at.point.z;
    let free: Vec<usize> = (0..n)
        .filter(|&i| z[i] > cn.lb[i] && z[i] < cn.ub[i])
        .collect();
    let gf: Vec<f64> = free.iter().map(|&i| at.g[i]).collect();
    let lambda = least_squares_multipliers(&columns(&at.jac, m, n, &free), &gf)
        .unwrap_or_else(|| vec![0.0; m]);
    let lambda = if free.is_empty() {
        vec![0.0; m]
    } else {
        lambda
    };
    projected(cn, at, &lambda)
}

/// The projected Lagrangian gradient for the multipliers of the QP at `at`.
pub(super) fn qp_stationarity(cn: &Counted, at: &Differentiated, step: &Step) -> f64 {
    projected(cn, at, &step.lambda)
}

fn projected(cn: &Counted, at: &Differentiated, lambda: &[f64]) -> f64 {
    let (n, m) = (cn.n, cn.m);
    let z = &at.point.z;
    (0..n)
        .map(|i| {
            let r = at.g[i] + (0..m).map(|k| at.jac[k * n + i] * lambda[k]).sum::<f64>();
            if z[i] >= cn.ub[i] {
                r.max(0.0)
            } else if z[i] <= cn.lb[i] {
                (-r).max(0.0)
            } else {
                r.abs()
            }
        })
        .fold(0.0, f64::max)
}
