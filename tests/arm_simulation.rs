//! Acceptance tests of the arm's exact, event-driven simulation (paper
//! eq. 2–4, Table I).
//!
//! The main check runs the simulator against an independent reference
//! written here from eq. 2–3: a fixed-step RK4 integrator (dt ≤ 1e-5 s) that
//! locates its own events (speed reaching zero, the torque crossing zero
//! with a voltage drive) by bisection on the RK4 step, applies eq. 3's stick
//! test at ω = 0, skips stuck intervals and steps exactly onto segment
//! boundaries. The other tests check invariants that hold exactly: sticking
//! below breakaway, odd symmetry, dissipation in the run-out, runaway
//! detection and the closed-form steady state at constant voltage.

use equifinal::arm1dof::{AfterStroke, Arm1Dof, Current, Voltage};
use equifinal::core::{Actuator, MotorConstants, Plant, Signal, SimError, State, Task};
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

fn nominal_values(arm: &Arm1Dof) -> Vec<f64> {
    arm.parameters().iter().map(|p| p.nominal).collect()
}

fn nominal() -> Vec<f64> {
    let values = nominal_values(&Arm1Dof::default());
    assert_eq!(values, [0.19, -0.05, 0.22, 0.17, 0.0267, 54.0], "Table I");
    values
}

/// The breakaway current μc / ((1 − μt)·n·kt) of eq. 3–4.
fn breakaway_current(v: &[f64]) -> f64 {
    v[MU_C] / ((1.0 - v[MU_T]) * v[N] * v[KT])
}

fn task(stroke_time: f64) -> Task {
    Task {
        stroke_time,
        ..Default::default()
    }
}

fn sign(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

/// `x` moved by `k` floats towards +∞ (towards −∞ for negative `k`); `x ≠ 0`.
fn ulps(x: f64, k: i64) -> f64 {
    let bits = x.to_bits() as i64 + if x > 0.0 { k } else { -k };
    f64::from_bits(bits as u64)
}

// ---------------------------------------------------------------------------
// The reference: eq. 2–3 integrated by RK4 with located events.
// ---------------------------------------------------------------------------

/// The arm of eq. 2–3 with joint torque `T = g·u − d·ω`.
#[derive(Debug, Clone, Copy)]
struct Reference {
    mu_c: f64,
    mu_v: f64,
    mu_t: f64,
    inertia: f64,
    /// Torque per unit command.
    g: f64,
    /// Torque per unit speed lost to back-EMF (zero for a current drive).
    d: f64,
    /// The same after the stroke (zero for a voltage drive switched off).
    d_runout: f64,
    /// Largest RK4 step, s.
    dt: f64,
}

/// How the reference arm moves: stuck (ω = 0 held), or sliding in direction `s`.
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

/// Events the reference met.
#[derive(Debug, Clone, Copy, Default)]
struct Events {
    /// The speed reached zero and the arm stuck.
    stops: usize,
    /// The speed reached zero and the arm went on the other way.
    reversals: usize,
    /// The arm broke away from rest.
    breakaways: usize,
    /// The torque changed sign while the arm was moving (voltage drive).
    torque_crossings: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum RefError {
    Runaway,
    NoRest,
}

#[derive(Debug, Clone)]
struct RefOutcome {
    /// State at each break of the signal (index 0 is the start, the last is t_f).
    at_breaks: Vec<(f64, f64)>,
    rest_position: f64,
    rest_time: f64,
    /// Events during the stroke (the run-out's final stop not counted).
    stroke_events: Events,
}

impl Reference {
    /// A current drive, eq. 4: T = n·kt·I.
    fn current(v: &[f64]) -> Self {
        let law = Current::default().torque_law(&MotorConstants {
            torque_constant: v[KT],
            gear_ratio: v[N],
        });
        let g = v[N] * v[KT];
        assert_eq!(law.gain, g, "current drive gain is n·kt");
        assert_eq!(law.damping, 0.0, "current drive has no damping");
        Self::with_law(v, g, 0.0)
    }

    /// A DC motor on a voltage: T = g·V − d·ω with g = n·kt/R, d = (n·kt)²/R.
    fn voltage(v: &[f64], drive: &Voltage) -> Self {
        let law = drive.torque_law(&MotorConstants {
            torque_constant: v[KT],
            gear_ratio: v[N],
        });
        let k = v[N] * v[KT];
        let r = drive.resistance;
        assert!((law.gain - k / r).abs() <= 1e-15 * law.gain);
        assert!((law.damping - k * k / r).abs() <= 1e-15 * law.damping);
        let mut reference = Self::with_law(v, law.gain, law.damping);
        // With the bridge off after the stroke no current flows: T = 0.
        if drive.runout == AfterStroke::Coast {
            reference.d_runout = 0.0;
        }
        reference
    }

    fn with_law(v: &[f64], g: f64, d: f64) -> Self {
        Reference {
            mu_c: v[MU_C],
            mu_v: v[MU_V],
            mu_t: v[MU_T],
            inertia: v[J],
            g,
            d,
            d_runout: d,
            dt: DT,
        }
    }

    fn torque(&self, u: f64, omega: f64) -> f64 {
        self.g * u - self.d * omega
    }

    /// Eq. 3's stick test at ω = 0: the friction available there,
    /// `min(μc + μt|T|, |T|)`, cancels the whole torque (a tie sticks).
    fn holds(&self, torque: f64) -> bool {
        (self.mu_c + self.mu_t * torque.abs()).min(torque.abs()) == torque.abs()
    }

    /// Eq. 2 with `sign(ω)` fixed to `s` and `|T|` to `σ·T`: the smooth
    /// vector field of one branch, integrated until an event leaves it.
    fn accel(&self, u: f64, omega: f64, s: f64, sigma: f64) -> f64 {
        let t = self.torque(u, omega);
        (t - self.mu_v * omega - s * (self.mu_c + self.mu_t * sigma * t)) / self.inertia
    }

    /// One classical RK4 step of (θ, ω) on the branch (s, σ).
    fn rk4(&self, u: f64, s: f64, sigma: f64, theta: f64, omega: f64, h: f64) -> (f64, f64) {
        let f = |w: f64| self.accel(u, w, s, sigma);
        let (k1t, k1w) = (omega, f(omega));
        let (k2t, k2w) = (omega + 0.5 * h * k1w, f(omega + 0.5 * h * k1w));
        let (k3t, k3w) = (omega + 0.5 * h * k2w, f(omega + 0.5 * h * k2w));
        let (k4t, k4w) = (omega + h * k3w, f(omega + h * k3w));
        (
            theta + h / 6.0 * (k1t + 2.0 * k2t + 2.0 * k3t + k4t),
            omega + h / 6.0 * (k1w + 2.0 * k2w + 2.0 * k3w + k4w),
        )
    }

    /// Whether the step to speed `omega` left the branch (s, σ): the speed
    /// reached zero, or the torque changed sign.
    fn left_branch(&self, u: f64, s: f64, sigma: f64, omega: f64) -> bool {
        s * omega <= 0.0 || (self.d != 0.0 && sigma * self.torque(u, omega) < 0.0)
    }

    /// Advances `st` by `duration` at constant command `u`, ending exactly
    /// at `duration`; returns the time into it at which the arm came to rest
    /// for good, if it did.
    fn advance(&self, st: &mut RefState, u: f64, duration: f64, ev: &mut Events) -> Option<f64> {
        let mut t = 0.0;
        loop {
            let s = match st.motion {
                Motion::Stuck => {
                    // At rest T = g·u; the command is constant until `duration`.
                    let t0 = self.torque(u, 0.0);
                    if self.holds(t0) {
                        return Some(t);
                    }
                    ev.breakaways += 1;
                    st.motion = Motion::Sliding(sign(t0));
                    sign(t0)
                }
                Motion::Sliding(s) => s,
            };
            if t >= duration {
                return None;
            }
            // |T| = σ·T on this step; a wrong guess at T = 0 is an event at once.
            let sigma = sign(self.torque(u, st.omega));
            let left = duration - t;
            let h = if left <= self.dt * (1.0 + 1e-9) {
                left
            } else {
                self.dt
            };
            let (theta1, omega1) = self.rk4(u, s, sigma, st.theta, st.omega, h);
            if !self.left_branch(u, s, sigma, omega1) {
                (st.theta, st.omega) = (theta1, omega1);
                t = if h == left { duration } else { t + h };
                continue;
            }
            // Locate the event: the shortest RK4 step that leaves the branch.
            let (mut lo, mut hi) = (0.0_f64, h);
            loop {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                let (_, w) = self.rk4(u, s, sigma, st.theta, st.omega, mid);
                if self.left_branch(u, s, sigma, w) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            (st.theta, st.omega) = self.rk4(u, s, sigma, st.theta, st.omega, hi);
            t = if hi == left { duration } else { t + hi };
            if s * st.omega <= 0.0 {
                // ω = 0: stick (eq. 3) or go on the way the torque pushes.
                st.omega = 0.0;
                let t0 = self.torque(u, 0.0);
                if self.holds(t0) {
                    st.motion = Motion::Stuck;
                    ev.stops += 1;
                } else {
                    st.motion = Motion::Sliding(sign(t0));
                    ev.reversals += usize::from(sign(t0) != s);
                }
            } else {
                ev.torque_crossings += 1;
            }
        }
    }

    /// Stroke from rest at `start` under `levels` (equal pieces over
    /// `stroke_time`), then the run-out at zero command until the arm sticks.
    fn run(&self, levels: &[f64], stroke_time: f64, start: f64) -> Result<RefOutcome, RefError> {
        let signal = Signal::piecewise_constant(stroke_time, levels);
        let mut st = RefState {
            theta: start,
            omega: 0.0,
            motion: Motion::Stuck,
        };
        let mut ev = Events::default();
        let mut at_breaks = vec![(st.theta, st.omega)];
        for (k, &u) in levels.iter().enumerate() {
            let h = signal.breaks[k + 1] - signal.breaks[k];
            self.advance(&mut st, u, h, &mut ev);
            at_breaks.push((st.theta, st.omega));
        }
        let stroke_events = ev;
        // Run-out, with the drive's torque law after the stroke. With zero
        // command the branch is linear in ω, so an arm that does not
        // decelerate at t_f never will: friction has turned negative (eq. 2
        // with μv < 0 and |ω| ≥ μc/|μv|).
        let runout = Reference {
            d: self.d_runout,
            ..*self
        };
        if let Motion::Sliding(s) = st.motion {
            let sigma = sign(runout.torque(0.0, st.omega));
            if s * runout.accel(0.0, st.omega, s, sigma) >= 0.0 {
                return Err(RefError::Runaway);
            }
        }
        let mut rest_time = stroke_time;
        loop {
            if rest_time - stroke_time >= MAX_RUNOUT {
                return Err(RefError::NoRest);
            }
            if let Some(after) = runout.advance(&mut st, 0.0, 1.0, &mut ev) {
                rest_time += after;
                break;
            }
            rest_time += 1.0;
        }
        Ok(RefOutcome {
            at_breaks,
            rest_position: st.theta,
            rest_time,
            stroke_events,
        })
    }
}

// ---------------------------------------------------------------------------
// Profiles
// ---------------------------------------------------------------------------

/// A random 10-level profile with |u| ≤ `max`, drawn from a mix of families
/// that make the arm stop, stick, break away and reverse mid-stroke.
/// `breakaway` is the command at which the arm just holds at rest.
fn random_profile(rng: &mut ChaCha8Rng, max: f64, breakaway: f64) -> Vec<f64> {
    let family = rng.random_range(0..5);
    (0..10)
        .scan(1.0_f64, |dir, k| {
            let u = match family {
                // Anything in the box.
                0 => rng.random_range(-max..=max),
                // Small commands around breakaway: sticks and breakaways.
                1 => rng.random_range(-3.0 * breakaway..=3.0 * breakaway),
                // Strong pushes whose direction flips now and then.
                2 => {
                    if rng.random_bool(0.35) {
                        *dir = -*dir;
                    }
                    *dir * rng.random_range(0.2 * max..=max)
                }
                // Stop-and-go: zeros, exact breakaway ties, and pushes.
                3 => match rng.random_range(0..4) {
                    0 => 0.0,
                    1 => sign(rng.random_range(-1.0..1.0)) * breakaway,
                    _ => rng.random_range(-max..=max),
                },
                // Accelerate, then brake hard: stops and reversals near t_f.
                _ => {
                    let push = rng.random_range(0.3 * max..=max);
                    if k < 4 {
                        push
                    } else {
                        -rng.random_range(0.0..=max)
                    }
                }
            };
            Some(u)
        })
        .collect()
}

/// Runs the simulator and the reference on one profile and returns the
/// largest position disagreement (rad) if both came to rest, or `None` if
/// both reported the same failure.
fn compare(
    arm: &Arm1Dof,
    values: &[f64],
    actuator: &dyn Actuator,
    reference: &Reference,
    levels: &[f64],
    events: &mut Vec<Events>,
) -> Option<f64> {
    let stroke_time = 1.0;
    let task = task(stroke_time);
    let signal = Signal::piecewise_constant(stroke_time, levels);
    let got = arm.simulate(values, actuator, &signal, &task);
    let want = reference.run(levels, stroke_time, task.start[0]);
    let (got, want) = match (got, want) {
        (Ok(got), Ok(want)) => (got, want),
        (Err(SimError::Runaway { .. }), Err(RefError::Runaway)) => return None,
        (Err(SimError::NoRest { .. }), Err(RefError::NoRest)) => return None,
        (got, want) => panic!("profile {levels:?}: simulator {got:?}, reference {want:?}"),
    };
    events.push(want.stroke_events);
    let ctx = |what: &str| format!("{what} for profile {levels:?}");

    let rest_error = (got.rest_position[0] - want.rest_position).abs();
    assert!(
        rest_error <= POSITION_TOL,
        "{}: simulator {} vs reference {} (|Δ| = {rest_error:.3e} rad)",
        ctx("rest position"),
        got.rest_position[0],
        want.rest_position
    );
    let (theta_f, omega_f) = *want.at_breaks.last().unwrap();
    assert!(
        (got.end_of_stroke.position[0] - theta_f).abs() <= POSITION_TOL
            && (got.end_of_stroke.speed[0] - omega_f).abs() <= POSITION_TOL,
        "{}: simulator {:?} vs reference ({theta_f}, {omega_f})",
        ctx("end of stroke"),
        got.end_of_stroke
    );
    assert!(
        (got.rest_time - want.rest_time).abs() <= 1e-6,
        "{}: simulator {} vs reference {}",
        ctx("rest time"),
        got.rest_time,
        want.rest_time
    );
    // The whole trajectory at the segment boundaries, through `sample`.
    let sampled = arm
        .sample(values, actuator, &signal, &task, &signal.breaks)
        .unwrap();
    let mut worst = rest_error;
    for (k, (s, &(theta, omega))) in sampled.iter().zip(&want.at_breaks).enumerate() {
        let e = (s.position[0] - theta)
            .abs()
            .max((s.speed[0] - omega).abs());
        assert!(
            e <= POSITION_TOL,
            "{}: at break {k} sampled {s:?} vs reference ({theta}, {omega})",
            ctx("state")
        );
        worst = worst.max(e);
    }
    let last = sampled.last().unwrap();
    assert!(
        (last.position[0] - got.end_of_stroke.position[0]).abs() <= 1e-12
            && (last.speed[0] - got.end_of_stroke.speed[0]).abs() <= 1e-12,
        "{}: {last:?} vs {:?}",
        ctx("sample at t_f"),
        got.end_of_stroke
    );
    Some(worst)
}

/// Checks `count` random profiles against the reference and that enough of
/// them stop or reverse mid-stroke.
fn check_against_reference(
    values: &[f64],
    actuator: &dyn Actuator,
    reference: &Reference,
    max: f64,
    breakaway: f64,
    seed: u64,
    count: usize,
) -> (f64, Vec<Events>) {
    let arm = Arm1Dof::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut events = Vec::new();
    let mut worst = 0.0_f64;
    let mut draws = 0;
    while events.len() < count {
        draws += 1;
        assert!(draws <= 4 * count, "too many profiles fail to come to rest");
        let levels = random_profile(&mut rng, max, breakaway);
        if let Some(e) = compare(&arm, values, actuator, reference, &levels, &mut events) {
            worst = worst.max(e);
        }
    }
    if draws > count {
        eprintln!(
            "seed {seed:#x}: {} of {draws} profiles ran away or did not rest, in both",
            draws - count
        );
    }
    (worst, events)
}

fn summarise(name: &str, worst: f64, events: &[Events]) -> (usize, usize, usize) {
    let stopping = events.iter().filter(|e| e.stops > 0).count();
    let reversing = events.iter().filter(|e| e.reversals > 0).count();
    let crossing = events.iter().filter(|e| e.torque_crossings > 0).count();
    eprintln!(
        "{name}: {} profiles, max |Δ| = {worst:.3e} rad; mid-stroke stops in {stopping}, \
         reversals in {reversing}, torque zero crossings in {crossing}",
        events.len()
    );
    (stopping, reversing, crossing)
}

// ---------------------------------------------------------------------------
// 1. Agreement with the reference integrator
// ---------------------------------------------------------------------------

#[test]
fn current_drive_matches_reference_integrator() {
    let v = nominal();
    let reference = Reference::current(&v);
    let (worst, events) = check_against_reference(
        &v,
        &Current::default(),
        &reference,
        2.0,
        breakaway_current(&v),
        0x5eed_0001,
        100,
    );
    let (stopping, reversing, _) = summarise("current", worst, &events);
    assert!(stopping >= 15, "only {stopping} profiles stick mid-stroke");
    assert!(
        reversing >= 30,
        "only {reversing} profiles reverse mid-stroke"
    );
}

#[test]
fn current_drive_matches_reference_on_paper_variants() {
    // The paper's ±10 %, ±20 % variants of each varied parameter (and kt,
    // which scales the torque and with it μt|T|).
    let base = nominal();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0002);
    let mut all = Vec::new();
    let mut worst = 0.0_f64;
    for index in [MU_C, MU_V, MU_T, J, KT] {
        for change in [-0.2, -0.1, 0.1, 0.2] {
            let mut v = base.clone();
            v[index] *= 1.0 + change;
            let reference = Reference::current(&v);
            let seed = rng.random();
            let (w, events) = check_against_reference(
                &v,
                &Current::default(),
                &reference,
                2.0,
                breakaway_current(&v),
                seed,
                3,
            );
            worst = worst.max(w);
            all.extend(events);
        }
    }
    let (stopping, reversing, _) = summarise("current, variants", worst, &all);
    assert!(stopping + reversing >= 15, "too few stops/reversals");
}

#[test]
fn voltage_drive_switched_off_after_the_stroke_matches_reference() {
    let v = nominal();
    let drive = Voltage {
        runout: AfterStroke::Coast,
        ..Voltage::default()
    };
    let reference = Reference::voltage(&v, &drive);
    assert_eq!(reference.d_runout, 0.0);
    let breakaway_voltage = v[MU_C] / ((1.0 - v[MU_T]) * reference.g);
    let (worst, events) = check_against_reference(
        &v,
        &drive,
        &reference,
        6.0,
        breakaway_voltage,
        0x5eed_0005,
        20,
    );
    summarise("voltage ≤ 6 V, coasting run-out", worst, &events);
    // Coasting runs out further than braking: the same profile stops later
    // and, moving forward, ends further on.
    let braking = Voltage::default();
    let profile = [6.0, 6.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0, 3.0];
    let signal = Signal::piecewise_constant(1.0, &profile);
    let arm = Arm1Dof::default();
    let coast = arm.simulate(&v, &drive, &signal, &Task::default()).unwrap();
    let brake = arm
        .simulate(&v, &braking, &signal, &Task::default())
        .unwrap();
    assert_eq!(coast.end_of_stroke, brake.end_of_stroke);
    assert!(coast.end_of_stroke.speed[0] > 0.1);
    assert!(coast.rest_position[0] > brake.rest_position[0] + 1e-3);
    assert!(coast.rest_time > brake.rest_time);
}

#[test]
fn voltage_drive_matches_reference_integrator() {
    let v = nominal();
    let drive = Voltage::default();
    let reference = Reference::voltage(&v, &drive);
    let breakaway_voltage = v[MU_C] / ((1.0 - v[MU_T]) * reference.g);
    // Weak voltages stop and reverse; the full 24 V makes the back-EMF
    // brake so the torque changes sign while moving.
    let (w_weak, weak) = check_against_reference(
        &v,
        &drive,
        &reference,
        3.0,
        breakaway_voltage,
        0x5eed_0003,
        20,
    );
    let (w_full, full) = check_against_reference(
        &v,
        &drive,
        &reference,
        drive.max_voltage,
        breakaway_voltage,
        0x5eed_0004,
        10,
    );
    let (stopping, reversing, _) = summarise("voltage ≤ 3 V", w_weak, &weak);
    let (_, _, crossing) = summarise("voltage ≤ 24 V", w_full, &full);
    assert!(stopping >= 3, "only {stopping} profiles stick mid-stroke");
    assert!(
        reversing >= 5,
        "only {reversing} profiles reverse mid-stroke"
    );
    let crossing = crossing + weak.iter().filter(|e| e.torque_crossings > 0).count();
    assert!(
        crossing >= 5,
        "only {crossing} profiles cross T = 0 while moving"
    );
}

#[test]
fn reference_integrator_is_converged() {
    // The reference itself: halving its step must not move the rest
    // position by more than a small fraction of the tolerance, on a profile
    // with a breakaway, a reversal and a stop.
    let v = nominal();
    let levels = [1.5, 1.5, -2.0, -0.1, 0.0, 0.5, -1.0, 0.17, 0.0, 0.0];
    let fine = Reference {
        dt: DT / 2.0,
        ..Reference::current(&v)
    };
    let (a, b) = (
        Reference::current(&v).run(&levels, 1.0, 0.0).unwrap(),
        fine.run(&levels, 1.0, 0.0).unwrap(),
    );
    let e = a.stroke_events;
    assert!(
        e.breakaways >= 1 && e.reversals >= 1 && e.stops >= 1,
        "{e:?}"
    );
    assert!((a.rest_position - b.rest_position).abs() < 1e-9);
    assert!((a.rest_time - b.rest_time).abs() < 1e-9);
    // The same on a voltage profile whose torque changes sign while moving.
    let drive = Voltage::default();
    let levels = [3.0, 3.0, 1.0, 1.0, -3.0, 0.0, 0.1, 2.0, 0.0, 0.0];
    let fine = Reference {
        dt: DT / 2.0,
        ..Reference::voltage(&v, &drive)
    };
    let (a, b) = (
        Reference::voltage(&v, &drive)
            .run(&levels, 1.0, 0.0)
            .unwrap(),
        fine.run(&levels, 1.0, 0.0).unwrap(),
    );
    assert!(
        a.stroke_events.torque_crossings >= 1,
        "{:?}",
        a.stroke_events
    );
    assert!((a.rest_position - b.rest_position).abs() < 1e-9);
}

// ---------------------------------------------------------------------------
// 2. Sticking at rest
// ---------------------------------------------------------------------------

/// Asserts the arm never leaves `start` while sampled densely over the
/// stroke and a run-out.
fn assert_holds(
    values: &[f64],
    actuator: &dyn Actuator,
    levels: &[f64],
    stroke_time: f64,
    start: f64,
) {
    let arm = Arm1Dof::default();
    let task = Task {
        start: start.into(),
        ..task(stroke_time)
    };
    let signal = Signal::piecewise_constant(stroke_time, levels);
    let times: Vec<f64> = (0..=1200)
        .map(|i| i as f64 * stroke_time / 1000.0)
        .collect();
    let rest = State::one(start, 0.0);
    for (t, s) in times.iter().zip(
        arm.sample(values, actuator, &signal, &task, &times)
            .unwrap(),
    ) {
        assert_eq!(s, rest, "moved at t = {t} under {levels:?}");
    }
    let out = arm.simulate(values, actuator, &signal, &task).unwrap();
    assert_eq!(out.end_of_stroke, rest, "{levels:?}");
    assert_eq!(out.rest_position[0], start, "{levels:?}");
    assert_eq!(out.rest_time, stroke_time, "{levels:?}");
}

#[test]
fn arm_at_rest_holds_up_to_breakaway_current() {
    let v = nominal();
    let i_b = breakaway_current(&v);
    assert!((i_b - 0.169).abs() < 1e-3, "breakaway current {i_b}");
    for factor in [0.0, 0.5, 0.99, 1.0] {
        for dir in [1.0, -1.0] {
            assert_holds(
                &v,
                &Current::default(),
                &[dir * factor * i_b; 10],
                10.0,
                0.0,
            );
            assert_holds(
                &v,
                &Current::default(),
                &[dir * factor * i_b; 10],
                10.0,
                0.7,
            );
        }
    }
    // And the threshold is where eq. 3 puts it: just above, it moves.
    let arm = Arm1Dof::default();
    for dir in [1.0, -1.0] {
        let signal = Signal::piecewise_constant(10.0, &[dir * i_b * (1.0 + 1e-6); 10]);
        let s = arm
            .sample(&v, &Current::default(), &signal, &task(10.0), &[10.0])
            .unwrap()[0]
            .clone();
        assert!(dir * s.position[0] > 0.0 && dir * s.speed[0] > 0.0, "{s:?}");
    }
}

#[test]
fn arm_at_rest_holds_up_to_breakaway_voltage() {
    let v = nominal();
    let drive = Voltage::default();
    let g = Reference::voltage(&v, &drive).g;
    let v_b = v[MU_C] / ((1.0 - v[MU_T]) * g);
    for factor in [0.5, 0.99] {
        for dir in [1.0, -1.0] {
            assert_holds(&v, &drive, &[dir * factor * v_b; 10], 10.0, 0.0);
        }
    }
    let arm = Arm1Dof::default();
    let signal = Signal::piecewise_constant(10.0, &[v_b * 1.01; 10]);
    let s = arm
        .sample(&v, &drive, &signal, &task(10.0), &[10.0])
        .unwrap()[0]
        .clone();
    assert!(s.position[0] > 0.0 && s.speed[0] > 0.0, "{s:?}");
}

#[test]
fn property_random_sub_breakaway_profiles_never_move() {
    // Any profile whose every level is below breakaway (signs mixed), on
    // random paper variants and start positions, leaves the arm exactly put.
    let base = nominal();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0005);
    for _ in 0..40 {
        let mut v = base.clone();
        for i in [MU_C, MU_V, MU_T, J, KT] {
            v[i] *= 1.0 + rng.random_range(-0.2..=0.2);
        }
        let i_b = breakaway_current(&v);
        let levels: Vec<f64> = (0..10)
            .map(|_| rng.random_range(-0.999..=0.999) * i_b)
            .collect();
        let start = rng.random_range(-3.0..=3.0);
        assert_holds(&v, &Current::default(), &levels, 1.0, start);
    }
}

/// The paper's variants: each varied parameter at −20 %, −10 %, +10 %, +20 %,
/// and the nominal model.
fn paper_variants() -> Vec<Vec<f64>> {
    let base = nominal();
    let mut all = vec![base.clone()];
    for index in [MU_C, MU_V, MU_T, J, KT] {
        for change in [-0.2, -0.1, 0.1, 0.2] {
            let mut v = base.clone();
            v[index] *= 1.0 + change;
            all.push(v);
        }
    }
    all
}

#[test]
fn breakaway_ties_and_near_ties_barely_move_on_every_variant() {
    // A command at (or a few ulps above) a variant's breakaway current
    // either holds the arm (eq. 3's tie sticks) or, if rounding says it
    // breaks away, accelerates it by ~1e-16 rad/s²: either way the arm must
    // not go anywhere, and zero command afterwards must bring it to rest.
    let arm = Arm1Dof::default();
    let mut failures = Vec::new();
    for v in paper_variants() {
        let mut u = breakaway_current(&v);
        for above in 0..8 {
            for dir in [1.0, -1.0] {
                let mut levels = [0.0; 10];
                levels[0] = dir * u;
                let signal = Signal::piecewise_constant(1.0, &levels);
                let result = arm.simulate(&v, &Current::default(), &signal, &task(1.0));
                if !matches!(result, Ok(ref o) if o.rest_position[0].abs() <= 1e-12) {
                    failures.push(format!(
                        "values {v:?}, first level {} (+{above} ulp): {result:?}",
                        dir * u
                    ));
                }
            }
            u = ulps(u, 1);
        }
    }
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn stop_exactly_at_end_of_stroke_comes_to_rest() {
    // The nominal constraint ω(t_f) = 0 asks for a stop right at t_f. Find
    // the last level that puts the stop there (to the ulp) and check the
    // floats around it: each must come to rest where the stroke ended.
    let v = nominal();
    let arm = Arm1Dof::default();
    let head = [1.0, 1.0, 1.0, 0.5, 0.5, 0.0, 0.0, 0.0, 0.0];
    let signal = |last: f64| {
        let mut l = head.to_vec();
        l.push(last);
        Signal::piecewise_constant(1.0, &l)
    };
    let end = |last: f64| {
        arm.sample(&v, &Current::default(), &signal(last), &task(1.0), &[1.0])
            .unwrap()[0]
            .clone()
    };
    // Still moving forward at t_f with `hi`, stopped or reversed with `lo`.
    let (mut lo, mut hi) = (-2.0_f64, 0.0_f64);
    assert!(end(lo).speed[0] < 0.0 && end(hi).speed[0] > 0.0);
    loop {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if end(mid).speed[0] > 0.0 {
            hi = mid
        } else {
            lo = mid
        }
    }
    let mut failures = Vec::new();
    let mut last = ulps(lo, 20);
    for _ in 0..40 {
        let e = end(last);
        let result = arm.simulate(&v, &Current::default(), &signal(last), &task(1.0));
        let ok = matches!(result, Ok(ref o)
            if o.rest_position[0] >= e.position[0] - 1e-12 && o.rest_position[0] <= e.position[0] + 1e-9);
        if !ok {
            failures.push(format!(
                "last level {last:e}: end of stroke {e:?}, {result:?}"
            ));
        }
        last = ulps(last, -1);
    }
    assert!(
        failures.is_empty(),
        "profile {head:?} + [last]:\n{}",
        failures.join("\n")
    );
}

#[test]
fn sampling_at_the_stop_time_does_not_restart_the_arm() {
    // A sample time that falls on (within ulps of) the instant the arm
    // stops must not change what happens next.
    let v = nominal();
    let arm = Arm1Dof::default();
    let mut failures = Vec::new();
    let profiles: [(&dyn Actuator, [f64; 10]); 4] = [
        (
            &Current::default(),
            [1.0, 1.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        (
            &Current::default(),
            [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.0, 0.0, 0.0],
        ),
        (
            &Current::default(),
            [1.0, 1.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ),
        (
            &Voltage::default(),
            [3.0, 3.0, 0.05, 0.05, 0.05, 0.05, 0.0, 0.0, 0.0, 0.0],
        ),
    ];
    for (actuator, levels) in profiles {
        let signal = Signal::piecewise_constant(1.0, &levels);
        let out = arm.simulate(&v, actuator, &signal, &task(1.0)).unwrap();
        let state = |times: &[f64]| {
            arm.sample(&v, actuator, &signal, &task(1.0), times)
                .unwrap()
        };
        // The first instant from which the speed stays zero.
        let (mut lo, mut hi) = (0.05, out.rest_time + 0.01);
        assert!(state(&[lo])[0].speed[0] != 0.0 && state(&[hi])[0].speed[0] == 0.0);
        loop {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            if state(&[mid])[0].speed[0] != 0.0 {
                lo = mid
            } else {
                hi = mid
            }
        }
        let mut t = ulps(lo, -20);
        for _ in 0..40 {
            let later = state(&[t, out.rest_time + 1.0])[1].clone();
            if (later.position[0] - out.rest_position[0]).abs() > 1e-12 || later.speed[0] != 0.0 {
                failures.push(format!(
                    "{levels:?}: sampled at {t:e} then at {}: {later:?}, rest at {}",
                    out.rest_time + 1.0,
                    out.rest_position[0]
                ));
            }
            t = ulps(t, 1);
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------
// 3. Odd symmetry
// ---------------------------------------------------------------------------

fn assert_odd(values: &[f64], actuator: &dyn Actuator, levels: &[f64]) {
    let arm = Arm1Dof::default();
    let task = task(1.0);
    let signal = Signal::piecewise_constant(1.0, levels);
    let negated = signal.negated();
    let (a, b) = (
        arm.simulate(values, actuator, &signal, &task),
        arm.simulate(values, actuator, &negated, &task),
    );
    let (a, b) = match (a, b) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(SimError::Runaway { speed: x, .. }), Err(SimError::Runaway { speed: y, .. })) => {
            assert!((x + y).abs() <= 1e-12 * x.abs(), "{levels:?}");
            return;
        }
        (a, b) => panic!("{levels:?}: {a:?} vs negated {b:?}"),
    };
    let close = |x: f64, y: f64| (x + y).abs() <= 1e-12;
    assert!(
        close(a.rest_position[0], b.rest_position[0]),
        "{levels:?}: {a:?} vs {b:?}"
    );
    assert!(
        close(a.end_of_stroke.position[0], b.end_of_stroke.position[0]),
        "{levels:?}"
    );
    assert!(
        close(a.end_of_stroke.speed[0], b.end_of_stroke.speed[0]),
        "{levels:?}"
    );
    assert!((a.rest_time - b.rest_time).abs() <= 1e-12, "{levels:?}");
    let end = a.rest_time + 0.5;
    let times: Vec<f64> = (0..=600).map(|i| i as f64 * end / 600.0).collect();
    let sa = arm
        .sample(values, actuator, &signal, &task, &times)
        .unwrap();
    let sb = arm
        .sample(values, actuator, &negated, &task, &times)
        .unwrap();
    for ((t, x), y) in times.iter().zip(&sa).zip(&sb) {
        assert!(
            close(x.position[0], y.position[0]) && close(x.speed[0], y.speed[0]),
            "{levels:?} at t = {t}: {x:?} vs negated {y:?}"
        );
    }
    assert!(
        (sa.last().unwrap().position[0] - a.rest_position[0]).abs() <= 1e-12,
        "{levels:?}"
    );
}

#[test]
fn negating_the_profile_negates_the_motion() {
    let v = nominal();
    // Hand-picked: a plain stroke, one with a reversal and stops, and one
    // with breakaway ties.
    let i_b = breakaway_current(&v);
    for levels in [
        [1.2, 1.0, 0.5, 0.0, -0.5, -1.0, -1.0, -0.8, 0.0, 0.0],
        [2.0, -2.0, -2.0, 0.1, 0.0, 1.0, -0.3, 0.0, 0.0, 0.0],
        [i_b, 1.0, i_b, -i_b, 0.0, -1.5, i_b, 0.0, i_b, -i_b],
    ] {
        assert_odd(&v, &Current::default(), &levels);
    }
}

#[test]
fn property_symmetry_on_random_profiles() {
    let base = nominal();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0006);
    for i in 0..60 {
        let mut v = base.clone();
        if i % 2 == 1 {
            for k in [MU_C, MU_V, MU_T, J, KT] {
                v[k] *= 1.0 + rng.random_range(-0.2..=0.2);
            }
        }
        let levels = random_profile(&mut rng, 2.0, breakaway_current(&v));
        assert_odd(&v, &Current::default(), &levels);
        let levels = random_profile(&mut rng, 3.0, 0.1);
        assert_odd(&v, &Voltage::default(), &levels);
    }
}

// ---------------------------------------------------------------------------
// 4. Dissipation in the run-out
// ---------------------------------------------------------------------------

/// Samples the run-out densely and checks ½Jω² never rises (strictly falls
/// while moving) as long as the total friction opposes motion.
fn assert_runout_dissipates(values: &[f64], actuator: &dyn Actuator, levels: &[f64]) -> bool {
    let arm = Arm1Dof::default();
    let task = task(1.0);
    let signal = Signal::piecewise_constant(1.0, levels);
    let Ok(out) = arm.simulate(values, actuator, &signal, &task) else {
        return false;
    };
    if out.end_of_stroke.speed[0] == 0.0 {
        return false;
    }
    // Friction μv·ω + sign(ω)·μc (and the back-EMF) opposes motion below this.
    let positive_friction_below = if values[MU_V] < 0.0 {
        values[MU_C] / -values[MU_V]
    } else {
        f64::INFINITY
    };
    let span = out.rest_time - 1.0;
    let times: Vec<f64> = (0..=2000)
        .map(|i| 1.0 + span * 1.05 * i as f64 / 2000.0)
        .collect();
    let states = arm
        .sample(values, actuator, &signal, &task, &times)
        .unwrap();
    let energy = |s: &State| 0.5 * values[J] * s.speed[0] * s.speed[0];
    assert!((states[0].position[0] - out.end_of_stroke.position[0]).abs() <= 1e-12);
    assert!((states[0].speed[0] - out.end_of_stroke.speed[0]).abs() <= 1e-12);
    for (w, t) in states.windows(2).zip(times.windows(2)) {
        if w[0].speed[0].abs() >= positive_friction_below {
            continue;
        }
        assert!(
            energy(&w[1]) <= energy(&w[0]),
            "{levels:?}: energy rises from t = {} to {}: {:?} -> {:?}",
            t[0],
            t[1],
            w[0],
            w[1]
        );
        if w[0].speed[0] != 0.0 && t[1] < out.rest_time {
            assert!(
                energy(&w[1]) < energy(&w[0]),
                "{levels:?}: not slowing at t = {}",
                t[0]
            );
            assert_eq!(
                sign(w[1].speed[0]),
                sign(w[0].speed[0]),
                "no reversal at zero command"
            );
        }
    }
    let last = states.last().unwrap();
    assert_eq!(last.speed[0], 0.0);
    assert!((last.position[0] - out.rest_position[0]).abs() <= 1e-12);
    true
}

#[test]
fn runout_kinetic_energy_never_rises() {
    let base = nominal();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0007);
    let mut checked = 0;
    for i in 0..40 {
        let mut v = base.clone();
        if i % 2 == 1 {
            for k in [MU_C, MU_V, MU_T, J, KT] {
                v[k] *= 1.0 + rng.random_range(-0.2..=0.2);
            }
        }
        let levels = random_profile(&mut rng, 2.0, breakaway_current(&v));
        checked += usize::from(assert_runout_dissipates(&v, &Current::default(), &levels));
        let levels = random_profile(&mut rng, 24.0, 0.1);
        checked += usize::from(assert_runout_dissipates(&v, &Voltage::default(), &levels));
    }
    // A stroke that ends close to the speed where friction vanishes: the
    // run-out is long and decelerates slowly at first.
    let near = [2.0, 2.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let s = Arm1Dof::default()
        .simulate(
            &base,
            &Current::default(),
            &Signal::piecewise_constant(1.0, &near),
            &task(1.0),
        )
        .unwrap();
    assert!(s.end_of_stroke.speed[0] > 2.5 && s.rest_time > 3.0, "{s:?}");
    assert!(assert_runout_dissipates(&base, &Current::default(), &near));
    assert!(checked >= 40, "only {checked} strokes ended moving");
}

// ---------------------------------------------------------------------------
// 5. Runaway
// ---------------------------------------------------------------------------

#[test]
fn full_current_stroke_is_a_runaway() {
    let v = nominal();
    let arm = Arm1Dof::default();
    let signal = Signal::piecewise_constant(1.0, &[2.0; 10]);
    let end = arm
        .sample(&v, &Current::default(), &signal, &task(1.0), &[1.0])
        .unwrap()[0]
        .clone();
    assert!(end.speed[0] > 3.8, "{end:?}");
    match arm.simulate(&v, &Current::default(), &signal, &task(1.0)) {
        Err(SimError::Runaway { time, speed }) => {
            assert!((time - 1.0).abs() < 1e-12, "detected at {time}");
            assert!(
                (speed - end.speed[0]).abs() <= 1e-12 * end.speed[0],
                "{speed} vs {end:?}"
            );
        }
        other => panic!("expected a runaway, got {other:?}"),
    }
    match arm.simulate(&v, &Current::default(), &signal.negated(), &task(1.0)) {
        Err(SimError::Runaway { speed, .. }) => assert!(speed < -3.8),
        other => panic!("expected a runaway, got {other:?}"),
    }
}

#[test]
fn runaway_exactly_when_end_speed_reaches_friction_zero() {
    // Constant current over the stroke sweeps the end speed through
    // μc/|μv|; the run-out must end below it and run away at or above it.
    let base = nominal();
    let arm = Arm1Dof::default();
    for scale in [0.8, 1.0, 1.2] {
        let mut v = base.clone();
        v[MU_V] *= scale;
        let threshold = v[MU_C] / -v[MU_V];
        let (mut below, mut above) = (0, 0);
        for i in 0..=60 {
            let u = 0.3 + 1.2 * i as f64 / 60.0;
            let signal = Signal::piecewise_constant(1.0, &[u; 10]);
            let end = arm
                .sample(&v, &Current::default(), &signal, &task(1.0), &[1.0])
                .unwrap()[0]
                .clone();
            let result = arm.simulate(&v, &Current::default(), &signal, &task(1.0));
            if end.speed[0] >= threshold {
                above += 1;
                assert!(
                    matches!(result, Err(SimError::Runaway { .. })),
                    "u = {u}: {result:?}"
                );
            } else {
                below += 1;
                // Well below the threshold the run-out ends within the limit.
                if end.speed[0] < 0.95 * threshold {
                    let out = result.unwrap_or_else(|e| panic!("u = {u}, {end:?}: {e}"));
                    assert!(out.rest_position[0] > end.position[0]);
                } else {
                    assert!(
                        matches!(result, Ok(_) | Err(SimError::NoRest { .. })),
                        "u = {u}: {result:?}"
                    );
                }
            }
        }
        assert!(
            below > 5 && above > 5,
            "sweep misses the threshold: {below}/{above}"
        );
    }
}

// ---------------------------------------------------------------------------
// 6. Steady state at constant voltage
// ---------------------------------------------------------------------------

#[test]
fn constant_voltage_settles_to_closed_form_speed() {
    let v = nominal();
    let arm = Arm1Dof::default();
    let drive = Voltage::default();
    let Reference { g, d, .. } = Reference::voltage(&v, &drive);
    let (mu_c, mu_v, mu_t) = (v[MU_C], v[MU_V], v[MU_T]);
    // T = g·V − d·ω at steady state; by eq. 2 with ω' = 0 and σ = sign T:
    //   ω_ss = (g·V·(1 − σμt) − μc) / (d·(1 − σμt) + μv).
    // With μv < 0 the torque is still positive there only for
    // V < μc·d/(g·|μv|) (≈ 5.5 V); above, the arm settles with T < 0.
    let v_switch = mu_c * d / (g * -mu_v);
    assert!((v_switch - 5.48).abs() < 0.01, "{v_switch}");
    for volts in [0.5, 1.0, 3.0, 5.0, 8.0, 12.0, 24.0] {
        let sigma = if volts < v_switch { 1.0 } else { -1.0 };
        let k = 1.0 - sigma * mu_t;
        let omega_ss = (g * volts * k - mu_c) / (d * k + mu_v);
        assert_eq!(sign(g * volts - d * omega_ss), sigma, "branch at {volts} V");
        for dir in [1.0, -1.0] {
            let signal = Signal::piecewise_constant(5.0, &[dir * volts; 10]);
            let out = arm.simulate(&v, &drive, &signal, &task(5.0)).unwrap();
            let speed = out.end_of_stroke.speed[0];
            assert!(
                (speed - dir * omega_ss).abs() <= 1e-9 * omega_ss,
                "{} V: speed {speed}, closed form {}",
                dir * volts,
                dir * omega_ss
            );
        }
    }
}

// ---------------------------------------------------------------------------
// Properties of the event-driven stepping itself
// ---------------------------------------------------------------------------

#[test]
fn sampling_grid_does_not_change_the_motion() {
    // Splitting the stroke at sample times must not change the trajectory:
    // a coarse and a fine grid agree where they meet, and both end at the
    // simulated outcome.
    let v = nominal();
    let arm = Arm1Dof::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0008);
    for i in 0..30 {
        let (actuator, levels): (Box<dyn Actuator>, Vec<f64>) = if i % 3 == 2 {
            (
                Box::new(Voltage::default()),
                random_profile(&mut rng, 3.0, 0.1),
            )
        } else {
            (
                Box::new(Current::default()),
                random_profile(&mut rng, 2.0, breakaway_current(&v)),
            )
        };
        let signal = Signal::piecewise_constant(1.0, &levels);
        let Ok(out) = arm.simulate(&v, actuator.as_ref(), &signal, &task(1.0)) else {
            continue;
        };
        let end = out.rest_time + 1.0;
        let coarse: Vec<f64> = (0..=20).map(|k| k as f64 * end / 20.0).collect();
        let fine: Vec<f64> = (0..=2000).map(|k| k as f64 * end / 2000.0).collect();
        let a = arm
            .sample(&v, actuator.as_ref(), &signal, &task(1.0), &coarse)
            .unwrap();
        let b = arm
            .sample(&v, actuator.as_ref(), &signal, &task(1.0), &fine)
            .unwrap();
        for (k, x) in a.iter().enumerate() {
            let y = &b[100 * k];
            assert!(
                (x.position[0] - y.position[0]).abs() <= 1e-12
                    && (x.speed[0] - y.speed[0]).abs() <= 1e-12,
                "{levels:?} at t = {}: coarse {x:?} vs fine {y:?}",
                coarse[k]
            );
        }
        assert!((a.last().unwrap().position[0] - out.rest_position[0]).abs() <= 1e-12);
        assert_eq!(a.last().unwrap().speed[0], 0.0);
    }
}

#[test]
fn start_position_only_shifts_the_motion() {
    let v = nominal();
    let arm = Arm1Dof::default();
    let mut rng = ChaCha8Rng::seed_from_u64(0x5eed_0009);
    for _ in 0..20 {
        let levels = random_profile(&mut rng, 2.0, breakaway_current(&v));
        let signal = Signal::piecewise_constant(1.0, &levels);
        let start = rng.random_range(-2.0..=2.0);
        let shifted = Task {
            start: start.into(),
            ..task(1.0)
        };
        let (Ok(a), Ok(b)) = (
            arm.simulate(&v, &Current::default(), &signal, &task(1.0)),
            arm.simulate(&v, &Current::default(), &signal, &shifted),
        ) else {
            continue;
        };
        assert!(
            (b.rest_position[0] - start - a.rest_position[0]).abs() <= 1e-12,
            "{levels:?}"
        );
        assert_eq!(
            a.end_of_stroke.speed[0], b.end_of_stroke.speed[0],
            "{levels:?}"
        );
        assert_eq!(a.rest_time, b.rest_time, "{levels:?}");
    }
}
