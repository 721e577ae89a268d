//! One 5-variant evaluation (nominal + the four μc variants, with run-out)
//! of a fixed 10-segment current profile: the unit of work of every solver.
//! For the one-joint arm (exact closed forms) and the two-link arm
//! (integrated, 10 segments per joint).

use criterion::{Criterion, criterion_group, criterion_main};
use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::arm2dof::Arm2Dof;
use equifinal::core::{PiecewiseConstant, Problem, Rms, Spline, Task};
use std::hint::black_box;

/// A feasible-looking profile with a reversal and a stop in it.
const PROFILE: [f64; 10] = [1.5, 0.8, -0.3, 0.5, 1.0, -1.2, 0.4, -0.6, 0.2, -0.1];

/// Shoulder then elbow, 10 set points each: pushes, reversals and stops.
const TWO_LINK_PROFILE: [f64; 20] = [
    1.2, 0.8, 0.3, -0.2, -0.6, -0.9, 0.4, -0.3, 0.2, -0.1, //
    0.6, 0.4, -0.2, 0.3, -0.5, 0.2, -0.3, 0.1, 0.0, -0.1,
];

fn two_link() -> Problem {
    Problem::new(
        Arm2Dof::default_task(),
        Box::new(Arm2Dof::default()),
        Box::new(Current::default()),
        Box::new(PiecewiseConstant { segments: 10 }),
        Box::new(Rms::default()),
        &["coulomb_friction_1"],
    )
    .expect("valid problem")
}

fn problem() -> Problem {
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current::default()),
        Box::new(PiecewiseConstant { segments: 10 }),
        Box::new(Rms::default()),
        &["coulomb_friction"],
    )
    .expect("valid problem")
}

fn bench(c: &mut Criterion) {
    let p = problem();
    c.bench_function("evaluate 5 variants", |b| {
        b.iter(|| p.evaluate(black_box(&PROFILE)).unwrap())
    });
    c.bench_function("evaluate 5 variants with gradient", |b| {
        b.iter(|| p.evaluate_with_gradient(black_box(&PROFILE)).unwrap())
    });
    let two = two_link();
    c.bench_function("two-link: evaluate 5 variants", |b| {
        b.iter(|| two.evaluate(black_box(&TWO_LINK_PROFILE)).unwrap())
    });
    c.bench_function("two-link: evaluate 5 variants with gradient", |b| {
        b.iter(|| {
            two.evaluate_with_gradient(black_box(&TWO_LINK_PROFILE))
                .unwrap()
        })
    });
}

/// Ten control points of a clamped cubic B-spline (7 intervals, the
/// parameterisation of `experiments/table2-spline.toml`): a push, a
/// reversal and a stop, as in `PROFILE`.
const SPLINE_PROFILE: [f64; 10] = [1.5, 1.2, -0.4, 0.6, 1.1, -1.3, 0.5, -0.7, 0.3, -0.1];

/// Twenty control points (17 intervals, `experiments/table2-spline-fine.toml`).
const SPLINE_FINE_PROFILE: [f64; 20] = [
    1.5, 1.4, 0.9, -0.3, -0.5, 0.4, 0.9, 1.0, -0.6, -1.3, //
    -0.8, 0.5, 0.4, -0.2, -0.7, 0.2, 0.3, -0.1, 0.05, -0.1,
];

fn spline_problem(knots: usize) -> Problem {
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current::default()),
        Box::new(Spline { knots, degree: 3 }),
        Box::new(Rms::default()),
        &["coulomb_friction"],
    )
    .expect("valid problem")
}

fn bench_spline(c: &mut Criterion) {
    let p = spline_problem(7);
    c.bench_function("spline: evaluate 5 variants", |b| {
        b.iter(|| p.evaluate(black_box(&SPLINE_PROFILE)).unwrap())
    });
    c.bench_function("spline: evaluate 5 variants with gradient", |b| {
        b.iter(|| {
            p.evaluate_with_gradient(black_box(&SPLINE_PROFILE))
                .unwrap()
        })
    });
    let fine = spline_problem(17);
    c.bench_function("spline fine: evaluate 5 variants with gradient", |b| {
        b.iter(|| {
            fine.evaluate_with_gradient(black_box(&SPLINE_FINE_PROFILE))
                .unwrap()
        })
    });
}

// The spline benchmarks run first: `Spline::signal_into` leaves the
// thread's scratch signal's `channels` as the two-link benchmark set it
// (2), so after it a one-joint spline evaluation is refused.
criterion_group!(benches, bench_spline, bench);
criterion_main!(benches);
