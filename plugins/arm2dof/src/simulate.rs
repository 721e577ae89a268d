//! The event-driven integration of a stroke and its run-out, for values and,
//! by chaining per-piece Jacobians from dual numbers, exact derivatives.

use equifinal_core::autodiff::{Dual, Real};
use equifinal_core::{Joints, Outcome, OutcomeGradient, Signal, SimError, State, Task, TorqueLaw};
use equifinal_ode::{
    Direction, Events, OdeError, Rhs, Settings, Stop, integrate, integrate_sampled,
};

use crate::model::{JointMode, Model};

/// Most events in one piece (or in the run-out) before the simulation
/// reports chattering.
pub const MAX_EVENTS: usize = 400;

/// Integration tolerance (`rtol = atol`): final positions agree with a
/// fine fixed-step reference to about 1e-11 rad.
pub const TOLERANCE: f64 = 1e-12;

/// A run-out in which a joint turns faster than this many times the speed
/// where its friction vanishes (negative μv) is reported as a runaway.
pub const RUNAWAY_FACTOR: f64 = 10.0;

pub(crate) fn settings() -> Settings {
    Settings {
        max_step: 0.05,
        max_steps: 50_000,
        ..Settings::default().with_tolerance(TOLERANCE)
    }
}

type D6 = Dual<6>;

/// One phase of constant command: a piece of the stroke or the run-out.
struct Phase<'a, S> {
    model: &'a Model,
    law: &'a [TorqueLaw; 2],
    u: [S; 2],
    /// Slipping joints continue through zero speed (the constraint branch).
    through_stops: bool,
    /// Squared speed above which the run-out is a runaway (infinite in the stroke).
    runaway: [f64; 2],
}

/// A phase's equations of motion in one mode.
struct PhaseRhs<'a, 'b, S> {
    phase: &'b Phase<'a, S>,
    mode: [JointMode; 2],
}

impl<S: Real> Rhs<S, 4> for PhaseRhs<'_, '_, S> {
    #[inline]
    fn rhs(&self, _t: S, y: &[S; 4]) -> [S; 4] {
        let p = self.phase;
        p.model.rhs(p.law, y, &p.u, self.mode)
    }

    /// The same expressions in values (the integrator's event location).
    #[inline]
    fn rhs_values(&self, _t: f64, y: &[f64; 4]) -> [f64; 4] {
        let p = self.phase;
        p.model.rhs(p.law, y, &p.u.map(Real::re), self.mode)
    }
}

struct PhaseEvents<'a, 'b, S> {
    phase: &'b Phase<'a, S>,
    mode: [JointMode; 2],
}

impl<S: Real> Events<S, 4, 8> for PhaseEvents<'_, '_, S> {
    fn directions(&self) -> [Direction; 8] {
        use Direction::*;
        [
            Falling, Falling, Falling, Falling, Either, Either, Falling, Falling,
        ]
    }

    fn g(&self, _t: S, y: &[S; 4]) -> [S; 8] {
        self.g_at(y, &self.phase.u)
    }

    fn g_values(&self, _t: f64, y: &[f64; 4]) -> [f64; 8] {
        self.g_at(y, &self.phase.u.map(Real::re))
    }

    /// The exact rates: the event functions in dual numbers along the flow
    /// `(y + ε f)`, one evaluation (a difference would take four).
    fn g_dot(&self, _t: f64, y: &[f64; 4], f: &[f64; 4], _step: f64) -> [f64; 8] {
        let yd: [Dual<1>; 4] = std::array::from_fn(|i| Dual { v: y[i], d: [f[i]] });
        let u = self.phase.u.map(|u| Dual::cst(u.re()));
        self.g_at(&yd, &u).map(|g| g.d[0])
    }

    /// A joint slipping from rest moves its way (the mode says so, even at
    /// a tie where its acceleration starts at zero): its speed event is on
    /// the positive side from the start.
    fn sides_at_zero(&self) -> [Option<f64>; 8] {
        let moving = |m: JointMode| {
            (matches!(m, JointMode::Slip(_)) && !self.phase.through_stops).then_some(1.0)
        };
        let mut sides = [None; 8];
        sides[..2].copy_from_slice(&self.mode.map(moving));
        sides
    }
}

impl<S> PhaseEvents<'_, '_, S> {
    /// The event functions at `y` under commands `u`: in the phase's
    /// scalars, or in values by the same expressions.
    #[inline]
    fn g_at<T: Real>(&self, y: &[T; 4], u: &[T; 2]) -> [T; 8] {
        let p = self.phase;
        let one = T::cst(1.0);
        let f = p.model.forces(p.law, y, u, self.mode);
        let mut g = [one; 8];
        for i in 0..2 {
            match self.mode[i] {
                JointMode::Slip(s) => {
                    if !p.through_stops {
                        g[i] = y[2 + i] * f64::from(s);
                    }
                    if p.law[i].damping != 0.0 {
                        g[4 + i] = f.torque[i];
                    }
                    if p.runaway[i].is_finite() {
                        g[6 + i] = -(y[2 + i] * y[2 + i]) + p.runaway[i];
                    }
                }
                JointMode::Stuck => g[2 + i] = f.limit[i] - f.hold[i].abs(),
            }
        }
        g
    }
}

/// How a phase ended.
#[derive(Debug, Clone, Copy, PartialEq)]
enum PhaseEnd {
    /// The phase's duration was reached.
    Done,
    /// Both joints stuck (run-out only), after this long.
    Rest(f64),
}

fn ode_error(e: OdeError, t0: f64, runout: Option<f64>) -> SimError {
    match (e, runout) {
        (OdeError::TooManySteps { .. }, Some(max_duration)) => SimError::NoRest { max_duration },
        (OdeError::NonFinite { time, .. }, _) => SimError::Runaway {
            time: t0 + time,
            speed: f64::INFINITY,
        },
        (e, _) => SimError::Unsupported(format!("integration failed at t = {t0:.6} s: {e}")),
    }
}

/// Samples written while integrating: absolute `times`, states in `out`.
struct Sampler<'t> {
    times: &'t [f64],
    out: Vec<State>,
}

impl Sampler<'_> {
    fn pending(&self) -> &[f64] {
        &self.times[self.out.len()..]
    }
    fn push(&mut self, y: &[f64; 4]) {
        self.out.push(State {
            position: Joints::from_slice(&y[..2]),
            speed: Joints::from_slice(&y[2..]),
        });
    }
}

/// Integrates `phase` from `y` in `mode` for `duration` (infinite: until
/// rest), locating and resolving events; `t0` is the absolute start time
/// (for messages and samples). Returns how it ended and how many slipping
/// joints stopped on the way.
fn advance<S: Real>(
    phase: &Phase<'_, S>,
    y: &mut [S; 4],
    mode: &mut [JointMode; 2],
    duration: S,
    t0: f64,
    runout: Option<f64>,
    mut sampler: Option<&mut Sampler<'_>>,
) -> Result<(PhaseEnd, usize), SimError> {
    let settings = settings();
    let uv = phase.u.map(Real::re);
    let values = |y: &[S; 4]| y.map(Real::re);
    *mode = phase.model.mode(phase.law, &values(y), &uv, None);
    let mut remaining = duration;
    let mut elapsed = 0.0;
    let mut stops = 0;
    for _ in 0..=MAX_EVENTS {
        if runout.is_some() && *mode == [JointMode::Stuck; 2] {
            if let Some(s) = sampler.as_deref_mut() {
                while s.out.len() < s.times.len() {
                    s.push(&values(y));
                }
            }
            return Ok((PhaseEnd::Rest(elapsed), stops));
        }
        let m = *mode;
        let rhs = PhaseRhs { phase, mode: m };
        let events = PhaseEvents { phase, mode: m };
        let stop = match sampler.as_deref_mut() {
            None => integrate(&rhs, &events, y, remaining, &settings),
            Some(s) => {
                let at = t0 + elapsed;
                let rel: Vec<f64> = s.pending().iter().map(|t| t - at).collect();
                let mut buf = vec![[0.0; 4]; rel.len()];
                let r = integrate_sampled(&rhs, &events, y, remaining, &settings, &rel, &mut buf);
                if let Ok((_, n)) = r {
                    for b in &buf[..n] {
                        s.push(b);
                    }
                }
                r.map(|(stop, _)| stop)
            }
        }
        .map_err(|e| ode_error(e, t0 + elapsed, runout))?;
        let (index, time) = match stop {
            Stop::End => return Ok((PhaseEnd::Done, stops)),
            Stop::Event { index, time } => (index, time),
        };
        remaining = remaining - time;
        elapsed += time.re();
        let mut breaking = None;
        match index {
            0 | 1 => {
                y[2 + index] = S::cst(0.0);
                stops += 1;
            }
            2 | 3 => breaking = Some(index - 2),
            4 | 5 => continue,
            _ => {
                return Err(SimError::Runaway {
                    time: t0 + elapsed,
                    speed: y[index - 4].re(),
                });
            }
        }
        *mode = phase.model.mode(phase.law, &values(y), &uv, breaking);
    }
    Err(SimError::TooManyEvents {
        limit: MAX_EVENTS,
        time: t0 + elapsed,
    })
}

/// The squared runaway speed of each joint during the run-out.
fn runaway(model: &Model) -> [f64; 2] {
    model.friction.map(|f| {
        if f.viscous < 0.0 {
            (RUNAWAY_FACTOR * f.coulomb.max(1e-3) / -f.viscous).powi(2)
        } else {
            f64::INFINITY
        }
    })
}

/// Checks that the signal is one this simulation covers.
pub(crate) fn check_signal(signal: &Signal) -> Result<(), SimError> {
    if signal.channels != 2 {
        return Err(SimError::Unsupported(format!(
            "the two-link arm needs one channel per joint (2); this signal has {}",
            signal.channels
        )));
    }
    if !signal.is_consistent() || !signal.duration().is_finite() {
        return Err(SimError::Unsupported(format!(
            "breaks must be finite and increase from 0, with `order` = {} coefficients per piece and channel",
            signal.order
        )));
    }
    if signal.order != 1 {
        return Err(SimError::Unsupported(format!(
            "the two-link arm simulates piecewise-constant commands (order 1) only; this signal has degree {}",
            signal.degree()
        )));
    }
    if signal.coefficients.iter().any(|c| !c.is_finite()) {
        return Err(SimError::Unsupported("non-finite command".into()));
    }
    Ok(())
}

fn piece(signal: &Signal, k: usize) -> ([f64; 2], f64) {
    let n = signal.pieces();
    (
        [signal.coefficients[k], signal.coefficients[n + k]],
        signal.breaks[k + 1] - signal.breaks[k],
    )
}

fn start(task: &Task) -> Result<[f64; 4], SimError> {
    if task.start.len() != 2 {
        return Err(SimError::Unsupported(format!(
            "the two-link arm needs a start position per joint (2); the task has {}",
            task.start.len()
        )));
    }
    Ok([task.start[0], task.start[1], 0.0, 0.0])
}

fn state(y: &[f64; 4]) -> State {
    State {
        position: Joints::from_slice(&y[..2]),
        speed: Joints::from_slice(&y[2..]),
    }
}

/// The run-out from `y` (in `mode`) at `t_f` under the holding command;
/// returns the rest time.
fn run_out<S: Real>(
    model: &Model,
    signal: &Signal,
    y: &mut [S; 4],
    mode: &mut [JointMode; 2],
    t_f: f64,
    task: &Task,
    sample: Option<(&mut Sampler<'_>, f64)>,
) -> Result<f64, SimError> {
    let until = sample.as_ref().map(|s| s.1);
    let sampler = sample.map(|s| s.0);
    let max = task.runout.max_duration;
    let phase = Phase {
        model,
        law: &model.runout,
        u: [S::cst(signal.hold[0]), S::cst(signal.hold[1])],
        through_stops: false,
        runaway: runaway(model),
    };
    let duration = until.map_or(max, |t| (t - t_f).max(0.0));
    match advance(&phase, y, mode, S::cst(duration), t_f, Some(max), sampler)? {
        (PhaseEnd::Rest(after), _) => Ok(t_f + after),
        (PhaseEnd::Done, _) if until.is_some() => Ok(f64::NAN),
        (PhaseEnd::Done, _) => Err(SimError::NoRest { max_duration: max }),
    }
}

/// Simulates the stroke and the run-out, values only.
pub(crate) fn outcome(model: &Model, signal: &Signal, task: &Task) -> Result<Outcome, SimError> {
    let mut y = start(task)?;
    let mut mode = [JointMode::Stuck; 2];
    let n = signal.pieces();
    let mut branch = y;
    for k in 0..n {
        let (u, h) = piece(signal, k);
        let phase = Phase {
            model,
            law: &model.stroke,
            u,
            through_stops: false,
            runaway: [f64::INFINITY; 2],
        };
        let before = y;
        let (_, stops) = advance(&phase, &mut y, &mut mode, h, signal.breaks[k], None, None)?;
        if k + 1 == n {
            branch = y;
            if stops > 0 {
                branch = before;
                let phase = Phase {
                    through_stops: true,
                    ..phase
                };
                let mut m = mode;
                advance(&phase, &mut branch, &mut m, h, signal.breaks[k], None, None)?;
            }
        }
    }
    let t_f = signal.duration();
    let end_of_stroke = state(&y);
    let rest_time = run_out(model, signal, &mut y, &mut mode, t_f, task, None)?;
    Ok(Outcome {
        end_of_stroke,
        constraint_state: state(&branch),
        rest_position: Joints::from_slice(&y[..2]),
        rest_time,
    })
}

/// Derivatives of the state by the signal coefficients: 4 rows × `m`.
#[derive(Clone)]
struct Tangent(Vec<[f64; 4]>);

impl Tangent {
    /// Applies a phase's Jacobian (duals seeded on the state, then the two
    /// commands of piece `k` of `pieces`) to the running tangent.
    fn chain(&mut self, y: &[D6; 4], k: Option<(usize, usize)>) {
        for col in &mut self.0 {
            let old = *col;
            for (r, yr) in y.iter().enumerate() {
                col[r] = (0..4).map(|c| yr.d[c] * old[c]).sum();
            }
        }
        if let Some((k, pieces)) = k {
            for j in 0..2 {
                let col = &mut self.0[j * pieces + k];
                for (r, yr) in y.iter().enumerate() {
                    col[r] += yr.d[4 + j];
                }
            }
        }
    }

    fn row(&self, r: usize) -> impl Iterator<Item = f64> + '_ {
        self.0.iter().map(move |c| c[r])
    }
}

fn seeded(y: &[f64; 4]) -> [D6; 4] {
    std::array::from_fn(|i| D6::var(y[i], i))
}

fn values(y: &[D6; 4]) -> [f64; 4] {
    y.map(|x| x.v)
}

/// Simulates the stroke and the run-out with exact derivatives by the
/// signal's coefficients.
pub(crate) fn outcome_with_gradient(
    model: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(Outcome, OutcomeGradient), SimError> {
    let mut y = start(task)?;
    let mut mode = [JointMode::Stuck; 2];
    let n = signal.pieces();
    let mut tangent = Tangent(vec![[0.0; 4]; 2 * n]);
    let mut branch = None;
    for k in 0..n {
        let (u, h) = piece(signal, k);
        let phase = Phase {
            model,
            law: &model.stroke,
            u: [D6::var(u[0], 4), D6::var(u[1], 5)],
            through_stops: false,
            runaway: [f64::INFINITY; 2],
        };
        let t = signal.breaks[k];
        let mut yd = seeded(&y);
        let (_, stops) = advance(&phase, &mut yd, &mut mode, D6::cst(h), t, None, None)?;
        if k + 1 == n && stops > 0 {
            let phase = Phase {
                through_stops: true,
                ..phase
            };
            let mut bd = seeded(&y);
            let mut m = mode;
            advance(&phase, &mut bd, &mut m, D6::cst(h), t, None, None)?;
            let mut bt = tangent.clone();
            bt.chain(&bd, Some((k, n)));
            branch = Some((values(&bd), bt));
        }
        tangent.chain(&yd, Some((k, n)));
        y = values(&yd);
    }
    let (by, bt) = branch.unwrap_or_else(|| (y, tangent.clone()));
    let t_f = signal.duration();
    let end_of_stroke = state(&y);
    let mut yd = seeded(&y);
    let rest_time = run_out(model, signal, &mut yd, &mut mode, t_f, task, None)?;
    tangent.chain(&yd, None);
    let rows = |t: &Tangent, r: std::ops::Range<usize>| -> Vec<f64> {
        r.flat_map(|i| t.row(i).collect::<Vec<_>>()).collect()
    };
    Ok((
        Outcome {
            end_of_stroke,
            constraint_state: state(&by),
            rest_position: Joints::from_slice(&values(&yd)[..2]),
            rest_time,
        },
        OutcomeGradient {
            rest_position: rows(&tangent, 0..2),
            constraint_position: rows(&bt, 0..2),
            constraint_speed: rows(&bt, 2..4),
        },
    ))
}

/// The state at each of `times` (s, increasing). The run-out is integrated
/// only as far as the last time, so the plant need not come to rest.
pub(crate) fn sample(
    model: &Model,
    signal: &Signal,
    task: &Task,
    times: &[f64],
) -> Result<Vec<State>, SimError> {
    let mut y = start(task)?;
    let mut mode = [JointMode::Stuck; 2];
    let mut s = Sampler {
        times,
        out: Vec::with_capacity(times.len()),
    };
    while s.out.len() < times.len() && times[s.out.len()] <= 0.0 {
        s.push(&y);
    }
    for k in 0..signal.pieces() {
        if s.out.len() == times.len() {
            return Ok(s.out);
        }
        let (u, h) = piece(signal, k);
        let phase = Phase {
            model,
            law: &model.stroke,
            u,
            through_stops: false,
            runaway: [f64::INFINITY; 2],
        };
        advance(
            &phase,
            &mut y,
            &mut mode,
            h,
            signal.breaks[k],
            None,
            Some(&mut s),
        )?;
    }
    if s.out.len() < times.len() {
        let t_f = signal.duration();
        let last = *times.last().expect("times");
        run_out(
            model,
            signal,
            &mut y,
            &mut mode,
            t_f,
            task,
            Some((&mut s, last)),
        )?;
        while s.out.len() < times.len() {
            s.push(&y);
        }
    }
    Ok(s.out)
}

/// Simulates the stroke and run-out (the outcome of [`outcome`]) and the
/// exact derivative of the rest positions by the start positions, 2 × 2 row
/// after row: dual numbers seeded on the state at each phase's start, their
/// Jacobians chained from `∂y/∂start = [I; 0]`, event times included.
pub(crate) fn outcome_by_start(
    model: &Model,
    signal: &Signal,
    task: &Task,
) -> Result<(Outcome, Vec<f64>), SimError> {
    let outcome = outcome(model, signal, task)?;
    let mut y = start(task)?;
    let mut mode = [JointMode::Stuck; 2];
    let n = signal.pieces();
    let mut tangent = Tangent(vec![[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]]);
    for k in 0..n {
        let (u, h) = piece(signal, k);
        let phase = Phase {
            model,
            law: &model.stroke,
            u: u.map(D6::cst),
            through_stops: false,
            runaway: [f64::INFINITY; 2],
        };
        let mut yd = seeded(&y);
        advance(
            &phase,
            &mut yd,
            &mut mode,
            D6::cst(h),
            signal.breaks[k],
            None,
            None,
        )?;
        tangent.chain(&yd, None);
        y = values(&yd);
    }
    let mut yd = seeded(&y);
    run_out(
        model,
        signal,
        &mut yd,
        &mut mode,
        signal.duration(),
        task,
        None,
    )?;
    tangent.chain(&yd, None);
    // Row j, column k: ∂rest_j/∂start_k.
    let d = (0..2)
        .flat_map(|j| tangent.0.iter().map(move |col| col[j]))
        .collect();
    Ok((outcome, d))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Arm2Dof;
    use equifinal_core::{Current, Voltage};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The value-only right-hand side and event functions, which the
    /// integrator uses to locate events, give the dual numbers' values bit
    /// for bit: a run with derivatives takes the same steps as one without.
    #[test]
    fn values_only_phases_match_the_dual_phases_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let values = Arm2Dof::default().values();
        let modes = [JointMode::Stuck, JointMode::Slip(1), JointMode::Slip(-1)];
        let mut checked = 0;
        for actuator in [
            &Current::default() as &dyn equifinal_core::Actuator,
            &Voltage::default(),
        ] {
            let model = Arm2Dof::model(&values, actuator).unwrap();
            for _ in 0..2000 {
                let y: [f64; 4] = std::array::from_fn(|i| {
                    let scale = if i < 2 { 3.0 } else { 5.0 };
                    rng.random_range(-scale..scale)
                });
                let u: [f64; 2] = std::array::from_fn(|_| rng.random_range(-2.0..2.0));
                let runout = rng.random_bool(0.5);
                let phase = Phase {
                    model: &model,
                    law: if runout { &model.runout } else { &model.stroke },
                    u: [D6::var(u[0], 4), D6::var(u[1], 5)],
                    through_stops: rng.random_bool(0.3),
                    runaway: if runout {
                        [rng.random_range(1.0..50.0); 2]
                    } else {
                        [f64::INFINITY; 2]
                    },
                };
                let mode = [modes[rng.random_range(0..3)], modes[rng.random_range(0..3)]];
                let yd = seeded(&y);
                let rhs = PhaseRhs {
                    phase: &phase,
                    mode,
                };
                let events = PhaseEvents {
                    phase: &phase,
                    mode,
                };
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                let t = D6::cst(0.25);
                assert_eq!(
                    bits(&rhs.rhs(t, &yd).map(|x| x.v)),
                    bits(&rhs.rhs_values(0.25, &y)),
                    "rhs at {y:?}, {u:?}, {mode:?}"
                );
                assert_eq!(
                    bits(&events.g(t, &yd).map(|x| x.v)),
                    bits(&events.g_values(0.25, &y)),
                    "events at {y:?}, {u:?}, {mode:?}"
                );
                checked += 1;
            }
        }
        assert_eq!(checked, 4000);
    }
}
