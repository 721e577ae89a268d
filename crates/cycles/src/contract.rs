//! The contraction term: a problem's program plus a weight on the squared
//! size of the variants' return-map derivatives.
//!
//! An [`Objective`](equifinal_core::Objective) sees only the variants' rest
//! errors of one stroke; the term needs the back stroke simulated from the
//! forward one's rest, which a [`Problem`] does not run. So the term wraps
//! the problem's program instead: `f(z) = ±surrogate(z) + w · C(z)` with
//! `C(z)` the mean of `‖P′_v(start)‖²_F` over the problem's variants, and
//! the same constraints.

use equifinal_core::{Direction, Nlp, NlpError, Problem, Signal};

use crate::cycle::{Cycle, negated};

/// `C(z)`: the mean over the problem's variants (the models its objective
/// scores; the nominal one is not among them) of `‖P′_v(s)‖²_F`, the
/// squared size of each variant's return-map derivative at the task's
/// start, for the command `z` gives and its negation as the back stroke.
///
/// The nominal model is left out: its cycle closes by construction (it
/// rests at the goal at `t_f`, and the negation brings it back), and a
/// stroke that ends exactly at rest at `t_f` sits where the return map need
/// not be smooth, so its `P′` is no target for an optimiser; the variants
/// rest somewhere in the run-out, where it is.
///
/// # Errors
/// If a simulation fails.
pub fn contraction(problem: &Problem, z: &[f64]) -> Result<f64, NlpError> {
    let forward = problem.signal(z);
    let back = negated(&forward);
    contraction_of(problem, &forward, &back)
}

/// [`contraction`] of the cycle of `forward` and `back` (any back stroke).
///
/// # Errors
/// If a simulation fails.
pub fn contraction_of(problem: &Problem, forward: &Signal, back: &Signal) -> Result<f64, NlpError> {
    let cycle = Cycle {
        plant: problem.plant(),
        actuator: problem.actuator(),
        task: problem.task(),
        forward,
        back,
    };
    let v = problem.variants().len();
    let mut sum = 0.0;
    for i in 1..=v {
        let m = cycle
            .map_derivative(&problem.values_of(i), &problem.task().start)
            .map_err(|e| NlpError(format!("the contraction term's cycle of variant {i}: {e}")))?;
        sum += m.derivative.iter().map(|d| d * d).sum::<f64>();
    }
    Ok(sum / v as f64)
}

/// A problem's program in `direction` plus `weight · C(z)` (see
/// [`contraction`]). The term's gradient is central differences in `z`
/// (a second derivative of the simulation, which no plant provides); the
/// problem's own part keeps its exact gradient.
#[derive(Debug)]
pub struct Contracting<'a> {
    /// The problem whose surrogate and constraints are kept.
    pub problem: &'a Problem,
    /// Which way the problem's objective is driven.
    pub direction: Direction,
    /// Weight on `C(z)`, in the surrogate's unit.
    pub weight: f64,
}

impl Nlp for Contracting<'_> {
    fn dim(&self) -> usize {
        self.problem.dim()
    }

    fn constraint_count(&self) -> usize {
        2 * self.problem.joints().len()
    }

    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        self.problem.bounds()
    }

    fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
        let f = self.problem.nlp(self.direction).eval(z, c)?;
        if self.weight == 0.0 {
            return Ok(f);
        }
        Ok(f + self.weight * contraction(self.problem, z)?)
    }

    fn eval_with_gradient(
        &self,
        z: &[f64],
        c: &mut [f64],
        grad: &mut [f64],
        jacobian: &mut [f64],
    ) -> Result<f64, NlpError> {
        let f = self
            .problem
            .nlp(self.direction)
            .eval_with_gradient(z, c, grad, jacobian)?;
        if self.weight == 0.0 {
            return Ok(f);
        }
        let limit = self.problem.actuator().limit();
        let mut p = z.to_vec();
        for i in 0..z.len() {
            let h = f64::EPSILON.cbrt() * z[i].abs().max(limit);
            p[i] = z[i] + h;
            let up = contraction(self.problem, &p)?;
            p[i] = z[i] - h;
            let dn = contraction(self.problem, &p)?;
            p[i] = z[i];
            grad[i] += self.weight * (up - dn) / (2.0 * h);
        }
        Ok(f + self.weight * contraction(self.problem, z)?)
    }
}

#[cfg(test)]
mod tests {
    use equifinal_core::{Current, Nlp, PiecewiseConstant, Problem, Rms, Task};

    use super::*;

    fn arm_problem() -> Problem {
        Problem::new(
            Task::default(),
            Box::new(equifinal_arm1dof::Arm1Dof::default()),
            Box::new(Current::default()),
            Box::new(PiecewiseConstant { segments: 6 }),
            Box::new(Rms::default()),
            &["inertia"],
        )
        .unwrap()
    }

    /// On the one-DOF arm `C = 1` for any command, so the term adds exactly
    /// `w` to the program's value and nothing to its gradient.
    #[test]
    fn the_one_dof_arm_term_is_the_constant_one() {
        let problem = arm_problem();
        let z = [1.5, 1.1, 0.2, -0.6, -1.3, 0.4];
        assert_eq!(contraction(&problem, &z).unwrap(), 1.0);
        let nlp = Contracting {
            problem: &problem,
            direction: Direction::Minimise,
            weight: 0.25,
        };
        let plain = problem.nlp(Direction::Minimise);
        let (mut c0, mut c1) = ([0.0; 2], [0.0; 2]);
        let (mut g0, mut g1) = ([0.0; 6], [0.0; 6]);
        let (mut j0, mut j1) = ([0.0; 12], [0.0; 12]);
        let f0 = plain
            .eval_with_gradient(&z, &mut c0, &mut g0, &mut j0)
            .unwrap();
        let f1 = nlp
            .eval_with_gradient(&z, &mut c1, &mut g1, &mut j1)
            .unwrap();
        assert_eq!(f1, f0 + 0.25);
        assert_eq!((c0, g0, j0), (c1, g1, j1));
        assert_eq!(nlp.eval(&z, &mut c1).unwrap(), f0 + 0.25);
    }
}
