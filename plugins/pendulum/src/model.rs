//! One parameter variant of the pendulum and its event-driven integration
//! over one command piece, generic over the scalar so dual numbers give
//! exact derivatives.
//!
//! The link is either stuck (`ω = 0` exactly, θ constant) or slipping with
//! a fixed friction sign `s`. Slipping integrates
//!
//! ```text
//! θ' = ω,  J ω' = τ_m − m g l_c sin θ − s (μc + μt |τ_m|) − μv ω,  τ_m = gain·u(t) − damping·ω
//! ```
//!
//! with two events: the speed reaching zero (`s ω` falling through 0, then
//! the tie rule decides stick or reverse) and the motor torque changing
//! sign (`|τ_m|` has a kink there; the integration restarts). Stuck, the
//! breakaway condition `|τ_m − m g l_c sin θ| > μc + μt |τ_m|` is checked at
//! the piece start and, for a polynomial command, located as an event.

use equifinal_core::SimError;
use equifinal_core::autodiff::Real;
use equifinal_ode::{Direction, Events, OdeError, Settings, Stop, integrate_observed};

/// Most events (stops, breakaways, torque sign changes) in one piece or run-out.
pub(crate) const MAX_EVENTS: usize = 200;

/// Highest polynomial order (coefficients per piece) a signal may have.
pub(crate) const MAX_ORDER: usize = 6;

/// Friction and motion mode of the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Mode {
    /// At rest, held by static friction.
    Stuck,
    /// Moving (or starting to move) in direction `s = ±1`.
    Slipping(f64),
}

/// The link's state during a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Link<S> {
    /// Angle from hanging down, rad.
    pub theta: S,
    /// Speed, rad/s.
    pub omega: S,
    /// Stuck or slipping.
    pub mode: Mode,
    /// Mode changes so far (stops and breakaways).
    pub stops: usize,
}

impl Link<f64> {
    /// At rest (stuck) at `theta`.
    pub fn at_rest(theta: f64) -> Self {
        Link {
            theta,
            omega: 0.0,
            mode: Mode::Stuck,
            stops: 0,
        }
    }
}

/// How a call to [`Model::advance`] ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum PieceEnd<S> {
    /// The piece ran to its end.
    End,
    /// The link stuck at this local time under a constant command, so it
    /// stays put to the end (and forever, in a run-out).
    Rests(S),
}

/// Receives the motion over a time span `[a, b]` (global s) as an
/// interpolant of `(θ, ω)`.
pub(crate) type Observer<'a> = dyn FnMut(f64, f64, &dyn Fn(f64) -> [f64; 2]) + 'a;

/// The dynamics of one parameter variant under one torque law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Model {
    pub mu_c: f64,
    pub mu_v: f64,
    pub mu_t: f64,
    pub inertia: f64,
    /// `m g l_c`, N·m.
    pub mgl: f64,
    pub gain: f64,
    pub damping: f64,
    pub settings: Settings,
}

/// `Σ c_m τ^m`, lowest power first.
#[inline]
fn horner<S: Real>(c: &[S], tau: S) -> S {
    let mut acc = S::cst(0.0);
    for &x in c.iter().rev() {
        acc = acc * tau + x;
    }
    acc
}

/// `d/dτ Σ c_m τ^m` in values.
#[inline]
fn horner_dot<S: Real>(c: &[S], tau: f64) -> f64 {
    let mut acc = 0.0;
    for (m, x) in c.iter().enumerate().skip(1).rev() {
        acc = acc * tau + m as f64 * x.re();
    }
    acc
}

fn sign(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

fn ode_error(at: f64) -> impl Fn(OdeError) -> SimError {
    move |e| {
        SimError::Unsupported(format!(
            "the integration failed in the piece starting at t = {at:.6} s: {e}"
        ))
    }
}

impl Model {
    /// Joint acceleration while slipping in direction `s` under command `u`;
    /// `sigma` is the motor torque's sign, if known (see [`Model::advance`]).
    #[inline]
    fn accel<S: Real>(&self, s: f64, sigma: Option<f64>, theta: S, omega: S, u: S) -> S {
        let tau = u * self.gain - omega * self.damping;
        let magnitude = match sigma {
            Some(sigma) => tau * sigma,
            None => tau.abs(),
        };
        let friction = (magnitude * self.mu_t + self.mu_c) * s + omega * self.mu_v;
        (tau - theta.sin() * self.mgl - friction) / self.inertia
    }

    /// `|net| − breakaway` at rest: positive means the link breaks away.
    /// Also returns the net torque.
    #[inline]
    fn breakaway<S: Real>(&self, theta: S, u: S) -> (S, S) {
        let tau = u * self.gain;
        let net = tau - theta.sin() * self.mgl;
        (net.abs() - (tau.abs() * self.mu_t + self.mu_c), net)
    }

    /// The speed above which the energy `½Jω² + m g l_c (1 − cos θ)` only
    /// grows while slipping in direction `s` under the constant command `u`:
    /// `None` if no such speed exists (friction or damping win at high speed).
    ///
    /// The rate of that energy is `v·ψ(v)` at speed `v = sω ≥ 0`, with
    /// `ψ(v) = s τ − μc − μt |τ| − μv v`, `τ = gain u − damping s v`:
    /// concave and piecewise linear, so if its slope at high speed is
    /// positive it increases everywhere and has at most one root.
    pub fn runaway_speed(&self, s: f64, u: f64) -> Option<f64> {
        let psi = |v: f64| {
            let tau = self.gain * u - self.damping * s * v;
            s * tau - self.mu_c - self.mu_t * tau.abs() - self.mu_v * v
        };
        let slope = -self.damping * (1.0 + self.mu_t) - self.mu_v;
        if slope.is_nan() || slope <= 0.0 {
            return (self.damping == 0.0 && self.mu_v == 0.0 && psi(0.0) > 0.0).then_some(0.0);
        }
        if psi(0.0) > 0.0 {
            return Some(0.0);
        }
        let mut hi = 1.0;
        while psi(hi) <= 0.0 {
            hi *= 2.0;
            if !hi.is_finite() {
                return None;
            }
        }
        let mut lo = 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if psi(mid) > 0.0 { hi = mid } else { lo = mid }
        }
        Some(hi)
    }

    /// The energy above which a link slipping in direction `s` under the
    /// constant command `u` never stops: then `|ω|` stays above
    /// [`Model::runaway_speed`] whatever the angle.
    fn runaway_energy(&self, s: f64, u: f64) -> Option<f64> {
        let v = self.runaway_speed(s, u)?;
        let e = 2.0 * self.mgl.max(0.0) + 0.5 * self.inertia * v * v;
        Some(e * (1.0 + 1e-9) + 1e-9)
    }

    /// Integrates one piece of length `h` (local time from 0) under the
    /// polynomial command `cmd` (lowest power first, in local time), from
    /// `st`. `start` is the piece's global start time, for the observer and
    /// error messages. With `branch`, events inside the piece are ignored:
    /// the motion continues on the mode it has after the check at the start.
    /// In a `runout` (a constant command to the end of time) a link whose
    /// energy passes [`Model::runaway_energy`] is reported as a runaway.
    #[allow(clippy::too_many_arguments)]
    pub fn advance<S: Real>(
        &self,
        st: &mut Link<S>,
        cmd: &[S],
        h: f64,
        branch: bool,
        runout: bool,
        start: f64,
        obs: &mut Observer<'_>,
    ) -> Result<PieceEnd<S>, SimError> {
        let constant = cmd.len() == 1;
        let mut t0 = S::cst(0.0);
        let mut events = 0usize;
        let mut first = true;
        loop {
            if events > MAX_EVENTS {
                return Err(SimError::TooManyEvents {
                    limit: MAX_EVENTS,
                    time: start + t0.re(),
                });
            }
            let remaining = S::cst(h) - t0;
            match st.mode {
                Mode::Stuck => {
                    let (g, net) = self.breakaway(st.theta, horner(cmd, t0));
                    if first && g.re() > 0.0 {
                        // Breaks away at the piece start.
                        st.mode = Mode::Slipping(sign(net.re()));
                        st.omega = S::cst(0.0);
                        st.stops += 1;
                        first = false;
                        continue;
                    }
                    first = false;
                    let theta = st.theta.re();
                    if constant || branch {
                        obs(start + t0.re(), start + h, &|_| [theta, 0.0]);
                        return Ok(if constant {
                            PieceEnd::Rests(t0)
                        } else {
                            PieceEnd::End
                        });
                    }
                    if remaining.re() <= 0.0 {
                        return Ok(PieceEnd::End);
                    }
                    let ev = StuckEvents {
                        model: self,
                        cmd,
                        t0,
                    };
                    let rhs = |_t: S, _y: &[S; 2]| [S::cst(0.0); 2];
                    let mut y = [st.theta, S::cst(0.0)];
                    let max_step = h / 64.0;
                    let settings = Settings {
                        max_step,
                        initial_step: Some(max_step),
                        ..self.settings
                    };
                    let t0v = t0.re();
                    let stop =
                        integrate_observed(&rhs, &ev, &mut y, remaining, &settings, |step| {
                            obs(
                                start + t0v + step.start(),
                                start + t0v + step.end(),
                                &|_| [theta, 0.0],
                            )
                        })
                        .map_err(ode_error(start))?;
                    match stop {
                        Stop::End => return Ok(PieceEnd::End),
                        Stop::Event { time, .. } => {
                            t0 = t0 + time;
                            events += 1;
                            let (_, net) = self.breakaway(st.theta, horner(cmd, t0));
                            st.mode = Mode::Slipping(sign(net.re()));
                            st.omega = S::cst(0.0);
                            st.stops += 1;
                        }
                    }
                }
                Mode::Slipping(s) => {
                    if std::mem::take(&mut first) && !branch && st.omega.re() == 0.0 {
                        // At rest exactly at the piece's start while still
                        // slipping: the stop fell on the previous piece's
                        // end. If eq. 3 holds the link there, it sticks, as
                        // after a stop inside a piece; no speed event would
                        // catch it from zero speed. (A link the torque can
                        // move on is left to the events, as before.)
                        let (g, _) = self.breakaway(st.theta, horner(cmd, t0));
                        if g.re() <= 0.0 {
                            st.mode = Mode::Stuck;
                            st.omega = S::cst(0.0);
                            st.stops += 1;
                            continue;
                        }
                    }
                    if remaining.re() <= 0.0 {
                        return Ok(PieceEnd::End);
                    }
                    let runaway = if runout && constant {
                        self.runaway_energy(s, cmd[0].re())
                    } else {
                        None
                    };
                    if let Some(e) = runaway {
                        let (theta, omega) = (st.theta.re(), st.omega.re());
                        let energy =
                            0.5 * self.inertia * omega * omega + self.mgl * (1.0 - theta.cos());
                        if energy > e {
                            return Err(SimError::Runaway {
                                time: start + t0.re(),
                                speed: omega,
                            });
                        }
                    }
                    let ev = SlipEvents {
                        model: self,
                        cmd,
                        t0,
                        s,
                        speed: !branch,
                        runaway,
                    };
                    // The torque's sign is fixed until the torque event stops
                    // this call, so `|τ_m| = σ τ_m` keeps the right-hand side
                    // smooth up to and at the event: its last stages, at the
                    // event time, differentiate on the side the step is on.
                    let tau0 = (horner(cmd, t0) * self.gain - st.omega * self.damping).re();
                    let sigma = (tau0 != 0.0).then(|| sign(tau0));
                    let rhs = |t: S, y: &[S; 2]| {
                        [y[1], self.accel(s, sigma, y[0], y[1], horner(cmd, t0 + t))]
                    };
                    let mut y = [st.theta, st.omega];
                    let t0v = t0.re();
                    // Under a polynomial command the speed can turn twice
                    // within one adaptive step (braking, driving, braking),
                    // and the integrator looks for one turn a step: steps
                    // of at most a sixteenth of the piece leave a missed
                    // dip only between two turns closer than that.
                    let settings = if constant {
                        self.settings
                    } else {
                        Settings {
                            max_step: self.settings.max_step.min(h / 16.0),
                            ..self.settings
                        }
                    };
                    let stop =
                        integrate_observed(&rhs, &ev, &mut y, remaining, &settings, |step| {
                            obs(start + t0v + step.start(), start + t0v + step.end(), &|t| {
                                step.state_at(t - start - t0v)
                            })
                        })
                        .map_err(ode_error(start))?;
                    st.theta = y[0];
                    st.omega = y[1];
                    match stop {
                        Stop::End => return Ok(PieceEnd::End),
                        Stop::Event { index: 2, time } => {
                            return Err(SimError::Runaway {
                                time: start + (t0 + time).re(),
                                speed: st.omega.re(),
                            });
                        }
                        Stop::Event { index, time } => {
                            t0 = t0 + time;
                            events += 1;
                            // A torque sign change at the very stop counts as the stop.
                            if branch || (index != 0 && s * st.omega.re() > 0.0) {
                                continue;
                            }
                            // Stopped: the tie rule of eq. 3 decides.
                            st.omega = S::cst(0.0);
                            st.stops += 1;
                            let (g, net) = self.breakaway(st.theta, horner(cmd, t0));
                            if g.re() <= 0.0 {
                                st.mode = Mode::Stuck;
                                if constant {
                                    let theta = st.theta.re();
                                    obs(start + t0.re(), start + h, &|_| [theta, 0.0]);
                                    return Ok(PieceEnd::Rests(t0));
                                }
                            } else {
                                st.mode = Mode::Slipping(sign(net.re()));
                            }
                        }
                    }
                }
            }
        }
    }
}

/// Events while slipping: the speed reaching zero, the motor torque's sign.
struct SlipEvents<'a, S> {
    model: &'a Model,
    cmd: &'a [S],
    t0: S,
    s: f64,
    speed: bool,
    /// The energy beyond which the link never stops, in a run-out.
    runaway: Option<f64>,
}

impl<S: Real> Events<S, 2, 3> for SlipEvents<'_, S> {
    fn directions(&self) -> [Direction; 3] {
        [Direction::Falling, Direction::Either, Direction::Rising]
    }
    fn g(&self, t: S, y: &[S; 2]) -> [S; 3] {
        let m = self.model;
        let u = horner(self.cmd, self.t0 + t);
        let tau = u * m.gain - y[1] * m.damping;
        let speed = if self.speed {
            y[1] * self.s
        } else {
            S::cst(1.0)
        };
        let runaway = match self.runaway {
            Some(e) => y[1] * y[1] * (0.5 * m.inertia) - (y[0].cos() - 1.0) * m.mgl - e,
            None => S::cst(-1.0),
        };
        [speed, tau, runaway]
    }
    /// A link slipping from rest moves its way (the mode says so, even at a
    /// tie where its acceleration starts at zero): its speed event is on the
    /// positive side from the start.
    fn sides_at_zero(&self) -> [Option<f64>; 3] {
        [self.speed.then_some(1.0), None, None]
    }
    fn g_dot(&self, t: f64, y: &[f64; 2], f: &[f64; 2], _step: f64) -> [f64; 3] {
        let m = self.model;
        let du = horner_dot(self.cmd, self.t0.re() + t);
        let speed = if self.speed { self.s * f[1] } else { 0.0 };
        let energy = m.inertia * y[1] * f[1] + m.mgl * y[0].sin() * f[0];
        [speed, m.gain * du - m.damping * f[1], energy]
    }
}

/// The event while stuck: the net torque exceeding the breakaway torque.
struct StuckEvents<'a, S> {
    model: &'a Model,
    cmd: &'a [S],
    t0: S,
}

impl<S: Real> Events<S, 2, 1> for StuckEvents<'_, S> {
    fn directions(&self) -> [Direction; 1] {
        [Direction::Rising]
    }
    fn g(&self, t: S, y: &[S; 2]) -> [S; 1] {
        [self.model.breakaway(y[0], horner(self.cmd, self.t0 + t)).0]
    }
    fn g_dot(&self, t: f64, y: &[f64; 2], _f: &[f64; 2], _step: f64) -> [f64; 1] {
        let tt = self.t0.re() + t;
        let u = horner(self.cmd, S::cst(tt)).re();
        let du = horner_dot(self.cmd, tt);
        let m = self.model;
        let tau = m.gain * u;
        let net = tau - m.mgl * y[0].sin();
        [(sign(net) - m.mu_t * sign(tau)) * m.gain * du]
    }
}
