//! Newton's method for square systems `c(z) = 0`.

use equifinal_core::{Control, Nlp, SolveReport, Solver, Status, ValidationError};
use serde::{Deserialize, Serialize};

use crate::counted::{Counted, Differentiated, max_abs};
use crate::sqp::positive;

/// Newton's method on the constraints alone: finds `z` with `c(z) = 0`
/// when there are as many constraints as variables (`f` is ignored), by
/// full Newton steps halved until `max |c|` falls by the fraction
/// `1e-4 · step` (down to a step of `min_step`), staying inside the bounds.
///
/// The Table IV grid study uses it: with the first set point fixed, the
/// other two are solved so that the nominal motion ends at the goal at rest.
///
/// ```
/// # use equifinal_core::{Nlp, NlpError, Solver};
/// /// z0² + z1² = 1 and z0 = z1.
/// struct Circle;
/// impl Nlp for Circle {
///     fn dim(&self) -> usize { 2 }
///     fn constraint_count(&self) -> usize { 2 }
///     fn bounds(&self) -> (Vec<f64>, Vec<f64>) { (vec![-2.0; 2], vec![2.0; 2]) }
///     fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
///         c[0] = z[0] * z[0] + z[1] * z[1] - 1.0;
///         c[1] = z[0] - z[1];
///         Ok(0.0)
///     }
///     fn eval_with_gradient(&self, z: &[f64], c: &mut [f64], _g: &mut [f64], j: &mut [f64])
///         -> Result<f64, NlpError> {
///         j.copy_from_slice(&[2.0 * z[0], 2.0 * z[1], 1.0, -1.0]);
///         self.eval(z, c)
///     }
/// }
/// use equifinal_solvers::Newton;
/// let r = Newton::default().minimise(&Circle, &[1.0, 0.5], 0);
/// assert!(r.converged());
/// assert!((r.z[0] - 0.5f64.sqrt()).abs() < 1e-12);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Newton {
    /// Stop once `max |c_i| ≤ tolerance` (default `1e-12`).
    pub tolerance: f64,
    /// Newton steps at most (default `60`).
    pub max_iterations: usize,
    /// Smallest step fraction the backtracking tries (default `1/1024`).
    pub min_step: f64,
}

impl Default for Newton {
    fn default() -> Self {
        Newton {
            tolerance: 1e-12,
            max_iterations: 60,
            min_step: 1.0 / 1024.0,
        }
    }
}

/// The Newton step `−J⁻¹ c`, or `None` if `J` is singular. Two variables
/// by Cramer's rule, more by Gaussian elimination with partial pivoting.
fn step(jac: &[f64], c: &[f64]) -> Option<Vec<f64>> {
    let n = c.len();
    if n == 2 {
        let (a, b, cc, d) = (jac[0], jac[1], jac[2], jac[3]);
        let det = a * d - b * cc;
        if !(det.is_finite() && det.abs() > 1e-300) {
            return None;
        }
        return Some(vec![
            -(d * c[0] - b * c[1]) / det,
            -(-cc * c[0] + a * c[1]) / det,
        ]);
    }
    let mut m: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let mut row = jac[i * n..(i + 1) * n].to_vec();
            row.push(-c[i]);
            row
        })
        .collect();
    for k in 0..n {
        let p = (k..n).max_by(|&i, &j| m[i][k].abs().total_cmp(&m[j][k].abs()))?;
        if !(m[p][k].is_finite() && m[p][k].abs() > 1e-300) {
            return None;
        }
        m.swap(k, p);
        let (top, rest) = m.split_at_mut(k + 1);
        let pivot = &top[k];
        for row in rest {
            let factor = row[k] / pivot[k];
            for (x, p) in row[k..].iter_mut().zip(&pivot[k..]) {
                *x -= factor * p;
            }
        }
    }
    let mut x = vec![0.0; n];
    for k in (0..n).rev() {
        let s: f64 = (k + 1..n).map(|j| m[k][j] * x[j]).sum();
        x[k] = (m[k][n] - s) / m[k][k];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

equifinal_core::register!(solver "newton");

#[typetag::serde(name = "newton")]
impl Solver for Newton {
    fn solve(&self, nlp: &dyn Nlp, z0: &[f64], _seed: u64, control: &dyn Control) -> SolveReport {
        let cn = Counted::new(nlp, control);
        let inside = |z: &[f64]| {
            z.iter()
                .zip(cn.lb.iter().zip(&cn.ub))
                .all(|(v, (l, u))| v >= l && v <= u)
        };
        if cn.m != cn.n {
            return SolveReport {
                status: Status::NumericalError(format!(
                    "newton needs as many constraints as variables, not {} and {}",
                    cn.m, cn.n
                )),
                ..cn.report(None, z0, Status::EvaluationFailed, 0)
            };
        }
        let Some(mut at): Option<Differentiated> = cn.eval_with_gradient(z0) else {
            return cn.report(None, z0, Status::EvaluationFailed, 0);
        };
        for it in 0..=self.max_iterations {
            let r = max_abs(&at.point.c);
            if r <= self.tolerance {
                return cn.report(Some(&at.point), z0, Status::Converged, it);
            }
            if it == self.max_iterations {
                break;
            }
            if let Some(stop) = cn.iteration(it, &at.point) {
                return cn.report(Some(&at.point), z0, stop, it);
            }
            let Some(dx) = step(&at.jac, &at.point.c) else {
                return cn.report(
                    Some(&at.point),
                    z0,
                    Status::NumericalError("singular Jacobian".into()),
                    it,
                );
            };
            let mut alpha = 1.0;
            let mut accepted = None;
            while alpha >= self.min_step {
                let y: Vec<f64> = at
                    .point
                    .z
                    .iter()
                    .zip(&dx)
                    .map(|(x, d)| x + alpha * d)
                    .collect();
                if inside(&y)
                    && let Some(next) = cn.eval_with_gradient(&y)
                    && max_abs(&next.point.c) < (1.0 - 1e-4 * alpha) * r
                {
                    accepted = Some(next);
                    break;
                }
                alpha *= 0.5;
            }
            match accepted {
                Some(next) => at = next,
                None => return cn.report(Some(&at.point), z0, Status::Stalled, it),
            }
        }
        cn.report(
            Some(&at.point),
            z0,
            Status::MaxIterations,
            self.max_iterations,
        )
    }

    fn validate(&self) -> Result<(), ValidationError> {
        positive("tolerance", self.tolerance)?;
        if self.max_iterations == 0 {
            return Err(ValidationError::new(
                "max_iterations",
                "0 must be at least 1",
            ));
        }
        if !(self.min_step > 0.0 && self.min_step <= 1.0) {
            return Err(ValidationError::new(
                "min_step",
                format!("{} must be in (0, 1]", self.min_step),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use equifinal_core::NlpError;

    /// `x³ = 8`, `y = 2x` on n = 2, and the same lifted to n = 3 with `w = x + y`.
    struct Cubic(usize);
    impl Nlp for Cubic {
        fn dim(&self) -> usize {
            self.0
        }
        fn constraint_count(&self) -> usize {
            self.0
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-10.0; self.0], vec![10.0; self.0])
        }
        fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
            c[0] = z[0].powi(3) - 8.0;
            c[1] = z[1] - 2.0 * z[0];
            if self.0 == 3 {
                c[2] = z[2] - z[0] - z[1];
            }
            Ok(0.0)
        }
        fn eval_with_gradient(
            &self,
            z: &[f64],
            c: &mut [f64],
            _: &mut [f64],
            j: &mut [f64],
        ) -> Result<f64, NlpError> {
            j.fill(0.0);
            let n = self.0;
            j[0] = 3.0 * z[0] * z[0];
            j[n] = -2.0;
            j[n + 1] = 1.0;
            if n == 3 {
                j[6] = -1.0;
                j[7] = -1.0;
                j[8] = 1.0;
            }
            self.eval(z, c)
        }
    }

    #[test]
    fn converges_quadratically_on_two_and_three_variables() {
        for n in [2, 3] {
            let r = Newton::default().minimise(&Cubic(n), &vec![1.0; n], 0);
            assert!(r.converged(), "{r:?}");
            assert!((r.z[0] - 2.0).abs() < 1e-12 && (r.z[1] - 4.0).abs() < 1e-12);
            assert!(r.iterations <= 8, "{r:?}");
        }
    }

    #[test]
    fn refuses_a_system_that_is_not_square_and_a_singular_start() {
        let r = Newton::default().minimise(&crate::testing::rosenbrock_circle(), &[0.5, 0.5], 0);
        assert!(matches!(r.status, Status::NumericalError(_)), "{r:?}");
        let r = Newton::default().minimise(&Cubic(2), &[0.0, 0.0], 0);
        assert_eq!(r.status, Status::NumericalError("singular Jacobian".into()));
    }

    #[test]
    fn validation_names_the_field() {
        let n = Newton {
            min_step: 0.0,
            ..Newton::default()
        };
        assert_eq!(
            n.validate().unwrap_err().to_string(),
            "min_step: 0 must be in (0, 1]"
        );
    }
}
