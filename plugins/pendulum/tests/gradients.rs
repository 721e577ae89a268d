//! Exact gradients against central differences of the plugin's own values.

use equifinal_core::{Current, Joints, Plant, Signal, Task, Voltage};
use equifinal_pendulum::Pendulum;

fn check(
    plant: &Pendulum,
    drive: &dyn equifinal_core::Actuator,
    signal: &Signal,
    task: &Task,
) -> usize {
    let values: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
    let (o, g) = plant
        .simulate_with_gradient(&values, drive, signal, task)
        .unwrap()
        .expect("exact gradients");
    assert_eq!(o, plant.simulate(&values, drive, signal, task).unwrap());
    let at = |c: usize, d: f64| {
        let mut s = signal.clone();
        s.coefficients[c] += d;
        plant.simulate(&values, drive, &s, task).unwrap()
    };
    let mut checked = 0;
    for c in 0..signal.coefficients.len() {
        let d = 1e-5 * signal.coefficients[c].abs().max(1.0);
        let (p, m) = (at(c, d), at(c, -d));
        let fd = [
            (p.rest_position[0] - m.rest_position[0]) / (2.0 * d),
            (p.constraint_state.position[0] - m.constraint_state.position[0]) / (2.0 * d),
            (p.constraint_state.speed[0] - m.constraint_state.speed[0]) / (2.0 * d),
        ];
        let exact = [
            g.rest_position[c],
            g.constraint_position[c],
            g.constraint_speed[c],
        ];
        for (what, (e, f)) in ["rest", "constraint θ", "constraint ω"]
            .iter()
            .zip(exact.iter().zip(fd))
        {
            assert!(
                (e - f).abs() <= 1e-6 * e.abs().max(f.abs()).max(1e-2),
                "coefficient {c} {what}: exact {e} vs central difference {f}"
            );
            checked += usize::from(e.abs() > 1e-3);
        }
    }
    checked
}

/// A profile that swings up, holds, and stops before the stroke ends (so
/// the run-out and a constraint branch through a stop are both exercised).
#[test]
fn piecewise_constant_gradients_match_central_differences() {
    let plant = Pendulum::default();
    let task = Task::default();
    let drive = Current { max_current: 2.0 };
    let values: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
    let hold = plant.holding_command(&values, &drive, &task).unwrap();
    let levels = [1.4, 1.1, 0.9, 0.7, 0.6, 0.45, 0.3, 0.25, 0.6, 0.9];
    let mut signal = Signal::piecewise_constant(1.0, &levels);
    signal.hold = hold;
    let o = plant.simulate(&values, &drive, &signal, &task).unwrap();
    assert!(o.rest_time > 1.0, "the profile runs out: {o:?}");
    assert!(check(&plant, &drive, &signal, &task) > 10);
}

/// A spline-like order-4 signal (cubic pieces, continuous values), under
/// the current drive and under a voltage drive (electrical damping, torque
/// sign changes inside pieces).
#[test]
fn polynomial_gradients_match_central_differences() {
    let plant = Pendulum::default();
    let task = Task::default();
    let knots = [0.0, 1.5, 1.0, 0.4, -0.2, 0.3, 0.8];
    let pieces = knots.len() - 1;
    let h = 1.0 / pieces as f64;
    let mut coefficients = Vec::new();
    for k in 0..pieces {
        // A cubic from knots[k] to knots[k+1] with zero end slopes.
        let (a, b) = (knots[k], knots[k + 1]);
        let d = b - a;
        coefficients.extend([a, 0.0, 3.0 * d / (h * h), -2.0 * d / (h * h * h)]);
    }
    let mut signal = Signal {
        breaks: (0..=pieces).map(|k| k as f64 * h).collect(),
        order: 4,
        channels: 1,
        coefficients,
        hold: Joints::one(0.0),
    };
    let values: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
    let current = Current { max_current: 2.0 };
    signal.hold = plant.holding_command(&values, &current, &task).unwrap();
    assert!(check(&plant, &current, &signal, &task) > 10);
    let volts: Vec<f64> = signal.coefficients.iter().map(|c| c * 6.0).collect();
    let voltage = Voltage::default();
    let mut vs = Signal {
        coefficients: volts,
        ..signal
    };
    vs.hold = plant.holding_command(&values, &voltage, &task).unwrap();
    assert!(check(&plant, &voltage, &vs, &task) > 10);
}
