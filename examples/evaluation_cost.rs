//! Runs the benchmark's fixed 5-variant evaluation (the profiles of
//! `benches/simulate.rs`) a given number of times, for instruction counts
//! under callgrind, which repeat on a shared machine where timings drift:
//!
//! ```sh
//! cargo build --release --example evaluation_cost
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/evaluation_cost gradient 10000
//! ```
//!
//! Modes: `value` and `gradient` (10 set points), `spline-value` and
//! `spline-gradient` (a cubic spline's 10 control points over 7 intervals,
//! `experiments/table2-spline.toml`), `fine-spline-value` and
//! `fine-spline-gradient` (20 control points over 17 intervals,
//! `experiments/table2-spline-fine.toml`), `two-link-value` and
//! `two-link-gradient` (the two-link arm, 10 set points per joint, the
//! Coulomb friction of the shoulder varied). The difference
//! between two counts (say 10000 and 20000 evaluations) divided by the
//! difference in evaluations is the cost of one.

use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::arm2dof::Arm2Dof;
use equifinal::core::{Parameterisation, PiecewiseConstant, Problem, Rms, Spline, Task};
use std::hint::black_box;

/// The profile of `benches/simulate.rs`: a reversal and a stop in it.
const PROFILE: [f64; 10] = [1.5, 0.8, -0.3, 0.5, 1.0, -1.2, 0.4, -0.6, 0.2, -0.1];

/// The spline profile of `benches/simulate.rs` (7 intervals).
const SPLINE_PROFILE: [f64; 10] = [1.5, 1.2, -0.4, 0.6, 1.1, -1.3, 0.5, -0.7, 0.3, -0.1];

/// The fine spline profile of `benches/simulate.rs` (17 intervals).
const SPLINE_FINE_PROFILE: [f64; 20] = [
    1.5, 1.4, 0.9, -0.3, -0.5, 0.4, 0.9, 1.0, -0.6, -1.3, //
    -0.8, 0.5, 0.4, -0.2, -0.7, 0.2, 0.3, -0.1, 0.05, -0.1,
];

/// The two-link profile of `benches/simulate.rs`: shoulder, then elbow.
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

fn problem(parameterisation: Box<dyn Parameterisation>) -> Problem {
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current::default()),
        parameterisation,
        Box::new(Rms::default()),
        &["coulomb_friction"],
    )
    .expect("valid problem")
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "value".into());
    let count: usize = args.next().and_then(|n| n.parse().ok()).unwrap_or(10_000);
    let spline = |knots| Box::new(Spline { knots, degree: 3 });
    let (p, z): (Problem, &[f64]) = if mode.starts_with("two-link") {
        (two_link(), &TWO_LINK_PROFILE)
    } else if mode.starts_with("fine-spline") {
        (problem(spline(17)), &SPLINE_FINE_PROFILE)
    } else if mode.starts_with("spline") {
        (problem(spline(7)), &SPLINE_PROFILE)
    } else {
        (
            problem(Box::new(PiecewiseConstant { segments: 10 })),
            &PROFILE,
        )
    };
    let mut sum = 0.0;
    for _ in 0..count {
        sum += if mode.ends_with("gradient") {
            let (e, g) = p.evaluate_with_gradient(black_box(z)).unwrap();
            e.value + g.surrogate[0]
        } else {
            p.evaluate(black_box(z)).unwrap().value
        };
    }
    println!("{mode} × {count}: {sum}");
}
