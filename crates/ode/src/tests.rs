use super::*;
use equifinal_core::autodiff::Dual;
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

fn tight() -> Settings {
    Settings::default().with_tolerance(1e-12)
}

fn oscillator<S: Real>(_t: S, y: &[S; 2]) -> [S; 2] {
    [y[1], -y[0]]
}

/// θ'' = −ω² sin θ, with ω² possibly dual.
struct Pendulum<S> {
    w2: S,
}

impl<S: Real> Rhs<S, 2> for Pendulum<S> {
    fn rhs(&self, _t: S, y: &[S; 2]) -> [S; 2] {
        [y[1], -(self.w2 * y[0].sin())]
    }
}

/// 4th-order central difference of `f` at `x` with step `h`.
fn central(f: impl Fn(f64) -> f64, x: f64, h: f64) -> f64 {
    (8.0 * (f(x + h) - f(x - h)) - (f(x + 2.0 * h) - f(x - 2.0 * h))) / (12.0 * h)
}

fn assert_rel(what: &str, got: f64, want: f64, rel: f64) {
    assert!(
        (got - want).abs() <= rel * want.abs().max(1e-3),
        "{what}: got {got}, want {want} (rel. error {:e})",
        (got - want).abs() / want.abs()
    );
}

/// Counts accepted steps of an event-free f64 integration.
fn steps_of<R: Rhs<f64, D>, const D: usize>(
    rhs: &R,
    y: &mut [f64; D],
    t: f64,
    s: &Settings,
) -> usize {
    let mut n = 0;
    let stop = integrate_observed(rhs, &NoEvents, y, t, s, |_| n += 1).unwrap();
    assert_eq!(stop, Stop::End);
    n
}

#[test]
fn exponential_decay_matches_closed_form() {
    for &(lambda, t_end) in &[(2.0, 3.0), (-0.5, 4.0), (10.0, 1.0)] {
        let rhs = move |_t: f64, y: &[f64; 1]| [-lambda * y[0]];
        let mut y = [1.5];
        let stop = integrate(&rhs, &NoEvents, &mut y, t_end, &tight()).unwrap();
        assert_eq!(stop, Stop::End);
        let exact = 1.5 * (-lambda * t_end).exp();
        assert!(
            (y[0] - exact).abs() < 1e-10 * exact.max(1.0),
            "λ = {lambda}: {} vs {exact}",
            y[0]
        );
    }
}

#[test]
fn harmonic_oscillator_matches_closed_form() {
    let w = 3.0;
    let rhs = |_t: f64, y: &[f64; 2]| [y[1], -w * w * y[0]];
    for &t_end in &[0.3, 1.0, 5.0, 10.0] {
        let mut y = [1.0, 0.5];
        integrate(&rhs, &NoEvents, &mut y, t_end, &tight()).unwrap();
        let x = (w * t_end).cos() + 0.5 / w * (w * t_end).sin();
        let v = -w * (w * t_end).sin() + 0.5 * (w * t_end).cos();
        assert!((y[0] - x).abs() < 1e-10, "x({t_end}): error {:e}", y[0] - x);
        assert!((y[1] - v).abs() < 1e-10, "v({t_end}): error {:e}", y[1] - v);
    }
}

#[test]
fn default_tolerance_accuracy_and_cost() {
    // Unit oscillator over 1 s and over 10 periods at the default settings.
    for &t_end in &[1.0, 20.0 * PI] {
        let mut y = [1.0, 0.0];
        let n = steps_of(&oscillator::<f64>, &mut y, t_end, &Settings::default());
        let err = (y[0] - t_end.cos()).abs().max((y[1] + t_end.sin()).abs());
        println!("oscillator over {t_end:.3} s at default tolerance: {n} steps, error {err:.2e}");
        assert!(err < 1e-9 * t_end.max(1.0), "error {err:e}");
        assert!(n < 80 * t_end.ceil() as usize, "{n} steps");
    }
    let mut y = [1.0, 0.0];
    let n = steps_of(&oscillator::<f64>, &mut y, 1.0, &tight());
    let err = (y[0] - 1f64.cos()).abs().max((y[1] + 1f64.sin()).abs());
    println!("oscillator over 1 s at tolerance 1e-12: {n} steps, error {err:.2e}");
    // Tolerances well below 1e-12 still converge (round-off limits them).
    for tol in [1e-13, 1e-14] {
        let mut y = [1.0, 0.0];
        let n = steps_of(
            &oscillator::<f64>,
            &mut y,
            10.0,
            &Settings::default().with_tolerance(tol),
        );
        let err = (y[0] - 10f64.cos()).abs().max((y[1] + 10f64.sin()).abs());
        println!("oscillator over 10 s at tolerance {tol:e}: {n} steps, error {err:.2e}");
        assert!(err < 1e-11, "tolerance {tol:e}: error {err:e}");
    }
}

#[test]
fn polynomial_in_t_rhs_is_integrated_exactly() {
    // x' = v, v' = 3t² − 2t + 1: v = t³ − t² + t + v0, x = t⁴/4 − t³/3 + t²/2 + v0 t + x0.
    // DP5 integrates polynomials of degree ≤ 4 in t exactly, whatever the steps.
    let rhs = |t: f64, y: &[f64; 2]| [y[1], 3.0 * t * t - 2.0 * t + 1.0];
    for s in [tight(), Settings::default().with_tolerance(1e-4)] {
        let (x0, v0, t_end) = (0.25, -1.0, 2.5);
        let mut y = [x0, v0];
        integrate(&rhs, &NoEvents, &mut y, t_end, &s).unwrap();
        let t: f64 = t_end;
        let v = t.powi(3) - t * t + t + v0;
        let x = t.powi(4) / 4.0 - t.powi(3) / 3.0 + t * t / 2.0 + v0 * t + x0;
        assert!((y[1] - v).abs() < 1e-12, "v error {:e}", y[1] - v);
        assert!((y[0] - x).abs() < 1e-12, "x error {:e}", y[0] - x);
    }
}

fn x_event(direction: Direction) -> EventFns<impl Fn(f64, &[f64; 2]) -> [f64; 1], 1> {
    EventFns {
        directions: [direction],
        g: |_t: f64, y: &[f64; 2]| [y[0]],
    }
}

#[test]
fn falling_event_located_at_half_pi() {
    for dir in [Direction::Falling, Direction::Either] {
        let mut y = [1.0, 0.0]; // x = cos t
        let stop = integrate(&oscillator::<f64>, &x_event(dir), &mut y, 3.0, &tight()).unwrap();
        let Stop::Event { index: 0, time } = stop else {
            panic!("{dir:?}: no event: {stop:?}")
        };
        assert!(
            (time - FRAC_PI_2).abs() < 1e-12,
            "{dir:?}: t = {time}, error {:e}",
            time - FRAC_PI_2
        );
        assert!(
            y[0].abs() < 1e-12 && (y[1] + 1.0).abs() < 1e-12,
            "state {y:?}"
        );
        // The state is on the post-crossing side (or at zero), so restarting
        // from it does not re-fire at once: the next crossing is π later.
        assert!(y[0] <= 0.0);
        let stop = integrate(
            &oscillator::<f64>,
            &x_event(Direction::Either),
            &mut y,
            5.0,
            &tight(),
        );
        let Ok(Stop::Event { time, .. }) = stop else {
            panic!("{stop:?}")
        };
        assert!((time - PI).abs() < 1e-11, "restart fired at {time}");
    }
}

#[test]
fn rising_event_does_not_fire_on_falling_crossing() {
    let mut y = [1.0, 0.0];
    let rising = x_event(Direction::Rising);
    let stop = integrate(&oscillator::<f64>, &rising, &mut y, 4.0, &tight()).unwrap();
    assert_eq!(stop, Stop::End, "fired at the falling crossing π/2");
    assert!((y[0] - 4f64.cos()).abs() < 1e-10);
    // It does fire at the rising crossing 3π/2.
    let mut y = [1.0, 0.0];
    let stop = integrate(&oscillator::<f64>, &rising, &mut y, 6.0, &tight()).unwrap();
    let Stop::Event { time, .. } = stop else {
        panic!("{stop:?}")
    };
    assert!((time - 1.5 * PI).abs() < 1e-11, "t = {time}");
}

#[test]
fn event_starting_at_zero_takes_the_side_its_rate_moves_onto() {
    // x = sin t starts at exactly 0 moving up: a falling event is armed
    // (x is on its pre-crossing side at once) and fires at π; a rising one
    // is crossing now and fires at the start; an either-way one waits for
    // the crossing back at π.
    for (dir, want) in [
        (Direction::Either, PI),
        (Direction::Falling, PI),
        (Direction::Rising, 0.0),
    ] {
        let mut y = [0.0, 1.0];
        let stop = integrate(&oscillator::<f64>, &x_event(dir), &mut y, 7.0, &tight()).unwrap();
        let Stop::Event { time, .. } = stop else {
            panic!("{dir:?}: {stop:?}")
        };
        assert!(
            (time - want).abs() < 1e-11,
            "{dir:?}: t = {time}, want {want}"
        );
    }
    // A function identically zero never fires.
    let zero = EventFns {
        directions: [Direction::Either],
        g: |_t: f64, _y: &[f64; 2]| [0.0],
    };
    let mut y = [0.0, 1.0];
    assert_eq!(
        integrate(&oscillator::<f64>, &zero, &mut y, 7.0, &tight()).unwrap(),
        Stop::End
    );
    // At zero with a zero rate, x = t² from rest leaves zero upwards: a
    // rising event has crossed and fires at the start; a falling one (it
    // is on its pre-crossing side) and an either-way one (no side yet) do
    // not fire.
    let accel = |_t: f64, y: &[f64; 2]| [y[1], 2.0];
    for (dir, want) in [
        (Direction::Falling, None),
        (Direction::Rising, Some(0.0)),
        (Direction::Either, None),
    ] {
        let mut y = [0.0, 0.0];
        let stop = integrate(&accel, &x_event(dir), &mut y, 1.0, &tight()).unwrap();
        match want {
            None => assert_eq!(stop, Stop::End, "{dir:?}"),
            Some(t) => assert_eq!(stop, Stop::Event { index: 0, time: t }, "{dir:?}"),
        }
    }
    // x = t³ − a t² (zero value and rate at the start, first below zero,
    // crossing upwards at a): the rising event fires at a, not at the
    // start, even when a lies inside the first step; x = −(t³ − a t²) is
    // above zero first and a falling event fires at a.
    for a in [1e-7, 1e-4, 1e-2, 0.3] {
        for (dir, sign) in [(Direction::Rising, 1.0), (Direction::Falling, -1.0)] {
            let cubic = move |t: f64, y: &[f64; 2]| [y[1], sign * (6.0 * t - 2.0 * a)];
            let settings = Settings {
                initial_step: Some(0.5),
                max_step: 0.5,
                ..tight()
            };
            let mut y = [0.0, 0.0];
            let stop = integrate(&cubic, &x_event(dir), &mut y, 1.0, &settings).unwrap();
            let Stop::Event { index: 0, time } = stop else {
                panic!("a = {a}, {dir:?}: {stop:?}")
            };
            assert!(
                (time - a).abs() < 1e-9 * a.max(1e-3),
                "a = {a}, {dir:?}: t = {time}"
            );
        }
    }
}

/// `v' = 1 − t/t_rev`: a speed `v = t − t²/(2 t_rev)` that leaves zero
/// upwards and returns through zero at `2 t_rev` (the joint that breaks
/// away and reverses at once). Polynomial, so every step is accepted
/// however long.
fn reversal(t_rev: f64) -> impl Fn(f64, &[f64; 2]) -> [f64; 2] {
    move |t: f64, y: &[f64; 2]| [y[1], 1.0 - t / t_rev]
}

fn speed_event(direction: Direction) -> EventFns<impl Fn(f64, &[f64; 2]) -> [f64; 1], 1> {
    EventFns {
        directions: [direction],
        g: |_t: f64, y: &[f64; 2]| [y[1]],
    }
}

#[test]
fn a_reversal_inside_the_first_step_is_caught() {
    // The speed starts at exactly 0 and returns through 0 at about 2 t_rev,
    // well inside the first step (forced to 0.1 s).
    for t_rev in [1e-6, 1e-4, 1e-3, 1e-2] {
        let settings = Settings {
            initial_step: Some(0.1),
            max_step: 0.1,
            ..tight()
        };
        let mut y = [0.0, 0.0];
        let mut steps = 0;
        let stop = integrate_observed(
            &reversal(t_rev),
            &speed_event(Direction::Falling),
            &mut y,
            1.0,
            &settings,
            |_| steps += 1,
        )
        .unwrap();
        let Stop::Event { index: 0, time } = stop else {
            panic!("t_rev = {t_rev}: the reversal was missed ({stop:?})")
        };
        assert_eq!(
            steps, 1,
            "t_rev = {t_rev}: the reversal was not in the first step"
        );
        assert!(
            (time - 2.0 * t_rev).abs() < 1e-12,
            "t_rev = {t_rev}: event at {time}, exact {}",
            2.0 * t_rev
        );
        assert!(
            y[1] <= 0.0 && y[1] > -1e-9,
            "speed after the event {}",
            y[1]
        );
    }
}

#[test]
fn a_pair_of_crossings_inside_one_step_is_caught() {
    // x = cos t + dip dips below zero for about 3e-3 s around π, inside
    // one step whose ends are both positive. For each direction, the event
    // fires at the right crossing.
    let dip = 1.0 - 1e-6;
    let ev = |direction| EventFns {
        directions: [direction],
        g: move |_t: f64, y: &[f64; 2]| [y[0] + dip],
    };
    let settings = Settings {
        max_step: 0.5,
        ..Settings::default().with_tolerance(1e-10)
    };
    // cos t = −dip first at acos(−dip), just before π; again at 2π − that.
    let first = (-dip).acos();
    // The steps without events: the dip lies inside one of them.
    let mut ends = vec![0.0];
    integrate_observed(
        &oscillator::<f64>,
        &NoEvents,
        &mut [1.0, 0.0],
        6.0,
        &settings,
        |s| ends.push(s.end()),
    )
    .unwrap();
    let inside = ends
        .windows(2)
        .filter(|w| w[0] < first && w[1] > 2.0 * PI - first);
    assert!(inside.count() == 1, "no step holds the dip: {ends:?}");
    for (dir, want) in [
        (Direction::Falling, first),
        (Direction::Either, first),
        (Direction::Rising, 2.0 * PI - first),
    ] {
        let mut y = [1.0, 0.0];
        let stop = integrate(&oscillator::<f64>, &ev(dir), &mut y, 6.0, &settings).unwrap();
        let Stop::Event { time, .. } = stop else {
            panic!("{dir:?}: the dip was missed ({stop:?})")
        };
        // The crossing's slope is sin t ≈ 1.4e-3: a 1e-10 state error is
        // about 1e-7 s.
        assert!(
            (time - want).abs() < 1e-6,
            "{dir:?}: at {time}, want {want}"
        );
    }
    // A dip that stays above zero fires nothing.
    let shallow = EventFns {
        directions: [Direction::Falling],
        g: |_t: f64, y: &[f64; 2]| [y[0] + 1.0 + 1e-9],
    };
    let mut y = [1.0, 0.0];
    let stop = integrate(&oscillator::<f64>, &shallow, &mut y, 6.0, &settings).unwrap();
    assert_eq!(stop, Stop::End);
}

#[test]
fn earliest_of_several_events_wins() {
    // x = cos t falls through 0.5001 and then 0.5 about 1.2e-4 s later,
    // within one step; the later one is listed first.
    let ev = EventFns {
        directions: [Direction::Falling, Direction::Either, Direction::Rising],
        g: |_t: f64, y: &[f64; 2]| [y[0] - 0.5, y[0] - 0.5001, y[1] + 2.0],
    };
    let mut first_step = None;
    let stop = integrate_observed(
        &oscillator::<f64>,
        &ev,
        &mut [1.0, 0.0],
        3.0,
        &tight(),
        |s| first_step = Some((s.start(), s.end())),
    )
    .unwrap();
    let Stop::Event { index, time } = stop else {
        panic!("{stop:?}")
    };
    assert_eq!(index, 1);
    assert!((time - 0.5001f64.acos()).abs() < 1e-11, "t = {time}");
    // Both crossings were in the final step (so the test tests something):
    // alone, the later event is found in a step with the same start.
    let later = EventFns {
        directions: [Direction::Falling],
        g: |_t: f64, y: &[f64; 2]| [y[0] - 0.5],
    };
    let mut alone_step = None;
    let stop = integrate_observed(
        &oscillator::<f64>,
        &later,
        &mut [1.0, 0.0],
        3.0,
        &tight(),
        |s| alone_step = Some((s.start(), s.end())),
    )
    .unwrap();
    assert!(matches!(stop, Stop::Event { index: 0, time } if (time - 0.5f64.acos()).abs() < 1e-11));
    assert_eq!(first_step.unwrap().0, alone_step.unwrap().0);
}

#[test]
fn final_state_derivatives_match_central_differences() {
    // Pendulum; Dual<2> seeded on θ0 and ω0.
    let (th0, om0, t_end) = (1.2, -0.4, 2.7);
    let p = Pendulum {
        w2: Dual::<2>::cst(9.81),
    };
    let mut y = [Dual::var(th0, 0), Dual::var(om0, 1)];
    integrate(&p, &NoEvents, &mut y, Dual::cst(t_end), &tight()).unwrap();
    let run = |th: f64, om: f64| {
        let mut y = [th, om];
        integrate(&Pendulum { w2: 9.81 }, &NoEvents, &mut y, t_end, &tight()).unwrap();
        y
    };
    let v = run(th0, om0);
    for k in 0..2 {
        assert_eq!(y[k].v, v[k], "values must equal the f64 run's");
        let d_th = central(|th| run(th, om0)[k], th0, 1e-3);
        let d_om = central(|om| run(th0, om)[k], om0, 1e-3);
        assert_rel(&format!("dy{k}/dθ0"), y[k].d[0], d_th, 1e-7);
        assert_rel(&format!("dy{k}/dω0"), y[k].d[1], d_om, 1e-7);
    }
}

#[test]
fn parameter_derivative_matches_central_differences() {
    let (w2, t_end) = (4.0, 3.3);
    let p = Pendulum {
        w2: Dual::<1>::var(w2, 0),
    };
    let mut y = [Dual::cst(0.8), Dual::cst(0.0)];
    integrate(&p, &NoEvents, &mut y, Dual::cst(t_end), &tight()).unwrap();
    for k in 0..2 {
        let fd = central(
            |w2| {
                let mut y = [0.8, 0.0];
                integrate(&Pendulum { w2 }, &NoEvents, &mut y, t_end, &tight()).unwrap();
                y[k]
            },
            w2,
            1e-3,
        );
        assert_rel(&format!("dy{k}/dω²"), y[k].d[0], fd, 1e-7);
    }
}

/// Pendulum events: θ falling through `c` (`c` possibly dual).
fn theta_through<S: Real>(c: S) -> EventFns<impl Fn(S, &[S; 2]) -> [S; 1], 1> {
    EventFns {
        directions: [Direction::Falling],
        g: move |_t: S, y: &[S; 2]| [y[0] - c],
    }
}

#[test]
fn event_time_derivatives_match_central_differences() {
    // Dual<3>: θ0, ω0 and the event threshold c.
    let (th0, om0, c) = (1.0, 0.3, 0.2);
    let p = Pendulum {
        w2: Dual::<3>::cst(9.81),
    };
    let mut y = [Dual::var(th0, 0), Dual::var(om0, 1)];
    let ev = theta_through(Dual::var(c, 2));
    let stop = integrate(&p, &ev, &mut y, Dual::cst(5.0), &tight()).unwrap();
    let Stop::Event { index: 0, time } = stop else {
        panic!("{stop:?}")
    };
    // Time and state at the event from f64 runs.
    let run = |th: f64, om: f64, c: f64| {
        let mut y = [th, om];
        let stop = integrate(
            &Pendulum { w2: 9.81 },
            &theta_through(c),
            &mut y,
            5.0,
            &tight(),
        );
        let Ok(Stop::Event { time, .. }) = stop else {
            panic!("{stop:?}")
        };
        [time, y[0], y[1]]
    };
    let base = run(th0, om0, c);
    assert_eq!(time.v, base[0]);
    let got = [time, y[0], y[1]];
    let names = ["t*", "θ*", "ω*"];
    for (q, g) in got.iter().enumerate() {
        let d = [
            central(|x| run(x, om0, c)[q], th0, 1e-3),
            central(|x| run(th0, x, c)[q], om0, 1e-3),
            central(|x| run(th0, om0, x)[q], c, 1e-3),
        ];
        for (j, dj) in d.iter().enumerate() {
            assert_rel(&format!("d{}/dp{j}", names[q]), g.d[j], *dj, 1e-6);
        }
    }
    // θ* = c exactly to first order: dθ*/dθ0 = dθ*/dω0 = 0, dθ*/dc = 1.
    assert!(y[0].d[0].abs() < 1e-9 && y[0].d[1].abs() < 1e-9 && (y[0].d[2] - 1.0).abs() < 1e-9);
}

#[test]
fn derivative_with_respect_to_dual_duration() {
    let p = Pendulum {
        w2: Dual::<1>::cst(2.0),
    };
    for t_end in [0.05, 1.0, 3.7] {
        let mut y = [Dual::cst(0.9), Dual::cst(-0.2)];
        integrate(&p, &NoEvents, &mut y, Dual::var(t_end, 0), &tight()).unwrap();
        // d y(T)/dT = f(y(T)).
        let f = Pendulum { w2: 2.0 }.rhs(t_end, &[y[0].v, y[1].v]);
        for k in 0..2 {
            assert_rel(&format!("dy{k}/dT at T = {t_end}"), y[k].d[0], f[k], 1e-9);
        }
    }
    // An event before the end does not depend on the duration.
    let mut y = [Dual::<1>::cst(1.0), Dual::cst(0.0)];
    let stop = integrate(
        &oscillator,
        &theta_through(Dual::cst(0.0)),
        &mut y,
        Dual::var(3.0, 0),
        &tight(),
    );
    let Ok(Stop::Event { time, .. }) = stop else {
        panic!("{stop:?}")
    };
    assert_eq!(time.d[0], 0.0);
    assert_eq!((y[0].d[0], y[1].d[0]), (0.0, 0.0));
    // Zero duration: the value stays, the derivative is f(y0).
    let mut y = [Dual::<1>::cst(1.0), Dual::cst(0.5)];
    integrate(&oscillator, &NoEvents, &mut y, Dual::var(0.0, 0), &tight()).unwrap();
    assert_eq!(y, [Dual { v: 1.0, d: [0.5] }, Dual { v: 0.5, d: [-1.0] }]);
}

#[test]
fn time_dependent_rhs_derivative_through_time() {
    // x' = sin(t + a)... with a dual duration the stage times carry it:
    // x(T) = cos(a) − cos(T + a), dx/dT = sin(T + a).
    let a = 0.3;
    let rhs = |t: Dual<1>, _y: &[Dual<1>; 1]| [(t + a).sin()];
    let t_end = 2.2;
    let mut y = [Dual::cst(0.0)];
    integrate(&rhs, &NoEvents, &mut y, Dual::var(t_end, 0), &tight()).unwrap();
    assert!((y[0].v - (a.cos() - (t_end + a).cos())).abs() < 1e-11);
    assert!((y[0].d[0] - (t_end + a).sin()).abs() < 1e-10);
}

#[test]
fn sampled_states_follow_the_solution() {
    let times: Vec<f64> = (0..=50).map(|i| i as f64 * 0.1).collect();
    let mut out = vec![[0.0; 2]; times.len()];
    let mut y = [1.0, 0.0];
    let (stop, n) = integrate_sampled(
        &oscillator::<f64>,
        &NoEvents,
        &mut y,
        5.0,
        &Settings::default(),
        &times,
        &mut out,
    )
    .unwrap();
    assert_eq!((stop, n), (Stop::End, times.len()));
    let worst = times
        .iter()
        .zip(&out)
        .map(|(t, s)| (s[0] - t.cos()).abs().max((s[1] + t.sin()).abs()))
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "worst dense-output error {worst:e}");
    assert_eq!(out[0], [1.0, 0.0]);
    assert_eq!(out[50], y);
    // With an event at π/2 only the samples up to it are written.
    let mut y = [1.0, 0.0];
    let ev = x_event(Direction::Falling);
    let (stop, n) = integrate_sampled(
        &oscillator::<f64>,
        &ev,
        &mut y,
        5.0,
        &tight(),
        &times,
        &mut out,
    )
    .unwrap();
    assert!(matches!(stop, Stop::Event { .. }));
    assert_eq!(n, 16); // 0.0, 0.1, …, 1.5 < π/2
}

#[test]
fn errors_name_what_happened() {
    let mut y = [1.0, 0.0];
    let s = Settings {
        max_steps: 5,
        ..tight()
    };
    let e = integrate(&oscillator::<f64>, &NoEvents, &mut y, 10.0, &s).unwrap_err();
    assert!(
        matches!(e, OdeError::TooManySteps { max_steps: 5, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("step limit of 5"), "{e}");

    // y' = y² from 1 blows up at t = 1.
    let mut y = [1.0];
    let e = integrate(
        &|_t: f64, y: &[f64; 1]| [y[0] * y[0]],
        &NoEvents,
        &mut y,
        2.0,
        &tight(),
    )
    .unwrap_err();
    match e {
        OdeError::StepSizeUnderflow { time, .. } | OdeError::NonFinite { time, .. } => {
            assert!((time - 1.0).abs() < 1e-3, "{e}")
        }
        _ => panic!("{e}"),
    }

    // A right-hand side that is NaN after t = 0.5.
    let mut y = [1.0];
    let rhs = |t: f64, _y: &[f64; 1]| [if t > 0.5 { f64::NAN } else { 1.0 }];
    let e = integrate(&rhs, &NoEvents, &mut y, 2.0, &tight()).unwrap_err();
    let OdeError::NonFinite { time, .. } = e else {
        panic!("{e}")
    };
    assert!((time - 0.5).abs() < 1e-9, "{e}");
    assert!(e.to_string().contains("non-finite right-hand side"), "{e}");

    let mut y = [1.0, 0.0];
    let e = integrate(&oscillator::<f64>, &NoEvents, &mut y, -1.0, &tight()).unwrap_err();
    assert_eq!(e, OdeError::InvalidDuration(-1.0));
    let mut y = [f64::NAN, 0.0];
    let e = integrate(&oscillator::<f64>, &NoEvents, &mut y, 1.0, &tight()).unwrap_err();
    assert!(matches!(
        e,
        OdeError::NonFinite {
            what: "state",
            time: 0.0
        }
    ));
    let s = Settings {
        rtol: 0.0,
        atol: 0.0,
        ..tight()
    };
    let e = integrate(&oscillator::<f64>, &NoEvents, &mut [1.0, 0.0], 1.0, &s).unwrap_err();
    assert!(matches!(e, OdeError::InvalidSettings(_)));
}

#[test]
fn dense_output_is_exact_at_step_ends_and_4th_order() {
    let mut y = [1.0, 0.0];
    let mut worst: f64 = 0.0;
    integrate_observed(
        &oscillator::<f64>,
        &NoEvents,
        &mut y,
        2.0,
        &Settings::default(),
        |s| {
            let e = s.state_at(s.end());
            let b = s.state_at(s.start());
            assert!((e[0] - s.end().cos()).abs() < 1e-10 && (b[0] - s.start().cos()).abs() < 1e-10);
            for j in 1..8 {
                let t = s.start() + (s.end() - s.start()) * j as f64 / 8.0;
                worst = worst.max((s.state_at(t)[0] - t.cos()).abs());
            }
        },
    )
    .unwrap();
    println!("worst interior dense error {worst:e}");
    assert!(worst < 3e-11, "worst interior error {worst:e}");
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn oscillator_energy_is_conserved(x0 in -2.0..2.0f64, v0 in -2.0..2.0f64, t_end in 0.1..15.0f64) {
        let mut y = [x0, v0];
        integrate(&oscillator::<f64>, &NoEvents, &mut y, t_end, &tight()).unwrap();
        let e0 = 0.5 * (x0 * x0 + v0 * v0);
        let e1 = 0.5 * (y[0] * y[0] + y[1] * y[1]);
        prop_assert!((e1 - e0).abs() < 1e-9, "energy {} → {}", e0, e1);
    }

    #[test]
    fn pendulum_event_lands_on_the_threshold(th0 in 0.3..2.5f64, c in -0.2..0.2f64) {
        let mut y = [th0, 0.0];
        let stop = integrate(&Pendulum { w2: 9.81 }, &theta_through(c), &mut y, 10.0, &tight()).unwrap();
        let fired = matches!(stop, Stop::Event { index: 0, .. });
        prop_assert!(fired);
        prop_assert!((y[0] - c).abs() < 1e-11 * y[1].abs().max(1.0));
    }
}
