//! Times one simulation of the default task, with and without derivatives.
use equifinal_arm2dof::Arm2Dof;
use equifinal_core::{Current, Plant, Signal};
use std::time::Instant;

fn main() {
    let plant = Arm2Dof::default();
    let task = Arm2Dof::default_task();
    let v = plant.values();
    let a = Current::default();
    let l1 = [1.2, 1.0, 0.8, 0.5, 0.3, -0.2, -0.5, -0.8, -1.0, -1.0];
    let l2 = [0.6, 0.5, 0.4, 0.2, 0.1, -0.1, -0.2, -0.4, -0.5, -0.5];
    let s = Signal::stack(
        &[
            Signal::piecewise_constant(1.0, &l1),
            Signal::piecewise_constant(1.0, &l2),
        ],
        [0.0, 0.0].into(),
    );
    let n = 2000;
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(plant.simulate(&v, &a, &s, &task).unwrap());
    }
    println!(
        "simulate: {:.1} µs",
        t.elapsed().as_secs_f64() / n as f64 * 1e6
    );
    let t = Instant::now();
    for _ in 0..n {
        std::hint::black_box(plant.simulate_with_gradient(&v, &a, &s, &task).unwrap());
    }
    println!(
        "simulate_with_gradient: {:.1} µs",
        t.elapsed().as_secs_f64() / n as f64 * 1e6
    );
    println!("{:?}", plant.simulate(&v, &a, &s, &task).unwrap());
}
