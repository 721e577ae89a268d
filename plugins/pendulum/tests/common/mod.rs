//! The independent reference of tests/reference.rs (its module
//! documentation says how it locates events and what it is checked
//! against), shared with tests/recipe.rs, which re-simulates a recipe's
//! cases with it. Written from the model's equations, not from the plugin's
//! code, and without crates/ode.
#![allow(dead_code)]

use equifinal_core::Signal;

/// The reference's RK4 step (s); pieces shorter than 64 steps take 64.
pub const DT: f64 = 1e-5;

/// The pendulum's constants as the reference sees them.
pub struct Ref {
    /// RK4 step (s), [`DT`] unless a test checks the reference's convergence.
    pub dt: f64,
    pub mu_c: f64,
    pub mu_v: f64,
    pub mu_t: f64,
    pub j: f64,
    pub mgl: f64,
    pub gain: f64,
}

/// What the reference saw, at global times (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// Broke away from rest in this direction.
    Breakaway(f64, f64),
    /// The speed reached zero and static friction held.
    Sticks(f64),
    /// The speed reached zero and the link started back (new direction).
    Reverses(f64, f64),
}

impl Event {
    pub fn time(self) -> f64 {
        match self {
            Event::Breakaway(t, _) | Event::Sticks(t) | Event::Reverses(t, _) => t,
        }
    }
}

/// What the reference found.
#[derive(Debug)]
pub struct RefOutcome {
    pub end_theta: f64,
    pub end_omega: f64,
    pub rest: f64,
    pub events: Vec<Event>,
}

/// `Σ c_m t^m`, lowest power first.
pub fn horner(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &x| acc * t + x)
}

/// The first point of `(lo, hi]` where `pred` holds, to the last bit:
/// `pred(lo)` is false (or taken as false), `pred(hi)` true.
pub fn first_true(mut lo: f64, mut hi: f64, pred: impl Fn(f64) -> bool) -> f64 {
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if pred(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Golden-section search for the minimum of `f` on `[0, b]`: (where, value).
pub fn golden_min(f: impl Fn(f64) -> f64, b: f64) -> (f64, f64) {
    const R: f64 = 0.618_033_988_749_894_9;
    let (mut lo, mut hi) = (0.0, b);
    let (mut x1, mut x2) = (hi - R * (hi - lo), lo + R * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if f1 <= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - R * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + R * (hi - lo);
            f2 = f(x2);
        }
    }
    if f1 <= f2 { (x1, f1) } else { (x2, f2) }
}

impl Ref {
    /// From the plant's parameter values (in `Plant::parameters` order).
    pub fn from_values(v: &[f64]) -> Self {
        Ref {
            dt: DT,
            mu_c: v[0],
            mu_v: v[1],
            mu_t: v[2],
            j: v[3],
            mgl: v[4] * v[6] * v[5],
            gain: v[8] * v[7],
        }
    }

    /// (θ', ω') slipping in direction `dir` under current `i`.
    pub fn f(&self, dir: f64, i: f64, theta: f64, omega: f64) -> (f64, f64) {
        let torque = self.gain * i;
        let friction = dir * (self.mu_c + self.mu_t * torque.abs()) + self.mu_v * omega;
        (omega, (torque - self.mgl * theta.sin() - friction) / self.j)
    }

    /// One RK4 step of length `dt` from local time `t` under command `c`.
    pub fn rk4(&self, dir: f64, c: &[f64], t: f64, (th, om): (f64, f64), dt: f64) -> (f64, f64) {
        let (i0, i1, i2) = (horner(c, t), horner(c, t + 0.5 * dt), horner(c, t + dt));
        let k1 = self.f(dir, i0, th, om);
        let k2 = self.f(dir, i1, th + 0.5 * dt * k1.0, om + 0.5 * dt * k1.1);
        let k3 = self.f(dir, i1, th + 0.5 * dt * k2.0, om + 0.5 * dt * k2.1);
        let k4 = self.f(dir, i2, th + dt * k3.0, om + dt * k3.1);
        (
            th + dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
            om + dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
        )
    }

    /// At rest at `theta` under current `i`: `|net| − (μc + μt |τ|)`
    /// (positive: it breaks away; a tie holds) and the net torque.
    pub fn excess(&self, i: f64, theta: f64) -> (f64, f64) {
        let torque = self.gain * i;
        let net = torque - self.mgl * theta.sin();
        (net.abs() - (self.mu_c + self.mu_t * torque.abs()), net)
    }

    /// The current nearest `guess` (in ulps) at which a link at rest at
    /// `theta` is exactly at a tie in floating point: `|net|` equal to the
    /// breakaway torque.
    pub fn tie(&self, guess: f64, theta: f64) -> f64 {
        let bits = guess.to_bits();
        for k in 0..100_000u64 {
            for b in [bits + k, bits - k] {
                let i = f64::from_bits(b);
                if self.excess(i, theta).0 == 0.0 {
                    return i;
                }
            }
        }
        panic!("no exact tie within 1e5 ulps of {guess} at θ = {theta}");
    }

    /// The least positive current that breaks a link at rest at `theta`
    /// away upward (`τ > 0`), in exact arithmetic.
    pub fn up(&self, theta: f64) -> f64 {
        (self.mu_c + self.mgl * theta.sin()) / (self.gain * (1.0 - self.mu_t))
    }

    /// The positive current below which a link at rest at `theta` (with
    /// `m g l_c sin θ > μc`) breaks away downward.
    pub fn down(&self, theta: f64) -> f64 {
        (self.mgl * theta.sin() - self.mu_c) / (self.gain * (1.0 + self.mu_t))
    }

    pub fn simulate(&self, signal: &Signal, start: f64) -> RefOutcome {
        let mut run = Run {
            r: self,
            theta: start,
            omega: 0.0,
            dir: None,
            at: 0.0,
            events: Vec::new(),
        };
        for k in 0..signal.pieces() {
            run.at = signal.breaks[k];
            run.piece(signal.piece(k), signal.breaks[k + 1] - signal.breaks[k]);
        }
        let (end_theta, end_omega) = (run.theta, run.omega);
        run.at = signal.duration();
        run.piece(&[signal.hold[0]], 60.0)
            .expect("the reference run-out rests");
        RefOutcome {
            end_theta,
            end_omega,
            rest: run.theta,
            events: run.events,
        }
    }

    /// The minimum over `[0, len]` of `s·ω` slipping in direction `s` under
    /// the command `c` from `state`, events ignored (the speed a step-wise
    /// integrator sees if it misses a stop); with `inside`, minima inside a
    /// step are searched too, else only the step ends count.
    pub fn slip_min(&self, s: f64, c: &[f64], state: (f64, f64), len: f64, inside: bool) -> f64 {
        let mut st = state;
        let (mut t, mut min) = (0.0, s * state.1);
        while t < len {
            let h = self.dt.min(len - t);
            let next = self.rk4(s, c, t, st, h);
            let a0 = s * self.f(s, horner(c, t), st.0, st.1).1;
            let a1 = s * self.f(s, horner(c, t + h), next.0, next.1).1;
            if inside && a0 < 0.0 && a1 > 0.0 {
                let (_, v) = golden_min(|d| s * self.rk4(s, c, t, st, d).1, h);
                min = min.min(v);
            }
            st = next;
            t += h;
            min = min.min(s * st.1);
        }
        min
    }
}

/// A reference run in progress.
pub struct Run<'a> {
    pub r: &'a Ref,
    pub theta: f64,
    pub omega: f64,
    /// `None` stuck, else the slipping direction.
    pub dir: Option<f64>,
    /// Global start time of the current piece.
    pub at: f64,
    pub events: Vec<Event>,
}

impl Run<'_> {
    pub fn break_away(&mut self, t: f64, i: f64) {
        let s = self.r.excess(i, self.theta).1.signum();
        self.dir = Some(s);
        self.omega = 0.0;
        self.events.push(Event::Breakaway(self.at + t, s));
    }

    /// Runs `len` under the polynomial command `c` (local time); returns
    /// when the link stuck for good, if it did (a constant command).
    pub fn piece(&mut self, c: &[f64], len: f64) -> Option<f64> {
        let r = self.r;
        let constant = c[1..].iter().all(|&x| x == 0.0);
        let dt = r.dt.min(len / 64.0);
        let u = |t: f64| horner(c, t);
        let mut t = 0.0;
        loop {
            let Some(s) = self.dir else {
                // Stuck: it breaks away where the excess first turns positive.
                if r.excess(u(t), self.theta).0 > 0.0 {
                    self.break_away(t, u(t));
                    continue;
                }
                if constant {
                    return Some(t);
                }
                let theta = self.theta;
                let breaks = |x: f64| r.excess(u(x), theta).0 > 0.0;
                loop {
                    if t >= len {
                        return None;
                    }
                    let b = (t + 0.1 * dt).min(len);
                    if breaks(b) {
                        t = first_true(t, b, breaks);
                        self.break_away(t, u(t));
                        break;
                    }
                    t = b;
                }
                continue;
            };
            if t >= len {
                return None;
            }
            let mut h = dt.min(len - t);
            // The motor torque changes sign: end the step there.
            if u(t) * u(t + h) < 0.0 {
                let u0 = u(t);
                h = first_true(t, t + h, |x| u0 * u(x) <= 0.0) - t;
            }
            let state = (self.theta, self.omega);
            let next = r.rk4(s, c, t, state, h);
            let speed = |d: f64| s * r.rk4(s, c, t, state, d).1;
            let crossing = if s * next.1 <= 0.0 {
                // From zero speed at a breakaway, too: the start counts as on
                // the side of `s`.
                Some(h)
            } else {
                // Braking at the start, driving at the end: the speed has a
                // minimum inside, which may lie on or past zero.
                let a0 = s * r.f(s, u(t), state.0, state.1).1;
                let a1 = s * r.f(s, u(t + h), next.0, next.1).1;
                if a0 < 0.0 && a1 > 0.0 {
                    let (d, v) = golden_min(speed, h);
                    (v <= 0.0).then_some(d)
                } else {
                    None
                }
            };
            let Some(hi) = crossing else {
                (self.theta, self.omega) = next;
                t += h;
                continue;
            };
            let d = first_true(0.0, hi, |d| speed(d) <= 0.0);
            self.theta = r.rk4(s, c, t, state, d).0;
            self.omega = 0.0;
            t += d;
            let (g, net) = r.excess(u(t), self.theta);
            if g > 0.0 {
                self.dir = Some(net.signum());
                self.events.push(Event::Reverses(self.at + t, net.signum()));
            } else {
                self.dir = None;
                self.events.push(Event::Sticks(self.at + t));
            }
        }
    }
}

/// The holding current at `goal` (the run-out's command).
pub fn holding(r: &Ref, goal: f64) -> f64 {
    r.mgl * goal.sin() / r.gain
}
