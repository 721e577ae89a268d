//! First-order optimality of a returned point, measured afresh: what a
//! results file's convergence certificate records.

use equifinal_core::{Nlp, NlpError};

use crate::linalg::{columns, least_squares_multipliers};

/// The first-order optimality measure at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FirstOrder {
    /// The largest component of the projected gradient of the Lagrangian,
    /// `∇f + Jᵀλ` with least-squares multipliers `λ` fitted on the variables
    /// strictly inside their bounds; a variable at a bound counts only where
    /// the sign is wrong (it would improve `f` by leaving the bound),
    /// divided by `max(‖∇f‖∞, 1)`. It is the quantity [`Sqp`](crate::Sqp)
    /// compares with its `optimality_tolerance` to declare convergence.
    pub stationarity: f64,
    /// `max |cᵢ(z)|`.
    pub max_residual: f64,
    /// Variables at one of their bounds.
    pub bounds_held: usize,
}

/// [`FirstOrder`] at `z` (within bounds) of `nlp`, from one evaluation with
/// derivatives.
///
/// # Errors
/// If `nlp` cannot be evaluated at `z`.
pub fn first_order<N: Nlp + ?Sized>(nlp: &N, z: &[f64]) -> Result<FirstOrder, NlpError> {
    let (n, m) = (nlp.dim(), nlp.constraint_count());
    let (lb, ub) = nlp.bounds();
    let (mut c, mut g, mut jac) = (vec![0.0; m], vec![0.0; n], vec![0.0; m * n]);
    nlp.eval_with_gradient(z, &mut c, &mut g, &mut jac)?;
    let measure = hull_measure(std::slice::from_ref(&g), z, (&lb, &ub), &jac, m);
    let scale = g.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1.0);
    Ok(FirstOrder {
        stationarity: measure / scale,
        max_residual: c.iter().fold(0.0, |a: f64, v| a.max(v.abs())),
        bounds_held: (0..n).filter(|&i| z[i] <= lb[i] || z[i] >= ub[i]).count(),
    })
}

/// Relative radius, of each variable's bound range, of the ball
/// [`sampled_first_order`] samples gradients in by default.
pub const SAMPLE_RADIUS: f64 = 1e-6;

/// First-order optimality where the objective may have kinks at `z` (a
/// stick-slip event appearing or vanishing as the command changes), where
/// no gradient vanishes and [`first_order`] cannot be small: the measure
/// of gradient sampling. The gradient is taken at `z` and at `samples`
/// points drawn uniformly (seeded by `seed`) in the box of half-width
/// `radius` times each free variable's bound range around `z` (the
/// variables at a bound held there); the measure is the smallest, over
/// every convex combination `v` of those gradients, of the largest
/// component of `v + Jᵀλ` (least-squares multipliers of the constraints'
/// Jacobian at `z`, variables at a bound counting only with the wrong
/// sign), relative to `max(‖∇f(z)‖∞, 1)`. Near zero means no direction
/// within the ball decreases `f` to first order on the constraints: a
/// minimum at a kink (Clarke stationarity, to the radius). The
/// combination is found by minimising its free part's 2-norm on the
/// simplex (projected gradient, 2000 steps) and compared with the gradient
/// at `z` alone, so the measure is an upper bound, and never above
/// [`first_order`]'s.
///
/// # Errors
/// If `nlp` cannot be differentiated at `z` (a sample that cannot is
/// skipped).
pub fn sampled_first_order<N: Nlp + ?Sized>(
    nlp: &N,
    z: &[f64],
    radius: f64,
    samples: usize,
    seed: u64,
) -> Result<f64, NlpError> {
    use rand::{Rng, SeedableRng};
    let (n, m) = (nlp.dim(), nlp.constraint_count());
    let (lb, ub) = nlp.bounds();
    let (mut c, mut g0, mut jac) = (vec![0.0; m], vec![0.0; n], vec![0.0; m * n]);
    nlp.eval_with_gradient(z, &mut c, &mut g0, &mut jac)?;
    let free: Vec<usize> = (0..n).filter(|&i| z[i] > lb[i] && z[i] < ub[i]).collect();
    let mut gradients = vec![g0.clone()];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut ck, mut gk, mut jk) = (vec![0.0; m], vec![0.0; n], vec![0.0; m * n]);
    for _ in 0..samples {
        let mut y = z.to_vec();
        for &i in &free {
            let w = radius * (ub[i] - lb[i]);
            y[i] = (z[i] + w * rng.random_range(-1.0..1.0)).clamp(lb[i], ub[i]);
        }
        if nlp
            .eval_with_gradient(&y, &mut ck, &mut gk, &mut jk)
            .is_ok()
            && gk.iter().all(|v| v.is_finite())
        {
            gradients.push(gk.clone());
        }
    }
    let best = hull_measure(&gradients, z, (&lb, &ub), &jac, m);
    let scale = g0.iter().fold(0.0f64, |a, x| a.max(x.abs())).max(1.0);
    Ok(best / scale)
}

/// The projected Lagrangian gradient's largest component (unscaled; of the
/// first gradient alone when it is the only one) minimised over convex
/// combinations of `gradients` (the first being the gradient at `z`), with
/// the multipliers
/// of the constraints' Jacobian `jac` (row-major, `m` rows) at `z`, fitted
/// on the variables strictly inside `bounds`: the combination with the
/// smallest free part is found on the simplex, and compared with the first
/// gradient alone.
pub(crate) fn hull_measure(
    gradients: &[Vec<f64>],
    z: &[f64],
    (lb, ub): (&[f64], &[f64]),
    jac: &[f64],
    m: usize,
) -> f64 {
    let n = z.len();
    let free: Vec<usize> = (0..n).filter(|&i| z[i] > lb[i] && z[i] < ub[i]).collect();
    let jf = columns(jac, m, n, &free);
    // The Lagrangian gradient of a gradient `g`, its multipliers fitted.
    let lagrangian = |g: &[f64]| -> Vec<f64> {
        let gf: Vec<f64> = free.iter().map(|&i| g[i]).collect();
        let lambda = if free.is_empty() {
            vec![0.0; m]
        } else {
            least_squares_multipliers(&jf, &gf).unwrap_or_else(|| vec![0.0; m])
        };
        (0..n)
            .map(|i| g[i] + (0..m).map(|k| jac[k * n + i] * lambda[k]).sum::<f64>())
            .collect()
    };
    // Its free, constraint-tangent part: linear in the gradient, so a
    // combination's is the combination of theirs.
    let parts: Vec<Vec<f64>> = gradients
        .iter()
        .map(|g| {
            let r = lagrangian(g);
            free.iter().map(|&i| r[i]).collect()
        })
        .collect();
    let measure = |w: &[f64]| {
        let v: Vec<f64> = (0..n)
            .map(|i| gradients.iter().zip(w).map(|(g, wk)| wk * g[i]).sum())
            .collect();
        let r = lagrangian(&v);
        (0..n)
            .map(|i| {
                if z[i] >= ub[i] {
                    r[i].max(0.0)
                } else if z[i] <= lb[i] {
                    (-r[i]).max(0.0)
                } else {
                    r[i].abs()
                }
            })
            .fold(0.0, f64::max)
    };
    let mut alone = vec![0.0; gradients.len()];
    alone[0] = 1.0;
    if gradients.len() == 1 {
        return measure(&alone);
    }
    measure(&min_norm_weights(&parts)).min(measure(&alone))
}

/// The weights on the simplex of the combination of `vectors` with the
/// smallest 2-norm, by projected gradient on the Gram matrix.
fn min_norm_weights(vectors: &[Vec<f64>]) -> Vec<f64> {
    let k = vectors.len();
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let gram: Vec<f64> = (0..k * k)
        .map(|ab| dot(&vectors[ab / k], &vectors[ab % k]))
        .collect();
    // A step of 1/L, L bounded by the Gram matrix's largest row sum.
    let l = (0..k)
        .map(|a| (0..k).map(|b| gram[a * k + b].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut w = vec![1.0 / k as f64; k];
    if !(l > 0.0 && l.is_finite()) {
        return w;
    }
    for _ in 0..2000 {
        let step: Vec<f64> = (0..k)
            .map(|a| w[a] - (0..k).map(|b| gram[a * k + b] * w[b]).sum::<f64>() / l)
            .collect();
        w = onto_simplex(&step);
    }
    w
}

/// The Euclidean projection of `v` onto the probability simplex.
fn onto_simplex(v: &[f64]) -> Vec<f64> {
    let mut u = v.to_vec();
    u.sort_by(|a, b| b.total_cmp(a));
    let (mut sum, mut theta) = (0.0, 0.0);
    for (i, ui) in u.iter().enumerate() {
        sum += ui;
        let t = (sum - 1.0) / (i + 1) as f64;
        if ui - t > 0.0 {
            theta = t;
        }
    }
    v.iter().map(|x| (x - theta).max(0.0)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing;

    /// `f = (z₀ − 2)² + (z₁ − 0.5)²` on `[−1, 1]²`, no constraints: the
    /// minimiser holds z₀ at its upper bound with the right sign.
    #[test]
    fn a_bound_held_with_the_right_sign_is_stationary_and_a_wrong_one_is_not() {
        let p = testing::problem(
            "box",
            (vec![-1.0; 2], vec![1.0; 2]),
            &[0.0, 0.0],
            1.0,
            &[1.0, 0.5],
            0,
            |z| (z[0] - 2.0).powi(2) + (z[1] - 0.5).powi(2),
            |z, g| {
                g[0] = 2.0 * (z[0] - 2.0);
                g[1] = 2.0 * (z[1] - 0.5);
            },
            |_, _| {},
            |_, _| {},
        );
        let at = first_order(&p, &[1.0, 0.5]).unwrap();
        assert_eq!(at.bounds_held, 1);
        assert_eq!(at.stationarity, 0.0, "{at:?}");
        // Held at the lower bound, where f would fall by leaving it.
        let wrong = first_order(&p, &[-1.0, 0.5]).unwrap();
        assert!(wrong.stationarity > 0.5, "{wrong:?}");
        // Inside, off the minimiser.
        let inside = first_order(&p, &[0.0, 0.0]).unwrap();
        assert_eq!(inside.bounds_held, 0);
        assert!(inside.stationarity > 0.2, "{inside:?}");
    }

    /// With an equality constraint the multipliers take the constraint's
    /// share: Rosenbrock on the unit circle is stationary where SQP
    /// converged (to its own tolerance, as it measures it), near its
    /// minimiser known to 7 digits, and not at its start.
    #[test]
    fn the_multipliers_absorb_the_constraints_gradient() {
        let p = testing::rosenbrock_circle();
        use equifinal_core::Solver;
        let r = crate::Sqp::default().minimise(&p, &p.x0, 0);
        assert!(r.converged(), "{r:?}");
        let at = first_order(&p, &r.z).unwrap();
        let tol = crate::Sqp::default().optimality_tolerance;
        assert!(at.stationarity <= tol && at.max_residual < 1e-9, "{at:?}");
        let near = first_order(&p, &p.x_star).unwrap();
        assert!(near.stationarity < 1e-4, "{near:?}");
        let start = first_order(&p, &p.x0).unwrap();
        assert!(start.stationarity > 1e-2, "{start:?}");
    }

    /// `f = |z₀| + z₁²` has a kink along z₀ = 0: at its minimiser no
    /// gradient vanishes, so the smooth measure stays at 1, but gradients
    /// sampled on both sides of the kink combine to zero; a point off the
    /// kink, or one on it but off the minimiser, is not stationary.
    #[test]
    fn gradient_sampling_sees_a_minimum_at_a_kink() {
        let p = testing::problem(
            "kink",
            (vec![-1.0; 2], vec![1.0; 2]),
            &[0.5, 0.5],
            0.0,
            &[0.0, 0.0],
            0,
            |z| z[0].abs() + z[1] * z[1],
            |z, g| {
                g[0] = if z[0] < 0.0 { -1.0 } else { 1.0 };
                g[1] = 2.0 * z[1];
            },
            |_, _| {},
            |_, _| {},
        );
        assert!(first_order(&p, &[0.0, 0.0]).unwrap().stationarity >= 0.5);
        let at = sampled_first_order(&p, &[0.0, 0.0], SAMPLE_RADIUS, 8, 1).unwrap();
        assert!(at < 1e-5, "{at}");
        let off = sampled_first_order(&p, &[0.3, 0.0], SAMPLE_RADIUS, 8, 1).unwrap();
        assert!(off > 0.5, "{off}");
        let along = sampled_first_order(&p, &[0.0, 0.4], SAMPLE_RADIUS, 8, 1).unwrap();
        assert!(along > 0.3, "{along}");
    }
}
