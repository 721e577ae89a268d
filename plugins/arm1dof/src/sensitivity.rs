//! Exact derivatives of the rest position with respect to the arm's
//! parameters, `∂θ_rest/∂p`, through every event of a piecewise-constant
//! stroke and its run-out.
//!
//! A separate path from the values and the command gradients of
//! [`simulate`](crate::simulate): the model's coefficients, not only the
//! state, are dual numbers here ([`SModel`], seeded on the six parameters
//! in the order of [`Arm1Dof::parameters`](crate::Arm1Dof)), so the fast
//! paths keep their arithmetic (Table II stays bit for bit). The event loop
//! is [`Model::advance`](crate::dynamics::Model)'s, operation for operation:
//! the value parts are the same `f64` operations in the same order, so every
//! branch (stop, stick or reverse, breakaway, torque crossing) is taken as in
//! [`simulate`](crate::simulate) and the rest position's value is its bits
//! (a test holds it so); the derivative parts carry the derivative of each
//! event time, `t* = δ ψ(b δ)` with `δ = −ω₀/α`, into the arcs after it.
//!
//! At a tie (a stop exactly at a break, a torque exactly at breakaway) the
//! rest position is not differentiable and the result is the derivative of
//! the branch the simulation took.

use equifinal_core::autodiff::{Dual, Real, phi1, phi2, psi};
use equifinal_core::{Actuator, MotorConstants, Signal, SimError, Task, TorqueLaw};

use crate::dynamics::{ArmState, MAX_EVENTS, Mode, StepEnd, sign};
use crate::index;

/// Dual numbers seeded on the six parameters.
pub(crate) type P = Dual<6>;

/// The arm's friction, inertia and torque law with every coefficient a dual
/// number: [`Model`](crate::dynamics::Model) with derivatives by the
/// parameters.
#[derive(Debug, Clone)]
pub(crate) struct SModel {
    mu_c: P,
    mu_v: P,
    mu_t: P,
    gain: P,
    damping: P,
    mu_c_j: P,
    piece: f64,
    regimes: [SRegime; 2],
}

#[derive(Debug, Clone)]
struct SRegime {
    ga: P,
    b: P,
    phi_piece: (P, P),
}

impl SModel {
    /// [`Model::new`](crate::dynamics::Model::new) in dual numbers.
    fn new(mu_c: P, mu_v: P, mu_t: P, inertia: P, gain: P, damping: P, piece: f64) -> Self {
        let regime = |ss: f64| {
            let k = -(mu_t * ss) + 1.0;
            let b = -(damping * k + mu_v) / inertia;
            SRegime {
                ga: gain * k / inertia,
                b,
                phi_piece: (phi1(b * piece), phi2(b * piece)),
            }
        };
        SModel {
            mu_c,
            mu_v,
            mu_t,
            gain,
            damping,
            mu_c_j: mu_c / inertia,
            piece,
            regimes: [regime(1.0), regime(-1.0)],
        }
    }

    fn sticks(&self, t0: f64) -> bool {
        t0.abs() <= self.mu_c.v + self.mu_t.v * t0.abs()
    }

    fn regime(&self, u: f64, s: f64, sigma: f64) -> (&SRegime, P) {
        let r = &self.regimes[usize::from(s * sigma < 0.0)];
        (r, r.ga * u - self.mu_c_j * s)
    }

    fn torque_sign(&self, u: f64, omega: P, s: f64, pinned: Option<f64>) -> f64 {
        let (tu, tw) = (self.gain.v * u, self.damping.v * omega.v);
        let t = tu - tw;
        if let Some(sigma) = pinned {
            if t.abs() <= 1e-12 * (tu.abs() + tw.abs()) {
                return sigma;
            }
        }
        if t != 0.0 || self.damping.v == 0.0 {
            return sign(t);
        }
        sign(self.mu_v.v * omega.v + s * self.mu_c.v)
    }

    fn arc(&self, state: &mut ArmState<P>, accel0: P, regime: &SRegime, t: P) {
        let w0 = state.omega;
        let b = regime.b;
        // The values path reuses φ(b·h) for a step within 1e-14 of the
        // typical piece `h`, whatever the step's origin (the rest of a piece
        // after an event too small to change it, say): the same values here,
        // with the derivatives of the step itself.
        let (p1, p2) = if (t.v - self.piece).abs() <= 1e-14 * self.piece {
            match t.constant() {
                Some(_) => regime.phi_piece,
                None => {
                    let (mut p1, mut p2) = (phi1(t * b), phi2(t * b));
                    (p1.v, p2.v) = (regime.phi_piece.0.v, regime.phi_piece.1.v);
                    (p1, p2)
                }
            }
        } else {
            (phi1(t * b), phi2(t * b))
        };
        state.theta = state.theta + w0 * t + accel0 * t * t * p2;
        state.omega = w0 + accel0 * t * p1;
    }

    /// [`Model::advance`](crate::dynamics::Model::advance) (not through
    /// stops) under constant command `u` for `duration` seconds.
    fn advance(&self, state: &mut ArmState<P>, u: f64, duration: f64) -> Result<StepEnd, usize> {
        let mut remaining = P::cst(duration);
        let mut elapsed = 0.0;
        for _ in 0..MAX_EVENTS {
            let (s, pinned) = match state.mode {
                Mode::Stuck => {
                    state.omega = P::cst(0.0);
                    let t0 = self.gain.v * u;
                    let s0 = sign(t0);
                    if self.sticks(t0) || s0 * self.regime(u, s0, s0).1.v <= 0.0 {
                        return Ok(StepEnd::Rest { after: elapsed });
                    }
                    (s0, None)
                }
                Mode::Moving { s, sigma } => (s, sigma),
            };
            if remaining.v <= 0.0 {
                return Ok(StepEnd::Moving);
            }
            let sigma = self.torque_sign(u, state.omega, s, pinned);
            let (regime, a) = self.regime(u, s, sigma);
            let b = regime.b;
            let accel0 = a + state.omega * b;
            if s * state.omega.v <= 0.0 && s * accel0.v <= 0.0 {
                state.omega = P::cst(0.0);
                state.stops += 1;
                state.mode = Mode::Stuck;
                continue;
            }
            let finite = remaining.v.is_finite();
            let mut trial = *state;
            if finite {
                self.arc(&mut trial, accel0, regime, remaining);
            }
            let w0 = state.omega.v;
            let passes = |w: f64| !finite || (w0 != w && (trial.omega.v - w) * (w0 - w) <= 0.0);
            let torque_zero_speed = (self.damping.v > 0.0).then(|| (self.gain / self.damping) * u);
            let mut event: Option<(P, bool)> = None;
            if passes(0.0) {
                event = time_to_reach(state.omega, accel0, b, P::cst(0.0)).map(|t| (t, true));
            }
            if let Some(w) = torque_zero_speed.filter(|w| passes(w.v)) {
                if let Some(t) = time_to_reach(state.omega, accel0, b, w) {
                    if event.is_none_or(|(te, _)| t.v < te.v) {
                        event = Some((t, false));
                    }
                }
            }
            let (t, stop) = match event {
                Some((t, stop)) if t.v < remaining.v => (t, stop),
                _ => {
                    state.mode = Mode::Moving { s, sigma: pinned };
                    if !finite {
                        return Ok(StepEnd::NeverStops {
                            accelerating: s * accel0.v >= 0.0,
                            after: elapsed,
                        });
                    }
                    state.theta = trial.theta;
                    state.omega = trial.omega;
                    return Ok(StepEnd::Moving);
                }
            };
            self.arc(state, accel0, regime, t);
            remaining = remaining - t;
            elapsed += t.v;
            if stop {
                state.stops += 1;
                state.omega = P::cst(0.0);
                let t0 = self.gain.v * u;
                state.mode = if self.sticks(t0) {
                    Mode::Stuck
                } else {
                    Mode::Moving {
                        s: sign(t0),
                        sigma: None,
                    }
                };
            } else {
                state.omega = (self.gain / self.damping) * u;
                state.mode = Mode::Moving {
                    s,
                    sigma: Some(-sigma),
                };
            }
        }
        Err(MAX_EVENTS)
    }
}

/// `time_to_reach` of [`dynamics`](crate::dynamics), every input a dual.
fn time_to_reach(omega0: P, accel0: P, b: P, w: P) -> Option<P> {
    let gap = (w - omega0).v;
    let acc = accel0.v;
    if gap == 0.0 || acc == 0.0 || gap.signum() != acc.signum() {
        return None;
    }
    let delta = (w - omega0) / accel0;
    let x = delta * b;
    if x.v <= -1.0 {
        return None;
    }
    Some(delta * psi(x))
}

/// The torque law's gain and damping as dual numbers in `k = n·kt`, for a
/// law of the form `gain = α k`, `damping = β k²` (both of this crate's
/// drives); checked by evaluating the law at `2 kt`, which scales such a
/// law exactly (by 2 and 4).
fn dual_law(
    law: impl Fn(&MotorConstants) -> TorqueLaw,
    kt: f64,
    n: f64,
) -> Result<(P, P), SimError> {
    let here = law(&MotorConstants {
        torque_constant: kt,
        gear_ratio: n,
    });
    let twice = law(&MotorConstants {
        torque_constant: 2.0 * kt,
        gear_ratio: n,
    });
    if twice.gain != 2.0 * here.gain || twice.damping != 4.0 * here.damping {
        return Err(SimError::Unsupported(format!(
            "parameter sensitivities need a torque law with gain ∝ n·kt and damping ∝ (n·kt)², \
             as the current and voltage drives have; this actuator gives gain {} and damping {} \
             at torque_constant = {kt}, and {} and {} at twice it",
            here.gain, here.damping, twice.gain, twice.damping
        )));
    }
    let k = n * kt;
    let mut dk = [0.0; 6];
    dk[index::KT] = n;
    dk[index::N] = kt;
    let scaled = |value: f64, power: f64| Dual {
        v: value,
        d: dk.map(|x| power * value / k * x),
    };
    Ok((scaled(here.gain, 1.0), scaled(here.damping, 2.0)))
}

/// What [`rest`] found: the rest position with its derivatives by the six
/// parameters, and the sequence of events (stop count and mode at the end of
/// every piece and of the run-out), which tests use to tell a smooth
/// neighbourhood from an event tie.
#[derive(Debug, Clone)]
pub(crate) struct Rest {
    /// θ_rest and ∂θ_rest/∂p for the six parameters.
    pub theta: P,
    /// Stops so far and the mode after each piece and after the run-out
    /// (read by the tests only).
    #[cfg_attr(not(test), allow(dead_code))]
    pub events: Vec<(u32, Mode)>,
}

/// The rest position of a piecewise-constant stroke and its run-out, with
/// its derivatives by the arm's six parameters `values`.
pub(crate) fn rest(
    values: &[f64],
    actuator: &dyn Actuator,
    signal: &Signal,
    task: &Task,
) -> Result<Rest, SimError> {
    use index::*;
    let p: Vec<P> = (0..6).map(|i| P::var(values[i], i)).collect();
    let (gain, damping) = dual_law(|m| actuator.torque_law(m), values[KT], values[N])?;
    let (rgain, rdamping) = dual_law(|m| actuator.runout_torque_law(m), values[KT], values[N])?;
    let piece = signal.breaks.get(1).copied().unwrap_or(0.0);
    let model = |gain, damping| SModel::new(p[MU_C], p[MU_V], p[MU_T], p[J], gain, damping, piece);
    let stroke = model(gain, damping);
    let runout = model(rgain, rdamping);
    let mut st = ArmState {
        theta: P::cst(task.start[0]),
        omega: P::cst(0.0),
        mode: Mode::Stuck,
        stops: 0,
    };
    let mut events = Vec::with_capacity(signal.pieces() + 1);
    for k in 0..signal.pieces() {
        let (u, h) = (
            signal.coefficients[k],
            signal.breaks[k + 1] - signal.breaks[k],
        );
        stroke
            .advance(&mut st, u, h)
            .map_err(|limit| SimError::TooManyEvents {
                limit,
                time: signal.breaks[k],
            })?;
        events.push((st.stops, st.mode));
    }
    let t_f = signal.duration();
    let end = runout
        .advance(&mut st, 0.0, f64::INFINITY)
        .map_err(|limit| SimError::TooManyEvents { limit, time: t_f })?;
    events.push((st.stops, st.mode));
    match end {
        StepEnd::Rest { after } if after <= task.runout.max_duration => Ok(Rest {
            theta: st.theta,
            events,
        }),
        StepEnd::NeverStops {
            accelerating: true,
            after,
        } => Err(SimError::Runaway {
            time: t_f + after,
            speed: st.omega.v,
        }),
        _ => Err(SimError::NoRest {
            max_duration: task.runout.max_duration,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Arm1Dof;
    use equifinal_core::{Current, Plant, Voltage};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random arm (every parameter within ±50 % of Table I, μv of either
    /// sign) and a random piecewise-constant profile of 1–12 levels over a
    /// 1 s stroke (0.37 s for every third case), with breakaway ties and
    /// exact zeros among the levels, under a current drive (and for every
    /// fourth case a voltage drive, braking or coasting).
    fn random_case(rng: &mut ChaCha8Rng, case: usize) -> ([f64; 6], Box<dyn Actuator>, Signal) {
        let values = [
            0.19 * rng.random_range(0.5..1.5),
            -0.05 * rng.random_range(-1.0..2.0),
            0.22 * rng.random_range(0.0..1.5),
            0.17 * rng.random_range(0.5..1.5),
            0.0267 * rng.random_range(0.5..1.5),
            54.0 * rng.random_range(0.8..1.2),
        ];
        let voltage = case % 4 == 3;
        let (actuator, scale): (Box<dyn Actuator>, f64) = if voltage {
            let v = Voltage {
                runout: if rng.random_bool(0.5) {
                    equifinal_core::AfterStroke::Brake
                } else {
                    equifinal_core::AfterStroke::Coast
                },
                ..Voltage::default()
            };
            (Box::new(v), 12.0)
        } else {
            (Box::new(Current::default()), 2.0)
        };
        let gain = values[4] * values[5] / if voltage { 0.611 } else { 1.0 };
        let breakaway = values[0] / ((1.0 - values[2]) * gain);
        let segments = rng.random_range(1..=12);
        let levels: Vec<f64> = (0..segments)
            .map(|_| match rng.random_range(0..6) {
                0 => 0.0,
                1 => breakaway * if rng.random_bool(0.5) { 1.0 } else { -1.0 },
                2 => breakaway * rng.random_range(-1.2..1.2),
                _ => scale * rng.random_range(-1.0..1.0),
            })
            .collect();
        let stroke = if case % 3 == 0 { 0.37 } else { 1.0 };
        (
            values,
            actuator,
            Signal::piecewise_constant(stroke, &levels),
        )
    }

    /// The value part of the sensitivity path is the simulation's rest
    /// position bit for bit: the same operations, so the same branches.
    #[test]
    fn the_rest_position_is_the_simulations_bit_for_bit() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (task, arm) = (Task::default(), Arm1Dof::default());
        let mut compared = 0;
        for case in 0..4000 {
            let (values, actuator, signal) = random_case(&mut rng, case);
            let simulated = arm.simulate(&values, actuator.as_ref(), &signal, &task);
            let exact = rest(&values, actuator.as_ref(), &signal, &task);
            match (&simulated, &exact) {
                (Ok(o), Ok(r)) => {
                    assert_eq!(
                        o.rest_position[0].to_bits(),
                        r.theta.v.to_bits(),
                        "case {case}: {values:?} {signal:?}"
                    );
                    compared += 1;
                }
                _ => assert_eq!(simulated.err(), exact.err(), "case {case}"),
            }
        }
        assert!(compared > 3000, "{compared}");
    }

    /// `∂θ_rest/∂p` against central differences of `simulate`, every
    /// parameter, on random arms and profiles (stops, reversals, sticking,
    /// breakaway, torque crossings under the voltage drive).
    ///
    /// The step is `h = 10⁻⁶ |p|`. A probe whose event sequence (stops and
    /// mode after every piece and after the run-out) differs at `p − h`,
    /// `p` and `p + h` straddles a tie (a stop moving across a break, a
    /// breakaway torque crossing the threshold), where the rest position is
    /// not differentiable: it is skipped, and counted, and where one side
    /// has the probe's events the derivative must match that side's
    /// one-sided difference (to 10⁻³: truncation O(h)). Elsewhere the rest
    /// position is smooth over the probe and the difference quotient's error
    /// is its rounding, about `ε·|θ|/h ≈ 2·10⁻¹⁰` in `p ∂θ/∂p`, amplified by
    /// the conditioning of event times near a grazing stop, plus a
    /// truncation `O(h²)`: the tolerance is `10⁻⁶ (1 + |p ∂θ/∂p|)` on the
    /// relative sensitivity `p ∂θ/∂p` (rad).
    #[test]
    fn sensitivities_match_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let (task, arm) = (Task::default(), Arm1Dof::default());
        let (mut checked, mut skipped, mut moved, mut ties) = (0, 0, 0, 0);
        let mut worst: f64 = 0.0;
        for case in 0..3000 {
            let (values, actuator, signal) = random_case(&mut rng, case);
            let actuator = actuator.as_ref();
            let Ok(r) = rest(&values, actuator, &signal, &task) else {
                continue;
            };
            let exact = arm
                .rest_sensitivity(&values, actuator, &signal, &task, &[0, 1, 2, 3, 4, 5])
                .unwrap()
                .unwrap();
            for i in 0..6 {
                let h = 1e-6 * values[i].abs();
                let (mut up, mut dn) = (values, values);
                up[i] += h;
                dn[i] -= h;
                let (Ok(ru), Ok(rd)) = (
                    rest(&up, actuator, &signal, &task),
                    rest(&dn, actuator, &signal, &task),
                ) else {
                    skipped += 1;
                    continue;
                };
                let f = |v: &[f64; 6]| {
                    arm.simulate(v, actuator, &signal, &task)
                        .unwrap()
                        .rest_position[0]
                };
                if ru.events != r.events || rd.events != r.events {
                    skipped += 1;
                    // A tie: the derivative is the branch's the simulation
                    // took, the one-sided difference on the side with the
                    // same events (truncation O(h), and the curvature next to a tie can be large: a looser 10⁻³).
                    let here = f(&values);
                    let sides = [
                        (ru.events == r.events, f(&up), h),
                        (rd.events == r.events, f(&dn), -h),
                    ];
                    let one_sided: Vec<f64> = sides
                        .iter()
                        .filter(|s| s.0)
                        .map(|&(_, y, step)| values[i] * (y - here) / step)
                        .collect();
                    let rel = values[i] * exact[i];
                    if !one_sided.is_empty() {
                        assert!(
                            one_sided
                                .iter()
                                .any(|d| (d - rel).abs() <= 1e-3 * (1.0 + rel.abs())),
                            "case {case}, parameter {i} at a tie: exact {rel:e}, one-sided {one_sided:?}"
                        );
                        ties += 1;
                    }
                    continue;
                }
                let fd = (f(&up) - f(&dn)) / (up[i] - dn[i]);
                let (rel, rel_fd) = (values[i] * exact[i], values[i] * fd);
                let err = (rel - rel_fd).abs();
                worst = worst.max(err / (1.0 + rel.abs()));
                assert!(
                    err <= 1e-6 * (1.0 + rel.abs()),
                    "case {case}, parameter {i}: exact {rel:e}, differences {rel_fd:e}\n{values:?}\n{signal:?}"
                );
                checked += 1;
                moved += usize::from(rel.abs() > 1e-3);
            }
        }
        eprintln!(
            "checked {checked}, skipped {skipped} (of which {ties} held to one side), worst relative error {worst:e}"
        );
        // Most probes are smooth; ties are rare but present.
        assert!(
            checked > 10_000 && moved > 5000,
            "checked {checked}, moved {moved}"
        );
        assert!(skipped > 0 && skipped < checked / 2, "skipped {skipped}");
    }

    /// Only the asked-for parameters, in the asked order; an index beyond
    /// the six, and a torque law of another form, are errors.
    #[test]
    fn parameters_are_selected_and_checked() {
        let (task, arm) = (Task::default(), Arm1Dof::default());
        let values = [0.19, -0.05, 0.22, 0.17, 0.0267, 54.0];
        let signal = Signal::piecewise_constant(1.0, &[1.5, 1.0, -0.5, -1.5]);
        let all = arm
            .rest_sensitivity(
                &values,
                &Current::default(),
                &signal,
                &task,
                &[0, 1, 2, 3, 4],
            )
            .unwrap()
            .unwrap();
        let some = arm
            .rest_sensitivity(&values, &Current::default(), &signal, &task, &[3, 0])
            .unwrap()
            .unwrap();
        assert_eq!(some, [all[3], all[0]]);
        let e = arm
            .rest_sensitivity(&values, &Current::default(), &signal, &task, &[6])
            .unwrap_err();
        assert!(e.to_string().contains("index 6"), "{e}");
        let spline = Signal {
            order: 2,
            coefficients: vec![0.0, 1.0],
            ..Signal::piecewise_constant(1.0, &[0.0])
        };
        assert_eq!(
            arm.rest_sensitivity(&values, &Current::default(), &spline, &task, &[0]),
            Ok(None)
        );
        let odd = |m: &MotorConstants| TorqueLaw {
            gain: m.torque_constant * m.torque_constant,
            damping: 0.0,
        };
        assert!(matches!(
            dual_law(odd, 0.0267, 54.0),
            Err(SimError::Unsupported(_))
        ));
    }
}
