//! Closed-form motion of the arm between events, generic over the scalar so
//! the same code gives values (`f64`) and exact derivatives (`Dual`).
//!
//! Between events the arm obeys `J ω' = T − μv ω − s (μc + μt |T|)` with the
//! direction `s = sign ω` and the sign `σ` of the torque `T = g u − d ω` both
//! fixed, which is linear in ω: `ω' = a + b ω` with
//!
//! ```text
//! a = (g u (1 − s σ μt) − s μc) / J,     b = −(d (1 − s σ μt) + μv) / J.
//! ```
//!
//! Its solution over a time `t`, with `α = a + b ω₀` the initial acceleration, is
//!
//! ```text
//! ω(t) = ω₀ + α t φ₁(b t),      θ(t) = θ₀ + ω₀ t + α t² φ₂(b t),
//! ```
//!
//! where `φ₁(x) = (eˣ − 1)/x`, `φ₂(x) = (eˣ − 1 − x)/x²`. The speed reaches a
//! value `w` after `t = δ ψ(b δ)` with `δ = (w − ω₀)/α` and
//! `ψ(x) = ln(1 + x)/x`, provided `δ > 0` and `b δ > −1`.

use equifinal_core::autodiff::{Real, phi1, phi2, phi12, psi};

/// Friction, inertia and torque law of one parameter variant.
#[derive(Debug, Clone)]
pub(crate) struct Model {
    /// Coulomb friction μc, N·m.
    pub mu_c: f64,
    /// Viscous friction μv, N·m·s/rad.
    pub mu_v: f64,
    /// Torque-dependent friction μt (fraction of |T|).
    pub mu_t: f64,
    /// Torque per unit command, N·m per unit.
    pub gain: f64,
    /// Electrical damping, N·m·s/rad.
    pub damping: f64,
    /// μc / J.
    mu_c_j: f64,
    /// Inertia J, kg·m².
    inertia: f64,
    /// Typical piece length, s.
    piece: f64,
    /// The two regimes, `s σ = +1` (friction grows with |T| against the
    /// motion) and `s σ = −1`.
    regimes: [Regime; 2],
}

/// Coefficients shared by every arc with the same `s σ`: `a = ga·u − s·μc/J`.
#[derive(Debug, Clone)]
struct Regime {
    ga: f64,
    b: f64,
    /// `φ₁(b h)` and `φ₂(b h)` for the typical piece length `h`: whole
    /// pieces reuse them.
    phi_piece: (f64, f64),
}

impl Model {
    /// A model with these friction, inertia and torque-law values, whose
    /// pieces are mostly `piece` seconds long.
    pub fn new(
        mu_c: f64,
        mu_v: f64,
        mu_t: f64,
        inertia: f64,
        gain: f64,
        damping: f64,
        piece: f64,
    ) -> Self {
        let regime = |ss: f64, shared: Option<&Regime>| {
            let k = 1.0 - ss * mu_t;
            let b = -(damping * k + mu_v) / inertia;
            let phi_piece = match shared {
                Some(r) if r.b == b => r.phi_piece,
                _ => phi12(b * piece),
            };
            Regime {
                ga: gain * k / inertia,
                b,
                phi_piece,
            }
        };
        let plus = regime(1.0, None);
        let minus = regime(-1.0, Some(&plus));
        Model {
            mu_c,
            mu_v,
            mu_t,
            gain,
            damping,
            mu_c_j: mu_c / inertia,
            inertia,
            regimes: [plus, minus],
            piece,
        }
    }
}

/// How the arm is moving.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Mode {
    /// At rest, held by static friction; ω is exactly zero.
    Stuck,
    /// Moving with direction `s = ±1`; `sigma` pins the torque's sign right
    /// after the torque crossed zero (where rounding could misjudge it).
    Moving { s: f64, sigma: Option<f64> },
}

/// Position, speed and mode of the arm.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ArmState<S> {
    pub theta: S,
    pub omega: S,
    pub mode: Mode,
    /// Number of times the speed reached zero while moving.
    pub stops: u32,
}

/// What ended a step of [`Model::advance`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum StepEnd {
    /// The arm was moving at the end of the duration.
    Moving,
    /// The arm is stuck and stays stuck for the rest of the duration; it came
    /// to rest `after` seconds into the step (0 if it never moved).
    Rest {
        /// Time into the step at which the arm stuck, s.
        after: f64,
    },
    /// Only with an infinite duration: the arm is moving and, in this regime,
    /// never stops; `accelerating` tells a runaway from an asymptotic approach.
    NeverStops {
        /// Whether the speed grows (runaway) rather than tending to a limit.
        accelerating: bool,
        /// Time into the step at which the final regime began, s.
        after: f64,
    },
}

/// The Jacobian `∂(θ', ω')/∂(ω, u)` of one event-free step (see
/// [`Model::whole_piece_undamped`]); `∂θ'/∂θ = 1` and `∂ω'/∂θ = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PieceJacobian {
    /// ∂θ'/∂ω.
    pub theta_omega: f64,
    /// ∂θ'/∂u.
    pub theta_u: f64,
    /// ∂ω'/∂ω.
    pub omega_omega: f64,
    /// ∂ω'/∂u.
    pub omega_u: f64,
}

impl PieceJacobian {
    /// Stuck and held: nothing moves, and the speed is the constant zero.
    const HELD: PieceJacobian = PieceJacobian {
        theta_omega: 0.0,
        theta_u: 0.0,
        omega_omega: 0.0,
        omega_u: 0.0,
    };
}

/// Events allowed in one call of [`Model::advance`] before it reports chattering.
pub(crate) const MAX_EVENTS: usize = 64;

pub(crate) fn sign(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

/// Time until the speed reaches `w` in a regime with `ω' = a + b ω`, if it does.
#[inline]
fn time_to_reach<S: Real>(omega0: S, accel0: S, b: f64, w: S) -> Option<S> {
    let gap = (w - omega0).re();
    let acc = accel0.re();
    if gap == 0.0 || acc == 0.0 || gap.signum() != acc.signum() {
        return None;
    }
    let delta = (w - omega0) / accel0;
    let x = delta * b;
    if x.re() <= -1.0 {
        return None;
    }
    Some(delta * psi(x))
}

impl Model {
    /// The stick test of eq. 3: a torque `t0` at ω = 0 cannot break the arm away.
    #[inline]
    pub fn sticks(&self, t0: f64) -> bool {
        t0.abs() <= self.mu_c + self.mu_t * t0.abs()
    }

    /// Whether the arm stuck at rest would stay stuck under command `u`.
    #[cfg(test)]
    pub fn holds(&self, u: f64) -> bool {
        self.sticks(self.gain * u)
    }

    /// `(g (1 − s σ μt)/J, b)` of the regime with direction `s` and torque
    /// sign `sigma`: `ω' = ga·u − s·μc/J + b·ω`.
    #[inline]
    pub(crate) fn regime_coefficients(&self, s: f64, sigma: f64) -> (f64, f64) {
        let r = &self.regimes[usize::from(s * sigma < 0.0)];
        (r.ga, r.b)
    }

    /// μc / J.
    #[inline]
    pub(crate) fn mu_c_over_j(&self) -> f64 {
        self.mu_c_j
    }

    /// Inertia J.
    #[inline]
    pub(crate) fn inertia(&self) -> f64 {
        self.inertia
    }

    /// The regime for direction `s` and torque sign `sigma`, and its `a`.
    #[inline]
    fn regime<S: Real>(&self, u: S, s: f64, sigma: f64) -> (&Regime, S) {
        let r = &self.regimes[usize::from(s * sigma < 0.0)];
        (r, u * r.ga - s * self.mu_c_j)
    }

    /// Sign of the joint torque while moving in direction `s`.
    #[inline]
    fn torque_sign<S: Real>(&self, u: S, omega: S, s: f64, pinned: Option<f64>) -> f64 {
        let (tu, tw) = (self.gain * u.re(), self.damping * omega.re());
        let t = tu - tw;
        if let Some(sigma) = pinned {
            // Right after a zero crossing T is zero up to rounding.
            if t.abs() <= 1e-12 * (tu.abs() + tw.abs()) {
                return sigma;
            }
        }
        if t != 0.0 || self.damping == 0.0 {
            return sign(t);
        }
        // T = 0 exactly: it takes the sign of T' = −d ω' next.
        sign(self.mu_v * omega.re() + s * self.mu_c)
    }

    /// Advances `state` by `duration` under constant command `u`.
    ///
    /// With `through_stops` the arm keeps the branch it is on when its speed
    /// reaches zero (the smooth continuation used for constraints) instead of
    /// sticking or reversing.
    #[inline(always)]
    pub fn advance<S: Real>(
        &self,
        state: &mut ArmState<S>,
        u: S,
        duration: S,
        through_stops: bool,
    ) -> Result<StepEnd, usize> {
        let mut remaining = duration;
        let mut elapsed = 0.0;
        for _ in 0..MAX_EVENTS {
            let (s, pinned) = match state.mode {
                Mode::Stuck => {
                    state.omega = S::cst(0.0);
                    let t0 = self.gain * u.re();
                    // Break away only if the regime really accelerates
                    // the arm in direction sign(T); a tie that rounds
                    // otherwise sticks.
                    let s0 = sign(t0);
                    if self.sticks(t0) || s0 * self.regime(u, s0, s0).1.re() <= 0.0 {
                        return Ok(StepEnd::Rest { after: elapsed });
                    }
                    (s0, None)
                }
                Mode::Moving { s, sigma } => (s, sigma),
            };
            if remaining.re() <= 0.0 {
                return Ok(StepEnd::Moving);
            }
            let sigma = self.torque_sign(u, state.omega, s, pinned);
            let (regime, a) = self.regime(u, s, sigma);
            let b = regime.b;
            let accel0 = a + state.omega * b;
            if !through_stops && s * state.omega.re() <= 0.0 && s * accel0.re() <= 0.0 {
                // At zero speed (an arc that ended on the stop) and not pushed
                // on in direction s: this is a stop, now.
                state.omega = S::cst(0.0);
                state.stops += 1;
                state.mode = Mode::Stuck;
                continue;
            }

            // Speed is monotone within a regime, so an event happens before
            // the end of a finite step exactly when the speed at its end lies
            // past the event's speed; most steps have none and cost one arc.
            let finite = remaining.re().is_finite();
            let mut trial = *state;
            if finite {
                self.arc(&mut trial, accel0, regime, remaining);
            }
            let w0 = state.omega.re();
            let passes = |w: f64| !finite || (w0 != w && (trial.omega.re() - w) * (w0 - w) <= 0.0);
            let torque_zero_speed = (self.damping > 0.0).then(|| u * (self.gain / self.damping));

            // The earliest event: speed reaching zero, or torque crossing zero.
            let mut event: Option<(S, bool)> = None;
            if !through_stops && passes(0.0) {
                event = time_to_reach(state.omega, accel0, b, S::cst(0.0)).map(|t| (t, true));
            }
            if let Some(w) = torque_zero_speed.filter(|w| passes(w.re())) {
                if let Some(t) = time_to_reach(state.omega, accel0, b, w) {
                    if event.is_none_or(|(te, _)| t.re() < te.re()) {
                        event = Some((t, false));
                    }
                }
            }
            let (t, stop) = match event {
                Some((t, stop)) if t.re() < remaining.re() => (t, stop),
                _ => {
                    state.mode = Mode::Moving { s, sigma: pinned };
                    if !finite {
                        return Ok(StepEnd::NeverStops {
                            accelerating: s * accel0.re() >= 0.0,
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
            elapsed += t.re();
            if stop {
                state.stops += 1;
                state.omega = S::cst(0.0);
                let t0 = self.gain * u.re();
                state.mode = if self.sticks(t0) {
                    Mode::Stuck
                } else {
                    Mode::Moving {
                        s: sign(t0),
                        sigma: None,
                    }
                };
            } else {
                state.omega = u * (self.gain / self.damping);
                state.mode = Mode::Moving {
                    s,
                    sigma: Some(-sigma),
                };
            }
        }
        Err(MAX_EVENTS)
    }

    /// The pieces `(u, h)` of a stroke under a drive without electrical
    /// damping: [`Model::advance_undamped`] on each, with its common case (a
    /// whole piece moving on without reaching zero speed) inline and the rest
    /// out of line. Every `h` must be positive and finite (as in a signal
    /// that passed `check_signal`). Returns the index of a piece that ran
    /// into [`MAX_EVENTS`], if one did.
    pub fn stroke_undamped(
        &self,
        state: &mut ArmState<f64>,
        pieces: impl Iterator<Item = (f64, f64)>,
    ) -> Result<(), usize> {
        for (k, (u, h)) in pieces.enumerate() {
            self.piece_undamped(state, u, h).map_err(|()| k)?;
        }
        Ok(())
    }

    /// One piece of [`Model::stroke_undamped`]: its common case inline, the
    /// rest out of line; `Err(())` if the piece ran into [`MAX_EVENTS`].
    #[inline(always)]
    pub fn piece_undamped(&self, state: &mut ArmState<f64>, u: f64, h: f64) -> Result<(), ()> {
        let t0 = self.gain * u;
        let sigma = sign(t0);
        let s = match state.mode {
            Mode::Stuck => {
                state.omega = 0.0;
                if self.sticks(t0) {
                    return Ok(());
                }
                // Breaks away in direction σ if the regime accelerates
                // it that way (checked below, as `s·α₀ > 0`).
                sigma
            }
            Mode::Moving { s, .. } => s,
        };
        debug_assert!(h > 0.0 && h.is_finite());
        let (regime, a) = self.regime(u, s, sigma);
        let w0 = state.omega;
        let accel0 = a + w0 * regime.b;
        if s * w0 > 0.0 || s * accel0 > 0.0 {
            let mut trial = *state;
            self.arc(&mut trial, accel0, regime, h);
            if w0 == 0.0 || trial.omega * w0 > 0.0 {
                state.theta = trial.theta;
                state.omega = trial.omega;
                state.mode = Mode::Moving { s, sigma: None };
                return Ok(());
            }
        }
        self.advance_undamped_cold(state, u, h)
            .map(|_| ())
            .map_err(|_| ())
    }

    /// The common steps of [`Model::advance_undamped`] with their Jacobian:
    /// a whole piece `(u, h)` on which the arm, moving or breaking away at
    /// its start, moves on without reaching zero speed, or on which it stays
    /// stuck. Returns `None`, with `state` untouched, for any other step (a
    /// stop inside the piece), which the caller takes through dual numbers.
    ///
    /// The values are the bits of [`Model::advance_undamped`]; the Jacobian
    /// entries are the dual numbers' own, without their products by exact
    /// zeros (which could only change the sign of a zero derivative).
    #[inline(always)]
    pub fn whole_piece_undamped(
        &self,
        state: &mut ArmState<f64>,
        u: f64,
        h: f64,
    ) -> Option<PieceJacobian> {
        debug_assert!(self.damping == 0.0);
        let t0 = self.gain * u;
        let sigma = sign(t0);
        let (s, w0) = match state.mode {
            Mode::Stuck => {
                if self.sticks(t0) {
                    state.omega = 0.0;
                    return Some(PieceJacobian::HELD);
                }
                (sigma, None)
            }
            Mode::Moving { s, .. } => (s, Some(state.omega)),
        };
        let (regime, a) = self.regime(u, s, sigma);
        let b = regime.b;
        let omega = w0.unwrap_or(0.0);
        let accel0 = a + omega * b;
        if w0.is_none() && sigma * accel0 <= 0.0 {
            // Held after all: the regime does not accelerate it away.
            state.omega = 0.0;
            return Some(PieceJacobian::HELD);
        }
        if h.is_nan() || h <= 0.0 || !h.is_finite() {
            return None;
        }
        if s * omega <= 0.0 && s * accel0 <= 0.0 {
            return None;
        }
        let (p1, p2) = if (h - self.piece).abs() <= 1e-14 * self.piece {
            regime.phi_piece
        } else {
            phi12(h * b)
        };
        let (ah, bh, gh) = (accel0 * h, b * h, regime.ga * h);
        let theta = state.theta + omega * h + ah * h * p2;
        let omega1 = omega + ah * p1;
        if omega != 0.0 && omega1 * omega <= 0.0 {
            return None;
        }
        state.theta = theta;
        state.omega = omega1;
        state.mode = Mode::Moving { s, sigma: None };
        Some(match w0 {
            Some(_) => PieceJacobian {
                theta_omega: h + bh * h * p2,
                theta_u: gh * h * p2,
                omega_omega: 1.0 + bh * p1,
                omega_u: gh * p1,
            },
            // Broke away from rest: the speed it started with was the
            // constant zero of the stuck state.
            None => PieceJacobian {
                theta_omega: 0.0,
                theta_u: gh * h * p2,
                omega_omega: 0.0,
                omega_u: gh * p1,
            },
        })
    }

    /// [`Model::advance_undamped`], never inlined.
    #[inline(never)]
    pub fn advance_undamped_cold(
        &self,
        state: &mut ArmState<f64>,
        u: f64,
        duration: f64,
    ) -> Result<StepEnd, usize> {
        self.advance_undamped(state, u, duration)
    }

    /// [`Model::advance`] (not through stops) under a drive without
    /// electrical damping (the current drive), where the torque's sign is the
    /// command's and the only events are stops: the same arithmetic in the
    /// same order, so the same bits, values and derivatives, without the
    /// generic loop's torque-crossing machinery. The tests hold it bit for
    /// bit against [`Model::advance`].
    #[inline(always)]
    pub fn advance_undamped<S: Real>(
        &self,
        state: &mut ArmState<S>,
        u: S,
        duration: S,
    ) -> Result<StepEnd, usize> {
        debug_assert!(self.damping == 0.0);
        let t0 = self.gain * u.re();
        let sigma = sign(t0);
        let holds = self.sticks(t0);
        let mut remaining = duration;
        let mut elapsed = 0.0;
        for _ in 0..MAX_EVENTS {
            let s = match state.mode {
                Mode::Stuck => {
                    state.omega = S::cst(0.0);
                    if holds || sigma * self.regime(u, sigma, sigma).1.re() <= 0.0 {
                        return Ok(StepEnd::Rest { after: elapsed });
                    }
                    sigma
                }
                Mode::Moving { s, .. } => s,
            };
            if remaining.re() <= 0.0 {
                return Ok(StepEnd::Moving);
            }
            let (regime, a) = self.regime(u, s, sigma);
            let b = regime.b;
            let accel0 = a + state.omega * b;
            if s * state.omega.re() <= 0.0 && s * accel0.re() <= 0.0 {
                state.omega = S::cst(0.0);
                state.stops += 1;
                state.mode = Mode::Stuck;
                continue;
            }
            let w0 = state.omega;
            let finite = remaining.re().is_finite();
            let mut trial = *state;
            let crosses = if finite {
                self.arc(&mut trial, accel0, regime, remaining);
                w0.re() != 0.0 && trial.omega.re() * w0.re() <= 0.0
            } else {
                true
            };
            let stop = if crosses {
                time_to_reach(w0, accel0, b, S::cst(0.0)).filter(|t| t.re() < remaining.re())
            } else {
                None
            };
            let Some(t) = stop else {
                state.mode = Mode::Moving { s, sigma: None };
                if !finite {
                    return Ok(StepEnd::NeverStops {
                        accelerating: s * accel0.re() >= 0.0,
                        after: elapsed,
                    });
                }
                state.theta = trial.theta;
                state.omega = trial.omega;
                return Ok(StepEnd::Moving);
            };
            self.arc(state, accel0, regime, t);
            remaining = remaining - t;
            elapsed += t.re();
            state.stops += 1;
            state.omega = S::cst(0.0);
            state.mode = if holds {
                Mode::Stuck
            } else {
                Mode::Moving {
                    s: sigma,
                    sigma: None,
                }
            };
        }
        Err(MAX_EVENTS)
    }

    /// Moves along the current regime for time `t` (no events inside).
    #[inline(always)]
    fn arc<S: Real>(&self, state: &mut ArmState<S>, accel0: S, regime: &Regime, t: S) {
        let w0 = state.omega;
        let b = regime.b;
        // Equal pieces differ only by the rounding of their breaks (~1e-17 s);
        // reusing φ across such a difference changes nothing measurable.
        let (p1, p2) = match t.constant() {
            Some(tc) if (tc - self.piece).abs() <= 1e-14 * self.piece => {
                (S::cst(regime.phi_piece.0), S::cst(regime.phi_piece.1))
            }
            _ => (phi1(t * b), phi2(t * b)),
        };
        state.theta = state.theta + w0 * t + accel0 * t * t * p2;
        state.omega = w0 + accel0 * t * p1;
    }

    /// The speed above which zero command no longer stops a moving arm, if
    /// friction turns negative at high speed (μv < 0 with a current drive).
    #[cfg(test)]
    pub fn runaway_speed(&self) -> Option<f64> {
        (self.damping + self.mu_v < 0.0).then(|| self.mu_c / (self.damping + self.mu_v).abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Model {
        Model::new(0.19, -0.05, 0.22, 0.17, 54.0 * 0.0267, 0.0, 0.1)
    }

    #[test]
    fn breakaway_current_matches_design_note() {
        let m = paper();
        let i_break = m.mu_c / ((1.0 - m.mu_t) * m.gain);
        assert!((i_break - 0.169).abs() < 1e-3);
        assert!(m.holds(i_break));
        assert!(!m.holds(i_break * (1.0 + 1e-12)));
    }

    #[test]
    fn constant_acceleration_when_b_is_zero() {
        let m = Model::new(0.19, 0.0, 0.22, 0.17, 54.0 * 0.0267, 0.0, 0.1);
        let mut st = ArmState {
            theta: 0.0,
            omega: 0.0,
            mode: Mode::Stuck,
            stops: 0,
        };
        m.advance(&mut st, 1.0, 0.5, false).unwrap();
        let a = (m.gain * (1.0 - m.mu_t) - m.mu_c) / 0.17;
        assert!((st.omega - a * 0.5).abs() < 1e-14);
        assert!((st.theta - a * 0.125).abs() < 1e-14);
    }

    #[test]
    fn runaway_speed_is_mu_c_over_mu_v() {
        assert!((paper().runaway_speed().unwrap() - 3.8).abs() < 1e-12);
    }
}
