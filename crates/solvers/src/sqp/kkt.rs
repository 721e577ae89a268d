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
    let free: Vec<usize> = (0..n).filter(|&i| is_free(cn, z, i)).collect();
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

/// Whether [`stationarity`] at `at` is at most `limit`; settled without the
/// multipliers' SVD where [`clearly_above`] shows it exceeds the limit (most
/// iterations, far from a KKT point).
pub(super) fn stationary(cn: &Counted, at: &Differentiated, limit: f64) -> bool {
    !clearly_above(cn, at, limit) && stationarity(cn, at) <= limit
}

/// Whether the free part of `g + Jᵀλ` has a component above `limit` for
/// every `λ` (so [`stationarity`], whichever multipliers it computes, is
/// above it): a cheap test that never says yes near the limit.
///
/// For any `λ`, `‖g_F + J_Fᵀλ‖₂ ≥ ρ`, the least-squares residual, with
/// `ρ² = ‖g_F‖² − hᵀG⁻¹h`, `G = J_F J_Fᵀ`, `h = J_F g_F` (by Cholesky); its
/// largest component is then at least `ρ/√|F|`. The bound is used only
/// where it is far from its rounding: every Cholesky pivot at least `1e-2`
/// of `G`'s largest diagonal entry, `ρ² ≥ 1e-8 ‖g_F‖²`, and `ρ/√|F|`
/// above twice the limit. Otherwise the caller computes the measure.
// Triangular loops over small fixed arrays read best indexed.
#[allow(clippy::needless_range_loop)]
fn clearly_above(cn: &Counted, at: &Differentiated, limit: f64) -> bool {
    const MAX_ROWS: usize = 4;
    let (n, m) = (cn.n, cn.m);
    if m > MAX_ROWS {
        return false;
    }
    let z = &at.point.z;
    let row = |k: usize| &at.jac[k * n..(k + 1) * n];
    let mut gram = [[0.0; MAX_ROWS]; MAX_ROWS];
    let mut h = [0.0; MAX_ROWS];
    let (mut gg, mut nf) = (0.0, 0);
    for i in (0..n).filter(|&i| is_free(cn, z, i)) {
        nf += 1;
        gg += at.g[i] * at.g[i];
        for a in 0..m {
            h[a] += row(a)[i] * at.g[i];
            for b in 0..=a {
                gram[a][b] += row(a)[i] * row(b)[i];
            }
        }
    }
    if nf <= m {
        return false;
    }
    let largest = (0..m).map(|a| gram[a][a]).fold(0.0, f64::max);
    if !(largest.is_finite() && gg.is_finite()) || (m > 0 && largest <= 0.0) {
        return false;
    }
    // Cholesky G = LLᵀ in place (lower triangle), then ‖L⁻¹h‖² = hᵀG⁻¹h.
    for a in 0..m {
        for b in 0..=a {
            let mut v = gram[a][b];
            for k in 0..b {
                v -= gram[a][k] * gram[b][k];
            }
            if a == b {
                if v < 1e-2 * largest {
                    return false;
                }
                gram[a][a] = v.sqrt();
            } else {
                gram[a][b] = v / gram[b][b];
            }
        }
    }
    let mut projected = 0.0;
    for a in 0..m {
        let mut v = h[a];
        for k in 0..a {
            v -= gram[a][k] * h[k];
        }
        h[a] = v / gram[a][a];
        projected += h[a] * h[a];
    }
    let rho2 = gg - projected;
    rho2 >= 1e-8 * gg && rho2 > 4.0 * limit * limit * nf as f64
}

/// Whether variable `i` lies strictly inside its bounds at `z`: the set on
/// which [`stationarity`] fits its multipliers and [`clearly_above`] bounds
/// them (the bound holds only for the same set).
fn is_free(cn: &Counted, z: &[f64], i: usize) -> bool {
    z[i] > cn.lb[i] && z[i] < cn.ub[i]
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

#[cfg(test)]
mod tests {
    use equifinal_core::Unlimited;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::counted::Point;
    use crate::testing;

    /// The cheap test says "above the limit" only where the measure is: on
    /// random points with bounds held, near-singular Jacobians, gradients
    /// near the rows' span (near-stationary) and limits around the measure.
    #[test]
    fn the_cheap_test_never_claims_a_point_within_the_limit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut claimed, mut near) = (0, 0);
        for _ in 0..20000 {
            let n = rng.random_range(1..=12);
            let m = rng.random_range(0..=n.min(3));
            // `n` variables in `[−1, 1]` and `m` constraints: only the
            // sizes and bounds are read.
            let shape = testing::problem(
                "shape",
                (vec![-1.0; n], vec![1.0; n]),
                &vec![0.0; n],
                0.0,
                &vec![0.0; n],
                m,
                |_| 0.0,
                |_, _| {},
                |_, _| {},
                |_, _| {},
            );
            let cn = Counted::new(&shape, &Unlimited);
            let z: Vec<f64> = (0..n)
                .map(|_| match rng.random_range(0..4) {
                    0 => -1.0,
                    1 => 1.0,
                    _ => rng.random_range(-0.99..0.99),
                })
                .collect();
            let mut jac: Vec<f64> = (0..m * n).map(|_| rng.random_range(-2.0..2.0)).collect();
            if m >= 2 && rng.random_bool(0.3) {
                // Two rows nearly parallel.
                let tiny = 10f64.powf(rng.random_range(-12.0..-1.0));
                for i in 0..n {
                    jac[n + i] = jac[i] + tiny * rng.random_range(-1.0..1.0);
                }
            }
            let scale = 10f64.powf(rng.random_range(-6.0..3.0));
            let mut g: Vec<f64> = (0..n)
                .map(|_| scale * rng.random_range(-1.0..1.0))
                .collect();
            if m > 0 && rng.random_bool(0.5) {
                // g = −Jᵀλ + δ with a small δ: close to stationary.
                near += 1;
                let lambda: Vec<f64> = (0..m)
                    .map(|_| scale * rng.random_range(-1.0..1.0))
                    .collect();
                let delta = scale * 10f64.powf(rng.random_range(-16.0..-2.0));
                for (i, gi) in g.iter_mut().enumerate() {
                    *gi = -(0..m).map(|k| jac[k * n + i] * lambda[k]).sum::<f64>()
                        + delta * rng.random_range(-1.0..1.0);
                }
            }
            let at = Differentiated {
                point: Point {
                    z,
                    f: 0.0,
                    c: vec![0.0; m],
                },
                g,
                jac,
            };
            let exact = stationarity(&cn, &at);
            for factor in [1e-3, 0.1, 0.25, 0.5, 0.9, 0.999, 1.0, 1.001, 1.1, 2.0] {
                let limit = exact * factor;
                if clearly_above(&cn, &at, limit) {
                    assert!(exact > limit, "{exact} ≤ {limit}: {:?}", at);
                    claimed += 1;
                }
                assert_eq!(stationary(&cn, &at, limit), exact <= limit);
            }
        }
        assert!(
            claimed > 20000 && near > 5000,
            "{claimed} claimed, {near} near"
        );
    }
}
