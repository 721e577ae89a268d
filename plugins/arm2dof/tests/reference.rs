//! An independent reference: fixed-step RK4 with its own event location by
//! bisection and its own stick/slip logic (a general linear solve per mode
//! combination), written apart from the plugin. Final rest positions agree
//! with the plugin's to 1e-8 rad on random two-channel profiles, and on
//! commands built to sit where an event detector fails: a joint that breaks
//! away and reverses within a fraction of a millisecond, a command an
//! optimiser made (it found exactly such a reversal), and stops at a tie.
//!
//! Its event rule: an event function strictly positive at a step start
//! fires when it is ≤ 0 at the step end; one at exactly zero (a joint just
//! broken away from rest, a stuck joint at a tie) fires when it is < 0
//! there. With steps of 1e-5 s, a reversal it could miss lasts less than
//! 1e-5 s and moves the joint by less than about 1e-10 rad.
//!
//! Not covered here: the book's two recipes on this plant (src/cli/book.rs,
//! `RECIPES`), experiments/arm2dof.toml and experiments/arm2dof-friction.toml,
//! are not run and re-simulated case by case, as
//! plugins/pendulum/tests/recipe.rs does experiments/pendulum.toml: a run
//! is too long for CI (the release binary, 25 Dec 2026: arm2dof-friction
//! 160 CPU-s, 89 s on 2 threads; arm2dof 219 CPU-s, 217 s with the 2 cores
//! shared, about 340 s before), and the book keeps no results of theirs to
//! re-simulate instead. Re-simulated once by hand with this reference (step
//! 2e-5 s, the stored `z` joint after joint, the stored holding command):
//! every case and model of such runs agreed, within 6.7e-11 rad
//! (arm2dof-friction, 8 cases × 66 models) and 9.2e-10 rad (arm2dof,
//! 16 cases × 5 models).

use equifinal_arm2dof::Arm2Dof;
use equifinal_core::{Current, Plant, Signal, SimError};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The arm's constants as the reference sees them.
struct Arm {
    m1: f64,
    m2: f64,
    l1: f64,
    lc1: f64,
    lc2: f64,
    i1: f64,
    i2: f64,
    jr: [f64; 2],
    mu_c: [f64; 2],
    mu_v: [f64; 2],
    mu_t: [f64; 2],
    gain: [f64; 2],
}

impl Arm {
    fn from(p: &Arm2Dof) -> Arm {
        Arm {
            m1: p.mass_1,
            m2: p.mass_2,
            l1: p.length_1,
            lc1: p.com_1,
            lc2: p.com_2,
            i1: p.link_inertia_1,
            i2: p.link_inertia_2,
            jr: [p.rotor_inertia_1, p.rotor_inertia_2],
            mu_c: [p.coulomb_friction_1, p.coulomb_friction_2],
            mu_v: [p.viscous_friction_1, p.viscous_friction_2],
            mu_t: [p.torque_friction_1, p.torque_friction_2],
            gain: [
                p.gear_ratio_1 * p.torque_constant,
                p.gear_ratio_2 * p.torque_constant,
            ],
        }
    }

    fn mass(&self, q2: f64) -> [[f64; 2]; 2] {
        let c = q2.cos();
        let h = self.m2 * self.l1 * self.lc2 * c;
        let m22 = self.i2 + self.m2 * self.lc2 * self.lc2;
        let m11 = self.jr[0]
            + self.i1
            + self.m1 * self.lc1 * self.lc1
            + self.i2
            + self.m2 * (self.l1 * self.l1 + self.lc2 * self.lc2 + 2.0 * self.l1 * self.lc2 * c);
        [[m11, m22 + h], [m22 + h, m22 + self.jr[1]]]
    }

    fn bias(&self, y: &[f64; 4]) -> [f64; 2] {
        let h = self.m2 * self.l1 * self.lc2 * y[1].sin();
        [-h * (2.0 * y[2] * y[3] + y[3] * y[3]), h * y[2] * y[2]]
    }
}

/// Per joint: `None` stuck, `Some(±1)` slipping that way.
type Mode = [Option<f64>; 2];

/// Solves `M q̈ = τ − c − f` where a stuck joint has unknown friction `f_i`
/// and `q̈_i = 0`, a slipping one known friction: returns (q̈, f).
fn solve(arm: &Arm, y: &[f64; 4], u: [f64; 2], mode: Mode) -> ([f64; 2], [f64; 2]) {
    let m = arm.mass(y[1]);
    let c = arm.bias(y);
    let tau = [arm.gain[0] * u[0], arm.gain[1] * u[1]];
    // Unknowns x = (x0, x1): x_i = q̈_i if slipping, f_i if stuck.
    // Row r: Σ_i (slip_i ? M[r][i] x_i : 0) + (stuck_r ? x_r : 0) = τ_r − c_r − (slip_r ? f_r : 0)
    let mut a = [[0.0; 2]; 2];
    let mut rhs = [0.0; 2];
    for r in 0..2 {
        rhs[r] = tau[r] - c[r];
        for i in 0..2 {
            if mode[i].is_some() {
                a[r][i] += m[r][i];
            }
        }
        match mode[r] {
            None => a[r][r] += 1.0,
            Some(s) => {
                rhs[r] -= s * (arm.mu_c[r] + arm.mu_t[r] * tau[r].abs()) + arm.mu_v[r] * y[2 + r]
            }
        }
    }
    let det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    let x = [
        (rhs[0] * a[1][1] - a[0][1] * rhs[1]) / det,
        (a[0][0] * rhs[1] - a[1][0] * rhs[0]) / det,
    ];
    let mut acc = [0.0; 2];
    let mut fric = [0.0; 2];
    for i in 0..2 {
        match mode[i] {
            None => fric[i] = x[i],
            Some(_) => acc[i] = x[i],
        }
    }
    (acc, fric)
}

fn limit(arm: &Arm, u: [f64; 2], i: usize) -> f64 {
    arm.mu_c[i] + arm.mu_t[i] * (arm.gain[i] * u[i]).abs()
}

/// The mode at a state: moving joints keep their direction; zero-speed ones
/// stick if that is consistent, else break away the way that is.
fn pick_mode(arm: &Arm, y: &[f64; 4], u: [f64; 2], forced: Option<(usize, f64)>) -> Mode {
    let opts = |i: usize| -> Vec<Option<f64>> {
        if let Some((j, s)) = forced
            && j == i
        {
            return vec![Some(s)];
        }
        if y[2 + i] != 0.0 {
            vec![Some(y[2 + i].signum())]
        } else {
            vec![None, Some(1.0), Some(-1.0)]
        }
    };
    let mut found = vec![];
    for a in opts(0) {
        for b in opts(1) {
            let mode = [a, b];
            let (acc, fric) = solve(arm, y, u, mode);
            let ok = (0..2).all(|i| match mode[i] {
                None => fric[i].abs() <= limit(arm, u, i),
                Some(s) => y[2 + i] != 0.0 || forced.is_some_and(|f| f.0 == i) || s * acc[i] > 0.0,
            });
            if ok {
                found.push(mode);
            }
        }
    }
    assert!(!found.is_empty(), "no consistent mode at {y:?} u {u:?}");
    found[0]
}

fn deriv(arm: &Arm, y: &[f64; 4], u: [f64; 2], mode: Mode) -> [f64; 4] {
    let (acc, _) = solve(arm, y, u, mode);
    let v = |i: usize| if mode[i].is_some() { y[2 + i] } else { 0.0 };
    [v(0), v(1), acc[0], acc[1]]
}

fn rk4(arm: &Arm, y: &[f64; 4], u: [f64; 2], mode: Mode, h: f64) -> [f64; 4] {
    let add = |a: &[f64; 4], b: &[f64; 4], s: f64| -> [f64; 4] {
        std::array::from_fn(|i| a[i] + s * b[i])
    };
    let k1 = deriv(arm, y, u, mode);
    let k2 = deriv(arm, &add(y, &k1, h / 2.0), u, mode);
    let k3 = deriv(arm, &add(y, &k2, h / 2.0), u, mode);
    let k4 = deriv(arm, &add(y, &k3, h), u, mode);
    std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

/// Event functions, positive before the event: slipping joints `s·q̇`,
/// stuck joints `limit − |f|`.
fn events(arm: &Arm, y: &[f64; 4], u: [f64; 2], mode: Mode) -> [f64; 2] {
    let (_, fric) = solve(arm, y, u, mode);
    std::array::from_fn(|i| match mode[i] {
        Some(s) => s * y[2 + i],
        None => limit(arm, u, i) - fric[i].abs(),
    })
}

/// What the reference saw: for each breakaway from rest, how long the
/// joint slipped before its speed next came back to zero.
#[derive(Default)]
struct Log {
    /// (joint, time slipping) of every slip that began at zero speed.
    slips_from_rest: Vec<(usize, f64)>,
}

/// Integrates for `duration` (or, if `None`, until both joints stick).
fn phase(arm: &Arm, y: &mut [f64; 4], u: [f64; 2], duration: Option<f64>, h: f64) -> f64 {
    phase_logged(arm, y, u, duration, h, &mut Log::default())
}

fn phase_logged(
    arm: &Arm,
    y: &mut [f64; 4],
    u: [f64; 2],
    duration: Option<f64>,
    h: f64,
    log: &mut Log,
) -> f64 {
    let mut mode = pick_mode(arm, y, u, None);
    // When each joint last began slipping from zero speed.
    let mut began: [Option<f64>; 2] = [None; 2];
    let mark = |mode: Mode, y: &[f64; 4], t: f64, began: &mut [Option<f64>; 2]| {
        for i in 0..2 {
            began[i] = match mode[i] {
                Some(_) if y[2 + i] == 0.0 => Some(t),
                Some(_) => began[i],
                None => None,
            };
        }
    };
    mark(mode, y, 0.0, &mut began);
    let mut t = 0.0;
    loop {
        if duration.is_none() && mode == [None, None] {
            return t;
        }
        assert!(t < 60.0, "no rest");
        let step = match duration {
            Some(d) if d - t < 1.5 * h => d - t,
            _ => h,
        };
        if step <= 1e-15 {
            return t;
        }
        let g0 = events(arm, y, u, mode);
        let y1 = rk4(arm, y, u, mode, step);
        let g1 = events(arm, &y1, u, mode);
        let fires = |g0: f64, g1: f64| (g0 > 0.0 && g1 <= 0.0) || (g0 == 0.0 && g1 < 0.0);
        let fired: Vec<usize> = (0..2).filter(|&i| fires(g0[i], g1[i])).collect();
        if fired.is_empty() {
            *y = y1;
            t += step;
            if duration.is_some_and(|d| t >= d - 1e-15) {
                return t;
            }
            continue;
        }
        // Earliest event by bisection on the sub-step length.
        let mut best = (step, fired[0]);
        for &i in &fired {
            let (mut lo, mut hi) = (0.0, best.0);
            if !fires(g0[i], events(arm, &rk4(arm, y, u, mode, hi), u, mode)[i]) {
                continue;
            }
            while hi - lo > 1e-14 {
                let mid = 0.5 * (lo + hi);
                if events(arm, &rk4(arm, y, u, mode, mid), u, mode)[i] > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            best = (hi, i);
        }
        let (d, i) = best;
        *y = rk4(arm, y, u, mode, d);
        t += d;
        let forced = match mode[i] {
            Some(_) => {
                y[2 + i] = 0.0;
                if let Some(b) = began[i] {
                    log.slips_from_rest.push((i, t - b));
                }
                None
            }
            None => {
                let (_, fric) = solve(arm, y, u, mode);
                Some((i, fric[i].signum()))
            }
        };
        mode = pick_mode(arm, y, u, forced);
        mark(mode, y, t, &mut began);
    }
}

/// Rest position of the reference for levels per joint over `t_f`.
fn reference(arm: &Arm, levels: &[[f64; 2]], t_f: f64, h: f64) -> [f64; 2] {
    reference_from(arm, [0.0, 0.0], levels, t_f, [0.0, 0.0], h)
}

/// [`reference`] from rest at `start`, holding `hold` in the run-out.
fn reference_from(
    arm: &Arm,
    start: [f64; 2],
    levels: &[[f64; 2]],
    t_f: f64,
    hold: [f64; 2],
    h: f64,
) -> [f64; 2] {
    let mut y = [start[0], start[1], 0.0, 0.0];
    let piece = t_f / levels.len() as f64;
    for &u in levels {
        phase(arm, &mut y, u, Some(piece), h);
    }
    phase(arm, &mut y, hold, None, h);
    [y[0], y[1]]
}

#[test]
#[allow(clippy::needless_range_loop)]
fn rest_positions_agree_with_an_independent_rk4_reference() {
    let plant = Arm2Dof::default();
    let arm = Arm::from(&plant);
    let values = plant.values();
    let mut task = Arm2Dof::default_task();
    task.start = [0.0, 0.0].into();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    let (mut sticks, mut worst, mut runaways) = (0, 0.0f64, 0);
    let breakaway = [0.19 / (0.78 * 54.0 * 0.0267), 0.10 / (0.78 * 54.0 * 0.0267)];
    let (mut case, mut compared) = (0, 0);
    while compared < 50 {
        case += 1;
        let pieces = rng.random_range(2..=10);
        let levels: Vec<[f64; 2]> = (0..pieces)
            .map(|_| {
                std::array::from_fn(|j| match rng.random_range(0..6) {
                    0 => 0.0,
                    1 => breakaway[j] * rng.random_range(-1.3..1.3),
                    _ => rng.random_range(-0.7..0.7) * [1.0, 0.5][j],
                })
            })
            .collect();
        let channels: Vec<Signal> = (0..2)
            .map(|j| {
                Signal::piecewise_constant(1.0, &levels.iter().map(|l| l[j]).collect::<Vec<_>>())
            })
            .collect();
        let signal = Signal::stack(&channels, [0.0, 0.0].into());
        let out = match plant.simulate(&values, &Current::default(), &signal, &task) {
            Ok(o) => o,
            // Negative viscous friction: a fast elbow never stops.
            Err(SimError::Runaway { .. }) => {
                runaways += 1;
                continue;
            }
            Err(e) => panic!("case {case}: {e} {levels:?}"),
        };
        compared += 1;
        sticks += usize::from(
            levels
                .iter()
                .any(|l| l.iter().any(|u| u.abs() < breakaway[0])),
        );
        let r = reference(&arm, &levels, 1.0, 2e-4);
        for j in 0..2 {
            let err = (out.rest_position[j] - r[j]).abs();
            worst = worst.max(err);
            assert!(
                err < 1e-8,
                "case {case} joint {j}: plugin {} reference {} ({err:e}) {levels:?}",
                out.rest_position[j],
                r[j]
            );
        }
    }
    eprintln!("worst rest-position difference {worst:e} rad, {runaways} runaways");
    assert!(runaways < 5, "{runaways} runaways");
    assert!(sticks > 10, "{sticks} cases with sticking commands");
}

/// The reference's rest position after `levels` (equal pieces over `t_f`)
/// and the run-out, with what it saw.
fn reference_logged(arm: &Arm, levels: &[[f64; 2]], t_f: f64, h: f64, log: &mut Log) -> [f64; 2] {
    let mut y = [0.0; 4];
    let piece = t_f / levels.len() as f64;
    for &u in levels {
        phase_logged(arm, &mut y, u, Some(piece), h, log);
    }
    phase_logged(arm, &mut y, [0.0, 0.0], None, h, log);
    [y[0], y[1]]
}

fn stacked(levels: &[[f64; 2]]) -> Signal {
    let channels: Vec<Signal> = (0..2)
        .map(|j| Signal::piecewise_constant(1.0, &levels.iter().map(|l| l[j]).collect::<Vec<_>>()))
        .collect();
    Signal::stack(&channels, [0.0, 0.0].into())
}

/// The plant with each named parameter scaled by `1 + change`.
fn varied(changes: &[(String, f64)]) -> Arm2Dof {
    let mut p = Arm2Dof::default();
    for (name, c) in changes {
        let field = match name.as_str() {
            "coulomb_friction_1" => &mut p.coulomb_friction_1,
            "viscous_friction_1" => &mut p.viscous_friction_1,
            "torque_friction_1" => &mut p.torque_friction_1,
            "coulomb_friction_2" => &mut p.coulomb_friction_2,
            "viscous_friction_2" => &mut p.viscous_friction_2,
            "torque_friction_2" => &mut p.torque_friction_2,
            "mass_1" => &mut p.mass_1,
            "mass_2" => &mut p.mass_2,
            other => panic!("parameter {other} not handled by this test"),
        };
        *field *= 1.0 + c;
    }
    p
}

/// The N = 10 minimiser that the all-frictions study at 4 A found on the
/// integrator before b673281 (its 20 levels, shoulder then elbow) and its
/// case, as book/src/data/all-frictions-arm2dof-4a.json held it then; kept
/// in tests/data because the book's file has since been regenerated.
fn stored_minimiser() -> (Vec<f64>, serde_json::Value) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/short-reversal-4a-n10.json"
    );
    let text = std::fs::read_to_string(path).expect("the kept minimiser");
    let case: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert!(
        case["name"]
            .as_str()
            .unwrap()
            .starts_with("parameterisation.segments=10/")
    );
    (serde_json::from_value(case["z"].clone()).unwrap(), case)
}

/// The optimiser found a command on which the elbow breaks away and
/// reverses within about 3e-4 s, inside the integrator's first step: the
/// N = 10 minimiser of the book's all-frictions study at 4 A, as it was
/// before the fix (tests/data). Every one of its 65 models agrees with the reference;
/// before the integrator armed a speed event that starts at zero, two of
/// them were 5.8e-3 rad off at the elbow.
// Two joints, compared joint by joint with both sides indexed.
#[allow(clippy::needless_range_loop)]
#[test]
fn the_optimisers_short_reversal_agrees_with_the_reference() {
    let (z, case) = stored_minimiser();
    let levels: Vec<[f64; 2]> = (0..10).map(|k| [z[k], z[10 + k]]).collect();
    let signal = stacked(&levels);
    let mut task = Arm2Dof::default_task();
    task.start = [0.0, 0.0].into();
    task.goal = [1.0, 0.5].into();
    let (mut worst, mut short) = (0.0f64, 0);
    for variant in case["variants"].as_array().unwrap() {
        let changes: Vec<(String, f64)> =
            serde_json::from_value(variant["changes"].clone()).unwrap();
        let plant = varied(&changes);
        let out = plant
            .simulate(
                &plant.values(),
                &Current { max_current: 4.0 },
                &signal,
                &task,
            )
            .unwrap();
        let mut log = Log::default();
        let r = reference_logged(&Arm::from(&plant), &levels, 1.0, 1e-5, &mut log);
        short += usize::from(log.slips_from_rest.iter().any(|&(_, d)| d < 1e-3));
        for j in 0..2 {
            let err = (out.rest_position[j] - r[j]).abs();
            worst = worst.max(err);
            assert!(
                err < 1e-8,
                "{changes:?} joint {j}: plugin {} reference {} ({err:e})",
                out.rest_position[j],
                r[j]
            );
        }
    }
    eprintln!("worst difference {worst:e} rad; {short} models with a slip from rest under 1 ms");
    // The command does what it is kept for.
    assert!(short >= 2, "{short} models with a short slip from rest");
}

/// Commands around the one the optimiser sat on (each level moved by up to
/// ±0.5 %, the frictions at a corner of the ±20 % box with the shoulder's
/// Coulomb friction high and its torque-dependent one low, where the
/// optimiser's two short reversals were): a seeded search
/// keeps those on which the reference sees a joint break away from rest and
/// stop again within 1 ms (the integrator's first step after a breakaway is
/// about that long). On every one the plugin agrees with the fine
/// reference.
// Two joints, compared joint by joint with both sides indexed.
#[allow(clippy::needless_range_loop)]
#[test]
fn short_slips_from_rest_agree_with_the_reference() {
    let (z, _) = stored_minimiser();
    let mut task = Arm2Dof::default_task();
    task.start = [0.0, 0.0].into();
    let names = [
        "coulomb_friction_1",
        "viscous_friction_1",
        "torque_friction_1",
        "coulomb_friction_2",
        "viscous_friction_2",
        "torque_friction_2",
    ];
    let mut rng = ChaCha8Rng::seed_from_u64(35);
    let (mut tried, mut found, mut shortest, mut worst) = (0, 0, f64::INFINITY, 0.0f64);
    while found < 3 {
        tried += 1;
        assert!(tried <= 300, "only {found} short slips in {tried} commands");
        let levels: Vec<[f64; 2]> = (0..10)
            .map(|k| [z[k], z[10 + k]].map(|u| u * (1.0 + rng.random_range(-0.005..0.005))))
            .collect();
        let changes: Vec<(String, f64)> = names
            .iter()
            .map(|&n| {
                let c = match n {
                    "coulomb_friction_1" => 0.2,
                    "torque_friction_1" => -0.2,
                    _ if rng.random_bool(0.5) => 0.2,
                    _ => -0.2,
                };
                (n.to_string(), c)
            })
            .collect();
        let plant = varied(&changes);
        let arm = Arm::from(&plant);
        let out = match plant.simulate(
            &plant.values(),
            &Current { max_current: 4.0 },
            &stacked(&levels),
            &task,
        ) {
            Ok(o) => o,
            Err(SimError::Runaway { .. }) => continue,
            Err(e) => panic!("{e} {levels:?}"),
        };
        // Screened on a coarser reference, then compared on the fine one.
        let mut log = Log::default();
        reference_logged(&arm, &levels, 1.0, 1e-4, &mut log);
        let Some(d) = log
            .slips_from_rest
            .iter()
            .map(|s| s.1)
            .filter(|&d| d < 1e-3)
            .reduce(f64::min)
        else {
            continue;
        };
        let r = reference(&arm, &levels, 1.0, 1e-5);
        found += 1;
        shortest = shortest.min(d);
        for j in 0..2 {
            let err = (out.rest_position[j] - r[j]).abs();
            worst = worst.max(err);
            assert!(
                err < 1e-8,
                "slip of {d:.2e} s; joint {j}: plugin {} reference {} ({err:e}) {changes:?} {levels:?}",
                out.rest_position[j],
                r[j]
            );
        }
    }
    eprintln!(
        "{found} of {tried} commands with a slip from rest under 1 ms (shortest {shortest:.2e} s); worst difference {worst:e} rad"
    );
}

/// Every case of the two-link results the book keeps (book/src/data), every
/// one of its 65 models and the nominal one, re-simulated by the reference:
/// the stored rest positions agree within 1e-7 rad.
#[test]
fn every_stored_two_link_result_agrees_with_the_reference() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../book/src/data");
    let (mut models, mut worst) = (0, 0.0f64);
    for name in [
        "all-frictions-arm2dof-2a",
        "all-frictions-arm2dof-4a",
        "all-frictions-arm2dof-2a-bounded",
        "all-frictions-arm2dof-4a-bounded",
        "all-frictions-arm2dof-2a-long",
    ] {
        let text = std::fs::read_to_string(format!("{dir}/{name}.json")).unwrap();
        let results: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(
            results["recipe_text"]
                .as_str()
                .unwrap()
                .contains("type = \"arm2dof\"")
        );
        for case in results["cases"].as_array().unwrap() {
            let z: Vec<f64> = serde_json::from_value(case["z"].clone()).unwrap();
            let n = z.len() / 2;
            let levels: Vec<[f64; 2]> = (0..n).map(|k| [z[k], z[n + k]]).collect();
            let nominal = (Vec::new(), case["nominal"]["rest_position"].clone());
            let variants = case["variants"].as_array().unwrap().iter().map(|v| {
                let changes: Vec<(String, f64)> =
                    serde_json::from_value(v["changes"].clone()).unwrap();
                (changes, v["final_position"].clone())
            });
            for (changes, stored) in std::iter::once(nominal).chain(variants) {
                let stored: [f64; 2] = serde_json::from_value(stored).unwrap();
                let r = reference(&Arm::from(&varied(&changes)), &levels, 1.0, 2e-5);
                for j in 0..2 {
                    let err = (stored[j] - r[j]).abs();
                    worst = worst.max(err);
                    assert!(
                        err < 1e-7,
                        "{name}, {}, {changes:?}, joint {j}: stored {} reference {} ({err:e})",
                        case["name"],
                        stored[j],
                        r[j]
                    );
                }
                models += 1;
            }
        }
    }
    eprintln!("{models} stored models re-simulated; worst difference {worst:e} rad");
    assert_eq!(models, (4 * 4 + 1) * 66);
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

/// Every cycle of the two-link cycles results the book keeps
/// (book/src/data/cycles-arm2dof.json), every profile × model × cycle,
/// re-simulated stroke by stroke by the reference: every arrival error and
/// every drift the file records agrees within 1e-7 rad.
///
/// As crates/cycles simulates it: the forward stroke is the profile's `z`
/// (shoulder levels, then elbow levels, over the recipe's stroke time),
/// holding the nominal holding command, zero for the horizontal arm; the
/// back stroke (`back_negated`) is the `z` of the profile named by `back`
/// with every level negated, its holding command too; each stroke starts at
/// rest where the previous one came to rest, cycle 1 at the file's `start`.
/// `arrival_errors[k]` is the forward stroke's rest position minus `goal`,
/// `drift[k]` the back stroke's minus `start`. Each stroke starts where the
/// file says the previous one rested (`goal + arrival_errors[k]`, `start +
/// drift[k − 1]`), so a difference cannot grow from cycle to cycle: the
/// reference run freely from the start agrees as well here (within 2e-10
/// rad over the 50 cycles), but on a return map that expands (the
/// pendulum's wandering models, `|P′| ≈ 2`) a free run departs from any
/// other integration of it by a factor of about |P′| per cycle.
///
/// About 15 s in release (1400 strokes at a step of 2e-5 s; at 1e-5 s the
/// rest positions move by less than 1e-12 rad).
// Two joints, compared joint by joint with both sides indexed.
#[allow(clippy::needless_range_loop)]
#[test]
fn every_stored_two_link_cycle_agrees_with_the_reference() {
    let name = "cycles-arm2dof";
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../book/src/data/cycles-arm2dof.json"
    );
    let file: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    // The setup the reference assumes: the default arm, a current drive
    // (the reference does not clip: every level within its limit), equal
    // pieces.
    let recipe = file["recipe_text"].as_str().unwrap();
    assert_eq!(recipe_section(recipe, "plant"), [("type", "\"arm2dof\"")]);
    assert!(recipe_section(recipe, "actuator").contains(&("type", "\"current\"")));
    assert!(
        recipe_section(recipe, "parameterisation").contains(&("type", "\"piecewise_constant\""))
    );
    assert!(recipe_section(recipe, "study").contains(&("type", "\"cycles\"")));
    let limit = recipe_number(recipe, "actuator", "max_current");
    let segments = recipe_number(recipe, "parameterisation", "segments") as usize;
    let t_f = recipe_number(recipe, "task", "stroke_time");
    let start: [f64; 2] = serde_json::from_value(file["start"].clone()).unwrap();
    let goal: [f64; 2] = serde_json::from_value(file["goal"].clone()).unwrap();
    let cycles = file["cycles"].as_u64().unwrap() as usize;
    assert_eq!(cycles, recipe_number(recipe, "study", "cycles") as usize);
    let profiles = file["profiles"].as_array().unwrap();
    let levels_of = |label: &str| -> Vec<[f64; 2]> {
        let p = profiles
            .iter()
            .find(|p| p["label"] == label)
            .unwrap_or_else(|| panic!("no profile {label}"));
        let z: Vec<f64> = serde_json::from_value(p["z"].clone()).unwrap();
        assert_eq!(z.len(), 2 * segments, "{label}");
        assert!(z.iter().all(|u| u.abs() <= limit), "{label}: {z:?}");
        (0..segments).map(|k| [z[k], z[segments + k]]).collect()
    };
    let (mut strokes, mut worst) = (0, (0.0f64, String::new()));
    for p in profiles {
        let label = p["label"].as_str().unwrap();
        let forward = levels_of(label);
        assert_eq!(
            p["back_negated"].as_bool(),
            Some(true),
            "{label}: a stored back stroke, whose command the file does not hold"
        );
        let back: Vec<[f64; 2]> = levels_of(p["back"].as_str().unwrap())
            .iter()
            .map(|l| l.map(|u| -u))
            .collect();
        // The holding commands: the horizontal arm's, zero, and its negation.
        let (hold, back_hold) = ([0.0; 2], [-0.0; 2]);
        for m in p["models"].as_array().unwrap() {
            let changes: Vec<(String, f64)> = serde_json::from_value(m["changes"].clone()).unwrap();
            let arm = Arm::from(&varied(&changes));
            let arrival_errors: Vec<[f64; 2]> =
                serde_json::from_value(m["arrival_errors"].clone()).unwrap();
            let drift: Vec<[f64; 2]> = serde_json::from_value(m["drift"].clone()).unwrap();
            assert_eq!((arrival_errors.len(), drift.len()), (cycles, cycles));
            for k in 0..cycles {
                let from = match k {
                    0 => start,
                    _ => std::array::from_fn(|j| start[j] + drift[k - 1][j]),
                };
                let arrival = reference_from(&arm, from, &forward, t_f, hold, 2e-5);
                let arrived = std::array::from_fn(|j| goal[j] + arrival_errors[k][j]);
                let end = reference_from(&arm, arrived, &back, t_f, back_hold, 2e-5);
                for j in 0..2 {
                    for (what, stored, reference) in [
                        ("arrival error", arrival_errors[k][j], arrival[j] - goal[j]),
                        ("drift", drift[k][j], end[j] - start[j]),
                    ] {
                        let err = (stored - reference).abs();
                        let at = format!(
                            "{name}, profile {label}, model {changes:?}, cycle {}, joint {j}: {what} stored {stored} reference {reference} ({err:e})",
                            k + 1
                        );
                        assert!(err < 1e-7, "{at}");
                        if err > worst.0 {
                            worst = (err, at);
                        }
                    }
                }
                strokes += 2;
            }
        }
    }
    eprintln!("{strokes} strokes re-simulated; worst: {}", worst.1);
    assert_eq!(strokes, 2 * 7 * 50 * 2);
}
