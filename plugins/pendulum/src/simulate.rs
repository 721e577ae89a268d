//! A whole stroke and its run-out: values, exact derivatives (per-piece
//! dual numbers chained in `f64`) and samples.

use equifinal_core::autodiff::{Dual, Real};
use equifinal_core::{Joints, Outcome, OutcomeGradient, Signal, SimError, State, Task};

use crate::model::{Link, MAX_ORDER, Model, Observer, PieceEnd};

/// Checks that the signal is one the simulation covers.
pub(crate) fn check(signal: &Signal, task: &Task) -> Result<(), SimError> {
    if signal.channels != 1 || task.goal.len() != 1 || task.start.len() != 1 {
        return Err(SimError::Unsupported(format!(
            "the pendulum has one joint; this signal has {} channels and the task {} joints",
            signal.channels,
            task.goal.len()
        )));
    }
    if signal.order == 0 || signal.order > MAX_ORDER {
        return Err(SimError::Unsupported(format!(
            "the pendulum takes piecewise-polynomial commands of order 1 to {MAX_ORDER}; this signal has order {}",
            signal.order
        )));
    }
    if !signal.is_consistent() || !signal.duration().is_finite() {
        return Err(SimError::Unsupported(format!(
            "breaks must be finite and increase from 0, with `order` = {} coefficients per piece and one finite holding command",
            signal.order
        )));
    }
    Ok(())
}

fn length(signal: &Signal, k: usize) -> f64 {
    signal.breaks[k + 1] - signal.breaks[k]
}

fn ignore(_: f64, _: f64, _: &dyn Fn(f64) -> [f64; 2]) {}

/// Runs out under the holding command from `st` at `t_f` for at most
/// `duration`; returns the rest time, or `None` if the link still moves at
/// the end of a run-out shorter than the task's limit.
fn run_out<S: Real>(
    runout: &Model,
    st: &mut Link<S>,
    signal: &Signal,
    task: &Task,
    duration: f64,
    obs: &mut Observer<'_>,
) -> Result<Option<f64>, SimError> {
    let t_f = signal.duration();
    let cmd = [S::cst(signal.hold[0])];
    match runout.advance(st, &cmd, duration, false, true, t_f, obs)? {
        PieceEnd::Rests(t) => Ok(Some(t_f + t.re())),
        PieceEnd::End if duration < task.runout.max_duration => Ok(None),
        PieceEnd::End => Err(SimError::NoRest {
            max_duration: task.runout.max_duration,
        }),
    }
}

/// The stroke of `signal` on `model` from rest at `task.start`, values only;
/// returns the end state and the constraint branch's end state.
fn stroke(
    model: &Model,
    signal: &Signal,
    task: &Task,
    obs: &mut Observer<'_>,
) -> Result<(Link<f64>, Link<f64>), SimError> {
    let n = signal.pieces();
    let mut st = Link::at_rest(task.start[0]);
    let mut branch = st;
    for k in 0..n {
        let before = st;
        let (u, h, at) = (signal.piece(k), length(signal, k), signal.breaks[k]);
        model.advance(&mut st, u, h, false, false, at, obs)?;
        if k + 1 == n {
            // The branch differs from the motion only if the last piece
            // changed mode.
            branch = st;
            if st.stops != before.stops {
                branch = before;
                model.advance(&mut branch, u, h, true, false, at, &mut ignore)?;
            }
        }
    }
    Ok((st, branch))
}

/// Simulates the stroke (on `model`) and run-out (on `runout`), values only.
pub(crate) fn outcome(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<Outcome, SimError> {
    let (mut st, branch) = stroke(model, signal, task, &mut ignore)?;
    let end_of_stroke = State::one(st.theta, st.omega);
    let rest_time = run_out(
        runout,
        &mut st,
        signal,
        task,
        task.runout.max_duration,
        &mut ignore,
    )?
    .expect("a full run-out rests or fails");
    Ok(Outcome {
        end_of_stroke,
        constraint_state: State::one(branch.theta, branch.omega),
        rest_position: Joints::one(st.theta),
        rest_time,
    })
}

/// Derivatives of position and speed with respect to the signal coefficients.
#[derive(Clone)]
struct Tangent {
    theta: Vec<f64>,
    omega: Vec<f64>,
}

impl Tangent {
    /// Applies one piece's Jacobian `∂(θ', ω')/∂(θ, ω, c_first, …)` (the
    /// dual parts) to the running tangent.
    fn chain(&mut self, theta: &[f64], omega: &[f64], first: usize) {
        for i in 0..self.theta.len() {
            let (t, w) = (self.theta[i], self.omega[i]);
            self.theta[i] = theta[0] * t + theta[1] * w;
            self.omega[i] = omega[0] * t + omega[1] * w;
        }
        for j in 2..theta.len() {
            self.theta[first + j - 2] += theta[j];
            self.omega[first + j - 2] += omega[j];
        }
    }
}

/// `st` in dual numbers seeded on (θ, ω).
fn seeded<const K: usize>(st: &Link<f64>) -> Link<Dual<K>> {
    Link {
        theta: Dual::var(st.theta, 0),
        omega: Dual::var(st.omega, 1),
        mode: st.mode,
        stops: st.stops,
    }
}

fn values<const K: usize>(sd: &Link<Dual<K>>) -> Link<f64> {
    Link {
        theta: sd.theta.v,
        omega: sd.omega.v,
        mode: sd.mode,
        stops: sd.stops,
    }
}

/// Runs piece `k` from `st` in dual numbers seeded on (θ, ω, c_k0, …) and
/// chains the result into `tangent`; `K = order + 2`.
fn dual_piece<const K: usize>(
    model: &Model,
    st: &mut Link<f64>,
    tangent: &mut Tangent,
    signal: &Signal,
    k: usize,
    branch: bool,
) -> Result<(), SimError> {
    let order = signal.order;
    debug_assert_eq!(K, order + 2);
    let mut c = [Dual::<K>::cst(0.0); MAX_ORDER];
    for (j, (x, &v)) in c.iter_mut().zip(signal.piece(k)).enumerate() {
        *x = Dual::var(v, 2 + j);
    }
    let mut sd = seeded::<K>(st);
    model.advance(
        &mut sd,
        &c[..order],
        length(signal, k),
        branch,
        false,
        signal.breaks[k],
        &mut ignore,
    )?;
    tangent.chain(&sd.theta.d, &sd.omega.d, k * order);
    *st = values(&sd);
    Ok(())
}

/// Simulates the stroke and run-out with exact derivatives.
pub(crate) fn outcome_with_gradient(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(Outcome, OutcomeGradient), SimError> {
    match signal.order {
        1 => gradient::<3>(model, runout, signal, task),
        2 => gradient::<4>(model, runout, signal, task),
        3 => gradient::<5>(model, runout, signal, task),
        4 => gradient::<6>(model, runout, signal, task),
        5 => gradient::<7>(model, runout, signal, task),
        6 => gradient::<8>(model, runout, signal, task),
        order => Err(SimError::Unsupported(format!(
            "no gradient path for order {order}"
        ))),
    }
}

fn gradient<const K: usize>(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(Outcome, OutcomeGradient), SimError> {
    let n = signal.pieces();
    let m = signal.coefficients.len();
    let mut st = Link::at_rest(task.start[0]);
    let mut tangent = Tangent {
        theta: vec![0.0; m],
        omega: vec![0.0; m],
    };
    let mut branch = None;
    for k in 0..n {
        let (before, before_tangent) = (st, tangent.clone());
        dual_piece::<K>(model, &mut st, &mut tangent, signal, k, false)?;
        if k + 1 == n && st.stops != before.stops {
            let (mut b, mut bt) = (before, before_tangent);
            dual_piece::<K>(model, &mut b, &mut bt, signal, k, true)?;
            branch = Some((b, bt));
        }
    }
    let (bst, btan) = branch.unwrap_or_else(|| (st, tangent.clone()));
    let end_of_stroke = State::one(st.theta, st.omega);
    // The run-out: the holding command does not depend on the coefficients.
    let mut sd = seeded::<2>(&st);
    let rest_time = run_out(
        runout,
        &mut sd,
        signal,
        task,
        task.runout.max_duration,
        &mut ignore,
    )?
    .expect("a full run-out rests or fails");
    tangent.chain(&sd.theta.d, &sd.omega.d, 0);
    Ok((
        Outcome {
            end_of_stroke,
            constraint_state: State::one(bst.theta, bst.omega),
            rest_position: Joints::one(sd.theta.v),
            rest_time,
        },
        OutcomeGradient {
            rest_position: tangent.theta,
            constraint_position: btan.theta,
            constraint_speed: btan.omega,
        },
    ))
}

/// The state at each of `times` (s, increasing): the stroke on `model`, the
/// run-out on `runout`, by the integrator's dense output.
pub(crate) fn sample(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
    times: &[f64],
) -> Result<Vec<State>, SimError> {
    let start = [task.start[0], 0.0];
    let mut out = vec![start; times.len()];
    let mut n = 0;
    while n < times.len() && times[n] <= 0.0 {
        n += 1;
    }
    let mut record = |_a: f64, b: f64, at: &dyn Fn(f64) -> [f64; 2]| {
        while n < times.len() && times[n] <= b {
            out[n] = at(times[n]);
            n += 1;
        }
    };
    let (mut st, _) = stroke(model, signal, task, &mut record)?;
    let t_f = signal.duration();
    let last = times.last().copied().unwrap_or(0.0);
    if last > t_f {
        let limit = task.runout.max_duration;
        let duration = if last - t_f < limit {
            last - t_f
        } else {
            limit
        };
        run_out(runout, &mut st, signal, task, duration, &mut record)?;
    }
    // Times after rest get the rest state.
    let end = [st.theta, st.omega];
    for o in &mut out[n..] {
        *o = end;
    }
    Ok(out.into_iter().map(|[p, v]| State::one(p, v)).collect())
}

/// Simulates the stroke and run-out (the outcome of [`outcome`]) and the
/// exact derivative of the rest angle by the start angle: dual numbers
/// seeded on (θ, ω) at each piece's start, their Jacobians chained from
/// `(∂θ, ∂ω)/∂θ_start = (1, 0)`, the event-time corrections included.
pub(crate) fn outcome_by_start(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(Outcome, f64), SimError> {
    let outcome = outcome(model, runout, signal, task)?;
    let order = signal.order;
    let mut st = Link::at_rest(task.start[0]);
    // (∂θ/∂θ_start, ∂ω/∂θ_start) of the running state.
    let mut d = [1.0, 0.0];
    let chain = |d: &mut [f64; 2], sd: &Link<Dual<2>>| {
        *d = [
            sd.theta.d[0] * d[0] + sd.theta.d[1] * d[1],
            sd.omega.d[0] * d[0] + sd.omega.d[1] * d[1],
        ];
    };
    for k in 0..signal.pieces() {
        let mut c = [Dual::<2>::cst(0.0); MAX_ORDER];
        for (x, &v) in c.iter_mut().zip(signal.piece(k)) {
            *x = Dual::cst(v);
        }
        let mut sd = seeded::<2>(&st);
        model.advance(
            &mut sd,
            &c[..order],
            length(signal, k),
            false,
            false,
            signal.breaks[k],
            &mut ignore,
        )?;
        chain(&mut d, &sd);
        st = values(&sd);
    }
    let mut sd = seeded::<2>(&st);
    run_out(
        runout,
        &mut sd,
        signal,
        task,
        task.runout.max_duration,
        &mut ignore,
    )?
    .expect("a full run-out rests or fails");
    chain(&mut d, &sd);
    Ok((outcome, d[0]))
}
