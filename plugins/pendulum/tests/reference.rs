//! The plugin against an independent reference: fixed-step RK4 (dt =
//! 1e-5 s, finer in short pieces) with its own location of every event by
//! bisection to below 1e-12 s and its own stick, reverse and breakaway
//! logic, written from the model's equations, not from the plugin's code.
//!
//! The reference's events: the speed reaching zero (a step that ends on or
//! past zero; a step that starts at zero speed after a breakaway counts as
//! starting on the side of its direction, so a return through zero in the
//! very first step is found; and a step whose acceleration turns from
//! braking to driving has its speed minimum searched, so a dip to zero and
//! back inside one step is found too), breakaway while stuck under a
//! polynomial command (sampled every dt/10, so a tie at a piece start with
//! a rising torque breaks away at once), and the motor torque's sign change
//! (a step ends on it: `|τ_m|` kinks there).
//!
//! The tests: random piecewise-constant commands; commands built on
//! purpose from the model's constants to put events where an integrator
//! that locates them step by step can miss them (most fail on the
//! integrator before b673281), with the reference checked at a quarter of
//! its step; the reference against itself at a far finer step where an
//! event lies inside one of its steps; and two commands the plugin got
//! wrong before its slipping steps were bounded under polynomial commands
//! and the integrator fired a tie with a zero rate (a double turn inside
//! one step; a tie whose torque rises as t²).

use equifinal_core::{Current, Joints, Plant, Signal, SimError, Task};
use equifinal_pendulum::Pendulum;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;

use common::*;

/// A signal of polynomial pieces `(length, coefficients lowest power
/// first)`, padded to one order, holding `hold` after.
fn polynomial(pieces: &[(f64, Vec<f64>)], hold: f64) -> Signal {
    let order = pieces.iter().map(|p| p.1.len()).max().unwrap_or(1);
    let mut breaks = vec![0.0];
    let mut coefficients = Vec::new();
    for (len, c) in pieces {
        breaks.push(breaks.last().unwrap() + len);
        coefficients.extend(c);
        coefficients.extend(std::iter::repeat_n(0.0, order - c.len()));
    }
    Signal {
        breaks,
        order,
        channels: 1,
        coefficients,
        hold: Joints::one(hold),
    }
}

#[test]
fn rest_positions_match_an_independent_rk4_reference() {
    let plant = Pendulum::default();
    let values: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
    let reference = Ref::from_values(&values);
    let drive = Current { max_current: 2.0 };
    let task = Task::default();
    let hold = plant.holding_command(&values, &drive, &task).unwrap()[0];
    // Breakaway current from hanging down.
    let i_b = reference.up(0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let (mut stuck_at_start, mut stopped_mid_stroke, mut worst) = (0, 0, 0.0f64);
    let (mut compared, mut runaways) = (0, 0);
    for case in 0.. {
        if compared == 50 {
            break;
        }
        let segments = rng.random_range(2..=10);
        let kind = case % 5;
        let levels: Vec<f64> = (0..segments)
            .map(|k| match kind {
                // Near the breakaway current, either side.
                0 => i_b * rng.random_range(0.9..1.1) * if k % 3 == 2 { -1.0 } else { 1.0 },
                // A push, then nothing: the link stops mid-stroke and swings.
                1 => {
                    if k == 0 {
                        rng.random_range(0.5..2.0)
                    } else {
                        0.0
                    }
                }
                // Below breakaway throughout, then a push.
                2 if k < segments / 2 => i_b * rng.random_range(-0.9..0.9),
                _ => rng.random_range(-2.0..2.0),
            })
            .collect();
        let h = if case % 2 == 0 { hold } else { 0.0 };
        let stroke = if case % 3 == 0 { 0.6 } else { 1.0 };
        let mut signal = Signal::piecewise_constant(stroke, &levels);
        signal.hold = Joints::one(h);
        let o = match plant.simulate(&values, &drive, &signal, &task) {
            Ok(o) => o,
            // A link swung over the top spins up for ever (friction falls
            // with speed, μv < 0; a held torque helps): the reference would not stop.
            Err(SimError::Runaway { .. }) => {
                runaways += 1;
                continue;
            }
            Err(e) => panic!("case {case}: {e} {levels:?} hold {h} stroke {stroke}"),
        };
        compared += 1;
        let r = reference.simulate(&signal, task.start[0]);
        let err = (o.rest_position[0] - r.rest).abs();
        worst = worst.max(err);
        assert!(
            err < 1e-8,
            "case {case}: rest {} vs reference {} ({levels:?}, hold {h})",
            o.rest_position[0],
            r.rest
        );
        assert!(
            (o.end_of_stroke.position[0] - r.end_theta).abs() < 1e-8,
            "case {case}"
        );
        assert!(
            (o.end_of_stroke.speed[0] - r.end_omega).abs() < 1e-7,
            "case {case}"
        );
        stuck_at_start += usize::from(levels[0].abs() < i_b);
        stopped_mid_stroke += usize::from(o.end_of_stroke.speed[0] == 0.0);
    }
    // The cases cover sticking at the start and stops before the stroke ends.
    assert!(
        stuck_at_start >= 5 && stopped_mid_stroke >= 5,
        "stuck at start {stuck_at_start}, stopped mid-stroke {stopped_mid_stroke}, worst {worst:e}"
    );
    assert!(runaways < 25, "{runaways} runaways");
    eprintln!("worst rest-position difference {worst:e}, {runaways} runaways skipped");
}

/// What the reference must see for a case to be what its name says.
type Check = Box<dyn Fn(&[Event]) -> Result<(), String>>;

/// An adversarial command: the plant's parameter values, the start angle,
/// the signal, and what the reference must see for the case to be what its
/// name says.
struct Case {
    name: String,
    values: Vec<f64>,
    start: f64,
    signal: Signal,
    check: Check,
}

/// A breakaway at `at` (within 1e-9 s) in direction `dir`, followed by a
/// stop (sticking or reversing, as `reverses` says) less than `within` s later.
fn breakaway_then_stop(at: Option<f64>, dir: f64, reverses: bool, within: f64) -> Check {
    Box::new(move |events: &[Event]| {
        let found = events.windows(2).any(|w| match (w[0], w[1]) {
            (Event::Breakaway(t, s), stop) => {
                at.is_none_or(|a| (t - a).abs() < 1e-9)
                    && s == dir
                    && stop.time() - t < within
                    && matches!(stop, Event::Reverses(..)) == reverses
                    && !matches!(stop, Event::Breakaway(..))
            }
            _ => false,
        });
        if found {
            Ok(())
        } else {
            Err(format!(
                "no breakaway (at {at:?}, direction {dir}) then a stop (reversing: {reverses}) within {within:e} s"
            ))
        }
    })
}

/// A stop (sticking) between `from` and `to`, then a breakaway within
/// `within` s of it in direction `dir`.
fn sticks_then_breaks(from: f64, to: f64, within: f64, dir: f64) -> Check {
    Box::new(move |events: &[Event]| {
        let found = events.windows(2).any(|w| match (w[0], w[1]) {
            (Event::Sticks(t), Event::Breakaway(b, s)) => {
                t > from && t < to && b - t < within && s == dir
            }
            _ => false,
        });
        if found {
            Ok(())
        } else {
            Err(format!(
                "no stop in ({from}, {to}) then a breakaway (direction {dir}) within {within:e} s"
            ))
        }
    })
}

/// From rest at `theta` under `up(theta) + excess` for `t1`: the link
/// creeps upward. Returns that piece and the reference's state at its end.
fn creeping(r: &Ref, theta: f64, excess: f64, t1: f64) -> (Vec<f64>, (f64, f64)) {
    let first = vec![r.up(theta) + excess];
    let mut run = Run {
        r,
        theta,
        omega: 0.0,
        dir: None,
        at: 0.0,
        events: Vec::new(),
    };
    run.piece(&first, t1);
    assert_eq!(run.dir, Some(1.0));
    (first, (run.theta, run.omega))
}

/// `c` with its constant term shifted (by bisection, within ±1 A) so that
/// the link slipping upward from `state` under it, events ignored, reaches
/// `−eps` as its lowest speed over `[0, window]`.
fn dipping(r: &Ref, state: (f64, f64), c: &[f64], window: f64, eps: f64) -> Vec<f64> {
    let shifted = |x: f64| {
        let mut c = c.to_vec();
        c[0] += x;
        c
    };
    let (mut lo, mut hi) = (-1.0, 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if r.slip_min(1.0, &shifted(mid), state, window, true) > -eps {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    shifted(lo)
}

/// The commands, each built from the model's constants to put a stop or a
/// breakaway where a step-wise event search can miss it.
fn adversarial_cases() -> Vec<Case> {
    let nominal: Vec<f64> = Pendulum::default()
        .parameters()
        .iter()
        .map(|p| p.nominal)
        .collect();
    let r = Ref::from_values(&nominal);
    let mut cases = Vec::new();
    let mut add = |name: String, start: f64, signal: Signal, check| {
        cases.push(Case {
            name,
            values: nominal.clone(),
            start,
            signal,
            check,
        });
    };

    // (1) A reversal within the first integration step after a breakaway.
    // From rest at 1.2 rad a falling ramp breaks the link away upward at
    // the piece start and stops it `t_r` later (the speed ∝ d·t − K t²/2),
    // where the current is already below the downward breakaway current:
    // it reverses. The torque stays positive (no torque event to restart
    // the integration), and the piece ends soon after the stop, inside
    // what would be the integrator's first step.
    for t_r in [3e-5, 1e-4, 3e-4] {
        let th0 = 1.2;
        let d = 0.63;
        let k = 2.0 * d / t_r;
        let len = 1.2 * t_r;
        let u1 = r.up(th0) + d - k * len;
        assert!(r.up(th0) - d < r.down(th0) && u1 > 0.0);
        add(
            format!("reversal {t_r:.0e} s after a breakaway (ramp piece)"),
            th0,
            polynomial(
                &[
                    (len, vec![r.up(th0) + d, -k]),
                    (0.3, vec![u1]),
                    (0.4, vec![0.9]),
                ],
                holding(&r, 0.8),
            ),
            breakaway_then_stop(Some(0.0), 1.0, true, len),
        );
    }
    // The same from a breakaway inside a piece: a parabolic bump of the
    // current, `up + d − Q (t − t_p)²` (`w = √(d/Q)`), breaks the stuck
    // link away at `t_p − w` and brings it back to zero speed `3w` later at
    // `up − 3d`, below the downward breakaway current.
    for w in [1e-5, 2e-5, 1e-4] {
        let th0 = 1.2;
        let d = 0.25;
        let (q, tp) = (d / (w * w), 1.5 * w);
        let up = r.up(th0);
        let c = vec![up + d - q * tp * tp, 2.0 * q * tp, -q];
        let len = 3.6 * w;
        let u1 = horner(&c, len);
        assert!(up - 3.0 * d < r.down(th0) && u1 > 0.0 && c[0] > r.down(th0));
        add(
            format!(
                "reversal {:.0e} s after a breakaway inside a quadratic piece",
                3.0 * w
            ),
            th0,
            polynomial(
                &[(len, c), (0.3, vec![u1, 0.0, 0.0]), (0.4, vec![0.9])],
                holding(&r, 0.8),
            ),
            breakaway_then_stop(Some(tp - w), 1.0, true, 3.2 * w),
        );
    }
    // A piece just above breakaway from hanging down, then a strong reverse piece.
    for gap in [1e-4, 1e-3] {
        let i_b = r.up(0.0);
        add(
            format!("{gap:.0e} s just above breakaway, then a strong reverse piece"),
            0.0,
            polynomial(
                &[(gap, vec![1.05 * i_b]), (0.3, vec![-1.5]), (0.5, vec![0.6])],
                holding(&r, 0.3),
            ),
            breakaway_then_stop(Some(0.0), 1.0, true, 1.1 * gap),
        );
    }

    // (2) Ties. At the task's start the angle is exact, so the current of
    // an exact tie (|net| = μc + μt |τ_m| in floating point) can be found:
    // a piece starting there with the torque rising breaks away at once.
    {
        let th0 = 0.3;
        let tie = r.tie(r.up(th0), th0);
        add(
            "a tie at the first piece's start, the current rising".into(),
            th0,
            polynomial(
                &[(0.2, vec![tie, 2.0]), (0.3, vec![0.3]), (0.3, vec![0.6])],
                holding(&r, 0.6),
            ),
            breakaway_then_stop(Some(0.0), 1.0, false, 1.0),
        );
        // Stuck through a first piece, then a downward tie (gravity wins
        // as the current falls).
        let tie = r.tie(r.down(th0), th0);
        assert!(tie > 0.0);
        add(
            "a downward tie at a later piece's start, the current falling".into(),
            th0,
            polynomial(
                &[
                    (0.1, vec![0.3]),
                    (0.2, vec![tie, -1.0]),
                    (0.3, vec![0.2]),
                    (0.3, vec![0.5]),
                ],
                holding(&r, 0.4),
            ),
            breakaway_then_stop(Some(0.1), -1.0, false, 1.0),
        );
        // Hanging down, a negative torque at its tie, growing.
        let tie = r.tie(-r.up(0.0), 0.0);
        add(
            "a negative tie at the start hanging down, the torque growing".into(),
            0.0,
            polynomial(&[(0.2, vec![tie, -3.0]), (0.4, vec![0.0])], 0.0),
            breakaway_then_stop(Some(0.0), -1.0, false, 1.0),
        );
    }
    // Without gravity (mass 0) the net torque is the motor torque at any
    // angle: a constant braking current at its exact tie stops the link
    // at a tie (it sticks), and the next piece starts there with the
    // torque growing (it breaks away back at once).
    {
        let mut values = nominal.clone();
        values[4] = 0.0;
        let r0 = Ref::from_values(&values);
        let tie = r0.tie(-r0.up(0.0), 0.0);
        cases.push(Case {
            name: "no gravity: a stop at a tie, then the torque grows".into(),
            values,
            start: 0.0,
            signal: polynomial(
                &[
                    (0.1, vec![1.0]),
                    (0.3, vec![tie]),
                    (0.2, vec![tie, -3.0]),
                    (0.2, vec![0.0]),
                ],
                0.0,
            ),
            check: sticks_then_breaks(0.1, 0.4, 0.4, -1.0),
        });
    }
    let mut add = |name: String, start: f64, signal: Signal, check| {
        cases.push(Case {
            name,
            values: nominal.clone(),
            start,
            signal,
            check,
        });
    };

    // (3) A breakaway, then an immediate stop (it sticks).
    // Hanging down a falling ramp from `i_b + d` stops the link
    // `t_r = 2d/K` later at `i_b − d`, inside the first step (from θ = 0
    // the integrator's first step is at most 1e-4 s).
    for k in [4000.0, 1000.0] {
        let i_b = r.up(0.0);
        let d = 0.5 * i_b;
        let t_r = 2.0 * d / k;
        let len = 1.25 * t_r;
        let u1 = i_b + d - k * len;
        add(
            format!("a stop {t_r:.1e} s after a breakaway hanging down (ramp)"),
            0.0,
            polynomial(
                &[
                    (len, vec![i_b + d, -k]),
                    (0.1, vec![u1]),
                    (0.3, vec![1.0]),
                    (0.3, vec![0.5]),
                ],
                holding(&r, 0.5),
            ),
            breakaway_then_stop(Some(0.0), 1.0, false, len),
        );
    }
    // A cubic (smoothstep) from `up + d` down to `up − D` over `T`: the
    // link breaks away at the start and sticks near `T/2`.
    for t in [2e-4, 1e-3, 5e-3] {
        let th0 = 1.2;
        let up = r.up(th0);
        let (d, big_d) = (0.2, 0.85);
        let e = d + big_d;
        let c = vec![up + d, 0.0, -3.0 * e / (t * t), 2.0 * e / (t * t * t)];
        add(
            format!("a stop after a breakaway inside a cubic piece of {t:.0e} s"),
            th0,
            polynomial(
                &[(t, c), (0.3, vec![up - big_d]), (0.4, vec![0.9])],
                holding(&r, 0.8),
            ),
            breakaway_then_stop(Some(0.0), 1.0, false, t),
        );
    }
    // A parabolic bump just above breakaway while stuck (from 0.5 rad):
    // breakaway at `t_p − w`, stop `3w` later at `up − 3d`, which holds.
    for w in [2e-5, 2e-4] {
        let th0 = 0.5;
        let d = 0.05;
        let (q, tp) = (d / (w * w), 1.5 * w);
        let up = r.up(th0);
        let c = vec![up + d - q * tp * tp, 2.0 * q * tp, -q];
        let len = 4.0 * w;
        let u1 = horner(&c, len);
        assert!(up - 3.0 * d > r.down(th0) && u1 > r.down(th0));
        add(
            format!(
                "a stop {:.0e} s after a breakaway inside a quadratic piece",
                3.0 * w
            ),
            th0,
            polynomial(
                &[(len, c), (0.2, vec![u1, 0.0, 0.0]), (0.4, vec![1.0])],
                holding(&r, 0.8),
            ),
            breakaway_then_stop(Some(tp - w), 1.0, false, 3.2 * w),
        );
    }
    // Pieces: just above breakaway for 1e-4 s, then just below (it sticks).
    {
        let i_b = r.up(0.0);
        add(
            "1e-4 s just above breakaway, then just below".into(),
            0.0,
            polynomial(
                &[
                    (1e-4, vec![1.02 * i_b]),
                    (0.2, vec![0.5 * i_b]),
                    (0.4, vec![1.0]),
                ],
                holding(&r, 0.5),
            ),
            breakaway_then_stop(Some(0.0), 1.0, false, 2e-4),
        );
    }

    // (4) A dip of the speed to zero and back. From rest at 0.5 rad a
    // current just above breakaway sets the link creeping; then a rising
    // ramp `u_a + B t` brakes it and drives it again. `u_a` is set (by
    // bisection on the reference's slipping motion, events ignored) so that
    // the speed would dip to −ε: the dip lasts `≈ 2√(2ε J / (gain (1 − μt) B))`,
    // 0.2 ms to 2 ms here. Physically the link sticks at the first zero and
    // breaks away again once the current has risen to breakaway.
    for eps in [1e-6, 1e-5, 1e-4] {
        let (th0, t1, len) = (0.5, 0.15, 0.03);
        let (first, state) = creeping(&r, th0, 0.01, t1);
        let ramp = dipping(&r, state, &[r.up(th0), 30.0], len, eps);
        add(
            format!("a dip of the speed to −{eps:.0e} rad/s and back"),
            th0,
            polynomial(
                &[(t1, first), (len, ramp), (0.3, vec![0.8])],
                holding(&r, 0.8),
            ),
            sticks_then_breaks(t1, t1 + len, 3e-3, 1.0),
        );
    }
    cases
}

#[test]
fn rest_positions_match_the_reference_on_adversarial_commands() {
    let plant = Pendulum::default();
    let drive = Current { max_current: 2.0 };
    let mut failures = Vec::new();
    let (mut worst, mut reference_worst) = (0.0f64, 0.0f64);
    for case in adversarial_cases() {
        let task = Task {
            start: Joints::one(case.start),
            ..Task::default()
        };
        let r = Ref::from_values(&case.values).simulate(&case.signal, case.start);
        if let Err(e) = (case.check)(&r.events) {
            panic!(
                "{}: not adversarial as built: {e}; {:?}",
                case.name, r.events
            );
        }
        // The reference at a quarter of its step agrees.
        let fine = Ref {
            dt: DT / 4.0,
            ..Ref::from_values(&case.values)
        }
        .simulate(&case.signal, case.start);
        let converged = (fine.rest - r.rest).abs();
        reference_worst = reference_worst.max(converged);
        assert!(
            converged < 1e-11,
            "{}: the reference moves {converged:e} at dt/4",
            case.name
        );
        match plant.simulate(&case.values, &drive, &case.signal, &task) {
            Ok(o) => {
                let err = (o.rest_position[0] - r.rest).abs();
                let stroke = (o.end_of_stroke.position[0] - r.end_theta).abs();
                eprintln!(
                    "{:<62} rest {:+.10} diff {err:.1e} (end of stroke {stroke:.1e}; {} events)",
                    case.name,
                    r.rest,
                    r.events.len()
                );
                worst = worst.max(err);
                if err.is_nan() || err >= 1e-8 {
                    failures.push(format!(
                        "{}: rest {} vs reference {} (diff {err:e})",
                        case.name, o.rest_position[0], r.rest
                    ));
                }
            }
            Err(e) => {
                eprintln!("{:<62} plugin error: {e}", case.name);
                failures.push(format!("{}: {e}", case.name));
            }
        }
    }
    eprintln!(
        "worst adversarial rest-position difference {worst:e}; the reference at dt/4 within {reference_worst:e}"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The reference's own event location, against itself at a step 500 to
/// 1000 times finer: a return through zero inside its first step after a
/// breakaway, and a dip of the speed to zero and back that lies inside one
/// of its steps (the speed is positive at every step end).
#[test]
fn the_reference_finds_events_inside_its_own_steps() {
    let nominal: Vec<f64> = Pendulum::default()
        .parameters()
        .iter()
        .map(|p| p.nominal)
        .collect();
    let coarse = Ref::from_values(&nominal);
    let same = |what: &str, c: &Run, f: &Run, tol: f64| {
        assert_eq!(
            c.events.len(),
            f.events.len(),
            "{what}: {:?} vs {:?}",
            c.events,
            f.events
        );
        for (a, b) in c.events.iter().zip(&f.events) {
            assert!(
                std::mem::discriminant(a) == std::mem::discriminant(b)
                    && (a.time() - b.time()).abs() < tol,
                "{what}: {:?} vs {:?}",
                c.events,
                f.events
            );
        }
        let dt_max = c
            .events
            .iter()
            .zip(&f.events)
            .map(|(a, b)| (a.time() - b.time()).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{what}: {:?}; against a finer step: events within {dt_max:.1e} s, θ {:.1e}, ω {:.1e}",
            c.events,
            (c.theta - f.theta).abs(),
            (c.omega - f.omega).abs()
        );
        assert!(
            (c.theta - f.theta).abs() < 1e-12 && (c.omega - f.omega).abs() < 1e-10,
            "{what}: ({}, {}) vs ({}, {})",
            c.theta,
            c.omega,
            f.theta,
            f.omega
        );
    };
    let at_rest = |r, theta| Run {
        r,
        theta,
        omega: 0.0,
        dir: None,
        at: 0.0,
        events: Vec::new(),
    };

    // From rest at 1.2 rad, `up + d − K t` breaks away at 0 and stops
    // (sticks) 2d/K = 5e-6 s later, inside the first 1e-5 s step; it
    // breaks away downward later in the piece.
    let (th0, d) = (1.2, 0.01);
    let k = 2.0 * d / 5e-6;
    let ramp = [coarse.up(th0) + d, -k];
    let len = 64.0 * DT;
    let fine = Ref {
        dt: 1e-8,
        ..Ref::from_values(&nominal)
    };
    let (mut c, mut f) = (at_rest(&coarse, th0), at_rest(&fine, th0));
    c.piece(&ramp, len);
    f.piece(&ramp, len);
    assert!(
        matches!(c.events[..], [Event::Breakaway(0.0, 1.0), Event::Sticks(t), Event::Breakaway(_, -1.0), ..] if t < DT),
        "{:?}",
        c.events
    );
    same("a stop inside the first step", &c, &f, 1e-11);

    // The creeping link of the adversarial dips, the dip set to 1e-10 rad/s
    // deep: it lasts about 2e-6 s; the ramp's slope is the first of a few
    // that puts it inside one step.
    let (th0, t1, len) = (0.5, 0.15, 0.03);
    let (_, state) = creeping(&coarse, th0, 0.01, t1);
    let ramp = (0..10)
        .map(|k| {
            dipping(
                &coarse,
                state,
                &[coarse.up(th0), 30.0 + k as f64],
                len,
                1e-10,
            )
        })
        .find(|ramp| coarse.slip_min(1.0, ramp, state, len, false) > 0.0)
        .expect("a dip inside one step");
    // Both from the same state at the ramp's start.
    let fine = Ref {
        dt: 1e-7,
        ..Ref::from_values(&nominal)
    };
    let run = |r| {
        let mut run = Run {
            r,
            theta: state.0,
            omega: state.1,
            dir: Some(1.0),
            at: 0.0,
            events: Vec::new(),
        };
        run.piece(&ramp, len);
        run
    };
    let (c, f) = (run(&coarse), run(&fine));
    assert!(
        matches!(c.events[..], [Event::Sticks(_), Event::Breakaway(_, 1.0)]),
        "{:?}",
        c.events
    );
    // A crossing at 2e-4 rad/s² (the dip's) moves 5e-11 s per 1e-14 rad/s.
    same("a dip inside one step", &c, &f, 1e-10);
}

/// Two commands that the plugin got wrong before its slipping steps were
/// bounded and the integrator fired a tie with a zero rate (crates/ode,
/// "What is guaranteed"):
///
/// 1. A dip of the speed to zero and back followed, inside the same
///    integrator step, by a second turn (the speed falls again at the
///    step's end): the rates at the two ends of the step show no turn, so
///    the pair of crossings was not looked for while the slipping steps
///    had no `max_step`. The link should stick for 1.2 ms; the plugin's
///    speed went to −5e-6 rad/s and back; rest off by 2.5e-6 rad.
/// 2. A tie at a piece start whose torque rises with zero first
///    derivative (`u = tie + q t²`): the breakaway function is zero with a
///    zero rate, so it had no side and never fired; the link should break
///    away at once and stayed stuck the whole piece; rest off by 1.8e-2 rad.
#[test]
fn a_double_turn_in_one_step_and_a_tie_with_zero_rate_are_caught() {
    let plant = Pendulum::default();
    let drive = Current { max_current: 2.0 };
    let values: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
    let r = Ref::from_values(&values);
    let mut cases = Vec::new();
    {
        // Acceleration ∝ −C (t − t1)(t − t2): braking, driving from t1 to
        // t2, braking again to the piece end; the dip at t1 is 0.3 of the
        // rise from t1 to t2 deep.
        let (th0, t0, t1, t2) = (0.5, 0.15, 0.025, 0.029);
        let (first, state) = creeping(&r, th0, 0.01, t0);
        let cc = state.1 / (r.gain * (1.0 - r.mu_t) / r.j * t1 * t1 * (t2 / 2.0 - t1 / 6.0));
        let rise = r.gain * (1.0 - r.mu_t) / r.j * cc * (t2 - t1).powi(3) / 6.0;
        let c = [r.up(th0) - cc * t1 * t2, cc * (t1 + t2), -cc];
        let c = dipping(&r, state, &c, 0.5 * (t1 + t2), 0.3 * rise);
        let len = t2 + (t2 - t1) / 8.0;
        cases.push((
            "a dip, then a second turn in the same step",
            th0,
            polynomial(&[(t0, first), (len, c), (0.3, vec![0.8])], holding(&r, 0.8)),
        ));
    }
    {
        let th0 = 0.3;
        let tie = r.tie(r.up(th0), th0);
        cases.push((
            "a tie at the start, the current rising as t²",
            th0,
            polynomial(
                &[
                    (0.2, vec![tie, 0.0, 20.0]),
                    (0.3, vec![0.3]),
                    (0.3, vec![0.6]),
                ],
                holding(&r, 0.6),
            ),
        ));
    }
    let mut failures = Vec::new();
    for (name, start, signal) in cases {
        let task = Task {
            start: Joints::one(start),
            ..Task::default()
        };
        let reference = r.simulate(&signal, start);
        let o = plant.simulate(&values, &drive, &signal, &task).unwrap();
        let err = (o.rest_position[0] - reference.rest).abs();
        eprintln!(
            "{name}: rest {} vs reference {} (diff {err:.1e})",
            o.rest_position[0], reference.rest
        );
        if err.is_nan() || err >= 1e-8 {
            failures.push(format!("{name}: diff {err:e}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The settings of `[section]` in a recipe's text, `(key, value)` with
/// comments cut (enough for the flat sections the checks below read).
fn recipe_section<'a>(text: &'a str, section: &str) -> Vec<(&'a str, &'a str)> {
    let header = format!("[{section}]");
    let mut inside = false;
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or_default().trim();
        if line.starts_with('[') {
            inside = line == header;
        } else if inside && let Some((key, value)) = line.split_once('=') {
            out.push((key.trim(), value.trim()));
        }
    }
    out
}

/// The number `key` of `[section]` in a recipe's text.
fn recipe_number(text: &str, section: &str, key: &str) -> f64 {
    let (_, v) = recipe_section(text, section)
        .into_iter()
        .find(|&(k, _)| k == key)
        .unwrap_or_else(|| panic!("the recipe sets no {section}.{key}"));
    v.parse()
        .unwrap_or_else(|e| panic!("{section}.{key} = {v}: {e}"))
}

/// The setup the reference assumes, checked in a recipe's text: the
/// default pendulum, a current drive (the reference does not clip) and
/// equal pieces; returns the drive's limit, the segments and the stroke time.
fn pendulum_setup(recipe: &str) -> (f64, usize, f64) {
    assert_eq!(recipe_section(recipe, "plant"), [("type", "\"pendulum\"")]);
    assert!(recipe_section(recipe, "actuator").contains(&("type", "\"current\"")));
    assert!(
        recipe_section(recipe, "parameterisation").contains(&("type", "\"piecewise_constant\""))
    );
    (
        recipe_number(recipe, "actuator", "max_current"),
        recipe_number(recipe, "parameterisation", "segments") as usize,
        recipe_number(recipe, "task", "stroke_time"),
    )
}

/// Every stroke of every cycle of the cycles results `book/src/data/NAME.json`,
/// every profile × model × cycle, re-simulated by the reference: every
/// arrival error and every drift it records must agree within 1e-7 rad.
///
/// As crates/cycles simulates it: the forward stroke is the profile's `z`
/// over the recipe's stroke time, holding the nominal model's holding
/// command at `goal`; the back stroke is, with `back_negated`, the command
/// of the profile named by `back` with every level and the holding command
/// negated, else the stored case `back` names, as it is, which
/// `stored_back` supplies (the file does not hold its command). Each stroke
/// starts at rest where the previous one came to rest, cycle 1 at `start`;
/// `arrival_errors[k]` is the forward stroke's rest position minus `goal`,
/// `drift[k]` the back stroke's minus `start`. Each stroke starts where the
/// file says the previous one rested (`goal + arrival_errors[k]`, `start +
/// drift[k − 1]`): on a model whose return map expands (a repelling fixed
/// point, `|P′| ≈ 2`: the chapter's wandering models) two integrations run
/// freely from the start part by about |P′| per cycle, from 1e-11 rad to
/// 1e-7 rad in 12 to 20 cycles, whichever of them is the more accurate.
///
/// Returns how many strokes it compared and the worst difference, described.
fn every_stroke_agrees(name: &str, stored_back: &dyn Fn(&str) -> Signal) -> (usize, String) {
    let path = format!(
        "{}/../../book/src/data/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let recipe = file["recipe_text"].as_str().unwrap();
    assert!(recipe_section(recipe, "study").contains(&("type", "\"cycles\"")));
    let (limit, segments, t_f) = pendulum_setup(recipe);
    let start = file["start"][0].as_f64().unwrap();
    let goal = file["goal"][0].as_f64().unwrap();
    let cycles = file["cycles"].as_u64().unwrap() as usize;
    assert_eq!(cycles, recipe_number(recipe, "study", "cycles") as usize);
    let parameters = Pendulum::default().parameters();
    let nominal: Vec<f64> = parameters.iter().map(|p| p.nominal).collect();
    let hold = holding(&Ref::from_values(&nominal), goal);
    let profiles = file["profiles"].as_array().unwrap();
    let command = |label: &str| -> Signal {
        let p = profiles
            .iter()
            .find(|p| p["label"] == label)
            .unwrap_or_else(|| panic!("{name}: no profile {label}"));
        let z: Vec<f64> = serde_json::from_value(p["z"].clone()).unwrap();
        assert_eq!(z.len(), segments, "{name}, {label}");
        assert!(z.iter().all(|u| u.abs() <= limit), "{name}, {label}: {z:?}");
        let mut signal = Signal::piecewise_constant(t_f, &z);
        signal.hold = Joints::one(hold);
        signal
    };
    let (mut strokes, mut worst) = (0, (0.0f64, String::new()));
    for p in profiles {
        let label = p["label"].as_str().unwrap();
        let forward = command(label);
        let back_label = p["back"].as_str().unwrap();
        let back = if p["back_negated"].as_bool().unwrap() {
            let mut back = command(back_label);
            back.coefficients.iter_mut().for_each(|c| *c = -*c);
            back.hold = Joints::one(-back.hold[0]);
            back
        } else {
            stored_back(back_label)
        };
        for m in p["models"].as_array().unwrap() {
            let changes: Vec<(String, f64)> = serde_json::from_value(m["changes"].clone()).unwrap();
            let mut values = nominal.clone();
            for (parameter, c) in &changes {
                let i = parameters
                    .iter()
                    .position(|q| &q.name == parameter)
                    .unwrap_or_else(|| panic!("{name}: no parameter {parameter}"));
                values[i] = nominal[i] * (1.0 + c);
            }
            let r = Ref::from_values(&values);
            let one = |key: &str| -> Vec<f64> {
                let v: Vec<[f64; 1]> = serde_json::from_value(m[key].clone()).unwrap();
                v.iter().map(|x| x[0]).collect()
            };
            let (arrival_errors, drift) = (one("arrival_errors"), one("drift"));
            assert_eq!((arrival_errors.len(), drift.len()), (cycles, cycles));
            for k in 0..cycles {
                let from = if k == 0 { start } else { start + drift[k - 1] };
                let arrival = r.simulate(&forward, from).rest;
                let end = r.simulate(&back, goal + arrival_errors[k]).rest;
                for (what, stored, reference) in [
                    ("arrival error", arrival_errors[k], arrival - goal),
                    ("drift", drift[k], end - start),
                ] {
                    let err = (stored - reference).abs();
                    let at = format!(
                        "{name}, profile {label}, model {changes:?}, cycle {}: {what} stored {stored} reference {reference} ({err:e})",
                        k + 1
                    );
                    assert!(err < 1e-7, "{at}");
                    if err > worst.0 {
                        worst = (err, at);
                    }
                }
                strokes += 2;
            }
        }
    }
    (strokes, worst.1)
}

/// Every cycle of book/src/data/cycles-pendulum.json (−0.5 → 0.5 rad and
/// back by the negated command, 2 profiles × 7 models × 50 cycles) agrees
/// with the reference stroke by stroke ([`every_stroke_agrees`]). About
/// 15 s in release.
#[test]
fn every_stored_pendulum_cycle_agrees_with_the_reference() {
    let (strokes, worst) = every_stroke_agrees("cycles-pendulum", &|back| {
        panic!("cycles-pendulum: a stored back stroke ({back}) where a negated one was expected")
    });
    eprintln!("{strokes} strokes re-simulated; worst: {worst}");
    assert_eq!(strokes, 2 * 7 * 50 * 2);
}

/// Every cycle of book/src/data/cycles-pendulum-updown.json (0 → 1 rad and
/// back by a stored case of the reversed task, 2 profiles × 7 models × 50
/// cycles) agrees with the reference stroke by stroke
/// ([`every_stroke_agrees`]).
///
/// The back stroke is a stored case of the reversed task
/// (experiments/cycles-pendulum-back.toml, checked to be the reversed task
/// on the same setup); the file records its command (`back_command`),
/// checked here to be piecewise constant over the back recipe's segments,
/// within the drive's limit, and holding the nominal holding command at
/// the reversed task's goal, this task's start (0 A hanging down). About
/// 15 s in release.
#[test]
fn every_stored_up_and_down_pendulum_cycle_agrees_with_the_reference() {
    let name = "cycles-pendulum-updown";
    let data = format!("{}/../..", env!("CARGO_MANIFEST_DIR"));
    let file: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(format!("{data}/book/src/data/{name}.json")).unwrap(),
    )
    .unwrap();
    let (start, goal) = (
        file["start"][0].as_f64().unwrap(),
        file["goal"][0].as_f64().unwrap(),
    );
    let back_recipe =
        std::fs::read_to_string(format!("{data}/experiments/cycles-pendulum-back.toml")).unwrap();
    let (limit, segments, t_f) = pendulum_setup(&back_recipe);
    assert_eq!(
        (
            recipe_number(&back_recipe, "task", "start"),
            recipe_number(&back_recipe, "task", "goal")
        ),
        (goal, start),
        "the back stroke's recipe is not the reversed task"
    );
    let nominal: Vec<f64> = Pendulum::default()
        .parameters()
        .iter()
        .map(|p| p.nominal)
        .collect();
    let hold = holding(&Ref::from_values(&nominal), start);
    // Every profile's recorded back stroke, by its name.
    let mut backs = std::collections::HashMap::new();
    for p in file["profiles"].as_array().unwrap() {
        assert_eq!(p["back_negated"], false, "{name}: a stored back stroke");
        let back: Signal = serde_json::from_value(p["back_command"].clone())
            .unwrap_or_else(|e| panic!("{name}: no back_command ({e}): regenerate the file"));
        assert_eq!((back.order, back.channels, back.pieces()), (1, 1, segments));
        let z: Vec<f64> = (0..segments).map(|k| back.piece(k)[0]).collect();
        let mut same = Signal::piecewise_constant(t_f, &z);
        same.hold = back.hold.clone();
        assert_eq!(
            back, same,
            "{name}: the back stroke is not {segments} levels"
        );
        assert!(z.iter().all(|u| u.abs() <= limit));
        assert!(
            (back.hold[0] - hold).abs() <= 1e-12,
            "{name}: holding {}",
            back.hold[0]
        );
        backs.insert(p["back"].as_str().unwrap().to_string(), back);
    }
    let (strokes, worst) = every_stroke_agrees(name, &|named| {
        backs
            .get(named)
            .unwrap_or_else(|| panic!("{name}: a back stroke the file does not record: {named}"))
            .clone()
    });
    eprintln!("{strokes} strokes re-simulated; worst: {worst}");
    assert_eq!(strokes, 2 * 7 * 50 * 2);
}
