//! Feasibility polish: Gauss–Newton least-norm steps onto `c(z) = 0`
//! within the bounds.

use serde::{Deserialize, Serialize};

use crate::counted::{Counted, Differentiated, Point};
use crate::linalg::{columns, least_norm};

/// Settings of the feasibility polish that finishes a run: steps
/// `z ← z − J_Fᵀ(J_F J_Fᵀ)⁻¹ c(z)` on the variables `F` not held at a bound,
/// backtracked until `max |c_i|` falls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Polish {
    /// Largest number of Gauss–Newton steps (default `30`; `0` disables the polish).
    pub max_iterations: usize,
    /// Target `max |c_i|`, in the constraints' units (default `1e-12`).
    pub tolerance: f64,
}

impl Default for Polish {
    fn default() -> Self {
        Polish {
            max_iterations: 30,
            tolerance: 1e-12,
        }
    }
}

impl Polish {
    /// Checks every setting; the message names the field and its value.
    pub fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(equifinal_core::ValidationError::new(
                "tolerance",
                format!("{} must be finite and > 0", self.tolerance),
            ));
        }
        Ok(())
    }

    /// Polishes `start`; returns the least-infeasible point reached, which
    /// is `start` itself when no step helped.
    pub(crate) fn run(&self, cn: &Counted, start: &Point) -> Point {
        if cn.m == 0 || self.max_iterations == 0 || start.residual() <= self.tolerance {
            return start.clone();
        }
        let Some(mut cur) = cn.eval_with_gradient(&start.z) else {
            return start.clone();
        };
        for _ in 0..self.max_iterations {
            let r0 = cur.point.residual();
            if r0 <= self.tolerance {
                break;
            }
            let Some(d) = bounded_least_norm(cn, &cur) else {
                break;
            };
            let mut alpha = 1.0;
            let mut accepted = None;
            for _ in 0..20 {
                let trial: Vec<f64> = cur
                    .point
                    .z
                    .iter()
                    .zip(&d)
                    .map(|(z, d)| z + alpha * d)
                    .collect();
                let trial = cn.clip(&trial);
                if let Some(p) = cn
                    .eval(&trial)
                    .filter(|p| p.residual() < (1.0 - 1e-4 * alpha) * r0)
                {
                    accepted = Some(p);
                    break;
                }
                alpha *= 0.5;
            }
            let Some(p) = accepted else { break };
            if p.residual() <= self.tolerance {
                return p;
            }
            match cn.eval_with_gradient(&p.z) {
                Some(next) => cur = next,
                None => return p,
            }
        }
        cur.point
    }
}

/// The least-norm step `d` with `J d = −c` and `lb ≤ z + d ≤ ub`, found by
/// holding variables that would leave the box at the bound they hit.
pub(crate) fn bounded_least_norm(cn: &Counted, at: &Differentiated) -> Option<Vec<f64>> {
    let (n, m) = (cn.n, cn.m);
    let z = &at.point.z;
    let mut d = vec![0.0; n];
    let mut held = vec![false; n];
    for _ in 0..=n {
        let free: Vec<usize> = (0..n).filter(|&i| !held[i]).collect();
        if free.is_empty() {
            return None;
        }
        // Right-hand side: −c minus what the held variables already do.
        let rhs: Vec<f64> = (0..m)
            .map(|r| {
                -at.point.c[r]
                    - (0..n)
                        .filter(|&i| held[i])
                        .map(|i| at.jac[r * n + i] * d[i])
                        .sum::<f64>()
            })
            .collect();
        let x = least_norm(&columns(&at.jac, m, n, &free), &rhs)?;
        let mut violated = false;
        for (k, &i) in free.iter().enumerate() {
            d[i] = x[k];
            if z[i] + d[i] > cn.ub[i] {
                d[i] = cn.ub[i] - z[i];
                held[i] = true;
                violated = true;
            } else if z[i] + d[i] < cn.lb[i] {
                d[i] = cn.lb[i] - z[i];
                held[i] = true;
                violated = true;
            }
        }
        if !violated {
            return Some(d);
        }
    }
    Some(d)
}
