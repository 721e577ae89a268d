//! The event-driven simulation of a whole stroke and its run-out, for values
//! and, by chaining per-piece Jacobians from dual numbers, exact derivatives.

use equifinal_core::autodiff::{Dual, Real};
use equifinal_core::{Outcome, OutcomeGradient, Signal, SimError, State, Task};

use crate::dynamics::{ArmState, Mode, Model, StepEnd};
use crate::polynomial::MAX_ORDER;

mod poly;

pub(crate) use poly::{outcome_poly, outcome_with_gradient_poly, sample_poly};

type D3 = Dual<3>;

fn at_rest(theta: f64) -> ArmState<f64> {
    ArmState {
        theta,
        omega: 0.0,
        mode: Mode::Stuck,
        stops: 0,
    }
}

fn piece(signal: &Signal, k: usize) -> (f64, f64) {
    (
        signal.coefficients[k],
        signal.breaks[k + 1] - signal.breaks[k],
    )
}

fn too_many(time: f64) -> impl Fn(usize) -> SimError {
    move |limit| SimError::TooManyEvents { limit, time }
}

/// Checks that the signal is one the closed forms cover: consistent, and of
/// degree at most 5.
pub(crate) fn check_signal(signal: &Signal) -> Result<(), SimError> {
    if signal.order > MAX_ORDER {
        return Err(SimError::Unsupported(format!(
            "the arm's exact simulation takes piecewise-polynomial commands of degree at most {}; this signal has degree {}",
            MAX_ORDER - 1,
            signal.degree()
        )));
    }
    if !signal.is_consistent() {
        return Err(SimError::Unsupported(format!(
            "breaks must increase from 0 with `order` = {} coefficients per piece",
            signal.order
        )));
    }
    Ok(())
}

/// Runs out with zero command from `state` at `t_f` until the arm sticks.
fn run_out<S: Real>(
    model: &Model,
    state: &mut ArmState<S>,
    t_f: f64,
    task: &Task,
) -> Result<f64, SimError> {
    let end = model
        .advance(state, S::cst(0.0), S::cst(f64::INFINITY), false)
        .map_err(too_many(t_f))?;
    match end {
        StepEnd::Rest { after } if after <= task.runout.max_duration => Ok(t_f + after),
        StepEnd::NeverStops {
            accelerating: true,
            after,
        } => Err(SimError::Runaway {
            time: t_f + after,
            speed: state.omega.re(),
        }),
        _ => Err(SimError::NoRest {
            max_duration: task.runout.max_duration,
        }),
    }
}

/// Simulates the stroke and run-out, values only.
pub(crate) fn outcome(model: &Model, signal: &Signal, task: &Task) -> Result<Outcome, SimError> {
    let n = signal.pieces();
    let mut st = at_rest(task.start);
    let mut branch = st;
    for k in 0..n {
        let (u, h) = piece(signal, k);
        let before = st;
        model
            .advance(&mut st, u, h, false)
            .map_err(too_many(signal.breaks[k]))?;
        if k + 1 == n {
            // The branch differs from the motion only if the last piece stopped.
            branch = if st.stops == before.stops {
                st
            } else {
                let mut b = before;
                model
                    .advance(&mut b, u, h, true)
                    .map_err(too_many(signal.breaks[k]))?;
                b
            };
        }
    }
    let t_f = signal.duration();
    let end_of_stroke = State {
        position: st.theta,
        speed: st.omega,
    };
    let rest_time = run_out(model, &mut st, t_f, task)?;
    Ok(Outcome {
        end_of_stroke,
        constraint_state: State {
            position: branch.theta,
            speed: branch.omega,
        },
        rest_position: st.theta,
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
    /// Applies one step's Jacobian `∂(θ', ω')/∂(θ, ω, u_k)` to the running tangent.
    fn chain(&mut self, theta: &D3, omega: &D3, k: Option<usize>) {
        for i in 0..self.theta.len() {
            let (t, w) = (self.theta[i], self.omega[i]);
            self.theta[i] = theta.d[0] * t + theta.d[1] * w;
            self.omega[i] = omega.d[0] * t + omega.d[1] * w;
        }
        if let Some(k) = k {
            self.theta[k] += theta.d[2];
            self.omega[k] += omega.d[2];
        }
    }
}

/// Runs one step from `st` in dual numbers seeded on (θ, ω, u) and chains the
/// result into `tangent`.
#[allow(clippy::too_many_arguments)]
fn dual_step(
    model: &Model,
    st: &mut ArmState<f64>,
    tangent: &mut Tangent,
    u: f64,
    duration: f64,
    piece: Option<usize>,
    through_stops: bool,
    time: f64,
) -> Result<StepEnd, SimError> {
    let mut sd = ArmState {
        theta: D3::var(st.theta, 0),
        omega: D3::var(st.omega, 1),
        mode: st.mode,
        stops: st.stops,
    };
    let end = model
        .advance(&mut sd, D3::var(u, 2), D3::cst(duration), through_stops)
        .map_err(too_many(time))?;
    tangent.chain(&sd.theta, &sd.omega, piece);
    *st = ArmState {
        theta: sd.theta.v,
        omega: sd.omega.v,
        mode: sd.mode,
        stops: sd.stops,
    };
    Ok(end)
}

/// Simulates the stroke and run-out with exact derivatives.
pub(crate) fn outcome_with_gradient(
    model: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(Outcome, OutcomeGradient), SimError> {
    let n = signal.pieces();
    let m = signal.coefficients.len();
    let mut st = at_rest(task.start);
    let mut tangent = Tangent {
        theta: vec![0.0; m],
        omega: vec![0.0; m],
    };
    let mut branch = (st, tangent.clone());
    for k in 0..n {
        let (u, h) = piece(signal, k);
        let t = signal.breaks[k];
        if k + 1 == n {
            let (before, before_tangent) = (st, tangent.clone());
            dual_step(model, &mut st, &mut tangent, u, h, Some(k), false, t)?;
            // The branch differs from the motion only if the last piece stopped.
            branch = if st.stops == before.stops {
                (st, tangent.clone())
            } else {
                let (mut b, mut bt) = (before, before_tangent);
                dual_step(model, &mut b, &mut bt, u, h, Some(k), true, t)?;
                (b, bt)
            };
        } else {
            dual_step(model, &mut st, &mut tangent, u, h, Some(k), false, t)?;
        }
    }
    let t_f = signal.duration();
    let end_of_stroke = State {
        position: st.theta,
        speed: st.omega,
    };
    // The run-out, seeded on the end-of-stroke state.
    let mut sd = ArmState {
        theta: D3::var(st.theta, 0),
        omega: D3::var(st.omega, 1),
        mode: st.mode,
        stops: st.stops,
    };
    let rest_time = run_out(model, &mut sd, t_f, task)?;
    tangent.chain(&sd.theta, &sd.omega, None);
    let (bst, btan) = branch;
    Ok((
        Outcome {
            end_of_stroke,
            constraint_state: State {
                position: bst.theta,
                speed: bst.omega,
            },
            rest_position: sd.theta.v,
            rest_time,
        },
        OutcomeGradient {
            rest_position: tangent.theta,
            constraint_position: btan.theta,
            constraint_speed: btan.omega,
        },
    ))
}

/// The state at each of `times` (s, increasing).
pub(crate) fn sample(
    model: &Model,
    signal: &Signal,
    task: &Task,
    times: &[f64],
) -> Result<Vec<State>, SimError> {
    let n = signal.pieces();
    let mut st = at_rest(task.start);
    let mut t = 0.0;
    let mut k = 0;
    let mut out = Vec::with_capacity(times.len());
    for &ts in times {
        while t < ts {
            let (u, end) = if k < n {
                (signal.coefficients[k], signal.breaks[k + 1])
            } else {
                (0.0, f64::INFINITY)
            };
            let to = ts.min(end);
            model
                .advance(&mut st, u, to - t, false)
                .map_err(too_many(t))?;
            t = to;
            if k < n && t >= end {
                k += 1;
            }
        }
        out.push(State {
            position: st.theta,
            speed: st.omega,
        });
    }
    Ok(out)
}
