//! The event-driven simulation of a whole stroke and its run-out, for values
//! and, by chaining per-piece Jacobians from dual numbers, exact derivatives.

use equifinal_core::autodiff::{Dual, Real};
use equifinal_core::{OneJointOutcome, OutcomeGradient, Signal, SimError, State, Task};

use crate::dynamics::{ArmState, MAX_EVENTS, Mode, Model, PieceJacobian, StepEnd};
use crate::polynomial::MAX_ORDER;

mod poly;

pub(crate) use poly::{
    outcome_poly, outcome_with_gradient_poly, outcome_with_gradient_poly_into, sample_poly,
};

/// A step's dual numbers: seeded on (ω, u). The position enters the
/// closed forms only additively (`θ' = θ + …`), so `∂θ'/∂θ = 1` and
/// `∂ω'/∂θ = 0` exactly and need no component of their own.
type D2 = Dual<2>;
/// The run-out's: seeded on ω (its command is the constant 0).
type D1 = Dual<1>;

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
#[inline]
pub(crate) fn check_signal(signal: &Signal) -> Result<(), SimError> {
    let ok = signal.order <= MAX_ORDER
        && signal.channels == 1
        && signal.hold.as_slice() == [0.0]
        && signal.is_consistent()
        && signal.duration().is_finite();
    if ok {
        Ok(())
    } else {
        Err(signal_error(signal))
    }
}

/// Why [`check_signal`] refused `signal`.
#[cold]
fn signal_error(signal: &Signal) -> SimError {
    SimError::Unsupported(if signal.order > MAX_ORDER {
        format!(
            "the arm's exact simulation takes piecewise-polynomial commands of degree at most {}; this signal has degree {}",
            MAX_ORDER - 1,
            signal.degree()
        )
    } else if signal.channels != 1 {
        format!(
            "the arm has one joint; this signal has {} channels",
            signal.channels
        )
    } else if signal.hold.as_slice() != [0.0] {
        format!(
            "the arm runs out at zero command (its holding command); this signal holds {:?} after the stroke",
            signal.hold.as_slice()
        )
    } else {
        format!(
            "breaks must be finite and increase from 0, with `order` = {} coefficients per piece",
            signal.order
        )
    })
}

/// Runs out with zero command from `state` at `t_f` until the arm sticks.
fn run_out<S: Real>(
    model: &Model,
    state: &mut ArmState<S>,
    t_f: f64,
    task: &Task,
) -> Result<f64, SimError> {
    let (u, forever) = (S::cst(0.0), S::cst(f64::INFINITY));
    let end = if model.damping == 0.0 {
        model.advance_undamped(state, u, forever)
    } else {
        model.advance(state, u, forever, false)
    }
    .map_err(too_many(t_f))?;
    rest_time(end, state.omega.re(), t_f, task)
}

/// The rest time of a run-out that ended with `end` at speed `speed`.
fn rest_time(end: StepEnd, speed: f64, t_f: f64, task: &Task) -> Result<f64, SimError> {
    match end {
        StepEnd::Rest { after } if after <= task.runout.max_duration => Ok(t_f + after),
        StepEnd::NeverStops {
            accelerating: true,
            after,
        } => Err(SimError::Runaway {
            time: t_f + after,
            speed,
        }),
        _ => Err(SimError::NoRest {
            max_duration: task.runout.max_duration,
        }),
    }
}

/// Simulates the stroke (on `model`) and run-out (on `runout`), values only.
pub(crate) fn outcome(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<OneJointOutcome, SimError> {
    let n = signal.pieces();
    let last = n.saturating_sub(1);
    let mut st = at_rest(task.start[0]);
    // Without electrical damping (a current drive) a leaner loop gives the
    // same bits.
    if model.damping == 0.0 {
        let pieces = signal.coefficients[..last]
            .iter()
            .zip(signal.breaks.windows(2))
            .map(|(&u, w)| (u, w[1] - w[0]));
        model
            .stroke_undamped(&mut st, pieces)
            .map_err(|k| too_many(signal.breaks[k])(MAX_EVENTS))?;
    } else {
        for k in 0..last {
            let (u, h) = piece(signal, k);
            model
                .advance(&mut st, u, h, false)
                .map_err(too_many(signal.breaks[k]))?;
        }
    }
    finish_outcome(model, runout, signal, task, st)
}

/// Most models [`outcomes_side_by_side`] steps at once.
pub(crate) const LANES: usize = 8;

/// [`outcome`] of each of `lanes` (a model and its run-out's, all without
/// electrical damping) under one signal, into `out`. The pieces before the
/// last are stepped side by side, piece after piece across the models, so
/// the processor overlaps the independent motions; then each motion's last
/// piece and run-out (stepping those side by side as well, the last
/// pieces and then the run-outs, took more instructions and no less
/// time). Each motion takes the operations of [`outcome`], so the bits are
/// the same. `Err(())` if a motion fails: the caller repeats
/// them one by one, for the error [`outcome`] would report.
pub(crate) fn outcomes_side_by_side(
    lanes: &[(&Model, &Model)],
    signal: &Signal,
    task: &Task,
    out: &mut [OneJointOutcome],
) -> Result<(), ()> {
    debug_assert!(lanes.len() <= LANES && lanes.len() == out.len());
    debug_assert!(lanes.iter().all(|(m, _)| m.damping == 0.0));
    let last = signal.pieces().saturating_sub(1);
    let mut states = [at_rest(task.start[0]); LANES];
    let states = &mut states[..lanes.len()];
    for k in 0..last {
        let (u, h) = piece(signal, k);
        for ((model, _), st) in lanes.iter().zip(states.iter_mut()) {
            model.piece_undamped(st, u, h)?;
        }
    }
    for (((model, runout), st), o) in lanes.iter().zip(states.iter()).zip(out.iter_mut()) {
        *o = finish_outcome(model, runout, signal, task, *st).map_err(|_| ())?;
    }
    Ok(())
}

/// The rest of [`outcome`] from the state `st` after every piece but the
/// last: that piece with its constraint branch, then the run-out.
fn finish_outcome(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
    mut st: ArmState<f64>,
) -> Result<OneJointOutcome, SimError> {
    let step = |st: &mut ArmState<f64>, u: f64, h: f64| {
        if model.damping == 0.0 {
            model.advance_undamped(st, u, h)
        } else {
            model.advance(st, u, h, false)
        }
    };
    let n = signal.pieces();
    let last = n.saturating_sub(1);
    let mut branch = st;
    if n > 0 {
        let (u, h) = piece(signal, last);
        let before = st;
        step(&mut st, u, h).map_err(too_many(signal.breaks[last]))?;
        // The branch differs from the motion only if the last piece stopped.
        if st.stops == before.stops {
            branch = st;
        } else {
            model
                .advance(&mut branch, u, h, true)
                .map_err(too_many(signal.breaks[last]))?;
        }
    }
    let t_f = signal.duration();
    let end_of_stroke = (st.theta, st.omega);
    let end = if runout.damping == 0.0 {
        runout.advance_undamped(&mut st, 0.0, f64::INFINITY)
    } else {
        runout.advance(&mut st, 0.0, f64::INFINITY, false)
    }
    .map_err(too_many(t_f))?;
    let rest_time = rest_time(end, st.omega, t_f, task)?;
    Ok(OneJointOutcome {
        end_of_stroke,
        constraint_state: (branch.theta, branch.omega),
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
    /// Applies one step's Jacobian to the running tangent: `∂(θ', ω')/∂ω`
    /// in the dual parts' component 0, `∂(θ', ω')/∂u_k` in component 1
    /// (with `k`), and `∂θ'/∂θ = 1`, `∂ω'/∂θ = 0`. Seeding θ as well gives
    /// the same bits (a zero's sign aside): `1·t` is `t`, and `0·t` adds
    /// nothing. A step of piece `k` leaves the entries after `k` zero, as
    /// they are (the commands after it have not acted yet), so the chain
    /// stops at `k`; the run-out (`None`) chains every entry.
    fn chain<const N: usize>(&mut self, theta: &Dual<N>, omega: &Dual<N>, k: Option<usize>) {
        let reached = k.map_or(self.theta.len(), |k| k + 1);
        for (t, w) in self.theta[..reached]
            .iter_mut()
            .zip(&mut self.omega[..reached])
        {
            *t += theta.d[0] * *w;
            *w *= omega.d[0];
        }
        if let Some(k) = k {
            self.theta[k] += theta.d[1];
            self.omega[k] += omega.d[1];
        }
    }
}

/// Runs one step from `st` in dual numbers seeded on (ω, u).
fn dual_advance(
    model: &Model,
    st: &ArmState<f64>,
    u: f64,
    duration: f64,
    through_stops: bool,
    time: f64,
) -> Result<ArmState<D2>, SimError> {
    let mut sd = seeded(st);
    let (u, duration) = (D2::var(u, 1), D2::cst(duration));
    if model.damping == 0.0 && !through_stops {
        model.advance_undamped(&mut sd, u, duration)
    } else {
        model.advance(&mut sd, u, duration, through_stops)
    }
    .map_err(too_many(time))?;
    Ok(sd)
}

/// Takes the step `sd` from [`dual_advance`]: its values into `st`, its
/// Jacobian chained into `tangent` (with the command of piece `k`).
fn take(st: &mut ArmState<f64>, tangent: &mut Tangent, sd: &ArmState<D2>, k: Option<usize>) {
    tangent.chain(&sd.theta, &sd.omega, k);
    *st = ArmState {
        theta: sd.theta.v,
        omega: sd.omega.v,
        mode: sd.mode,
        stops: sd.stops,
    };
}

/// Simulates the stroke (on `model`) and run-out (on `runout`) with exact
/// derivatives.
pub(crate) fn outcome_with_gradient(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(OneJointOutcome, OutcomeGradient), SimError> {
    let mut gradient = OutcomeGradient::default();
    let outcome = outcome_with_gradient_into(model, runout, signal, task, &mut gradient)?;
    Ok((outcome, gradient))
}

/// [`outcome_with_gradient`], the derivatives written into `gradient`'s
/// vectors (resized; no allocation once they are long enough).
///
/// Under a drive without electrical damping, a piece on which the arm moves
/// on without stopping (most of them) is stepped by
/// [`Model::whole_piece_undamped`], which gives the dual numbers' bits at a
/// fraction of their cost; any other piece goes through dual numbers. A
/// piece's Jacobian only reaches the coefficients of that piece and the ones
/// before it, so the chain stops there.
pub(crate) fn outcome_with_gradient_into(
    model: &Model,
    runout: &Model,
    signal: &Signal,
    task: &Task,
    gradient: &mut OutcomeGradient,
) -> Result<OneJointOutcome, SimError> {
    let n = signal.pieces();
    let mut st = at_rest(task.start[0]);
    let undamped = model.damping == 0.0;
    let last = n.saturating_sub(1);
    Tangent::lent(gradient, signal.coefficients.len(), |tangent, branch| {
        for k in 0..last {
            let (u, h) = piece(signal, k);
            if undamped {
                if let Some(jac) = model.whole_piece_undamped(&mut st, u, h) {
                    tangent.chain_piece_to(&jac, k);
                    continue;
                }
            }
            let sd = dual_advance(model, &st, u, h, false, signal.breaks[k])?;
            take(&mut st, tangent, &sd, Some(k));
        }
        let mut branch_state = None;
        if n > 0 {
            let (u, h) = piece(signal, last);
            let t = signal.breaks[last];
            let fast = if undamped {
                model.whole_piece_undamped(&mut st, u, h)
            } else {
                None
            };
            if let Some(jac) = fast {
                tangent.chain_piece_to(&jac, last);
            } else {
                let sd = dual_advance(model, &st, u, h, false, t)?;
                // The branch differs from the motion only if the last piece stopped.
                if sd.stops != st.stops {
                    let bd = dual_advance(model, &st, u, h, true, t)?;
                    let mut b = st;
                    branch.copy_from(tangent);
                    take(&mut b, branch, &bd, Some(last));
                    branch_state = Some(b);
                }
                take(&mut st, tangent, &sd, Some(last));
            }
        }
        let branch_state = match branch_state {
            Some(b) => b,
            None => {
                branch.copy_from(tangent);
                st
            }
        };
        run_out_with_gradient(runout, st, branch_state, tangent, signal, task)
    })
}

/// The run-out (zero command) from the end-of-stroke state `st` on
/// `runout`, its Jacobian chained into `tangent`, and the outcome, the
/// constraints taken from `branch_state`: the end of both stroke paths
/// with derivatives.
#[inline(always)]
fn run_out_with_gradient(
    runout: &Model,
    st: ArmState<f64>,
    branch_state: ArmState<f64>,
    tangent: &mut Tangent,
    signal: &Signal,
    task: &Task,
) -> Result<OneJointOutcome, SimError> {
    let end_of_stroke = (st.theta, st.omega);
    let mut sd: ArmState<D1> = seeded(&st);
    let rest_time = run_out(runout, &mut sd, signal.duration(), task)?;
    tangent.chain(&sd.theta, &sd.omega, None);
    Ok(OneJointOutcome {
        end_of_stroke,
        constraint_state: (branch_state.theta, branch_state.omega),
        rest_position: sd.theta.v,
        rest_time,
    })
}

thread_local! {
    /// The running tangent's ω part between calls: the one vector of an
    /// exact evaluation that is not part of its result.
    static SPARE: std::cell::Cell<Vec<f64>> = const { std::cell::Cell::new(Vec::new()) };
}

fn spare_buffer() -> Vec<f64> {
    SPARE.with(std::cell::Cell::take)
}

fn return_spare_buffer(v: Vec<f64>) {
    SPARE.with(|s| s.set(v));
}

impl Tangent {
    /// Runs `body` on the running tangent and the constraint branch's,
    /// lent from `gradient`'s vectors (and the thread's spare one), the
    /// running one reset to `m` zeros; the vectors go back after, holding
    /// the rest position's and the constraints' gradients.
    #[inline(always)]
    fn lent<R>(
        gradient: &mut OutcomeGradient,
        m: usize,
        body: impl FnOnce(&mut Tangent, &mut Tangent) -> R,
    ) -> R {
        let reset = |v: &mut Vec<f64>| {
            v.clear();
            v.resize(m, 0.0);
        };
        let mut tangent = Tangent {
            theta: std::mem::take(&mut gradient.rest_position),
            omega: spare_buffer(),
        };
        reset(&mut tangent.theta);
        reset(&mut tangent.omega);
        let mut branch = Tangent {
            theta: std::mem::take(&mut gradient.constraint_position),
            omega: std::mem::take(&mut gradient.constraint_speed),
        };
        let result = body(&mut tangent, &mut branch);
        gradient.rest_position = tangent.theta;
        gradient.constraint_position = branch.theta;
        gradient.constraint_speed = branch.omega;
        return_spare_buffer(tangent.omega);
        result
    }

    /// Applies an event-free piece's Jacobian (see
    /// [`Model::whole_piece_undamped`]) to the tangent, whose entries after
    /// `k` are still zero: `θ ← θ + ∂θ'/∂ω · ω`, `ω ← ∂ω'/∂ω · ω`, then the
    /// command of piece `k`.
    #[inline]
    fn chain_piece_to(&mut self, jac: &PieceJacobian, k: usize) {
        for (t, w) in self.theta[..k].iter_mut().zip(&mut self.omega[..k]) {
            *t += jac.theta_omega * *w;
            *w *= jac.omega_omega;
        }
        // Entry k was zero: the chain leaves it zero.
        self.theta[k] = jac.theta_u;
        self.omega[k] = jac.omega_u;
    }

    /// Makes `self` a copy of `other`, reusing its vectors.
    fn copy_from(&mut self, other: &Tangent) {
        self.theta.clear();
        self.theta.extend_from_slice(&other.theta);
        self.omega.clear();
        self.omega.extend_from_slice(&other.omega);
    }
}

/// The state `st` as dual numbers seeded on ω, their component 0 (θ is a
/// constant: see [`D2`]).
fn seeded<const N: usize>(st: &ArmState<f64>) -> ArmState<Dual<N>> {
    ArmState {
        theta: Dual::cst(st.theta),
        omega: Dual::var(st.omega, 0),
        mode: st.mode,
        stops: st.stops,
    }
}

/// The state at each of `times` (s, increasing): the stroke on `model`, the
/// run-out on `runout`.
pub(crate) fn sample(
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
            let (u, end, m) = if k < n {
                (signal.coefficients[k], signal.breaks[k + 1], model)
            } else {
                (0.0, f64::INFINITY, runout)
            };
            let to = ts.min(end);
            m.advance(&mut st, u, to - t, false).map_err(too_many(t))?;
            t = to;
            if k < n && t >= end {
                k += 1;
            }
        }
        out.push(State::one(st.theta, st.omega));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use equifinal_core::{Joints, Outcome};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Runs out from the end-of-stroke state `st` (with its tangent) on
    /// `runout` and assembles the outcome and its gradient, the constraints
    /// taken from `branch`: the reference loop's finish, as the simulation's
    /// was before it wrote into the caller's buffers.
    pub(super) fn finish_with_gradient(
        runout: &Model,
        st: ArmState<f64>,
        mut tangent: Tangent,
        branch: (ArmState<f64>, Tangent),
        t_f: f64,
        task: &Task,
    ) -> Result<(OneJointOutcome, OutcomeGradient), SimError> {
        let end_of_stroke = (st.theta, st.omega);
        let mut sd: ArmState<D1> = seeded(&st);
        let rest_time = run_out(runout, &mut sd, t_f, task)?;
        tangent.chain(&sd.theta, &sd.omega, None);
        let (bst, btan) = branch;
        Ok((
            OneJointOutcome {
                end_of_stroke,
                constraint_state: (bst.theta, bst.omega),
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

    /// Dual numbers seeded on (θ, ω, u), as the loops were before [`D2`].
    type D3 = Dual<3>;

    /// The stroke and run-out by the generic event loop alone: what
    /// [`outcome`] computed before its undamped fast path.
    fn outcome_generic(model: &Model, signal: &Signal, task: &Task) -> Result<Outcome, SimError> {
        let n = signal.pieces();
        let mut st = at_rest(task.start[0]);
        let mut branch = st;
        for k in 0..n {
            let (u, h) = piece(signal, k);
            let before = st;
            model
                .advance(&mut st, u, h, false)
                .map_err(too_many(signal.breaks[k]))?;
            if k + 1 == n {
                branch = before;
                if st.stops == before.stops {
                    branch = st;
                } else {
                    model
                        .advance(&mut branch, u, h, true)
                        .map_err(too_many(signal.breaks[k]))?;
                }
            }
        }
        let t_f = signal.duration();
        let end_of_stroke = State::one(st.theta, st.omega);
        let end = model
            .advance(&mut st, 0.0, f64::INFINITY, false)
            .map_err(too_many(t_f))?;
        let rest_time = rest_time(end, st.omega, t_f, task)?;
        Ok(Outcome {
            end_of_stroke,
            constraint_state: State::one(branch.theta, branch.omega),
            rest_position: Joints::one(st.theta),
            rest_time,
        })
    }

    fn bits(o: &Outcome) -> [u64; 6] {
        [
            o.end_of_stroke.position[0].to_bits(),
            o.end_of_stroke.speed[0].to_bits(),
            o.constraint_state.position[0].to_bits(),
            o.constraint_state.speed[0].to_bits(),
            o.rest_position[0].to_bits(),
            o.rest_time.to_bits(),
        ]
    }

    /// One step of the undamped loop gives the generic loop's bits, values
    /// and derivatives (dual numbers), from random states (stuck, moving
    /// either way, at zero speed), commands (ties at breakaway, zeros) and
    /// durations (run-outs included).
    #[test]
    fn undamped_step_matches_generic_step_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut kinds = [0usize; 3];
        for case in 0..20000 {
            let (mu_c, mu_t, gain) = (0.19, 0.22 * rng.random_range(0.0..1.5), 1.44);
            let mu_v = -0.05 * rng.random_range(-1.0..2.0);
            let model = Model::new(mu_c, mu_v, mu_t, 0.17, gain, 0.0, 0.1);
            let breakaway = mu_c / ((1.0 - mu_t) * gain);
            let u = match rng.random_range(0..5) {
                0 => 0.0,
                1 => breakaway * if rng.random_bool(0.5) { 1.0 } else { -1.0 },
                _ => rng.random_range(-2.0..2.0),
            };
            let h = match rng.random_range(0..4) {
                0 => f64::INFINITY,
                1 => 0.1,
                _ => rng.random_range(0.0..0.3),
            };
            let start = random_state(&mut rng);
            let (mut a, mut b) = (start, start);
            let ends = (
                model.advance_undamped(&mut a, u, h),
                model.advance(&mut b, u, h, false),
            );
            assert_eq!(ends.0, ends.1, "case {case}");
            assert_eq!(
                (a.theta.to_bits(), a.omega.to_bits(), a.mode, a.stops),
                (b.theta.to_bits(), b.omega.to_bits(), b.mode, b.stops),
                "case {case}: {start:?} u {u} h {h}"
            );
            let seed = |st: &ArmState<f64>| ArmState {
                theta: D3::var(st.theta, 0),
                omega: D3::var(st.omega, 1),
                mode: st.mode,
                stops: st.stops,
            };
            let (mut da, mut db) = (seed(&start), seed(&start));
            let (ud, hd) = (D3::var(u, 2), D3::cst(h));
            let ends = (
                model.advance_undamped(&mut da, ud, hd),
                model.advance(&mut db, ud, hd, false),
            );
            assert_eq!(ends.0, ends.1, "case {case} (dual)");
            let bits = |st: &ArmState<D3>| {
                let mut v = vec![st.theta.v.to_bits(), st.omega.v.to_bits()];
                v.extend(st.theta.d.iter().chain(&st.omega.d).map(|x| x.to_bits()));
                v
            };
            assert_eq!(
                bits(&da),
                bits(&db),
                "case {case} (dual): {start:?} u {u} h {h}"
            );
            // Without a component for θ (the loops' D2 and the run-out's
            // D1): the other components' bits, and ∂θ'/∂θ = 1, ∂ω'/∂θ = 0.
            assert_eq!((da.theta.d[0], da.omega.d[0]), (1.0, 0.0), "case {case}");
            let mut d2: ArmState<D2> = seeded(&start);
            let end2 = model.advance_undamped(&mut d2, D2::var(u, 1), D2::cst(h));
            assert_eq!(end2, ends.0, "case {case} (D2)");
            let mut d1: ArmState<D1> = seeded(&start);
            let end1 = model.advance_undamped(&mut d1, D1::cst(u), D1::cst(h));
            assert_eq!(end1, ends.0, "case {case} (D1)");
            let tail =
                |x: &Dual<3>, n: usize| x.d[1..=n].iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            let all = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            for (name, full, two, one) in [
                ("θ", &da.theta, &d2.theta, &d1.theta),
                ("ω", &da.omega, &d2.omega, &d1.omega),
            ] {
                assert_eq!(two.v.to_bits(), full.v.to_bits(), "case {case} {name}");
                assert_eq!(all(&two.d), tail(full, 2), "case {case} {name} (D2)");
                assert_eq!(one.v.to_bits(), full.v.to_bits(), "case {case} {name}");
                assert_eq!(all(&one.d), tail(full, 1), "case {case} {name} (D1)");
            }
            kinds[match ends.0 {
                Ok(StepEnd::Moving) => 0,
                Ok(StepEnd::Rest { .. }) => 1,
                _ => 2,
            }] += 1;
        }
        assert!(kinds.iter().all(|&k| k > 1000), "{kinds:?}");
    }

    /// A random state: stuck, moving either way at zero speed, or moving
    /// at up to 3 rad/s.
    fn random_state(rng: &mut ChaCha8Rng) -> ArmState<f64> {
        let s = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let (omega, mode) = match rng.random_range(0..4) {
            0 => (0.0, Mode::Stuck),
            1 => (0.0, Mode::Moving { s, sigma: None }),
            _ => (
                s * rng.random_range(0.0..3.0),
                Mode::Moving { s, sigma: None },
            ),
        };
        ArmState {
            theta: rng.random_range(-1.0..1.0),
            omega,
            mode,
            stops: 0,
        }
    }

    /// One polynomial piece of commands `u` (seeded as dual components
    /// `first..`) and length `h` from `start`: its motion, or with `branch`
    /// its constraint branch.
    fn run_piece<const N: usize>(
        model: &Model,
        start: ArmState<Dual<N>>,
        u: &[f64],
        first: usize,
        h: f64,
        branch: bool,
    ) -> ArmState<Dual<N>> {
        let ud: Vec<Dual<N>> = u
            .iter()
            .enumerate()
            .map(|(j, &c)| Dual::var(c, first + j))
            .collect();
        let zero = Dual::cst(0.0);
        if branch {
            model.branch_poly(&start, &ud, zero, h).unwrap()
        } else {
            let mut st = start;
            model.advance_poly(&mut st, &ud, zero, h, false).unwrap();
            st
        }
    }

    /// A cubic piece (and its constraint branch) in dual numbers without a
    /// component for θ gives the components of the run seeded on θ too, bit
    /// for bit, with `∂θ'/∂θ = 1` and `∂ω'/∂θ = 0`: from random states,
    /// commands with stops, reversals and breakaway, current and voltage
    /// drives.
    #[test]
    fn polynomial_pieces_need_no_component_for_theta() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let mut stops = 0;
        for case in 0..4000 {
            let damping = if case % 3 == 0 { 0.4 } else { 0.0 };
            let mu_t = 0.22 * rng.random_range(0.0..1.5);
            let model = Model::new(0.19, 0.05, mu_t, 0.17, 1.44, damping, 0.1);
            let u: Vec<f64> = (0..4).map(|_| rng.random_range(-3.0..3.0)).collect();
            let h = rng.random_range(0.01..0.3);
            let start = random_state(&mut rng);
            let full = ArmState {
                theta: Dual::<6>::var(start.theta, 0),
                omega: Dual::var(start.omega, 1),
                mode: start.mode,
                stops: 0,
            };
            let short: ArmState<Dual<5>> = seeded(&start);
            for branch in [false, true] {
                let a = run_piece(&model, full, &u, 2, h, branch);
                let b = run_piece(&model, short, &u, 1, h, branch);
                stops += a.stops;
                assert_eq!((a.mode, a.stops), (b.mode, b.stops), "case {case}");
                assert_eq!((a.theta.d[0], a.omega.d[0]), (1.0, 0.0), "case {case}");
                let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                for (x, y) in [(&a.theta, &b.theta), (&a.omega, &b.omega)] {
                    assert_eq!(x.v.to_bits(), y.v.to_bits(), "case {case}");
                    assert_eq!(bits(&x.d[1..]), bits(&y.d), "case {case} {branch}");
                }
            }
        }
        assert!(stops > 1000, "{stops} stops");
    }

    /// A random current-drive arm (friction, inertia and gain around the
    /// paper's) and a random profile of 1–12 pieces over a stroke of 1 s
    /// (or 0.37 s for every third `case`), with stops, reversals, breakaway
    /// ties and exact zeros: the model, the levels and the signal.
    fn random_case(rng: &mut ChaCha8Rng, case: usize) -> (Model, Vec<f64>, Signal) {
        let mu_c = 0.19 * rng.random_range(0.5..1.5);
        let mu_v = -0.05 * rng.random_range(-1.0..2.0);
        let mu_t = 0.22 * rng.random_range(0.0..1.5);
        let inertia = 0.17 * rng.random_range(0.5..1.5);
        let gain = 54.0 * 0.0267 * rng.random_range(0.5..1.5);
        let segments = rng.random_range(1..=12);
        let breakaway = mu_c / ((1.0 - mu_t) * gain);
        let levels: Vec<f64> = (0..segments)
            .map(|_| match rng.random_range(0..6) {
                0 => 0.0,
                1 => breakaway * if rng.random_bool(0.5) { 1.0 } else { -1.0 },
                2 => breakaway * rng.random_range(-1.2..1.2),
                _ => rng.random_range(-2.0..2.0),
            })
            .collect();
        let stroke = if case % 3 == 0 { 0.37 } else { 1.0 };
        let signal = Signal::piecewise_constant(stroke, &levels);
        let model = Model::new(
            mu_c,
            mu_v,
            mu_t,
            inertia,
            gain,
            0.0,
            stroke / segments as f64,
        );
        (model, levels, signal)
    }

    /// The stroke with exact derivatives through dual numbers at every
    /// piece: what [`outcome_with_gradient`] computed before its event-free
    /// pieces took [`Model::whole_piece_undamped`].
    fn outcome_with_gradient_dual(
        model: &Model,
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
        let last = n.saturating_sub(1);
        for k in 0..last {
            let (u, h) = piece(signal, k);
            let sd = dual_advance(model, &st, u, h, false, signal.breaks[k])?;
            take(&mut st, &mut tangent, &sd, Some(k));
        }
        let mut branch = None;
        if n > 0 {
            let (u, h) = piece(signal, last);
            let t = signal.breaks[last];
            let sd = dual_advance(model, &st, u, h, false, t)?;
            if sd.stops != st.stops {
                let bd = dual_advance(model, &st, u, h, true, t)?;
                let (mut b, mut bt) = (st, tangent.clone());
                take(&mut b, &mut bt, &bd, Some(last));
                branch = Some((b, bt));
            }
            take(&mut st, &mut tangent, &sd, Some(last));
        }
        let branch = branch.unwrap_or_else(|| (st, tangent.clone()));
        finish_with_gradient(model, st, tangent, branch, signal.duration(), task)
    }

    /// Event-free pieces stepped by their closed-form Jacobian give the dual
    /// numbers' values and derivatives bit for bit (a zero derivative's sign
    /// aside), on random profiles with stops, reversals, breakaway ties and
    /// exact zeros, over random friction, inertia and gain, and on buffers
    /// reused from call to call.
    #[test]
    fn whole_pieces_match_dual_numbers_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let task = Task::default();
        let mut gradient = OutcomeGradient::default();
        let (mut fast, mut stops) = (0, 0);
        for case in 0..4000 {
            let (model, levels, signal) = random_case(&mut rng, case);
            let (segments, piece) = (levels.len(), signal.breaks[1]);
            let new = outcome_with_gradient_into(&model, &model, &signal, &task, &mut gradient);
            let old = outcome_with_gradient_dual(&model, &signal, &task);
            // +0.0 folds −0 into 0: only a zero's sign may differ.
            let bits = |v: &[f64]| v.iter().map(|x| (x + 0.0).to_bits()).collect::<Vec<_>>();
            match (&new, &old) {
                (Ok(n), Ok((o, g))) => {
                    assert_eq!(n, o, "case {case}: {levels:?}");
                    assert_eq!(
                        bits(&gradient.rest_position),
                        bits(&g.rest_position),
                        "case {case}: {levels:?}"
                    );
                    assert_eq!(
                        bits(&gradient.constraint_position),
                        bits(&g.constraint_position)
                    );
                    assert_eq!(bits(&gradient.constraint_speed), bits(&g.constraint_speed));
                    stops += usize::from(n.end_of_stroke.1 == 0.0);
                }
                _ => assert_eq!(new.err(), old.err(), "case {case}: {levels:?}"),
            }
            let mut st = at_rest(0.0);
            fast += (0..segments)
                .filter(|&k| {
                    let (u, h) = (levels[k], piece);
                    let hit = model.whole_piece_undamped(&mut st, u, h).is_some();
                    if !hit {
                        let _ = model.advance_undamped(&mut st, u, h);
                    }
                    hit
                })
                .count();
        }
        // Both kinds of piece, and ends at rest, are covered.
        assert!(fast > 10_000 && stops > 200, "fast {fast}, stops {stops}");
    }

    /// The undamped fast path (current drive) gives the generic loop's bits
    /// on random profiles with stops, reversals, breakaway ties and exact
    /// zeros, over random friction, inertia and gain.
    #[test]
    fn undamped_fast_path_matches_generic_loop_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let task = Task::default();
        let (mut stops, mut errors) = (0, 0);
        for case in 0..4000 {
            let (model, levels, signal) = random_case(&mut rng, case);
            let fast = outcome(&model, &model, &signal, &task).map(Outcome::from);
            let generic = outcome_generic(&model, &signal, &task);
            match (&fast, &generic) {
                (Ok(f), Ok(g)) => {
                    assert_eq!(bits(f), bits(g), "case {case}: {levels:?}\n{f:?}\n{g:?}");
                    stops += usize::from(f.end_of_stroke.speed[0] == 0.0);
                }
                _ => {
                    assert_eq!(fast, generic, "case {case}: {levels:?}");
                    errors += 1;
                }
            }
        }
        // The cases cover ends at rest and failing run-outs, not only motion.
        assert!(stops > 200 && errors > 20, "stops {stops}, errors {errors}");
    }
}
