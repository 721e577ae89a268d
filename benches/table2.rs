//! The whole of Table II: ten cases (five parameters, minimise and
//! maximise), each an `Elite` multi-start of 150 SQP runs whose 6 best are
//! refined by basin hopping, run in parallel on rayon's global pool. Keep
//! the settings in step with `tests/table2.rs`.

use criterion::{Criterion, criterion_group, criterion_main};
use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::core::{Direction, PiecewiseConstant, Problem, Rms, Task};
use equifinal_solvers::{Elite, Sqp};
use rayon::prelude::*;
use std::hint::black_box;
use std::time::Duration;

const SEED: u64 = 2014;
const STARTS: usize = 150;
const KEEP: usize = 6;
const PARAMETERS: [&str; 5] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "torque_constant",
];

fn problem(parameter: &str) -> Problem {
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current::default()),
        Box::new(PiecewiseConstant { segments: 10 }),
        Box::new(Rms::default()),
        &[parameter],
    )
    .expect("the paper's problem is valid")
}

/// Every case's best `f`, in case order.
fn table2(problems: &[Problem]) -> Vec<f64> {
    let search = Elite {
        starts: STARTS,
        keep: KEEP,
        ..Elite::default()
    };
    let cases: Vec<(&Problem, Direction)> = problems
        .iter()
        .flat_map(|p| [(p, Direction::Minimise), (p, Direction::Maximise)])
        .collect();
    cases
        .into_par_iter()
        .map(|(p, direction)| {
            let z0 = p.initial_guess();
            search
                .run(&p.nlp(direction), &Sqp::default(), &z0, SEED)
                .best
                .f
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let problems: Vec<Problem> = PARAMETERS.iter().map(|p| problem(p)).collect();
    let mut group = c.benchmark_group("table2");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(20));
    group.bench_function("10 cases, 150 starts + 6 refined", |b| {
        b.iter(|| table2(black_box(&problems)))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
