//! One 5-variant evaluation (nominal + the four μc variants, with run-out)
//! of a fixed 10-segment current profile: the unit of work of every solver.

use criterion::{Criterion, criterion_group, criterion_main};
use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::core::{PiecewiseConstant, Problem, Rms, Task};
use std::hint::black_box;

/// A feasible-looking profile with a reversal and a stop in it.
const PROFILE: [f64; 10] = [1.5, 0.8, -0.3, 0.5, 1.0, -1.2, 0.4, -0.6, 0.2, -0.1];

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
}

criterion_group!(benches, bench);
criterion_main!(benches);
