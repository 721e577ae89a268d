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

use std::hint::black_box;

#[path = "../benches/profiles/mod.rs"]
mod profiles;
use profiles::{
    PROFILE, SPLINE_FINE_PROFILE, SPLINE_PROFILE, TWO_LINK_PROFILE, problem, spline_problem,
    two_link,
};

fn main() {
    let mut args = std::env::args().skip(1);
    let mode = args.next().unwrap_or_else(|| "value".into());
    let count: usize = args.next().and_then(|n| n.parse().ok()).unwrap_or(10_000);
    let (p, z): (equifinal::core::Problem, &[f64]) = if mode.starts_with("two-link") {
        (two_link(), &TWO_LINK_PROFILE)
    } else if mode.starts_with("fine-spline") {
        (spline_problem(17), &SPLINE_FINE_PROFILE)
    } else if mode.starts_with("spline") {
        (spline_problem(7), &SPLINE_PROFILE)
    } else {
        (problem(), &PROFILE)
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
