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
    let free: Vec<usize> = (0..n).filter(|&i| z[i] > lb[i] && z[i] < ub[i]).collect();
    let lambda = if free.is_empty() {
        vec![0.0; m]
    } else {
        let gf: Vec<f64> = free.iter().map(|&i| g[i]).collect();
        least_squares_multipliers(&columns(&jac, m, n, &free), &gf).unwrap_or_else(|| vec![0.0; m])
    };
    let measure = (0..n)
        .map(|i| {
            let r = g[i] + (0..m).map(|k| jac[k * n + i] * lambda[k]).sum::<f64>();
            if z[i] >= ub[i] {
                r.max(0.0)
            } else if z[i] <= lb[i] {
                (-r).max(0.0)
            } else {
                r.abs()
            }
        })
        .fold(0.0, f64::max);
    let scale = g.iter().fold(0.0f64, |a, v| a.max(v.abs())).max(1.0);
    Ok(FirstOrder {
        stationarity: measure / scale,
        max_residual: c.iter().fold(0.0, |a: f64, v| a.max(v.abs())),
        bounds_held: n - free.len(),
    })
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
}
