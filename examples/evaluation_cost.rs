//! Runs the benchmark's fixed 5-variant evaluation (the profile of
//! `benches/simulate.rs`) a given number of times, for instruction counts
//! under callgrind, which repeat on a shared machine where timings drift:
//!
//! ```sh
//! cargo build --release --example evaluation_cost
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null \
//!     target/release/examples/evaluation_cost gradient 10000
//! ```
//!
//! The difference between two counts (say 10000 and 20000 evaluations)
//! divided by the difference in evaluations is the cost of one.

use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::core::{PiecewiseConstant, Problem, Rms, Task};
use std::hint::black_box;

/// The profile of `benches/simulate.rs`: a reversal and a stop in it.
const PROFILE: [f64; 10] = [1.5, 0.8, -0.3, 0.5, 1.0, -1.2, 0.4, -0.6, 0.2, -0.1];

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "value".into());
    let count: usize = args.next().and_then(|n| n.parse().ok()).unwrap_or(10_000);
    let p = Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current::default()),
        Box::new(PiecewiseConstant { segments: 10 }),
        Box::new(Rms::default()),
        &["coulomb_friction"],
    )
    .expect("valid problem");
    let mut sum = 0.0;
    for _ in 0..count {
        sum += match mode.as_str() {
            "gradient" => {
                let (e, g) = p.evaluate_with_gradient(black_box(&PROFILE)).unwrap();
                e.value + g.surrogate[0]
            }
            _ => p.evaluate(black_box(&PROFILE)).unwrap().value,
        };
    }
    println!("{mode} × {count}: {sum}");
}
