//! Acceptance tests of the arm under spline commands (issue 6): the exact,
//! event-driven simulation of piecewise-polynomial signals and its exact
//! derivatives through `Spline::pull_back`.
//!
//! The main check runs the simulator against an independent reference
//! written here from eq. 2–4: the command is evaluated from the control
//! points by de Boor's algorithm (not through `Signal`), integrated by a
//! classical RK4 (dt ≤ 1e-5 s, stepping exactly onto the knots) on the branch
//! `(sign ω, sign T)`, with its own event location by bisection on the RK4
//! step: the speed reaching zero (then eq. 3's stick test at ω = 0, a tie
//! sticks), and the torque changing sign. While stuck the reference marches
//! the time-varying torque on the same grid and bisects the instant eq. 3's
//! stick test first fails (breakaway).

use equifinal::arm1dof::{Arm1Dof, Current, Voltage};
use equifinal::core::{
    Actuator, Direction, MotorConstants, Nlp, Parameterisation, PiecewiseConstant, Plant, Problem,
    Rms, SimError, Spline, Task,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Index of each parameter in `values` (the order of `Arm1Dof::parameters`).
const MU_C: usize = 0;
const MU_V: usize = 1;
const MU_T: usize = 2;
const J: usize = 3;
const KT: usize = 4;
const N: usize = 5;

/// Largest RK4 step of the reference, s.
const DT: f64 = 1e-5;
/// Required agreement of final positions with the reference, rad.
const POSITION_TOL: f64 = 1e-6;
/// The task's default run-out limit, s.
const MAX_RUNOUT: f64 = 60.0;
/// The current limit, A.
const I_MAX: f64 = 2.0;

fn nominal() -> Vec<f64> {
    let values: Vec<f64> = Arm1Dof::default()
        .parameters()
        .iter()
        .map(|p| p.nominal)
        .collect();
    assert_eq!(values, [0.19, -0.05, 0.22, 0.17, 0.0267, 54.0], "Table I");
    values
}

/// The breakaway command μc / ((1 − μt)·g) of eq. 3 for torque gain `g`.
fn breakaway(v: &[f64], g: f64) -> f64 {
    v[MU_C] / ((1.0 - v[MU_T]) * g)
}

/// The breakaway voltage of the default voltage drive on values `v`.
fn breakaway_voltage(v: &[f64]) -> f64 {
    breakaway(v, Reference::new(v, &Voltage::default()).g)
}

fn sign(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

// ---------------------------------------------------------------------------
// The command, from its control points (de Boor), independently of `Signal`.
// ---------------------------------------------------------------------------

/// A clamped uniform B-spline: `knots` equal intervals over `[0, t_f]`.
#[derive(Debug, Clone)]
struct Curve {
    knots: usize,
    degree: usize,
    t_f: f64,
    points: Vec<f64>,
}

impl Curve {
    fn spline(&self) -> Spline {
        Spline {
            knots: self.knots,
            degree: self.degree,
        }
    }

    /// Knot `i` of the clamped knot vector, s.
    fn knot(&self, i: usize) -> f64 {
        let n = self.knots;
        (i.saturating_sub(self.degree).min(n)) as f64 * self.t_f / n as f64
    }

    /// Start of knot interval `k`, s.
    fn start(&self, k: usize) -> f64 {
        self.t_f * k as f64 / self.knots as f64
    }

    /// The command at `t`, using the polynomial of interval `k` (also at
    /// its closing end), by de Boor's algorithm.
    fn value(&self, k: usize, t: f64) -> f64 {
        let p = self.degree;
        let mu = k + p;
        let mut d: Vec<f64> = (0..=p).map(|j| self.points[j + mu - p]).collect();
        for r in 1..=p {
            for j in (r..=p).rev() {
                let lo = self.knot(j + mu - p);
                let hi = self.knot(j + 1 + mu - r);
                let a = (t - lo) / (hi - lo);
                d[j] = (1.0 - a) * d[j - 1] + a * d[j];
            }
        }
        d[p]
    }

    fn negated(&self) -> Curve {
        Curve {
            points: self.points.iter().map(|x| -x).collect(),
            ..self.clone()
        }
    }
}

// ---------------------------------------------------------------------------
// The reference: eq. 2–3 integrated by RK4 with located events.
// ---------------------------------------------------------------------------

/// The arm of eq. 2–3 with joint torque `T = g·u(t) − d·ω`.
#[derive(Debug, Clone, Copy)]
struct Reference {
    mu_c: f64,
    mu_v: f64,
    mu_t: f64,
    inertia: f64,
    g: f64,
    d: f64,
    dt: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Motion {
    Stuck,
    Sliding(f64),
}

#[derive(Debug, Clone, Copy)]
struct RefState {
    theta: f64,
    omega: f64,
    motion: Motion,
}

/// Events the reference met during the stroke.
#[derive(Debug, Clone, Copy, Default)]
struct Events {
    /// The speed reached zero and the arm stuck.
    stops: usize,
    /// The speed reached zero and the arm went on the other way at once.
    reversals: usize,
    /// The arm broke away from rest under a time-varying torque.
    breakaways: usize,
    /// Breakaways after the arm had stuck mid-stroke (stick, then go again).
    restarts: usize,
    /// The torque changed sign while the arm was moving.
    torque_crossings: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RefError {
    Runaway,
    NoRest,
}

#[derive(Debug, Clone)]
struct RefOutcome {
    /// State at each knot (index 0 is the start, the last is t_f).
    at_knots: Vec<(f64, f64)>,
    rest_position: f64,
    rest_time: f64,
    events: Events,
}

impl Reference {
    fn new(v: &[f64], actuator: &dyn Actuator) -> Self {
        let law = actuator.torque_law(&MotorConstants {
            torque_constant: v[KT],
            gear_ratio: v[N],
        });
        Reference {
            mu_c: v[MU_C],
            mu_v: v[MU_V],
            mu_t: v[MU_T],
            inertia: v[J],
            g: law.gain,
            d: law.damping,
            dt: DT,
        }
    }

    fn torque(&self, u: f64, omega: f64) -> f64 {
        self.g * u - self.d * omega
    }

    /// Eq. 3 at ω = 0: the friction available, `min(μc + μt|T|, |T|)`,
    /// cancels the whole torque (a tie sticks).
    fn holds(&self, torque: f64) -> bool {
        (self.mu_c + self.mu_t * torque.abs()).min(torque.abs()) == torque.abs()
    }

    /// Eq. 2 on the branch `sign ω = s`, `|T| = σ T`.
    fn accel(&self, u: f64, omega: f64, s: f64, sigma: f64) -> f64 {
        let t = self.torque(u, omega);
        (t - self.mu_v * omega - s * (self.mu_c + self.mu_t * sigma * t)) / self.inertia
    }

    /// One classical RK4 step of (θ, ω) from time `t` on branch (s, σ).
    #[allow(clippy::too_many_arguments)]
    fn rk4(
        &self,
        u: &dyn Fn(f64) -> f64,
        s: f64,
        sigma: f64,
        t: f64,
        theta: f64,
        omega: f64,
        h: f64,
    ) -> (f64, f64) {
        let f = |tt: f64, w: f64| self.accel(u(tt), w, s, sigma);
        let (u0, um, u1) = (t, t + 0.5 * h, t + h);
        let k1w = f(u0, omega);
        let k2w = f(um, omega + 0.5 * h * k1w);
        let k3w = f(um, omega + 0.5 * h * k2w);
        let k4w = f(u1, omega + h * k3w);
        let (k1t, k2t, k3t, k4t) = (
            omega,
            omega + 0.5 * h * k1w,
            omega + 0.5 * h * k2w,
            omega + h * k3w,
        );
        (
            theta + h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t),
            omega + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w),
        )
    }

    fn left_branch(&self, u: f64, s: f64, sigma: f64, omega: f64) -> bool {
        s * omega <= 0.0 || sigma * self.torque(u, omega) < 0.0
    }

    /// Advances `st` from `t0` to `t1` under command `u(t)` (smooth on the
    /// interval); returns the time at which the arm was last found stuck
    /// for good, if it ends stuck.
    fn advance(
        &self,
        st: &mut RefState,
        u: &dyn Fn(f64) -> f64,
        t0: f64,
        t1: f64,
        ev: &mut Events,
        stopped: &mut bool,
    ) -> Option<f64> {
        let mut t = t0;
        let mut stuck_since = t0;
        loop {
            let s = match st.motion {
                Motion::Stuck => {
                    // March the torque at rest and bisect the first instant
                    // the stick test fails.
                    let mut found = None;
                    if !self.holds(self.torque(u(t), 0.0)) {
                        found = Some(t);
                    }
                    while found.is_none() && t < t1 {
                        let next = if t1 - t <= self.dt * (1.0 + 1e-9) {
                            t1
                        } else {
                            t + self.dt
                        };
                        if self.holds(self.torque(u(next), 0.0)) {
                            t = next;
                            continue;
                        }
                        let (mut lo, mut hi) = (t, next);
                        loop {
                            let mid = 0.5 * (lo + hi);
                            if mid <= lo || mid >= hi {
                                break;
                            }
                            if self.holds(self.torque(u(mid), 0.0)) {
                                lo = mid;
                            } else {
                                hi = mid;
                            }
                        }
                        found = Some(hi);
                    }
                    let Some(tb) = found else {
                        return Some(stuck_since);
                    };
                    t = tb;
                    let s0 = sign(self.torque(u(t), 0.0));
                    ev.breakaways += 1;
                    ev.restarts += usize::from(*stopped);
                    st.motion = Motion::Sliding(s0);
                    s0
                }
                Motion::Sliding(s) => s,
            };
            if t >= t1 {
                return None;
            }
            let sigma = sign(self.torque(u(t), st.omega));
            let left = t1 - t;
            let h = if left <= self.dt * (1.0 + 1e-9) {
                left
            } else {
                self.dt
            };
            let (theta1, omega1) = self.rk4(u, s, sigma, t, st.theta, st.omega, h);
            let t_next = if h == left { t1 } else { t + h };
            if !self.left_branch(u(t_next), s, sigma, omega1) {
                (st.theta, st.omega) = (theta1, omega1);
                t = t_next;
                continue;
            }
            // Locate the event: the shortest RK4 step that leaves the branch.
            let (mut lo, mut hi) = (0.0_f64, h);
            loop {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                let (_, w) = self.rk4(u, s, sigma, t, st.theta, st.omega, mid);
                if self.left_branch(u(t + mid), s, sigma, w) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            (st.theta, st.omega) = self.rk4(u, s, sigma, t, st.theta, st.omega, hi);
            t = if hi == left { t1 } else { t + hi };
            if s * st.omega <= 0.0 {
                st.omega = 0.0;
                let t0 = self.torque(u(t), 0.0);
                if self.holds(t0) {
                    st.motion = Motion::Stuck;
                    stuck_since = t;
                    ev.stops += 1;
                    *stopped = true;
                } else {
                    st.motion = Motion::Sliding(sign(t0));
                    ev.reversals += usize::from(sign(t0) != s);
                }
            } else {
                ev.torque_crossings += 1;
            }
        }
    }

    /// The stroke under `curve`, then the run-out at zero command.
    fn run(&self, curve: &Curve, start: f64) -> Result<RefOutcome, RefError> {
        let mut st = RefState {
            theta: start,
            omega: 0.0,
            motion: Motion::Stuck,
        };
        let mut ev = Events::default();
        let mut stopped = false;
        let mut at_knots = vec![(st.theta, st.omega)];
        for k in 0..curve.knots {
            let u = |t: f64| curve.value(k, t);
            let (a, b) = (curve.start(k), curve.start(k + 1));
            self.advance(&mut st, &u, a, b, &mut ev, &mut stopped);
            at_knots.push((st.theta, st.omega));
        }
        let events = ev;
        let t_f = curve.t_f;
        if let Motion::Sliding(s) = st.motion {
            let sigma = sign(self.torque(0.0, st.omega));
            if s * self.accel(0.0, st.omega, s, sigma) >= 0.0 {
                return Err(RefError::Runaway);
            }
        }
        let zero = |_: f64| 0.0;
        let mut t = t_f;
        loop {
            if t - t_f >= MAX_RUNOUT {
                return Err(RefError::NoRest);
            }
            if let Some(at) = self.advance(&mut st, &zero, t, t + 1.0, &mut ev, &mut stopped) {
                return Ok(RefOutcome {
                    at_knots,
                    rest_position: st.theta,
                    rest_time: at,
                    events,
                });
            }
            t += 1.0;
        }
    }
}

// ---------------------------------------------------------------------------
// Random splines
// ---------------------------------------------------------------------------

/// A random spline (degree 1–3, 4–10 knot intervals over 1 s) with control
/// points within `±max`, from a mix of families that make the arm stop,
/// stick and break away, and reverse mid-stroke. `i_b` is the breakaway
/// command.
fn random_curve(rng: &mut ChaCha8Rng, max: f64, i_b: f64) -> Curve {
    let degree = rng.random_range(1..=3);
    let knots = rng.random_range(4..=10);
    let n = knots + degree;
    let family = rng.random_range(0..6);
    let mut dir = 1.0_f64;
    let points = (0..n)
        .map(|k| {
            let x: f64 = match family {
                // Anything in the box.
                0 => rng.random_range(-max..=max),
                // Small commands around breakaway: sticks and breakaways.
                1 => rng.random_range(-3.0 * i_b..=3.0 * i_b),
                // Strong pushes whose direction flips now and then.
                2 => {
                    if rng.random_bool(0.35) {
                        dir = -dir;
                    }
                    dir * rng.random_range(0.2 * max..=max)
                }
                // Stop-and-go: zeros and sub-breakaway holds between pushes.
                3 => match rng.random_range(0..4) {
                    0 => 0.0,
                    1 => rng.random_range(-i_b..=i_b),
                    _ => rng.random_range(-max..=max),
                },
                // Accelerate, then brake hard: stops and reversals near t_f.
                4 => {
                    if 2 * k < n {
                        rng.random_range(0.3 * max..=max)
                    } else {
                        -rng.random_range(0.0..=max)
                    }
                }
                // Push, coast to a standstill, push again.
                _ => {
                    let third = n / 3;
                    if k <= third / 2 {
                        rng.random_range(0.5 * max..=max)
                    } else if k <= third + third / 2 + 1 {
                        rng.random_range(-1.5 * i_b..=0.5 * i_b)
                    } else {
                        rng.random_range(-max..=max)
                    }
                }
            };
            x.clamp(-max, max)
        })
        .collect();
    Curve {
        knots,
        degree,
        t_f: 1.0,
        points,
    }
}

fn task() -> Task {
    Task::default()
}

/// Runs the simulator and the reference on one curve and returns the
/// largest disagreement (rad, rad/s) if both came to rest, `None` if both
/// reported the same failure.
fn compare(
    values: &[f64],
    actuator: &dyn Actuator,
    curve: &Curve,
    all_events: &mut Vec<Events>,
) -> Option<f64> {
    let arm = Arm1Dof::default();
    let reference = Reference::new(values, actuator);
    let signal = curve.spline().signal(&curve.points, curve.t_f);
    let got = arm.simulate(values, actuator, &signal, &task());
    let want = reference.run(curve, task().start[0]);
    let (got, want) = match (got, want) {
        (Ok(got), Ok(want)) => (got, want),
        (Err(SimError::Runaway { .. }), Err(RefError::Runaway)) => return None,
        (Err(SimError::NoRest { .. }), Err(RefError::NoRest)) => return None,
        (got, want) => panic!("{curve:?}: simulator {got:?}, reference {want:?}"),
    };
    all_events.push(want.events);
    let rest_error = (got.rest_position[0] - want.rest_position).abs();
    assert!(
        rest_error <= POSITION_TOL,
        "{curve:?}: rest position {} vs reference {} (|Δ| = {rest_error:.3e}), events {:?}",
        got.rest_position[0],
        want.rest_position,
        want.events
    );
    assert!(
        (got.rest_time - want.rest_time).abs() <= 1e-6,
        "{curve:?}: rest time {} vs reference {}",
        got.rest_time,
        want.rest_time
    );
    let (theta_f, omega_f) = *want.at_knots.last().unwrap();
    let mut worst = rest_error
        .max((got.end_of_stroke.position[0] - theta_f).abs())
        .max((got.end_of_stroke.speed[0] - omega_f).abs());
    // The whole trajectory at the knots, through `sample`.
    let sampled = arm
        .sample(values, actuator, &signal, &task(), &signal.breaks)
        .unwrap();
    for (k, (s, &(theta, omega))) in sampled.iter().zip(&want.at_knots).enumerate() {
        let e = (s.position[0] - theta)
            .abs()
            .max((s.speed[0] - omega).abs());
        assert!(
            e <= POSITION_TOL,
            "{curve:?}: at knot {k} sampled {s:?} vs reference ({theta}, {omega})"
        );
        worst = worst.max(e);
    }
    assert!(worst <= POSITION_TOL, "{curve:?}: |Δ| = {worst:.3e}");
    let last = sampled.last().unwrap();
    assert!(
        (last.position[0] - got.end_of_stroke.position[0]).abs() <= 1e-12
            && (last.speed[0] - got.end_of_stroke.speed[0]).abs() <= 1e-12,
        "{curve:?}: sample at t_f {last:?} vs {:?}",
        got.end_of_stroke
    );
    Some(worst)
}

/// Compares `count` random curves that come to rest; returns the worst
/// disagreement and the reference's events.
fn check_against_reference(
    values: &[f64],
    actuator: &dyn Actuator,
    max: f64,
    i_b: f64,
    seed: u64,
    count: usize,
) -> (f64, Vec<Events>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut events = Vec::new();
    let mut worst = 0.0_f64;
    let mut draws = 0;
    while events.len() < count {
        draws += 1;
        assert!(draws <= 4 * count, "too many curves fail to come to rest");
        let curve = random_curve(&mut rng, max, i_b);
        if let Some(e) = compare(values, actuator, &curve, &mut events) {
            worst = worst.max(e);
        }
    }
    eprintln!(
        "seed {seed:#x}: {count} of {draws} curves came to rest (the others ran away in both)"
    );
    (worst, events)
}

fn summarise(name: &str, worst: f64, events: &[Events]) -> [usize; 4] {
    let count = |f: fn(&Events) -> usize| events.iter().filter(|e| f(e) > 0).count();
    let stops = count(|e| e.stops);
    let restarts = count(|e| e.restarts);
    let reversals = count(|e| e.reversals);
    let crossings = count(|e| e.torque_crossings);
    eprintln!(
        "{name}: {} curves, max |Δ| = {worst:.3e}; stick mid-stroke in {stops}, stick and \
         break away again in {restarts}, reverse in {reversals}, torque crosses zero while \
         moving in {crossings}",
        events.len()
    );
    [stops, restarts, reversals, crossings]
}

// ---------------------------------------------------------------------------
// 1. Agreement with the reference integrator
// ---------------------------------------------------------------------------

#[test]
fn current_drive_splines_match_reference_integrator() {
    let v = nominal();
    let g = v[N] * v[KT];
    let (worst, events) = check_against_reference(
        &v,
        &Current::default(),
        I_MAX,
        breakaway(&v, g),
        0x5911_0001,
        60,
    );
    let [stops, restarts, reversals, crossings] = summarise("current", worst, &events);
    assert!(worst <= POSITION_TOL);
    assert!(stops >= 10, "only {stops} curves stick mid-stroke");
    assert!(
        restarts >= 5,
        "only {restarts} curves stick and break away again"
    );
    assert!(
        reversals >= 10,
        "only {reversals} curves reverse mid-stroke"
    );
    assert!(
        crossings >= 10,
        "only {crossings} curves cross T = 0 moving"
    );
}

#[test]
fn current_drive_splines_match_reference_on_random_variants() {
    // Random parameter values within the paper's ±20 % of Table I.
    let base = nominal();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5911_0002);
    let mut all = Vec::new();
    let mut worst = 0.0_f64;
    for _ in 0..10 {
        let mut v = base.clone();
        for k in [MU_C, MU_V, MU_T, J, KT] {
            v[k] *= 1.0 + rng.random_range(-0.2..=0.2);
        }
        let g = v[N] * v[KT];
        let (w, events) = check_against_reference(
            &v,
            &Current::default(),
            I_MAX,
            breakaway(&v, g),
            rng.random(),
            3,
        );
        worst = worst.max(w);
        all.extend(events);
    }
    let [stops, _, reversals, _] = summarise("current, variants", worst, &all);
    assert!(stops + reversals >= 8, "too few stops/reversals");
}

#[test]
fn voltage_drive_splines_match_reference_integrator() {
    let v = nominal();
    let drive = Voltage::default();
    let g = Reference::new(&v, &drive).g;
    let v_b = breakaway(&v, g);
    // Weak voltages stop and reverse; strong ones make the back-EMF brake
    // so the torque changes sign while moving.
    let (w_weak, weak) = check_against_reference(&v, &drive, 3.0, v_b, 0x5911_0003, 15);
    let (w_full, full) = check_against_reference(&v, &drive, 12.0, v_b, 0x5911_0004, 10);
    let [stops, _, reversals, _] = summarise("voltage ≤ 3 V", w_weak, &weak);
    let [_, _, _, crossings] = summarise("voltage ≤ 12 V", w_full, &full);
    assert!(stops >= 3, "only {stops} curves stick mid-stroke");
    assert!(reversals >= 3, "only {reversals} curves reverse mid-stroke");
    assert!(crossings >= 3, "only {crossings} curves cross T = 0 moving");
}

#[test]
fn reference_integrator_is_converged() {
    // Halving the reference's step must not move the rest position by more
    // than a small fraction of the tolerance, on a curve that sticks, breaks
    // away under a ramp and reverses.
    let v = nominal();
    let coarse = Reference::new(&v, &Current::default());
    let curve = Curve {
        knots: 6,
        degree: 2,
        t_f: 1.0,
        points: vec![1.5, 1.5, -1.0, 0.0, 0.0, 1.2, -1.5, 0.0],
    };
    let fine = Reference {
        dt: DT / 2.0,
        ..coarse
    };
    let (a, b) = (
        coarse.run(&curve, 0.0).unwrap(),
        fine.run(&curve, 0.0).unwrap(),
    );
    let e = a.events;
    assert!(e.stops >= 1 && e.restarts >= 1 && e.reversals >= 1, "{e:?}");
    assert!((a.rest_position - b.rest_position).abs() < 1e-9);
    assert!((a.rest_time - b.rest_time).abs() < 1e-9);
}

#[test]
fn de_boor_and_signal_agree() {
    // The reference's command (de Boor) and the simulator's (the Signal)
    // are the same curve.
    let mut rng = ChaCha8Rng::seed_from_u64(0x5911_0005);
    for _ in 0..30 {
        let curve = random_curve(&mut rng, I_MAX, 0.169);
        let signal = curve.spline().signal(&curve.points, curve.t_f);
        for i in 0..997 {
            let t = curve.t_f * i as f64 / 997.0;
            let k = ((t / curve.t_f * curve.knots as f64) as usize).min(curve.knots - 1);
            let (a, b) = (curve.value(k, t), signal.value(t));
            assert!((a - b).abs() < 1e-12, "{curve:?} at {t}: {a} vs {b}");
        }
    }
}

// ---------------------------------------------------------------------------
// 2. Invariants that hold exactly
// ---------------------------------------------------------------------------

#[test]
fn degree_one_spline_with_equal_points_is_the_constant_command() {
    let v = nominal();
    let arm = Arm1Dof::default();
    let i_b = breakaway(&v, v[N] * v[KT]);
    let problem = |p: Box<dyn Parameterisation>| {
        Problem::new(
            task(),
            Box::new(Arm1Dof::default()),
            Box::new(Current::default()),
            p,
            Box::new(Rms::default()),
            &["coulomb_friction"],
        )
        .unwrap()
    };
    for knots in [2, 4, 10] {
        let spline = Spline { knots, degree: 1 };
        let constant = PiecewiseConstant { segments: knots };
        for c in [0.0, 0.5 * i_b, i_b, -i_b, 0.3, 0.9, -1.1, 1.2, 2.0, -2.0] {
            let (s, p) = (
                spline.signal(&vec![c; knots + 1], 1.0),
                constant.signal(&vec![c; knots], 1.0),
            );
            assert_eq!(s.degree(), 1);
            let (a, b) = (
                arm.simulate(&v, &Current::default(), &s, &task()),
                arm.simulate(&v, &Current::default(), &p, &task()),
            );
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    for (x, y, what) in [
                        (a.rest_position[0], b.rest_position[0], "rest position"),
                        (a.rest_time, b.rest_time, "rest time"),
                        (
                            a.end_of_stroke.position[0],
                            b.end_of_stroke.position[0],
                            "θ(t_f)",
                        ),
                        (a.end_of_stroke.speed[0], b.end_of_stroke.speed[0], "ω(t_f)"),
                        (
                            a.constraint_state.position[0],
                            b.constraint_state.position[0],
                            "branch θ",
                        ),
                        (
                            a.constraint_state.speed[0],
                            b.constraint_state.speed[0],
                            "branch ω",
                        ),
                    ] {
                        assert!(
                            (x - y).abs() <= 1e-12,
                            "c = {c}, {knots} knots: {what} {x} vs {y}"
                        );
                    }
                }
                (
                    Err(SimError::Runaway { speed: x, .. }),
                    Err(SimError::Runaway { speed: y, .. }),
                ) => {
                    assert!((x - y).abs() <= 1e-12 * x.abs(), "c = {c}");
                    continue;
                }
                (a, b) => panic!("c = {c}: spline {a:?} vs constant {b:?}"),
            }
            // Whole trajectories agree too.
            let times: Vec<f64> = (0..=400).map(|i| i as f64 * 0.005).collect();
            let sa = arm
                .sample(&v, &Current::default(), &s, &task(), &times)
                .unwrap();
            let sb = arm
                .sample(&v, &Current::default(), &p, &task(), &times)
                .unwrap();
            for ((t, x), y) in times.iter().zip(&sa).zip(&sb) {
                assert!(
                    (x.position[0] - y.position[0]).abs() <= 1e-12
                        && (x.speed[0] - y.speed[0]).abs() <= 1e-12,
                    "c = {c} at t = {t}: {x:?} vs {y:?}"
                );
            }
            // The derivative along "all points up by the same amount" is
            // the same in both parameterisations.
            if c.abs() > 1.5 * i_b && c.abs() < 1.0 {
                let (ps, pc) = (
                    problem(Box::new(spline.clone())),
                    problem(Box::new(constant.clone())),
                );
                let (_, gs) = ps.evaluate_with_gradient(&vec![c; knots + 1]).unwrap();
                let (_, gc) = pc.evaluate_with_gradient(&vec![c; knots]).unwrap();
                assert!(gs.exact && gc.exact);
                let sum = |g: &[f64]| g.iter().sum::<f64>();
                for (a, b) in [
                    (sum(&gs.surrogate), sum(&gc.surrogate)),
                    (sum(gs.residual_row(0)), sum(gc.residual_row(0))),
                    (sum(gs.residual_row(1)), sum(gc.residual_row(1))),
                ] {
                    assert!(
                        (a - b).abs() <= 1e-10 * (1.0 + b.abs()),
                        "c = {c}: {a} vs {b}"
                    );
                }
            }
        }
    }
}

#[test]
fn negating_the_spline_negates_the_motion() {
    let v = nominal();
    let arm = Arm1Dof::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5911_0006);
    let mut checked = 0;
    for _ in 0..40 {
        let curve = random_curve(&mut rng, I_MAX, 0.169);
        let sp = curve.spline();
        let (a, b) = (
            arm.simulate(
                &v,
                &Current::default(),
                &sp.signal(&curve.points, 1.0),
                &task(),
            ),
            arm.simulate(
                &v,
                &Current::default(),
                &sp.signal(&curve.negated().points, 1.0),
                &task(),
            ),
        );
        match (a, b) {
            (Ok(a), Ok(b)) => {
                assert!(
                    (a.rest_position[0] + b.rest_position[0]).abs() <= 1e-12,
                    "{curve:?}"
                );
                assert!((a.end_of_stroke.speed[0] + b.end_of_stroke.speed[0]).abs() <= 1e-12);
                assert!((a.rest_time - b.rest_time).abs() <= 1e-12, "{curve:?}");
                checked += 1;
            }
            (Err(SimError::Runaway { .. }), Err(SimError::Runaway { .. })) => {}
            (a, b) => panic!("{curve:?}: {a:?} vs negated {b:?}"),
        }
    }
    assert!(checked >= 20);
}

#[test]
fn sampling_grid_does_not_change_the_motion() {
    let v = nominal();
    let arm = Arm1Dof::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5911_0007);
    for i in 0..20 {
        let (actuator, curve): (Box<dyn Actuator>, Curve) = if i % 4 == 3 {
            (
                Box::new(Voltage::default()),
                random_curve(&mut rng, 6.0, breakaway_voltage(&v)),
            )
        } else {
            (
                Box::new(Current::default()),
                random_curve(&mut rng, I_MAX, 0.169),
            )
        };
        let signal = curve.spline().signal(&curve.points, 1.0);
        let Ok(out) = arm.simulate(&v, actuator.as_ref(), &signal, &task()) else {
            continue;
        };
        let end = out.rest_time + 0.5;
        let coarse: Vec<f64> = (0..=20).map(|k| k as f64 * end / 20.0).collect();
        let fine: Vec<f64> = (0..=2000).map(|k| k as f64 * end / 2000.0).collect();
        let a = arm
            .sample(&v, actuator.as_ref(), &signal, &task(), &coarse)
            .unwrap();
        let b = arm
            .sample(&v, actuator.as_ref(), &signal, &task(), &fine)
            .unwrap();
        for (k, x) in a.iter().enumerate() {
            let y = &b[100 * k];
            assert!(
                (x.position[0] - y.position[0]).abs() <= 1e-12
                    && (x.speed[0] - y.speed[0]).abs() <= 1e-12,
                "{curve:?} at t = {}: coarse {x:?} vs fine {y:?}",
                coarse[k]
            );
        }
        assert!((a.last().unwrap().position[0] - out.rest_position[0]).abs() <= 1e-12);
        assert_eq!(a.last().unwrap().speed[0], 0.0);
    }
}

#[test]
fn sub_breakaway_spline_never_moves() {
    let v = nominal();
    let arm = Arm1Dof::default();
    let i_b = breakaway(&v, v[N] * v[KT]);
    let mut rng = ChaCha8Rng::seed_from_u64(0x5911_0008);
    for _ in 0..20 {
        let mut curve = random_curve(&mut rng, I_MAX, i_b);
        for x in &mut curve.points {
            *x = rng.random_range(-0.999..=0.999) * i_b;
        }
        let signal = curve.spline().signal(&curve.points, 1.0);
        let out = arm
            .simulate(&v, &Current::default(), &signal, &task())
            .unwrap();
        assert_eq!(out.rest_position[0], 0.0, "{curve:?}");
        assert_eq!(out.rest_time, 1.0, "{curve:?}");
    }
}

#[test]
fn degree_above_five_is_unsupported() {
    let v = nominal();
    let signal = Spline {
        knots: 3,
        degree: 5,
    }
    .signal(&[0.5; 8], 1.0);
    assert!(
        Arm1Dof::default()
            .simulate(&v, &Current::default(), &signal, &task())
            .is_ok()
    );
    let mut signal = signal;
    signal.order = 7;
    signal.coefficients = vec![0.1; 21];
    match Arm1Dof::default().simulate(&v, &Current::default(), &signal, &task()) {
        Err(SimError::Unsupported(m)) => assert!(m.contains("degree"), "{m}"),
        other => panic!("{other:?}"),
    }
}

// ---------------------------------------------------------------------------
// 3. Exact gradients of the problem
// ---------------------------------------------------------------------------

/// (surrogate, residual θ, residual ω) at `z` with `z[i]` moved by `dz`.
fn outputs(problem: &Problem, z: &[f64], i: usize, dz: f64) -> Option<[f64; 3]> {
    let mut zp = z.to_vec();
    zp[i] += dz;
    let e = problem.evaluate(&zp).ok()?;
    Some([e.surrogate, e.residuals[0], e.residuals[1]])
}

/// The derivative of output `r` along `z[i]` by central differences, where
/// one is defined: for the first step `h` in 1e-4, 1e-5, 1e-6 at which
/// the central differences with `h` and `h/2` agree to 1e-7 (relative to at
/// least `floor`) and the one-sided differences show no kink at `z`, the
/// Richardson extrapolation of the two (error O(h⁴)). `None` next to an
/// event switch: a kink at `z` (a piece where the command is exactly zero,
/// say, makes |T| kink) or within reach of every step.
fn central_derivative(problem: &Problem, z: &[f64], i: usize, r: usize, floor: f64) -> Option<f64> {
    let f0 = outputs(problem, z, i, 0.0)?[r];
    for h in [1e-4, 1e-5, 1e-6] {
        let (up, dn) = (
            outputs(problem, z, i, h)?[r],
            outputs(problem, z, i, -h)?[r],
        );
        let (up2, dn2) = (
            outputs(problem, z, i, 0.5 * h)?[r],
            outputs(problem, z, i, -0.5 * h)?[r],
        );
        let (a, b) = ((up - dn) / (2.0 * h), (up2 - dn2) / h);
        let scale = a.abs().max(floor);
        // Forward minus backward difference: O(h) where smooth, a jump's
        // size at every h at a kink.
        let (kink, kink2) = ((up - 2.0 * f0 + dn) / h, (up2 - 2.0 * f0 + dn2) / (0.5 * h));
        let kinked = kink.abs() > 1e-7 * scale && kink2.abs() > 0.75 * kink.abs();
        if (a - b).abs() <= 1e-7 * scale && !kinked {
            return Some((4.0 * b - a) / 3.0);
        }
        if kinked {
            return None;
        }
    }
    None
}

/// Checks the exact gradients of `problem` at `z` against central
/// differences; returns (components checked, skipped, worst relative error).
fn check_gradients(problem: &Problem, z: &[f64], what: &str) -> (usize, usize, f64) {
    let (eval, grad) = problem.evaluate_with_gradient(z).unwrap();
    assert!(grad.exact, "{what}");
    // The same values as `evaluate`.
    let plain = problem.evaluate(z).unwrap();
    assert_eq!(plain.surrogate, eval.surrogate, "{what}");
    assert_eq!(plain.residuals, eval.residuals, "{what}");
    let exact = [&grad.surrogate, grad.residual_row(0), grad.residual_row(1)];
    let (mut checked, mut skipped, mut worst) = (0, 0, 0.0_f64);
    for (r, g) in exact.iter().enumerate() {
        // Components far below the largest of their gradient are compared
        // relative to 1e-3 of it (differences cannot resolve them better).
        let floor = 1e-3 * g.iter().fold(1e-6_f64, |m, x| m.max(x.abs()));
        for i in 0..z.len() {
            let Some(fd) = central_derivative(problem, z, i, r, floor) else {
                skipped += 1;
                continue;
            };
            let rel = (g[i] - fd).abs() / fd.abs().max(floor);
            worst = worst.max(rel);
            assert!(
                rel <= 1e-6,
                "{what}: d/dz[{i}] of output {r}: exact {} vs central {fd} (relative {rel:.2e})",
                g[i]
            );
            checked += 1;
        }
    }
    (checked, skipped, worst)
}

/// A random curve for the gradient checks: exact zeros in the control
/// points (which the reference comparisons keep on purpose) are moved off
/// zero, since a piece where the command is exactly zero while the arm
/// moves is an event switch (|T| has a kink there).
fn gradient_curve(rng: &mut ChaCha8Rng, max: f64, i_b: f64) -> Curve {
    let mut curve = random_curve(rng, max, i_b);
    for x in &mut curve.points {
        if *x == 0.0 {
            *x = rng.random_range(-0.05..=0.05) * max;
        }
    }
    curve
}

fn spline_problem(curve: &Curve, actuator: Box<dyn Actuator>, studied: &[&str]) -> Problem {
    Problem::new(
        task(),
        Box::new(Arm1Dof::default()),
        actuator,
        Box::new(curve.spline()),
        Box::new(Rms::default()),
        studied,
    )
    .unwrap()
}

#[test]
fn exact_gradients_match_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5911_0009);
    let i_b = breakaway(&nominal(), 54.0 * 0.0267);
    let (mut checked, mut skipped, mut curves) = (0, 0, 0);
    let mut worst = 0.0_f64;
    let mut draws = 0;
    while curves < 24 {
        draws += 1;
        assert!(draws < 200, "too many curves fail");
        let curve = gradient_curve(&mut rng, I_MAX, i_b);
        let studied: &[&str] = match draws % 3 {
            0 => &["coulomb_friction"],
            1 => &["torque_friction"],
            _ => &["inertia"],
        };
        let problem = spline_problem(&curve, Box::new(Current::default()), studied);
        if problem.evaluate(&curve.points).is_err() {
            continue;
        }
        curves += 1;
        let (c, s, w) = check_gradients(&problem, &curve.points, &format!("{curve:?} {studied:?}"));
        (checked, skipped, worst) = (checked + c, skipped + s, worst.max(w));
    }
    eprintln!(
        "current gradients: {curves} curves, {checked} components agree with central \
         differences to relative {worst:.2e} ({skipped} skipped next to an event switch)"
    );
    assert!(checked >= 500, "only {checked} components checked");
    assert!(
        skipped * 20 <= checked,
        "{skipped} skipped vs {checked} checked"
    );
}

#[test]
fn voltage_gradients_match_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5911_000a);
    let v_b = breakaway_voltage(&nominal());
    let (mut checked, mut skipped, mut curves) = (0, 0, 0);
    let mut worst = 0.0_f64;
    let mut draws = 0;
    while curves < 8 {
        draws += 1;
        assert!(draws < 100, "too many curves fail");
        let curve = gradient_curve(&mut rng, 6.0, v_b);
        let problem = spline_problem(&curve, Box::new(Voltage::default()), &["viscous_friction"]);
        if problem.evaluate(&curve.points).is_err() {
            continue;
        }
        curves += 1;
        let (c, s, w) = check_gradients(&problem, &curve.points, &format!("{curve:?}"));
        (checked, skipped, worst) = (checked + c, skipped + s, worst.max(w));
    }
    eprintln!(
        "voltage gradients: {curves} curves, {checked} components agree with central \
         differences to relative {worst:.2e} ({skipped} skipped next to an event switch)"
    );
    assert!(checked >= 150, "only {checked} components checked");
}

#[test]
fn solvers_see_the_same_gradient_signed_by_direction() {
    let curve = Curve {
        knots: 5,
        degree: 3,
        t_f: 1.0,
        points: vec![1.2, 1.0, 0.4, -0.6, -1.0, -0.2, 0.05, 0.02],
    };
    let problem = spline_problem(&curve, Box::new(Current::default()), &["coulomb_friction"]);
    let (_, g) = problem.evaluate_with_gradient(&curve.points).unwrap();
    let n = curve.points.len();
    for (direction, s) in [(Direction::Minimise, 1.0), (Direction::Maximise, -1.0)] {
        let nlp = problem.nlp(direction);
        let (mut c, mut grad, mut jac) = ([0.0; 2], vec![0.0; n], vec![0.0; 2 * n]);
        nlp.eval_with_gradient(&curve.points, &mut c, &mut grad, &mut jac)
            .unwrap();
        for i in 0..n {
            assert_eq!(grad[i], s * g.surrogate[i]);
            assert_eq!(jac[i], g.residual_row(0)[i]);
            assert_eq!(jac[n + i], g.residual_row(1)[i]);
        }
    }
}

#[test]
fn torque_touching_zero_at_a_knot_and_sampling_there() {
    // Two equal zero control points of a quadratic spline make the torque
    // touch zero (a double root) at a knot, here met right after a sample
    // split: the arm must neither chatter nor change its motion.
    let v = nominal();
    let arm = Arm1Dof::default();
    let i_b = 0.16894835871115518;
    let z = [
        -0.5325060988950163,
        i_b,
        -1.3374498679120261,
        1.5018906746420448,
        -i_b,
        0.0,
        0.0,
        -i_b,
        -0.02129850353459034,
        -1.762282408489808,
        -1.5540284931755295,
        -0.4834885833347702,
        -1.7109907927317467,
        i_b,
    ];
    let signal = Spline {
        knots: 12,
        degree: 2,
    }
    .signal(&z, 1.0);
    let out = arm
        .simulate(&v, &Current::default(), &signal, &task())
        .unwrap();
    let times: Vec<f64> = (0..50)
        .map(|i| i as f64 * (out.rest_time + 0.1) / 49.0)
        .collect();
    let states = arm
        .sample(&v, &Current::default(), &signal, &task(), &times)
        .unwrap();
    assert!((states.last().unwrap().position[0] - out.rest_position[0]).abs() <= 1e-12);
    let curve = Curve {
        knots: 12,
        degree: 2,
        t_f: 1.0,
        points: z.to_vec(),
    };
    let want = Reference::new(&v, &Current::default())
        .run(&curve, 0.0)
        .unwrap();
    assert!((out.rest_position[0] - want.rest_position).abs() <= POSITION_TOL);
}

/// A cubic spline over few, long intervals whose last control points push,
/// drop to around breakaway and push again: the arm often stops inside the
/// last interval and then sticks, or breaks away again before `t_f`.
fn stop_and_go_at_the_end(rng: &mut ChaCha8Rng, max: f64, i_b: f64) -> Curve {
    let knots = rng.random_range(3..=5);
    let n = knots + 3;
    let mut points: Vec<f64> = (0..n).map(|_| rng.random_range(-max..=max)).collect();
    points[n - 4] = rng.random_range(0.3 * max..=max);
    points[n - 3] = rng.random_range(-2.0 * i_b..=0.5 * i_b);
    points[n - 2] = rng.random_range(-1.5 * i_b..=1.5 * i_b);
    points[n - 1] = if rng.random_bool(0.5) {
        rng.random_range(-i_b..=i_b)
    } else {
        rng.random_range(-max..=max)
    };
    Curve {
        knots,
        degree: 3,
        t_f: 1.0,
        points,
    }
}

/// The constraint branch cannot claim a rest the arm does not reach (the
/// spline Table II's maximisers once ended "feasible" on a branch that went
/// back through zero speed while the arm had broken away again and was
/// moving at 0.4 rad/s). On random splines: the branch is the motion itself
/// unless the arm ends stuck after a stop in the last interval; then it has
/// gone on past the stop, backwards, and only as far as its speed allows:
/// `(θ_b − θ)·ω_b ≥ 0` and `|θ_b − θ| ≤ |ω_b|·h`, so `ω_b = 0` means
/// `θ_b = θ`.
#[test]
fn constraint_branch_continues_only_through_a_final_stop() {
    let v = nominal();
    let arm = Arm1Dof::default();
    let drives: [(Box<dyn Actuator>, f64); 2] = [
        (Box::new(Current::default()), I_MAX),
        (Box::new(Voltage::default()), 6.0),
    ];
    for (drive, max) in &drives {
        let g = Reference::new(&v, drive.as_ref()).g;
        let i_b = breakaway(&v, g);
        let mut rng = ChaCha8Rng::seed_from_u64(0x5911_00b7);
        let (mut continued, mut restarted) = (0, 0);
        for _ in 0..1500 {
            let curve = stop_and_go_at_the_end(&mut rng, *max, i_b);
            let signal = curve.spline().signal(&curve.points, curve.t_f);
            let Ok(o) = arm.simulate(&v, drive.as_ref(), &signal, &task()) else {
                continue;
            };
            let (truth, branch) = (o.end_of_stroke, o.constraint_state);
            let h = curve.t_f / curve.knots as f64;
            if truth.speed[0] != 0.0 {
                assert_eq!(branch, truth, "{curve:?}: moving at t_f, yet a branch");
                // Did it stop inside the last interval and go on?
                let start = curve.t_f - h;
                let times: Vec<f64> = (1..400).map(|i| start + h * i as f64 / 400.0).collect();
                let states = arm
                    .sample(&v, drive.as_ref(), &signal, &task(), &times)
                    .unwrap();
                restarted += usize::from(states.iter().any(|s| s.speed[0] == 0.0));
            } else if branch != truth {
                continued += 1;
                let gap = branch.position[0] - truth.position[0];
                assert!(
                    gap * branch.speed[0] >= 0.0 && gap.abs() <= branch.speed[0].abs() * h + 1e-12,
                    "{curve:?}: stuck at {truth:?}, branch {branch:?}"
                );
            }
        }
        eprintln!(
            "{drive:?}: {continued} branches through a final stop, {restarted} stops with a restart"
        );
        assert!(
            continued >= 30,
            "only {continued} curves end stuck after a last-interval stop"
        );
        assert!(
            restarted >= 30,
            "only {restarted} curves stop and go on in the last interval"
        );
    }
}
