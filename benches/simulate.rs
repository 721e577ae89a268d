//! One 5-variant evaluation (nominal + the four μc variants, with run-out)
//! of a fixed 10-segment current profile: the unit of work of every solver.
//! For the one-joint arm (exact closed forms) and the two-link arm
//! (integrated, 10 segments per joint).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

mod profiles;
use profiles::{
    PROFILE, SPLINE_FINE_PROFILE, SPLINE_PROFILE, TWO_LINK_PROFILE, problem, spline_problem,
    two_link,
};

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

// The spline benchmarks run first, as they always have (the order once
// mattered: before c8d82f8, `Spline::signal_into` left the thread's scratch
// signal with the two-link benchmark's two channels).
criterion_group!(benches, bench_spline, bench);
criterion_main!(benches);
