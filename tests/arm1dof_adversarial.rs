//! Adversarial tests of the one-joint arm's exact simulation (piecewise
//! constant commands, `plugins/arm1dof/src/dynamics.rs` and `simulate.rs`)
//! and of its spline path (`polynomial.rs`, `simulate/poly.rs`).
//!
//! Every command here is built on purpose to put events where an event
//! locator is weakest: a reversal right after a breakaway, a stop at an
//! exact breakaway tie, a breakaway followed at once by a stop, a stop
//! exactly at a piece boundary, and, inside one cubic piece, a speed that
//! dips through zero and comes back, or reverses twice. The plant's rest
//! position (through `simulate`, `simulate_with_gradient` and
//! `simulate_one_joint_each`) must match, to 1e-8 rad, an independent
//! reference written here from eq. 2–3:
//!
//! * classical RK4 with a fixed step (1e-5 s in the stroke, 1e-4 s in the
//!   run-out at zero command), stepping exactly onto piece boundaries (a
//!   test holds it converged: half and four times the step change the rest
//!   positions by < 1e-10 rad);
//! * on the branch `(s, σ) = (sign ω, sign T)`; the speed event `s·ω ≤ 0`
//!   is armed from the very start of a branch that starts at zero speed (a
//!   breakaway or a reversal), and the torque event `σ·T < 0`;
//! * events located by bisection on the RK4 step length to adjacent
//!   floats; a turning point of the event function inside a step (its
//!   derivative changing sign from − to +) is located too, so a dip through
//!   zero and back within one step is not missed; the same for the command
//!   while stuck (an excursion past breakaway inside one step);
//! * eq. 3 at ω = 0: the arm sticks when `|T| ≤ μc + μt|T|` (a tie sticks),
//!   else it leaves in the direction of `T` if that branch accelerates it.
//!
//! The reference can also be run with faults (a coarse step without
//! turning points and with the speed event disarmed on the first step of a
//! branch, as an ODE event locator with that bug would do; or one stop
//! missed, the motion carried on through it): each test checks that such a
//! fault moves the rest position by far more than the tolerance on its
//! cases, so a plant with that fault would fail them.
//!
//! Last, the book's one-joint recipes (section 6, `COVERED`: every
//! `arm1dof` recipe with a `min_max` study in `src/cli/book.rs`'s
//! `RECIPES`, and `table2-range`) run through the command line, and every
//! final position their results files store (each case's nominal model and
//! every variant) is re-simulated by this reference from the stored command
//! and must agree to 1e-7 rad. None is left out (`NOT_COVERED` is empty).

mod common;

use equifinal::arm1dof::{Arm1Dof, Current, Voltage};
use equifinal::core::{
    Actuator, MotorConstants, OneJointOutcome, Plant, Signal, SimError, Task, TorqueLaw,
};

/// Index of each parameter in `values` (the order of `Arm1Dof::parameters`).
const MU_C: usize = 0;
const MU_V: usize = 1;
const MU_T: usize = 2;
const J: usize = 3;
const KT: usize = 4;
const N: usize = 5;

/// Required agreement of rest positions (and end-of-stroke states), rad.
const TOL: f64 = 1e-8;
/// A fault must move the rest position by more than this to count as caught.
const CAUGHT: f64 = 10.0 * TOL;
/// The task's default run-out limit, s.
const MAX_RUNOUT: f64 = 60.0;

fn sign(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

/// `x` moved by `k` floats towards +∞ (towards −∞ for negative `k`); `x ≠ 0`.
fn ulps(x: f64, k: i64) -> f64 {
    let bits = x.to_bits() as i64 + if x > 0.0 { k } else { -k };
    f64::from_bits(bits as u64)
}

/// Table I.
fn nominal() -> Vec<f64> {
    let values: Vec<f64> = Arm1Dof::default()
        .parameters()
        .iter()
        .map(|p| p.nominal)
        .collect();
    assert_eq!(values, [0.19, -0.05, 0.22, 0.17, 0.0267, 54.0], "Table I");
    values
}

/// Table I with another viscous friction (b > 0, b = 0, b < 0 on the branches).
fn with_mu_v(mu_v: f64) -> Vec<f64> {
    let mut v = nominal();
    v[MU_V] = mu_v;
    v
}

// ---------------------------------------------------------------------------
// The reference
// ---------------------------------------------------------------------------

/// Eq. 2–3 with joint torque `T = g·u − d·ω`.
#[derive(Debug, Clone, Copy)]
struct Physics {
    mu_c: f64,
    mu_v: f64,
    mu_t: f64,
    inertia: f64,
    g: f64,
    d: f64,
}

impl Physics {
    fn new(values: &[f64], law: TorqueLaw) -> Self {
        Physics {
            mu_c: values[MU_C],
            mu_v: values[MU_V],
            mu_t: values[MU_T],
            inertia: values[J],
            g: law.gain,
            d: law.damping,
        }
    }

    fn torque(&self, u: f64, omega: f64) -> f64 {
        self.g * u - self.d * omega
    }

    /// Eq. 3 at ω = 0: static friction cancels the torque (a tie sticks).
    fn holds(&self, torque: f64) -> bool {
        torque.abs() <= self.mu_c + self.mu_t * torque.abs()
    }

    /// Eq. 2 on the branch `sign ω = s`, `|T| = σ·T`.
    fn accel(&self, u: f64, omega: f64, s: f64, sigma: f64) -> f64 {
        let t = self.torque(u, omega);
        (t - self.mu_v * omega - s * (self.mu_c + self.mu_t * sigma * t)) / self.inertia
    }

    /// The direction in which the arm at rest leaves under command `u`, if
    /// it does: the stick test fails and that branch accelerates it (a tie
    /// that rounds the other way in the acceleration sticks too, so a stop
    /// never leaves on a branch that stops it again at once).
    fn leaves(&self, u: f64) -> Option<f64> {
        let t = self.torque(u, 0.0);
        if self.holds(t) {
            return None;
        }
        let s = sign(t);
        (s * self.accel(u, 0.0, s, s) > 0.0).then_some(s)
    }

    /// The command at which the arm at rest just holds, `μc/((1 − μt)·g)`.
    fn breakaway(&self) -> f64 {
        self.mu_c / ((1.0 - self.mu_t) * self.g)
    }

    /// `(a, b)` of the branch `(s, σ)` under a constant command `u`:
    /// `ω' = a + b·ω`.
    fn branch(&self, u: f64, s: f64, sigma: f64) -> (f64, f64) {
        let k = 1.0 - s * sigma * self.mu_t;
        (
            (self.g * u * k - s * self.mu_c) / self.inertia,
            -(self.d * k + self.mu_v) / self.inertia,
        )
    }
}

/// `ω(h)` from `ω0` under `ω' = a + b·ω`.
fn speed_after(a: f64, b: f64, omega0: f64, h: f64) -> f64 {
    if b == 0.0 {
        omega0 + a * h
    } else {
        omega0 + (a + b * omega0) * (b * h).exp_m1() / b
    }
}

// (Plain loops: the integration tests of this package are built without
// optimisation, and iterator adapters cost there.)
fn horner(c: &[f64], x: f64) -> f64 {
    let mut acc = 0.0;
    let mut i = c.len();
    while i > 0 {
        i -= 1;
        acc = acc * x + c[i];
    }
    acc
}

fn horner_derivative(c: &[f64], x: f64) -> f64 {
    let mut acc = 0.0;
    let mut i = c.len();
    while i > 1 {
        i -= 1;
        acc = acc * x + i as f64 * c[i];
    }
    acc
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Stuck,
    Sliding(f64),
}

/// How the reference locates its events.
#[derive(Debug, Clone, Copy)]
struct Options {
    /// RK4 step in the stroke, s.
    dt: f64,
    /// RK4 step in the run-out, s.
    dt_runout: f64,
    /// Locate turning points of the event functions inside a step.
    turning_points: bool,
    /// The speed event is armed on the first step of a branch that starts
    /// at zero speed.
    armed_at_start: bool,
    /// Miss the stop of this index (counted over the stroke and run-out):
    /// carry on through it on the same branch for [`MISSED_FOR`], as a
    /// simulation that noticed it only at its next coarse step would.
    through_stop: Option<usize>,
}

/// How long the fault `through_stop` carries on through the missed stop, s.
const MISSED_FOR: f64 = 0.01;

/// The reference proper.
const FAITHFUL: Options = Options {
    dt: 1e-5,
    dt_runout: 1e-4,
    turning_points: true,
    armed_at_start: true,
    through_stop: None,
};

/// An event locator with the ODE integrator's bug: coarse steps (10 ms, an
/// adaptive integrator's step in smooth motion), only the sign at a step's
/// end, and no speed event on the first step of a branch that starts at
/// zero speed.
const NAIVE: Options = Options {
    dt: 1e-2,
    dt_runout: 1e-2,
    turning_points: false,
    armed_at_start: false,
    through_stop: None,
};

/// Events the reference met.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Events {
    /// The arm broke away from rest.
    breakaways: usize,
    /// The speed reached zero and the arm stuck.
    sticks: usize,
    /// The speed reached zero and the arm went on the other way.
    reversals: usize,
    /// The torque changed sign while moving.
    torque_crossings: usize,
    /// Stops located at a turning point inside a step (the speed at both
    /// ends of the step positive).
    dips: usize,
}

impl Events {
    fn stops(&self) -> usize {
        self.sticks + self.reversals
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RefError {
    Runaway,
    NoRest,
}

#[derive(Debug, Clone, Copy)]
struct RefOutcome {
    end_of_stroke: (f64, f64),
    rest_position: f64,
    stroke_events: Events,
}

/// The reference's state while it runs.
struct Sim {
    p: Physics,
    opt: Options,
    theta: f64,
    omega: f64,
    motion: Motion,
    /// The torque's sign on the far side of a located crossing, for the
    /// next step while T is zero to rounding.
    pinned: Option<f64>,
    /// On the first step of a branch that started at zero speed.
    fresh: bool,
    /// Carrying on through a missed stop (fault) until `missed_until`.
    missed: bool,
    missed_until: f64,
    /// Time at the start of the current piece, s.
    time0: f64,
    stops_seen: usize,
    ev: Events,
}

/// Where an event function first reaches zero inside `(0, h]`: `f ≤ 0`
/// (or `f < 0` with `strict`). `slope0` is its time derivative at the
/// step's start, `end` its value and derivative at `h`, and `f` gives both
/// at any step length inside. With `turning_points`, a minimum of `f`
/// inside the step (its derivative going from − to +) is located by
/// bisection and tested as well. Returns the step length at the event and
/// whether it was found at a turning point only.
fn first_fall(
    slope0: f64,
    end: (f64, f64),
    f: impl Fn(f64) -> (f64, f64),
    h: f64,
    strict: bool,
    turning_points: bool,
) -> Option<(f64, bool)> {
    let hit = |v: f64| if strict { v < 0.0 } else { v <= 0.0 };
    let (f1, d1) = end;
    let mut upper = None;
    let mut dip = false;
    if turning_points && slope0 < 0.0 && d1 > 0.0 {
        let (mut lo, mut hi) = (0.0_f64, h);
        loop {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if f(mid).1 < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        for x in [lo, hi] {
            if x > 0.0 && hit(f(x).0) {
                upper = Some(x);
                dip = !hit(f1);
                break;
            }
        }
    }
    if upper.is_none() && hit(f1) {
        upper = Some(h);
    }
    let upper = upper?;
    // The first crossing in (0, upper]: the function is monotone between
    // its start (or the maximum after a zero-speed start) and there.
    let (mut lo, mut hi) = (0.0_f64, upper);
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if hit(f(mid).0) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some((hi, dip))
}

impl Sim {
    fn new(p: Physics, opt: Options, start: f64) -> Self {
        Sim {
            p,
            opt,
            theta: start,
            omega: 0.0,
            motion: Motion::Stuck,
            pinned: None,
            fresh: false,
            missed: false,
            missed_until: 0.0,
            time0: 0.0,
            stops_seen: 0,
            ev: Events::default(),
        }
    }

    /// One RK4 step of length `h` from local time `tau` on branch (s, σ)
    /// under command `c`, from the current state.
    fn rk4(&self, c: &[f64], tau: f64, h: f64, s: f64, sigma: f64) -> (f64, f64) {
        let p = &self.p;
        let (u0, um, u1) = if c.len() == 1 {
            (c[0], c[0], c[0])
        } else {
            (horner(c, tau), horner(c, tau + 0.5 * h), horner(c, tau + h))
        };
        let (th, w) = (self.theta, self.omega);
        let k1 = p.accel(u0, w, s, sigma);
        let k2 = p.accel(um, w + 0.5 * h * k1, s, sigma);
        let k3 = p.accel(um, w + 0.5 * h * k2, s, sigma);
        let k4 = p.accel(u1, w + h * k3, s, sigma);
        (
            th + h / 6.0 * (w + 2.0 * (w + 0.5 * h * k1) + 2.0 * (w + 0.5 * h * k2) + (w + h * k3)),
            w + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4),
        )
    }

    /// The torque's sign to integrate with from local time `tau`.
    fn sigma(&self, c: &[f64], tau: f64, s: f64) -> f64 {
        let p = &self.p;
        let u = horner(c, tau);
        let t = p.torque(u, self.omega);
        let scale = p.g * u.abs() + p.d * self.omega.abs();
        if t.abs() > 1e-12 * scale {
            return sign(t);
        }
        if let Some(sigma) = self.pinned {
            return sigma;
        }
        // T = 0: the sign of T' = g u' − d ω' (ω' is the same on both
        // branches where T = 0).
        let slope = p.g * horner_derivative(c, tau) - p.d * p.accel(u, self.omega, s, 1.0);
        if slope != 0.0 { sign(slope) } else { 1.0 }
    }

    /// The first local time in `[from, len]` at which the arm at rest
    /// leaves under command `c`, and its direction.
    fn breakaway(&self, c: &[f64], from: f64, len: f64) -> Option<(f64, f64)> {
        let leaves = |x: f64| self.p.leaves(horner(c, x));
        if let Some(s) = leaves(from) {
            return Some((from, s));
        }
        if c[1..].iter().all(|&x| x == 0.0) {
            return None;
        }
        let dt = self.opt.dt;
        let mut a = from;
        while a < len {
            let last = len - a <= dt * (1.0 + 1e-9);
            let b = if last { len } else { a + dt };
            let mut hit = None;
            if self.opt.turning_points {
                let (da, db) = (horner_derivative(c, a), horner_derivative(c, b));
                if da * db < 0.0 {
                    // An extremum of the command inside: test it too.
                    let (mut lo, mut hi) = (a, b);
                    loop {
                        let mid = 0.5 * (lo + hi);
                        if mid <= lo || mid >= hi {
                            break;
                        }
                        if horner_derivative(c, mid) * da > 0.0 {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                    }
                    if leaves(lo).is_some() {
                        hit = Some(lo);
                    }
                }
            }
            if hit.is_none() && leaves(b).is_some() {
                hit = Some(b);
            }
            if let Some(x) = hit {
                // The command is monotone on [a, x]: bisect the first float.
                let (mut lo, mut hi) = (a, x);
                loop {
                    let mid = 0.5 * (lo + hi);
                    if mid <= lo || mid >= hi {
                        break;
                    }
                    if leaves(mid).is_some() {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return leaves(hi).map(|s| (hi, s));
            }
            a = b;
        }
        None
    }

    /// The speed reached zero at command value `u`: stick, or leave the
    /// other way (or, with the fault, carry on as if nothing happened).
    fn stop(&mut self, u: f64, tau: f64) {
        let k = self.stops_seen;
        self.stops_seen += 1;
        if self.opt.through_stop == Some(k) {
            self.missed = true;
            self.missed_until = self.time0 + tau + MISSED_FOR;
            return;
        }
        let Motion::Sliding(s) = self.motion else {
            unreachable!("only a moving arm stops")
        };
        self.omega = 0.0;
        self.pinned = None;
        match self.p.leaves(u) {
            None => {
                self.motion = Motion::Stuck;
                self.ev.sticks += 1;
            }
            Some(s2) => {
                self.motion = Motion::Sliding(s2);
                self.fresh = true;
                if s2 != s {
                    self.ev.reversals += 1;
                } else {
                    self.ev.sticks += 1;
                }
            }
        }
    }

    /// Advances through one piece of command `c` (local time `0..len`) with
    /// RK4 steps of at most `dt`.
    fn piece(&mut self, c: &[f64], len: f64, dt: f64) {
        let mut tau = 0.0;
        let mut events = 0;
        loop {
            if self.motion == Motion::Stuck {
                match self.breakaway(c, tau, len) {
                    None => return,
                    Some((tb, s0)) => {
                        tau = tb;
                        self.omega = 0.0;
                        self.motion = Motion::Sliding(s0);
                        self.fresh = true;
                        self.pinned = None;
                        self.ev.breakaways += 1;
                    }
                }
            }
            if self.missed && self.time0 + tau >= self.missed_until {
                // A simulation that missed a stop carries on, when it
                // notices, in the direction its speed has taken.
                self.missed = false;
                self.fresh = false;
                self.motion = Motion::Sliding(sign(self.omega));
            }
            let Motion::Sliding(s) = self.motion else {
                unreachable!()
            };
            if tau >= len {
                return;
            }
            let p = self.p;
            let u0 = horner(c, tau);
            let sigma = self.sigma(c, tau, s);
            if !self.missed && s * self.omega <= 0.0 && s * p.accel(u0, self.omega, s, sigma) <= 0.0
            {
                // At zero speed and not pushed on: a stop, now.
                events += 1;
                assert!(
                    events < 100_000,
                    "the reference makes no progress at {tau} in {c:?}"
                );
                self.stop(u0, tau);
                continue;
            }
            let last = len - tau <= dt * (1.0 + 1e-9);
            let h = if last { len - tau } else { dt };
            let at = |x: f64| {
                let (_, w) = self.rk4(c, tau, x, s, sigma);
                let (u, du) = (horner(c, tau + x), horner_derivative(c, tau + x));
                (w, u, du, p.accel(u, w, s, sigma))
            };
            let (th1, w1) = self.rk4(c, tau, h, s, sigma);
            let (u1, du1) = (horner(c, tau + h), horner_derivative(c, tau + h));
            let a1 = p.accel(u1, w1, s, sigma);
            let a0 = p.accel(u0, self.omega, s, sigma);
            let du0 = horner_derivative(c, tau);
            let tp = self.opt.turning_points;
            let speed = if self.missed || (self.fresh && !self.opt.armed_at_start) {
                None
            } else {
                first_fall(
                    s * a0,
                    (s * w1, s * a1),
                    |x| {
                        let (w, _, _, a) = at(x);
                        (s * w, s * a)
                    },
                    h,
                    false,
                    tp,
                )
            };
            let torque_fn = |w: f64, u: f64, du: f64, a: f64| {
                (sigma * p.torque(u, w), sigma * (p.g * du - p.d * a))
            };
            let torque = first_fall(
                torque_fn(self.omega, u0, du0, a0).1,
                torque_fn(w1, u1, du1, a1),
                |x| {
                    let (w, u, du, a) = at(x);
                    torque_fn(w, u, du, a)
                },
                h,
                true,
                tp,
            );
            let event = match (speed, torque) {
                (Some((xs, dip)), Some((xt, _))) if xs <= xt => Some((xs, true, dip)),
                (_, Some((xt, _))) => Some((xt, false, false)),
                (Some((xs, dip)), None) => Some((xs, true, dip)),
                (None, None) => None,
            };
            let Some((x, is_stop, dip)) = event else {
                (self.theta, self.omega) = (th1, w1);
                tau = if last { len } else { tau + h };
                self.fresh = false;
                self.pinned = None;
                continue;
            };
            (self.theta, self.omega) = self.rk4(c, tau, x, s, sigma);
            tau = if last && x == h { len } else { tau + x };
            events += 1;
            assert!(
                events < 100_000,
                "the reference makes no progress at {tau} in {c:?}"
            );
            if is_stop {
                self.ev.dips += usize::from(dip);
                self.stop(horner(c, tau), tau);
            } else {
                self.ev.torque_crossings += 1;
                self.pinned = Some(-sigma);
                self.fresh = false;
            }
        }
    }
}

/// The reference run of `signal` from rest at `start`: the stroke under
/// `stroke`'s torque law, the run-out at zero command under `runout`'s.
fn reference(
    stroke: Physics,
    runout: Physics,
    signal: &Signal,
    start: f64,
    opt: Options,
) -> Result<RefOutcome, RefError> {
    let mut sim = Sim::new(stroke, opt, start);
    for k in 0..signal.pieces() {
        let len = signal.breaks[k + 1] - signal.breaks[k];
        sim.time0 = signal.breaks[k];
        sim.piece(signal.piece(k), len, opt.dt);
    }
    let end_of_stroke = (sim.theta, sim.omega);
    let stroke_events = sim.ev;
    sim.p = runout;
    let zero = [0.0];
    let mut t = 0.0;
    loop {
        match sim.motion {
            Motion::Stuck if !sim.missed => {
                return Ok(RefOutcome {
                    end_of_stroke,
                    rest_position: sim.theta,
                    stroke_events,
                });
            }
            Motion::Sliding(s) if !sim.missed => {
                // Constant command: a branch that does not decelerate the
                // arm never will.
                let sigma = sign(runout.torque(0.0, sim.omega));
                if s * sim.omega > 0.0 && s * runout.accel(0.0, sim.omega, s, sigma) >= 0.0 {
                    return Err(RefError::Runaway);
                }
            }
            _ => {}
        }
        if t >= MAX_RUNOUT {
            return Err(RefError::NoRest);
        }
        sim.time0 = signal.duration() + t;
        sim.piece(&zero, 1.0, opt.dt_runout);
        t += 1.0;
    }
}

// ---------------------------------------------------------------------------
// Cases and the comparison
// ---------------------------------------------------------------------------

#[derive(Debug, Clone, Copy)]
enum Drive {
    Current,
    Voltage,
}

impl Drive {
    fn actuator(self) -> Box<dyn Actuator> {
        match self {
            Drive::Current => Box::new(Current::default()),
            Drive::Voltage => Box::new(Voltage::default()),
        }
    }

    fn motor(values: &[f64]) -> MotorConstants {
        MotorConstants {
            torque_constant: values[KT],
            gear_ratio: values[N],
        }
    }

    /// The stroke's and the run-out's physics.
    fn physics(self, values: &[f64]) -> (Physics, Physics) {
        let a = self.actuator();
        let m = Drive::motor(values);
        (
            Physics::new(values, a.torque_law(&m)),
            Physics::new(values, a.runout_torque_law(&m)),
        )
    }
}

#[derive(Debug, Clone)]
struct Case {
    name: String,
    values: Vec<f64>,
    drive: Drive,
    signal: Signal,
}

/// A signal of pieces `(length, coefficients)` (lowest power first, padded
/// to the longest), holding zero after the stroke.
fn signal(pieces: &[(f64, Vec<f64>)]) -> Signal {
    let order = pieces.iter().map(|(_, c)| c.len()).max().unwrap_or(1);
    let mut s = Signal::piecewise_constant(1.0, &[0.0]);
    s.order = order;
    s.breaks = vec![0.0];
    s.coefficients.clear();
    for (len, c) in pieces {
        let t = s.breaks.last().unwrap() + len;
        s.breaks.push(t);
        s.coefficients.extend(c);
        s.coefficients
            .extend(std::iter::repeat_n(0.0, order - c.len()));
    }
    assert!(s.is_consistent(), "{s:?}");
    s
}

/// A piecewise-constant signal of `(length, level)` pieces.
fn steps(pieces: &[(f64, f64)]) -> Signal {
    signal(
        &pieces
            .iter()
            .map(|&(len, u)| (len, vec![u]))
            .collect::<Vec<_>>(),
    )
}

fn task(signal: &Signal) -> Task {
    Task {
        stroke_time: signal.duration(),
        ..Task::default()
    }
}

/// What one case gave: the plant's worst disagreement with the reference,
/// the reference's events, and how far the faults moved the rest position.
#[derive(Debug, Clone)]
struct Report {
    name: String,
    /// Largest |plant − reference| over the rest position and the state at
    /// the end of the stroke, over the plant's entry points.
    diff: f64,
    rest: Option<f64>,
    events: Events,
    /// |Δ rest| when the reference misses its first stop (∞ if it fails or
    /// comes to rest otherwise).
    missed_first_stop: f64,
    /// |Δ rest| under the naive event locator.
    naive: f64,
}

fn rest_of(r: &Result<RefOutcome, RefError>) -> Result<f64, RefError> {
    r.map(|o| o.rest_position)
}

/// How far `opt` moves the reference's rest position away from `want`.
fn deviation(case: &Case, opt: Options, want: &Result<RefOutcome, RefError>) -> f64 {
    let (stroke, runout) = case.drive.physics(&case.values);
    let got = reference(stroke, runout, &case.signal, 0.0, opt);
    match (rest_of(&got), rest_of(want)) {
        (Ok(a), Ok(b)) => (a - b).abs(),
        (Err(a), Err(b)) if a == b => 0.0,
        _ => f64::INFINITY,
    }
}

/// Runs the plant (three entry points: `simulate_one_joint`,
/// `simulate_with_gradient` and `simulate_one_joint_each` of two sets) and
/// the reference on `case`, and the reference with its faults.
fn compare(case: &Case) -> Report {
    let plant = Arm1Dof::default();
    let actuator = case.drive.actuator();
    let (stroke, runout) = case.drive.physics(&case.values);
    let signal = &case.signal;
    let task = task(signal);
    let want = reference(stroke, runout, signal, 0.0, FAITHFUL);
    let ctx = || format!("{}: {:?} {:?}", case.name, case.drive, signal);

    let got = plant.simulate_one_joint(&case.values, actuator.as_ref(), signal, &task);
    let with_gradient = plant
        .simulate_with_gradient(&case.values, actuator.as_ref(), signal, &task)
        .map(|o| o.expect("the arm gives gradients").0);
    let mut each = vec![OneJointOutcome::default(); 2];
    let twice: Vec<f64> = case.values.iter().chain(&case.values).copied().collect();
    let each_result =
        plant.simulate_one_joint_each(&twice, actuator.as_ref(), signal, &task, &mut each);

    let mut diff = 0.0_f64;
    let mut rest = None;
    match (&got, &want) {
        (Ok(o), Ok(w)) => {
            let g = with_gradient.unwrap_or_else(|e| panic!("{}: with gradient {e}", ctx()));
            each_result.unwrap_or_else(|e| panic!("{}: each {e:?}", ctx()));
            let rests = [
                o.rest_position,
                g.rest_position[0],
                each[0].rest_position,
                each[1].rest_position,
            ];
            let ends = [
                o.end_of_stroke,
                (g.end_of_stroke.position[0], g.end_of_stroke.speed[0]),
                each[0].end_of_stroke,
                each[1].end_of_stroke,
            ];
            for (r, e) in rests.iter().zip(&ends) {
                diff = diff
                    .max((r - w.rest_position).abs())
                    .max((e.0 - w.end_of_stroke.0).abs())
                    .max((e.1 - w.end_of_stroke.1).abs());
            }
            assert!(
                diff <= TOL,
                "{}\nplant rest {rests:?}, end of stroke {ends:?}\nreference {w:?}\n|Δ| = {diff:.3e}",
                ctx()
            );
            rest = Some(o.rest_position);
        }
        (Err(SimError::Runaway { .. }), Err(RefError::Runaway))
        | (Err(SimError::NoRest { .. }), Err(RefError::NoRest)) => {}
        (got, want) => panic!("{}\nplant {got:?}\nreference {want:?}", ctx()),
    }
    let events = want.map(|w| w.stroke_events).unwrap_or_default();
    // (The stroke's step must be the reference's, so that the stops are
    // the same; the run-out's need not.)
    let missed_first_stop = deviation(
        case,
        Options {
            dt_runout: 1e-3,
            through_stop: Some(0),
            ..FAITHFUL
        },
        &want,
    );
    let naive = deviation(case, NAIVE, &want);
    Report {
        name: case.name.clone(),
        diff,
        rest,
        events,
        missed_first_stop,
        naive,
    }
}

fn run_all(cases: &[Case]) -> Vec<Report> {
    std::thread::scope(|scope| {
        let chunks: Vec<_> = cases
            .chunks(cases.len().div_ceil(2).max(1))
            .map(|chunk| scope.spawn(move || chunk.iter().map(compare).collect::<Vec<_>>()))
            .collect();
        chunks
            .into_iter()
            .flat_map(|h| h.join().expect("a comparison panicked"))
            .collect()
    })
}

fn summarise(what: &str, reports: &[Report]) {
    let worst = reports.iter().map(|r| r.diff).fold(0.0, f64::max);
    let caught = reports
        .iter()
        .filter(|r| r.missed_first_stop > CAUGHT)
        .count();
    let naive = reports.iter().filter(|r| r.naive > CAUGHT).count();
    eprintln!(
        "{what}: {} cases, worst |plant − reference| = {worst:.3e} rad; a missed first stop \
         caught in {caught}, the naive locator in {naive}",
        reports.len()
    );
    for r in reports {
        eprintln!(
            "  {:<48} |Δ| {:.2e}  rest {:>14}  {:?}  missed stop {:.1e}  naive {:.1e}",
            r.name,
            r.diff,
            r.rest.map_or("error".to_string(), |x| format!("{x:.9}")),
            r.events,
            r.missed_first_stop,
            r.naive
        );
    }
}

/// Every case with a stop in the stroke is sensitive to missing it, but
/// those tagged `[pushed on]`: a stop followed at once by a breakaway the
/// same way (a stop at a piece's end whose next command pushes on past
/// breakaway) is, to first order, no stop at all.
fn assert_stops_matter(reports: &[Report]) {
    let bad: Vec<String> = reports
        .iter()
        .filter(|r| {
            r.events.stops() > 0 && !r.name.contains("[pushed on]") && r.missed_first_stop <= CAUGHT
        })
        .map(|r| format!("{}: {:.2e}", r.name, r.missed_first_stop))
        .collect();
    assert!(
        bad.is_empty(),
        "missing the first stop moves the rest position by less than {CAUGHT:e} in {} cases:\n{}",
        bad.len(),
        bad.join("\n")
    );
}

// ---------------------------------------------------------------------------
// Constructions
// ---------------------------------------------------------------------------

/// The speed after `h` seconds at constant command `u > 0` from rest
/// (moving forward with positive torque throughout).
fn speed_from_rest(p: &Physics, u: f64, h: f64) -> f64 {
    let (a, b) = p.branch(u, 1.0, 1.0);
    assert!(a > 0.0, "u = {u} does not break away");
    let w = speed_after(a, b, 0.0, h);
    assert!(p.torque(u, w) > 0.0, "the torque changes sign");
    w
}

/// The constant command under which the arm, moving forward at `omega0`,
/// stops exactly `h` seconds later (to rounding), with negative torque.
fn command_stopping_after(p: &Physics, omega0: f64, h: f64) -> f64 {
    let (s, sigma) = (1.0, -1.0);
    let k = 1.0 - s * sigma * p.mu_t;
    let b = -(p.d * k + p.mu_v) / p.inertia;
    // ω(h) = 0 from ω0 under ω' = a + b ω: a = b ω0 / (e^{−bh} − 1).
    let a = if b == 0.0 {
        -omega0 / h
    } else {
        b * omega0 / (-b * h).exp_m1()
    };
    let u = (a * p.inertia + s * p.mu_c) / (p.g * k);
    assert!(u < 0.0, "the braking command {u} must be negative");
    let (a2, b2) = p.branch(u, s, sigma);
    assert!((a2 - a).abs() <= 1e-12 * a.abs() && b2 == b);
    u
}

/// The command (coefficients in local time) under which the arm moving
/// forward with positive torque follows the speed polynomial `w`:
/// `J ω' = (1 − μt)(g u − d ω) − μc − μv ω`.
fn command_for_speed(p: &Physics, w: &[f64]) -> Vec<f64> {
    let k = (1.0 - p.mu_t) * p.g;
    let mut u: Vec<f64> = w.iter().map(|&wj| (p.mu_v / k + p.d / p.g) * wj).collect();
    for j in 0..w.len() - 1 {
        u[j] += p.inertia * (j + 1) as f64 * w[j + 1] / k;
    }
    u[0] += p.mu_c / k;
    u
}

/// Asserts that the command `c` stays positive on `[0, len]` (so the
/// designed branch, positive torque, is the one the arm is on).
fn assert_positive(c: &[f64], len: f64, what: &str) {
    for i in 0..=1000 {
        let x = len * i as f64 / 1000.0;
        assert!(horner(c, x) > 0.0, "{what}: command {c:?} ≤ 0 at {x}");
    }
}

/// The speed polynomial with a local minimum `omega_min` at `tau_m`, the
/// value `omega0` at 0 and the cubic coefficient `q`:
/// `ω = ω_m + k (τ − τm)² + q (τ − τm)³`, expanded in powers of τ.
fn dip(omega0: f64, omega_min: f64, tau_m: f64, q: f64) -> Vec<f64> {
    let k = (omega0 - omega_min + q * tau_m.powi(3)) / (tau_m * tau_m);
    assert!(k > 0.0);
    vec![
        omega_min + k * tau_m * tau_m - q * tau_m.powi(3),
        -2.0 * k * tau_m + 3.0 * q * tau_m * tau_m,
        k - 3.0 * q * tau_m,
        q,
    ]
}

/// A push from rest at `push` to about `0.2·τm` rad/s, then a cubic piece
/// of length `len` along which the speed falls to a minimum `−depth` at
/// `τm = at·len` and rises again (positive torque throughout), then a push
/// and zero: the speed dips through zero (depth > 0) or not (depth < 0)
/// within one piece.
fn dip_signal(p: &Physics, push: f64, len: f64, at: f64, depth: f64) -> Signal {
    let tau_m = at * len;
    let (a, _) = p.branch(push, 1.0, 1.0);
    let h = 0.2 * tau_m / a;
    let w0 = speed_from_rest(p, push, h);
    // A cubic term, small enough to keep the one minimum.
    let q = 0.3 * (w0 + depth.abs()) / len.powi(3);
    let c = command_for_speed(p, &dip(w0, -depth, tau_m, q));
    assert_positive(&c, len, "dip");
    signal(&[
        (h, vec![push]),
        (len, c),
        (0.1, vec![push]),
        (0.05, vec![0.0]),
    ])
}

// ---------------------------------------------------------------------------
// 1. A reversal a very short time after breakaway
// ---------------------------------------------------------------------------

#[test]
fn reversal_right_after_breakaway() {
    let mut cases = Vec::new();
    for (label, values) in [
        ("nominal", nominal()),
        ("mu_v = +0.05", with_mu_v(0.05)),
        ("mu_v = 0", with_mu_v(0.0)),
    ] {
        let (p, _) = Drive::Current.physics(&values);
        let u_b = p.breakaway();
        for above in [1e-9, 1e-3, 0.5] {
            for first in [1e-6, 1e-4, 3e-4, 1e-3] {
                for (reverse, back) in [(-2.0, 1e-4), (-1.5 * u_b, 1e-3), (-2.0, 1e-3)] {
                    cases.push(Case {
                        name: format!(
                            "{label}: +{above:e} for {first:e}, {reverse:.3} for {back:e}"
                        ),
                        values: values.clone(),
                        drive: Drive::Current,
                        signal: steps(&[
                            (first, u_b * (1.0 + above)),
                            (back, reverse),
                            (0.05, -0.5 * u_b),
                            (0.1, 1.0),
                            (0.05, 0.0),
                        ]),
                    });
                }
            }
        }
        // Chattering: alternating strong and just-above-breakaway pushes of
        // 1e-4 s, each a stop and a reversal.
        for level in [2.0, 1.01 * u_b] {
            let pieces: Vec<(f64, f64)> = (0..40)
                .map(|k| (1e-4, if k % 2 == 0 { level } else { -level }))
                .chain([(0.05, 0.6)])
                .collect();
            cases.push(Case {
                name: format!("{label}: chatter ±{level:.4}"),
                values: values.clone(),
                drive: Drive::Current,
                signal: steps(&pieces),
            });
        }
    }
    // The voltage drive: torque crossings as well.
    let values = nominal();
    let (p, _) = Drive::Voltage.physics(&values);
    let v_b = p.breakaway();
    for first in [1e-4, 1e-3] {
        for reverse in [-6.0, -1.5 * v_b, 24.0] {
            cases.push(Case {
                name: format!("voltage: +1e-3 for {first:e}, {reverse:.3}"),
                values: values.clone(),
                drive: Drive::Voltage,
                signal: steps(&[
                    (first, v_b * 1.001),
                    (1e-3, reverse),
                    (0.05, -0.5 * v_b),
                    (0.1, 3.0),
                ]),
            });
        }
    }
    let reports = run_all(&cases);
    summarise("reversal right after breakaway", &reports);
    for r in &reports {
        assert!(r.events.breakaways >= 1, "{}: {:?}", r.name, r.events);
    }
    // Nearly all reverse at once after the breakaway: every current-drive
    // case does; of the voltage drive's, the 24 V pulse pushes on the way
    // the arm goes, which then stops only in the run-out.
    let reversing = reports.iter().filter(|r| r.events.reversals >= 1).count();
    assert!(reversing * 10 >= reports.len() * 9, "{reversing}");
    for r in reports.iter().filter(|r| !r.name.starts_with("voltage")) {
        assert!(r.events.reversals >= 1, "{}: {:?}", r.name, r.events);
    }
    assert_stops_matter(&reports);
}

// ---------------------------------------------------------------------------
// 2. A stop at a tie: the torque at rest exactly at the breakaway limit
// ---------------------------------------------------------------------------

#[test]
fn stop_at_a_breakaway_tie() {
    let mut cases = Vec::new();
    for (label, values) in [
        ("nominal", nominal()),
        ("mu_v = +0.05", with_mu_v(0.05)),
        ("mu_v = 0", with_mu_v(0.0)),
    ] {
        for drive in [Drive::Current, Drive::Voltage] {
            let (p, _) = drive.physics(&values);
            let u_b = p.breakaway();
            let push = if let Drive::Voltage = drive { 4.0 } else { 1.0 };
            for k in -2..=2 {
                let tie = ulps(u_b, k);
                // Backwards, then held at the tie: decelerates, stops, holds.
                cases.push(Case {
                    name: format!("{label} {drive:?}: backwards, then tie {k:+} ulp"),
                    values: values.clone(),
                    drive,
                    signal: steps(&[(0.1, -push), (0.4, tie), (0.1, 0.0)]),
                });
                // The tie as the last piece: the stroke ends stuck on it.
                cases.push(Case {
                    name: format!("{label} {drive:?}: tie {k:+} ulp to the end"),
                    values: values.clone(),
                    drive,
                    signal: steps(&[(0.1, push), (0.5, -tie)]),
                });
                // The tie held from rest, then a push past it by the same few
                // ulps and the tie again.
                cases.push(Case {
                    name: format!("{label} {drive:?}: tie from rest {k:+} ulp"),
                    values: values.clone(),
                    drive,
                    signal: steps(&[(0.1, tie), (0.1, ulps(tie, 4)), (0.2, -tie), (0.1, push)]),
                });
            }
        }
    }
    // A tie at the end of a piece: backwards under the tie, stopping
    // exactly at its end (current drive, constructed), then the tie again
    // or a little less.
    for (label, values) in [("nominal", nominal()), ("mu_v = +0.05", with_mu_v(0.05))] {
        let (p, _) = Drive::Current.physics(&values);
        let u_b = p.breakaway();
        // Forward at w1, then −u_b (σ = −1): ω' = a + b ω reaches zero
        // after ln(a/(a + b w1))/b, the piece's length; at the stop the
        // torque at rest is the tie −g·u_b.
        let w1 = speed_from_rest(&p, 1.0, 0.05);
        let (a, b) = p.branch(-u_b, 1.0, -1.0);
        let stop_after = if b == 0.0 {
            -w1 / a
        } else {
            (a / (a + b * w1)).ln() / b
        };
        for next in [u_b, 0.999 * u_b, -u_b, 0.0] {
            // (Then −next: −u_b the same tie again, +u_b the tie the way
            // the arm went.)
            let tag = if next < 0.0 { " [pushed on]" } else { "" };
            cases.push(Case {
                name: format!(
                    "{label}: stop at a tie at a piece end, then {:.4}{tag}",
                    -next
                ),
                values: values.clone(),
                drive: Drive::Current,
                signal: steps(&[(0.05, 1.0), (stop_after, -u_b), (0.2, -next), (0.05, 0.0)]),
            });
        }
    }
    let reports = run_all(&cases);
    summarise("stop at a breakaway tie", &reports);
    for r in &reports {
        let e = r.events;
        if r.name.contains("tie from rest") {
            // Nothing moves past the tie by so few ulps until the push.
            assert!(e.breakaways >= 1, "{}: {e:?}", r.name);
        } else {
            assert!(e.stops() >= 1, "{}: {e:?}", r.name);
        }
    }
    assert_stops_matter(&reports);

    // With μc = 0 the breakaway limit is zero: the zero command of the
    // run-out is itself a tie, which holds only at rest, and a moving arm
    // with μv > 0 approaches rest without reaching it: no rest in either.
    let mut values = with_mu_v(0.05);
    values[MU_C] = 0.0;
    let case = Case {
        name: "mu_c = 0".into(),
        values,
        drive: Drive::Current,
        signal: steps(&[(0.1, 0.0), (0.1, 1e-3), (0.1, 0.0)]),
    };
    let r = compare(&case);
    assert!(r.rest.is_none(), "{r:?}");
}

// ---------------------------------------------------------------------------
// 3. A breakaway followed at once by a stop
// ---------------------------------------------------------------------------

#[test]
fn breakaway_then_immediate_stop() {
    let mut cases = Vec::new();
    for (label, values) in [
        ("nominal", nominal()),
        ("mu_v = +0.05", with_mu_v(0.05)),
        ("mu_v = 0", with_mu_v(0.0)),
    ] {
        let (p, _) = Drive::Current.physics(&values);
        let u_b = p.breakaway();
        for above in [1e-9, 1e-3, 1.0, 10.0] {
            for first in [1e-9, 1e-6, 1e-4, 1e-3] {
                // (At 0.9 u_b the arm may creep on through the piece.)
                for next in [0.0, 0.5 * u_b, -0.5 * u_b, -u_b, 0.9 * u_b] {
                    let tag = if next > 0.5 * u_b { " [creeps]" } else { "" };
                    cases.push(Case {
                        name: format!("{label}: {above:e} over for {first:e}, then {next:.4}{tag}"),
                        values: values.clone(),
                        drive: Drive::Current,
                        signal: steps(&[(first, u_b * (1.0 + above)), (0.1, next), (0.05, 0.8)]),
                    });
                }
            }
        }
        // Inside one cubic piece: the command rises just past breakaway
        // and falls back (breakaway at a root, the stop within the piece),
        // and one that breaks away at the piece's start and stops
        // 4.5e-4..4.5e-3 s later (the speed event of a zero-speed start).
        for excess in [1e-2, 1e-4, 1e-6] {
            for half_width in [1e-2, 1e-3, 1e-4] {
                // u = u_b (1 + excess) − K (τ − τ0)² + small cubic on a
                // piece of 4·half_width, past breakaway for about
                // 2·half_width around τ0 and down to u_b (1 − 3 excess) at
                // its ends.
                let len = 4.0 * half_width;
                let tau0 = 0.5 * len;
                let kk = u_b * excess / (half_width * half_width);
                let c = vec![
                    u_b * (1.0 + excess) - kk * tau0 * tau0,
                    2.0 * kk * tau0,
                    -kk,
                    0.1 * u_b * excess / len.powi(3),
                ];
                assert!(
                    p.leaves(horner(&c, 0.0)).is_none() && p.leaves(horner(&c, tau0)).is_some()
                );
                cases.push(Case {
                    name: format!("{label}: spline bump {excess:e} for {half_width:e}"),
                    values: values.clone(),
                    drive: Drive::Current,
                    signal: signal(&[
                        (0.01, vec![0.0]),
                        (len, c),
                        (0.05, vec![0.0]),
                        (0.05, vec![0.8]),
                    ]),
                });
            }
        }
        for len in [1e-2, 3e-3, 1e-3] {
            // u = 2 u_b (1 − τ/len)³: the arm leaves at the piece's start
            // (at zero speed), the command drops below breakaway at
            // 0.21 len and the speed is back to zero at about 0.45 len,
            // within one step of a coarse integrator; then it holds.
            let x = -1.0 / len;
            let c = vec![
                2.0 * u_b,
                6.0 * u_b * x,
                6.0 * u_b * x * x,
                2.0 * u_b * x * x * x,
            ];
            cases.push(Case {
                name: format!("{label}: spline leaves at its start, len {len:e}"),
                values: values.clone(),
                drive: Drive::Current,
                signal: signal(&[(0.02, vec![0.0]), (len, c), (0.05, vec![0.5 * u_b])]),
            });
        }
    }
    let reports = run_all(&cases);
    summarise("breakaway then immediate stop", &reports);
    for r in &reports {
        let e = r.events;
        assert!(
            e.breakaways >= 1 && (e.stops() >= 1 || r.name.contains("[creeps]")),
            "{}: {e:?}",
            r.name
        );
    }
    assert_stops_matter(&reports);
    // The zero-speed starts that stop within a coarse step are exactly
    // what an event locator with the ODE's bug misses.
    for r in reports
        .iter()
        .filter(|r| r.name.contains("leaves at its start"))
    {
        assert!(r.naive > CAUGHT, "{}: naive only {:.2e}", r.name, r.naive);
    }
}

// ---------------------------------------------------------------------------
// 4. A stop exactly at a piece boundary
// ---------------------------------------------------------------------------

#[test]
fn stop_exactly_at_a_piece_boundary() {
    let mut cases = Vec::new();
    for (label, values) in [
        ("nominal", nominal()),
        ("mu_v = +0.05", with_mu_v(0.05)),
        ("mu_v = 0", with_mu_v(0.0)),
    ] {
        for drive in [Drive::Current, Drive::Voltage] {
            let (p, _) = drive.physics(&values);
            let u_b = p.breakaway();
            let (push, h_a, h_b) = match drive {
                Drive::Current => (1.0, 0.05, 0.03),
                Drive::Voltage => (3.0, 0.05, 0.01),
            };
            let w1 = speed_from_rest(&p, push, h_a);
            let brake = command_stopping_after(&p, w1, h_b);
            for k in [-3, -1, 0, 1, 3] {
                for next in [
                    0.0,
                    2.0 * push,
                    -2.0 * push,
                    u_b,
                    -u_b,
                    0.5 * u_b,
                    1.5 * u_b,
                ] {
                    let tag = if next >= u_b { " [pushed on]" } else { "" };
                    cases.push(Case {
                        name: format!("{label} {drive:?}: brake {k:+} ulp, then {next:.4}{tag}"),
                        values: values.clone(),
                        drive,
                        signal: steps(&[
                            (h_a, push),
                            (h_b, ulps(brake, k)),
                            (0.05, next),
                            (0.05, -0.3 * push),
                        ]),
                    });
                }
            }
            // The stop at the very end of the stroke (in the stroke or the
            // run-out, by rounding).
            cases.push(Case {
                name: format!("{label} {drive:?}: stop exactly at t_f [at t_f]"),
                values: values.clone(),
                drive,
                signal: steps(&[(h_a, push), (h_b, brake)]),
            });
        }
        // Splines: a cubic piece along which the speed reaches zero exactly
        // at its end, crossing (m = 1) or touching with zero acceleration
        // (m = 2, 3: the command at the end is then the breakaway tie).
        let (p, _) = Drive::Current.physics(&values);
        let u_b = p.breakaway();
        let w0 = speed_from_rest(&p, 0.6, 0.01);
        let len: f64 = 0.12;
        for m in 1..=3 {
            // ω = w0 (1 − τ/len)^m.
            let w: Vec<f64> = (0..=m)
                .map(|j| {
                    let binom = [1.0, m as f64, (m * (m - 1) / 2) as f64, 1.0][j];
                    w0 * binom * (-1.0 / len).powi(j as i32)
                })
                .collect();
            let mut w = w;
            w.resize(4, 0.0);
            let c = command_for_speed(&p, &w);
            assert_positive(&c, len, "stop at a knot");
            let end = horner(&c, len);
            for (what, next) in [
                ("rising", vec![end, 5.0]),
                ("falling", vec![end, -5.0]),
                ("flat", vec![end]),
                ("reversing", vec![-2.0 * u_b, 1.0]),
                ("pushing [pushed on]", vec![2.0 * u_b, -1.0]),
            ] {
                // A tangential stop (m ≥ 2: zero speed and acceleration at
                // the tie) then held at the tie or pushed on is, to first
                // order, no stop at all.
                let tag = if m >= 2 && (what == "rising" || what == "flat") {
                    " [pushed on]"
                } else {
                    ""
                };
                cases.push(Case {
                    name: format!("{label}: spline stop at a knot m = {m}, then {what}{tag}"),
                    values: values.clone(),
                    drive: Drive::Current,
                    signal: signal(&[
                        (0.01, vec![0.6]),
                        (len, c.clone()),
                        (0.05, next),
                        (0.05, vec![0.0]),
                    ]),
                });
            }
        }
    }
    let reports = run_all(&cases);
    summarise("stop exactly at a piece boundary", &reports);
    for r in &reports {
        // (Pushed on at once, the arm stops or not by rounding; at t_f the
        // stop falls in the stroke or the run-out by rounding.)
        assert!(
            r.events.stops() >= 1 || r.name.contains("[pushed on]") || r.name.contains("[at t_f]"),
            "{}: {:?}",
            r.name,
            r.events
        );
    }
    assert_stops_matter(&reports);
}

// ---------------------------------------------------------------------------
// 5. Splines: the speed dips to zero and back within one cubic piece
// ---------------------------------------------------------------------------

#[test]
fn spline_speed_dips_to_zero_and_back_within_one_piece() {
    let mut cases = Vec::new();
    let mut expect = Vec::new();
    for (label, values) in [
        ("nominal", nominal()),
        ("mu_v = +0.05", with_mu_v(0.05)),
        ("mu_v = 0", with_mu_v(0.0)),
    ] {
        for drive in [Drive::Current, Drive::Voltage] {
            let (p, _) = drive.physics(&values);
            let push = match drive {
                Drive::Current => 0.4,
                Drive::Voltage => 1.0,
            };
            for len in [0.1, 0.01] {
                // (Off the reference's step grid, so that narrow dips fall
                // inside one of its steps.)
                for at in [0.4987654, 0.9991234, 0.0212345] {
                    for depth in [1e-3, 1e-5, 1e-7, 1e-9, 0.0, -1e-9, -1e-6] {
                        // Deeper dips than this would need a negative torque.
                        if depth > 0.1 * at * len {
                            continue;
                        }
                        cases.push(Case {
                            name: format!("{label} {drive:?}: dip {depth:e} at {at} of {len}"),
                            values: values.clone(),
                            drive,
                            signal: dip_signal(&p, push, len, at, depth),
                        });
                        expect.push(depth);
                    }
                }
            }
        }
        // A short reversal, and back, inside one cubic piece: from rest,
        // a strong push, a negative lobe 2e-3..2e-5 s wide, and a push
        // again.
        let (p, _) = Drive::Current.physics(&values);
        let u_b = p.breakaway();
        for (amplitude, width) in [(2.0, 2e-3), (20.0, 2e-4), (200.0, 2e-5)] {
            let len = 2.0 * width;
            let centre = 0.5 * len;
            let kk = amplitude / (0.25 * width * width);
            // u = −A + K (τ − c)² + a small cubic.
            let c = vec![
                -amplitude + kk * centre * centre,
                -2.0 * kk * centre,
                kk,
                kk / len * 1e-2,
            ];
            assert!(horner(&c, 0.0) > 2.0 * u_b && horner(&c, centre) < -2.0 * u_b);
            cases.push(Case {
                name: format!("{label}: reversal and back, lobe {width:e}"),
                values: values.clone(),
                drive: Drive::Current,
                signal: signal(&[(0.01, vec![0.0]), (len, c), (0.05, vec![0.3])]),
            });
            expect.push(f64::NAN);
        }
    }
    let reports = run_all(&cases);
    summarise("speed dips within one cubic piece", &reports);
    let mut naive_missed = 0;
    for (r, &depth) in reports.iter().zip(&expect) {
        let e = r.events;
        if depth.is_nan() {
            assert!(e.reversals >= 2, "{}: {e:?}", r.name);
            continue;
        }
        if depth > 0.0 {
            // The designed dip: a stop (with the arm held) inside the piece.
            assert!(e.stops() >= 1, "{}: {e:?}", r.name);
            if depth >= 1e-5 {
                assert!(r.missed_first_stop > CAUGHT, "{}: {r:?}", r.name);
            }
            naive_missed += usize::from(r.naive > CAUGHT);
        } else if depth < 0.0 {
            assert_eq!(e.stops(), 0, "{}: {e:?}", r.name);
        }
    }
    // Dips narrower than the naive locator's step are missed by it, and
    // by far more than the tolerance.
    assert!(
        naive_missed >= 20,
        "naive locator missed only {naive_missed}"
    );
    // Some dips are narrower than the reference's own step: located at a
    // turning point inside the step.
    let inside = reports.iter().filter(|r| r.events.dips > 0).count();
    eprintln!("dips located inside one reference step: {inside}");
}

// ---------------------------------------------------------------------------
// The reference itself
// ---------------------------------------------------------------------------

#[test]
fn reference_is_converged_and_locates_dips_inside_a_step() {
    let values = nominal();
    let (p, runout) = Drive::Current.physics(&values);
    let u_b = p.breakaway();
    let dip_signal = dip_signal(&p, 0.4, 0.01, 0.5, 1e-6);
    let chatter = steps(&[
        (1e-4, 1.001 * u_b),
        (1e-3, -2.0),
        (0.05, -0.5 * u_b),
        (0.1, 1.0),
    ]);
    // The narrowest reversal lobe of the dip test (2e-5 s of −200 A), the
    // hardest case for the reference's own step.
    let (amplitude, width) = (200.0, 2e-5);
    let kk = amplitude / (0.25 * width * width);
    let c = vec![
        -amplitude + kk * width * width,
        -2.0 * kk * width,
        kk,
        kk / (2.0 * width) * 1e-2,
    ];
    let lobe = signal(&[(0.01, vec![0.0]), (2.0 * width, c), (0.05, vec![0.3])]);
    for s in [&dip_signal, &chatter, &lobe] {
        let a = reference(p, runout, s, 0.0, FAITHFUL).unwrap();
        for opt in [
            Options {
                dt: FAITHFUL.dt / 2.0,
                ..FAITHFUL
            },
            Options {
                dt: FAITHFUL.dt * 4.0,
                dt_runout: FAITHFUL.dt_runout * 4.0,
                ..FAITHFUL
            },
        ] {
            let b = reference(p, runout, s, 0.0, opt).unwrap();
            assert_eq!(a.stroke_events.stops(), b.stroke_events.stops());
            assert!(
                (a.rest_position - b.rest_position).abs() < 1e-10,
                "{a:?} vs {b:?}"
            );
        }
    }
    // The dip is 2·sqrt(1e-6/k) ≈ 3e-4 s wide at zero (k ≈ 40 rad/s³):
    // with a step of 1.5e-3 s the reference finds it at a turning point
    // inside one step, and without turning points it misses it.
    // (Step boundaries at 1.5 ms from the piece's start: none inside the
    // dip, centred at 5 ms.)
    let coarse = Options {
        dt: 1.5e-3,
        ..FAITHFUL
    };
    let a = reference(p, runout, &dip_signal, 0.0, FAITHFUL).unwrap();
    let b = reference(p, runout, &dip_signal, 0.0, coarse).unwrap();
    assert!(b.stroke_events.dips >= 1, "{b:?}");
    assert!((a.rest_position - b.rest_position).abs() < 1e-10);
    let blind = reference(
        p,
        runout,
        &dip_signal,
        0.0,
        Options {
            turning_points: false,
            ..coarse
        },
    )
    .unwrap();
    assert_eq!(blind.stroke_events.stops(), 0, "{blind:?}");
    assert!((a.rest_position - blind.rest_position).abs() > CAUGHT);
}

// ---------------------------------------------------------------------------
// 6. The book's one-joint recipes, every stored final position re-simulated
// ---------------------------------------------------------------------------
//
// Each recipe runs through the command line (`equifinal run RECIPE --out
// DIR`, into a temporary directory), and every final position its results
// file stores is re-simulated by the reference above from the case's stored
// command `z`: per case, the nominal model's rest position and its state at
// the end of the stroke (`nominal`), and every variant's final position
// (`variants[].final_position`, the variant's parameters the nominal ones
// times `1 + change`). Each must agree with the reference to within
// `STORED_TOL`. What the reference takes from the recipe (at the case's
// sweep point, if any) it reads for itself:
//
// * the plant's nominal values, from its serialised fields (the recipe's
//   [plant] table with the Table I defaults), checked against its
//   parameter list;
// * the drive's torque law, written here from the actuator's fields, not
//   taken from `Actuator::torque_law`: `T = n·kt·u` for the current drive;
//   `T = n·kt·(V − n·kt·ω)/R` for the voltage drive, and after the stroke
//   the same at 0 V (`runout = "brake"`) or no torque at all (`"coast"`);
// * the command: the parameterisation's signal, held against its
//   definition: `segments` equal pieces at the levels `z`, or the clamped
//   uniform B-spline of control points `z`, evaluated by de Boor's
//   algorithm at five points of every piece (so every cubic piece is that
//   spline's, to rounding); zero after the stroke (the holding command of
//   the horizontal arm, which the results file must hold).

/// Required agreement of every stored final position (and of the nominal
/// model's end-of-stroke position and speed) with the reference, rad (rad/s).
const STORED_TOL: f64 = 1e-7;

/// The one-joint recipes re-simulated here, one test each: every recipe of
/// `RECIPES` in `src/cli/book.rs` whose plant is `arm1dof` and whose study
/// is `min_max`, and `table2-range`, which the book shows (*Reproducing the
/// paper*) but `equifinal book` does not run. Each runs in 0.1–8 s
/// (`equifinal run`, release build, two cores; `table2-spline-fine` the
/// longest, 17 s when the cores are shared), so none is left out for its
/// time: see [`NOT_COVERED`]. All of them, run and re-simulated one after
/// another, took about 75 s (`cargo test --release`, two shared cores).
const COVERED: [&str; 17] = [
    "table2",
    "table2-voltage",
    "table2-voltage-coast",
    "table2-spline",
    "table2-spline-fine",
    "table2-range",
    "voltage-sweep",
    "voltage-resistance",
    "multi-friction",
    "fig8-segments",
    "fig8-distance",
    "fig8-time",
    "fig8-current",
    "expected-error",
    "expected-error-all",
    "all-frictions-2a",
    "all-frictions-4a",
];

/// The book's `arm1dof` recipes with a `min_max` study that are not
/// re-simulated here, and why: none. (The book's other recipes are of
/// other plants: `pendulum`, `arm2dof`, `arm2dof-friction`.)
const NOT_COVERED: [(&str, &str); 0] = [];

/// The arm's parameters in the order of `values` (`MU_C` … `N`).
const ARM_PARAMETERS: [&str; 6] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "torque_constant",
    "gear_ratio",
];

/// One recipe's run and re-simulation at a time: they are separate tests,
/// which the harness would otherwise run side by side.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The names in `RECIPES` of `src/cli/book.rs` (a private module, read as
/// text).
fn book_recipes() -> Vec<String> {
    let text = std::fs::read_to_string("src/cli/book.rs").expect("src/cli/book.rs");
    let at = text
        .find("pub const RECIPES")
        .expect("RECIPES in src/cli/book.rs");
    let list = &text[at..];
    let open = list.find("= [").expect("RECIPES = [") + 3;
    let close = open + list[open..].find("];").expect("the end of RECIPES");
    list[open..close]
        .split('"')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// A recipe's plant type and study type (`min_max` when the study gives none).
fn recipe_kind(name: &str) -> (String, String) {
    let path = format!("experiments/{name}.toml");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let table: toml::Table = toml::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"));
    let kind = |section: &str, default: &str| {
        table
            .get(section)
            .and_then(|s| s.get("type"))
            .and_then(toml::Value::as_str)
            .unwrap_or(default)
            .to_string()
    };
    (kind("plant", ""), kind("study", "min_max"))
}

#[test]
fn every_one_joint_min_max_recipe_of_the_book_is_covered() {
    let book = book_recipes();
    assert!(
        book.iter().any(|n| n == "table2"),
        "RECIPES read as {book:?}"
    );
    for name in &book {
        let (plant, study) = recipe_kind(name);
        let one_joint = plant == "arm1dof" && study == "min_max";
        let listed = COVERED.contains(&name.as_str()) || NOT_COVERED.iter().any(|(n, _)| n == name);
        assert_eq!(one_joint, listed, "{name}: plant {plant}, study {study}");
    }
    for name in COVERED {
        assert_eq!(
            recipe_kind(name),
            ("arm1dof".to_string(), "min_max".to_string()),
            "{name}"
        );
        assert!(
            book.iter().any(|n| n == name) || name == "table2-range",
            "{name} is not a book recipe"
        );
    }
}

/// The clamped uniform B-spline of degree `p` over `n` unit knot intervals
/// with control points `z` (`n + p` of them), at `x ∈ [0, n]`, by de Boor's
/// algorithm. Knots `t_i = clamp(i − p, 0, n)`, `i = 0..=n + 2p`.
fn de_boor(z: &[f64], n: usize, p: usize, x: f64) -> f64 {
    assert_eq!(z.len(), n + p);
    let t = |i: usize| (i as f64 - p as f64).clamp(0.0, n as f64);
    // t(span) ≤ x < t(span + 1) (the last interval closed).
    let span = (x.floor().max(0.0) as usize).min(n - 1) + p;
    let mut d: Vec<f64> = z[span - p..=span].to_vec();
    for r in 1..=p {
        let mut j = p;
        while j >= r {
            let i = j + span - p;
            let alpha = (x - t(i)) / (t(i + p + 1 - r) - t(i));
            d[j] = (1.0 - alpha) * d[j - 1] + alpha * d[j];
            j -= 1;
        }
    }
    d[p]
}

/// What the reference reads from one recipe (at one sweep point).
struct Setup {
    /// The plant's nominal values, in the order of `ARM_PARAMETERS`.
    nominal: Vec<f64>,
    /// The actuator's fields, with its `type`.
    actuator: serde_json::Value,
    /// The parameterisation's fields, with its `type`.
    parameterisation: serde_json::Value,
    start: f64,
    stroke_time: f64,
}

impl Setup {
    fn of(r: &equifinal::recipe::Recipe) -> Self {
        let plant = serde_json::to_value(&r.plant).expect("the plant serialises");
        assert_eq!(plant["type"], "arm1dof", "{plant}");
        let nominal: Vec<f64> = ARM_PARAMETERS
            .iter()
            .map(|&n| {
                plant[n]
                    .as_f64()
                    .unwrap_or_else(|| panic!("plant field {n}: {plant}"))
            })
            .collect();
        let listed: Vec<(String, f64)> = r
            .plant
            .parameters()
            .iter()
            .map(|p| (p.name.clone(), p.nominal))
            .collect();
        let fields: Vec<(String, f64)> = ARM_PARAMETERS
            .iter()
            .zip(&nominal)
            .map(|(&n, &v)| (n.to_string(), v))
            .collect();
        assert_eq!(listed, fields, "the plant's parameters and its fields");
        assert_eq!(r.task.start.len(), 1, "one joint");
        assert_eq!(
            r.task.runout.max_duration, MAX_RUNOUT,
            "the reference's run-out limit"
        );
        Setup {
            nominal,
            actuator: serde_json::to_value(&r.actuator).expect("the actuator serialises"),
            parameterisation: serde_json::to_value(&r.parameterisation)
                .expect("the parameterisation serialises"),
            start: r.task.start.as_slice()[0],
            stroke_time: r.task.stroke_time,
        }
    }

    /// The stroke's and the run-out's torque laws for parameter values
    /// `values`, from the actuator's fields.
    fn laws(&self, values: &[f64]) -> (TorqueLaw, TorqueLaw) {
        let a = &self.actuator;
        let k = values[N] * values[KT];
        match a["type"].as_str() {
            Some("current") => (
                TorqueLaw {
                    gain: k,
                    damping: 0.0,
                },
                TorqueLaw {
                    gain: k,
                    damping: 0.0,
                },
            ),
            Some("voltage") => {
                let r = a["resistance"].as_f64().expect("resistance");
                let stroke = TorqueLaw {
                    gain: k / r,
                    damping: k * k / r,
                };
                let runout = match a["runout"].as_str() {
                    Some("brake") => stroke,
                    Some("coast") => TorqueLaw {
                        gain: k / r,
                        damping: 0.0,
                    },
                    other => panic!("voltage runout {other:?}: not known to the reference"),
                };
                (stroke, runout)
            }
            _ => panic!("actuator {a}: not a drive the reference knows"),
        }
    }

    /// The command of decision vector `z`: the parameterisation's signal,
    /// checked against its definition.
    fn signal(&self, r: &equifinal::recipe::Recipe, z: &[f64]) -> Signal {
        let t_f = self.stroke_time;
        let s = r.parameterisation.signal(z, t_f);
        let p = &self.parameterisation;
        let n = s.pieces();
        assert!(s.is_consistent() && s.channels == 1 && n > 0, "{s:?}");
        assert_eq!(s.hold.as_slice(), [0.0], "zero after the stroke");
        for (k, &b) in s.breaks.iter().enumerate() {
            assert!(
                (b - t_f * k as f64 / n as f64).abs() <= 1e-15 * t_f,
                "{s:?}"
            );
        }
        match p["type"].as_str() {
            Some("piecewise_constant") => {
                assert_eq!(p["segments"].as_u64(), Some(z.len() as u64), "{p}");
                assert_eq!((s.order, s.coefficients.as_slice()), (1, z), "{p}");
            }
            Some("spline") => {
                let knots = p["knots"].as_u64().expect("knots") as usize;
                let degree = p["degree"].as_u64().expect("degree") as usize;
                assert_eq!((n, s.order, z.len()), (knots, degree + 1, knots + degree));
                let h = t_f / knots as f64;
                let scale = z.iter().fold(1.0_f64, |m, x| m.max(x.abs()));
                for k in 0..knots {
                    for f in [0.0, 0.21, 0.5, 0.77, 1.0] {
                        let want = de_boor(z, knots, degree, k as f64 + f);
                        let got = horner(s.piece(k), f * h);
                        assert!(
                            (got - want).abs() <= 1e-12 * scale,
                            "{p}: piece {k} at {f}: {got} against the B-spline's {want}"
                        );
                    }
                }
            }
            _ => panic!("parameterisation {p}: not known to the reference"),
        }
        s
    }
}

/// One model of one case, to re-simulate.
struct Stored {
    /// Case and model, for messages.
    what: String,
    /// Index of the case (its signal and recipe).
    case: usize,
    values: Vec<f64>,
    stroke: Physics,
    runout: Physics,
    /// The task's start position, rad.
    start: f64,
    /// The final (rest) position the results file holds.
    rest: f64,
    /// The nominal model's end-of-stroke position and speed, if this is it.
    end_of_stroke: Option<(f64, f64)>,
}

/// Runs recipe `name` through the command line and re-simulates every
/// stored final position with the reference; returns the worst
/// |stored − reference|.
fn book_recipe(name: &str) -> f64 {
    use equifinal::recipe::{LoadedRecipe, Results};
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let clock = std::time::Instant::now();
    let dir = common::TempDir::new(&format!("adversarial-{name}"));
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_equifinal"))
        .args([
            "run",
            &format!("experiments/{name}.toml"),
            "--threads",
            "2",
            "--out",
        ])
        .arg(&*dir)
        .output()
        .expect("the binary runs");
    assert!(
        run.status.success(),
        "equifinal run experiments/{name}.toml: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let ran = clock.elapsed().as_secs_f64();
    let results = Results::read(&dir.join(format!("{name}.json"))).expect("the results file");
    assert_eq!(results.plugins.plant, "arm1dof");
    // The recipe as it ran (the results embed its text).
    let recipe = LoadedRecipe::from_text(
        std::path::Path::new(&results.recipe_file),
        results.recipe_text.clone(),
    )
    .expect("the recipe loads");
    let points = recipe.sweep_points();
    let at_points: Vec<LoadedRecipe> = (0..points.len())
        .map(|i| recipe.at_point(i).expect("the sweep point loads"))
        .collect();
    let setups: Vec<Setup> = if points.is_empty() {
        vec![Setup::of(&recipe.recipe)]
    } else {
        at_points.iter().map(|r| Setup::of(&r.recipe)).collect()
    };

    let mut case_recipe = Vec::new();
    let mut signals = Vec::new();
    let mut stored = Vec::new();
    assert!(!results.cases.is_empty(), "{name}: no cases");
    for (ci, case) in results.cases.iter().enumerate() {
        let point = match case.sweep_value {
            None => {
                assert!(points.is_empty(), "{}: no sweep value", case.name);
                0
            }
            Some(v) => {
                let i = points
                    .iter()
                    .position(|p| p.value == v)
                    .unwrap_or_else(|| panic!("{}: sweep value {v} not a point", case.name));
                assert!(
                    case.name.starts_with(&format!("{}/", points[i])),
                    "{}",
                    case.name
                );
                i
            }
        };
        let (r, setup) = if points.is_empty() {
            (&recipe.recipe, &setups[0])
        } else {
            (&at_points[point].recipe, &setups[point])
        };
        assert_eq!(
            case.holding_command,
            [0.0],
            "{}: the reference runs out at zero command",
            case.name
        );
        case_recipe.push(r);
        signals.push(setup.signal(r, &case.z));
        let mut model = |what: String, values: Vec<f64>, rest: f64, end: Option<(f64, f64)>| {
            let (stroke, runout) = setup.laws(&values);
            // The plant takes the same law from the actuator.
            let motor = MotorConstants {
                torque_constant: values[KT],
                gear_ratio: values[N],
            };
            for (mine, its) in [
                (stroke, r.actuator.torque_law(&motor)),
                (runout, r.actuator.runout_torque_law(&motor)),
            ] {
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-15 * a.abs().max(b.abs());
                assert!(
                    close(mine.gain, its.gain) && close(mine.damping, its.damping),
                    "{what}: torque law {mine:?}, the actuator's {its:?}"
                );
            }
            stored.push(Stored {
                what,
                case: ci,
                stroke: Physics::new(&values, stroke),
                runout: Physics::new(&values, runout),
                start: setup.start,
                values,
                rest,
                end_of_stroke: end,
            });
        };
        let nominal = &case.nominal;
        let rest = nominal
            .rest_position
            .as_ref()
            .unwrap_or_else(|| panic!("{}: the nominal model has no rest position", case.name));
        model(
            format!("{name}: case {}, nominal model", case.name),
            setup.nominal.clone(),
            rest[0],
            Some((nominal.position[0], nominal.speed[0])),
        );
        for variant in &case.variants {
            let mut values = setup.nominal.clone();
            for (parameter, change) in &variant.changes {
                let i = ARM_PARAMETERS
                    .iter()
                    .position(|p| p == parameter)
                    .unwrap_or_else(|| panic!("{}: parameter {parameter}", case.name));
                values[i] = setup.nominal[i] * (1.0 + change);
            }
            model(
                format!("{name}: case {}, variant {:?}", case.name, variant.changes),
                values,
                variant.final_position[0],
                None,
            );
        }
    }

    // The reference, on both cores.
    let simulated = std::time::Instant::now();
    let want: Vec<Result<RefOutcome, RefError>> = std::thread::scope(|scope| {
        let (signals, stored) = (&signals, &stored);
        let workers: Vec<_> = (0..2)
            .map(|w| {
                scope.spawn(move || {
                    let mut out = Vec::new();
                    let mut i = w;
                    while i < stored.len() {
                        let m = &stored[i];
                        let s = &signals[m.case];
                        out.push((i, reference(m.stroke, m.runout, s, m.start, FAITHFUL)));
                        i += 2;
                    }
                    out
                })
            })
            .collect();
        let mut all: Vec<_> = workers
            .into_iter()
            .flat_map(|h| h.join().expect("a reference run panicked"))
            .collect();
        all.sort_by_key(|&(i, _)| i);
        all.into_iter().map(|(_, r)| r).collect()
    });
    let simulated = simulated.elapsed().as_secs_f64();

    let mut worst = (0.0_f64, String::new());
    let mut worst_plant = 0.0_f64;
    let mut failures = Vec::new();
    for (m, want) in stored.iter().zip(&want) {
        let r = case_recipe[m.case];
        // The plant, here, on the same command (for the report).
        let here = r
            .plant
            .simulate_one_joint(&m.values, r.actuator.as_ref(), &signals[m.case], &r.task)
            .map(|o| o.rest_position);
        if let Ok(x) = here {
            worst_plant = worst_plant.max((x - m.rest).abs());
        }
        let Ok(w) = want else {
            failures.push(format!(
                "{}: the reference gives {want:?}, the results file {:.15} (the plant here {here:?})",
                m.what, m.rest
            ));
            continue;
        };
        let mut checks = vec![("final position", m.rest, w.rest_position)];
        if let Some((theta, omega)) = m.end_of_stroke {
            checks.push(("end-of-stroke position", theta, w.end_of_stroke.0));
            checks.push(("end-of-stroke speed", omega, w.end_of_stroke.1));
        }
        for (quantity, got, reference) in checks {
            let d = (got - reference).abs();
            if d > worst.0 || worst.1.is_empty() {
                worst = (d, format!("{}, {quantity}", m.what));
            }
            // (A NaN fails too.)
            if d.is_nan() || d >= STORED_TOL {
                failures.push(format!(
                    "{}, {quantity}: stored {got:.15}, reference {reference:.15}, |Δ| = {d:.3e} \
                     (the plant here: rest {here:?})",
                    m.what
                ));
            }
        }
    }
    eprintln!(
        "{name}: {} cases, {} models re-simulated; worst |stored − reference| = {:.3e} \
         ({}); worst |stored − plant here| = {worst_plant:.1e}; run {ran:.1} s, reference \
         {simulated:.1} s",
        results.cases.len(),
        stored.len(),
        worst.0,
        worst.1
    );
    assert!(
        failures.is_empty(),
        "{name}: {} stored numbers disagree with the reference by {STORED_TOL:e} or more:\n{}",
        failures.len(),
        failures.join("\n")
    );
    worst.0
}

#[test]
fn book_recipe_table2() {
    book_recipe("table2");
}

#[test]
fn book_recipe_table2_voltage() {
    book_recipe("table2-voltage");
}

#[test]
fn book_recipe_table2_voltage_coast() {
    book_recipe("table2-voltage-coast");
}

#[test]
fn book_recipe_table2_spline() {
    book_recipe("table2-spline");
}

#[test]
fn book_recipe_table2_spline_fine() {
    book_recipe("table2-spline-fine");
}

#[test]
fn book_recipe_table2_range() {
    book_recipe("table2-range");
}

#[test]
fn book_recipe_voltage_sweep() {
    book_recipe("voltage-sweep");
}

#[test]
fn book_recipe_voltage_resistance() {
    book_recipe("voltage-resistance");
}

#[test]
fn book_recipe_multi_friction() {
    book_recipe("multi-friction");
}

#[test]
fn book_recipe_fig8_segments() {
    book_recipe("fig8-segments");
}

#[test]
fn book_recipe_fig8_distance() {
    book_recipe("fig8-distance");
}

#[test]
fn book_recipe_fig8_time() {
    book_recipe("fig8-time");
}

#[test]
fn book_recipe_fig8_current() {
    book_recipe("fig8-current");
}

#[test]
fn book_recipe_expected_error() {
    book_recipe("expected-error");
}

#[test]
fn book_recipe_expected_error_all() {
    book_recipe("expected-error-all");
}

#[test]
fn book_recipe_all_frictions_2a() {
    book_recipe("all-frictions-2a");
}

#[test]
fn book_recipe_all_frictions_4a() {
    book_recipe("all-frictions-4a");
}
