//! Piecewise-polynomial commands (order ≥ 2): the same stroke, run-out and
//! branch logic as for constant commands, on `Model::advance_poly`.

use equifinal_core::autodiff::{Dual, Real};
use equifinal_core::{OneJointOutcome, OutcomeGradient, Signal, SimError, State, Task};

use super::{Tangent, at_rest, finish_with_gradient, run_out, too_many};
use crate::dynamics::{ArmState, Model};
use crate::polynomial::MAX_ORDER;

/// Local length of piece `k`.
fn length(signal: &Signal, k: usize) -> f64 {
    signal.breaks[k + 1] - signal.breaks[k]
}

/// Simulates the stroke and run-out of a piecewise-polynomial signal, values only.
pub(crate) fn outcome_poly(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<OneJointOutcome, SimError> {
    let n = signal.pieces();
    let mut st = at_rest(task.start[0]);
    let mut branch = st;
    for k in 0..n {
        let (u, h) = (signal.piece(k), length(signal, k));
        let before = st;
        model
            .advance_poly(&mut st, u, 0.0, h, false)
            .map_err(too_many(signal.breaks[k]))?;
        if k + 1 == n {
            // The branch differs from the motion only if the last piece
            // stopped; see `Model::branch_poly` for why it continues through
            // the final stop only.
            branch = if st.stops == before.stops {
                st
            } else {
                model
                    .branch_poly(&before, u, 0.0, h)
                    .map_err(too_many(signal.breaks[k]))?
            };
        }
    }
    let t_f = signal.duration();
    let end_of_stroke = (st.theta, st.omega);
    let rest_time = run_out(runout, &mut st, t_f, task)?;
    Ok(OneJointOutcome {
        end_of_stroke,
        constraint_state: (branch.theta, branch.omega),
        rest_position: st.theta,
        rest_time,
    })
}

impl Tangent {
    /// Applies one piece's Jacobian `∂(θ', ω')/∂(ω, u_{first..first+N−1})`
    /// (the dual parts `theta`, `omega`), with `∂θ'/∂θ = 1` and
    /// `∂ω'/∂θ = 0` (see [`Tangent::chain`]), to the running tangent.
    ///
    /// Pieces are chained in order, so the entries from `first` on (this
    /// piece's coefficients and later ones) are still zero and stay zero
    /// under the state Jacobian: only those before `first` are multiplied.
    fn chain_piece(&mut self, theta: &[f64], omega: &[f64], first: usize) {
        debug_assert!(
            self.theta[first..]
                .iter()
                .chain(&self.omega[first..])
                .all(|&x| x == 0.0)
        );
        for i in 0..first {
            let (t, w) = (self.theta[i], self.omega[i]);
            self.theta[i] = t + theta[0] * w;
            self.omega[i] = omega[0] * w;
        }
        for j in 1..theta.len() {
            self.theta[first + j - 1] += theta[j];
            self.omega[first + j - 1] += omega[j];
        }
    }
}

/// Runs piece `k` from `st` in dual numbers seeded on (ω, u_k0, …), θ a
/// constant (it enters the closed forms only additively), and chains the
/// result into `tangent`; `N = order + 1`. With `branch`, the
/// piece's constraint branch ([`Model::branch_poly`]) instead of the motion.
fn dual_piece<const N: usize>(
    model: &Model,
    st: &mut ArmState<f64>,
    tangent: &mut Tangent,
    signal: &Signal,
    k: usize,
    branch: bool,
) -> Result<(), SimError> {
    let order = signal.order;
    debug_assert_eq!(N, order + 1);
    let mut u = [Dual::<N>::cst(0.0); MAX_ORDER];
    for (j, (x, &c)) in u.iter_mut().zip(signal.piece(k)).enumerate() {
        *x = Dual::var(c, 1 + j);
    }
    let mut sd = ArmState {
        theta: Dual::<N>::cst(st.theta),
        omega: Dual::<N>::var(st.omega, 0),
        mode: st.mode,
        stops: st.stops,
    };
    let (u, h) = (&u[..order], length(signal, k));
    let too_many = too_many(signal.breaks[k]);
    if branch {
        sd = model
            .branch_poly(&sd, u, Dual::cst(0.0), h)
            .map_err(too_many)?;
    } else {
        model
            .advance_poly(&mut sd, u, Dual::cst(0.0), h, false)
            .map_err(too_many)?;
    }
    tangent.chain_piece(&sd.theta.d, &sd.omega.d, k * order);
    *st = ArmState {
        theta: sd.theta.v,
        omega: sd.omega.v,
        mode: sd.mode,
        stops: sd.stops,
    };
    Ok(())
}

/// Simulates a piecewise-polynomial stroke and run-out with exact derivatives.
pub(crate) fn outcome_with_gradient_poly(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(OneJointOutcome, OutcomeGradient), SimError> {
    match signal.order {
        2 => gradient_poly::<3>(model, runout, signal, task),
        3 => gradient_poly::<4>(model, runout, signal, task),
        4 => gradient_poly::<5>(model, runout, signal, task),
        5 => gradient_poly::<6>(model, runout, signal, task),
        6 => gradient_poly::<7>(model, runout, signal, task),
        order => Err(SimError::Unsupported(format!(
            "no polynomial path for order {order}"
        ))),
    }
}

fn gradient_poly<const N: usize>(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(OneJointOutcome, OutcomeGradient), SimError> {
    let n = signal.pieces();
    let m = signal.coefficients.len();
    let mut st = at_rest(task.start[0]);
    let mut tangent = Tangent {
        theta: vec![0.0; m],
        omega: vec![0.0; m],
    };
    let mut branch = (st, tangent.clone());
    for k in 0..n {
        if k + 1 == n {
            let (before, before_tangent) = (st, tangent.clone());
            dual_piece::<N>(model, &mut st, &mut tangent, signal, k, false)?;
            // The branch differs from the motion only if the last piece stopped.
            branch = if st.stops == before.stops {
                (st, tangent.clone())
            } else {
                let (mut b, mut bt) = (before, before_tangent);
                dual_piece::<N>(model, &mut b, &mut bt, signal, k, true)?;
                (b, bt)
            };
        } else {
            dual_piece::<N>(model, &mut st, &mut tangent, signal, k, false)?;
        }
    }
    // The run-out: zero command, the constant-command path.
    finish_with_gradient(runout, st, tangent, branch, signal.duration(), task)
}

/// The state at each of `times` (s, increasing) under a piecewise-polynomial signal.
pub(crate) fn sample_poly(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
    times: &[f64],
) -> Result<Vec<State>, SimError> {
    let n = signal.pieces();
    let mut st = at_rest(task.start[0]);
    let mut t = 0.0;
    let mut k = 0;
    let mut out = Vec::with_capacity(times.len());
    for &ts in times {
        while t < ts {
            if k < n {
                let (start, end) = (signal.breaks[k], signal.breaks[k + 1]);
                // Whole pieces use the same local end as `outcome_poly`.
                let to = if ts >= end { end - start } else { ts - start };
                model
                    .advance_poly(&mut st, signal.piece(k), t - start, to, false)
                    .map_err(too_many(t))?;
                t = ts.min(end);
                if t >= end {
                    k += 1;
                }
            } else {
                runout
                    .advance(&mut st, 0.0, ts - t, false)
                    .map_err(too_many(t))?;
                t = ts;
            }
        }
        out.push(State::one(st.theta, st.omega));
    }
    Ok(out)
}
