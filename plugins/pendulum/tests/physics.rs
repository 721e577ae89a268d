//! Energy, holding and validation: what the physics says must happen.

use equifinal_core::{Current, Joints, Plant, Signal, SimError, Task};
use equifinal_pendulum::Pendulum;

fn nominal(plant: &Pendulum) -> Vec<f64> {
    plant.parameters().iter().map(|p| p.nominal).collect()
}

fn energy(plant: &Pendulum, theta: f64, omega: f64) -> f64 {
    0.5 * plant.inertia * omega * omega
        + plant.mass * plant.gravity * plant.com_distance * (1.0 - theta.cos())
}

/// Released from rest under zero command and zero hold, friction only
/// takes energy out while the speed stays below μc/|μv| (≈ 3.8 rad/s),
/// where negative viscous friction could turn the total positive.
#[test]
fn friction_never_adds_energy_in_a_free_run_out() {
    let plant = Pendulum::default();
    let values = nominal(&plant);
    let drive = Current::default();
    let signal = Signal::piecewise_constant(0.3, &[0.0]);
    let v_max = plant.coulomb_friction / plant.viscous_friction.abs();
    for start in [1.2, -1.5, 0.7] {
        let task = Task {
            start: Joints::one(start),
            goal: Joints::one(0.0),
            ..Task::default()
        };
        let o = plant.simulate(&values, &drive, &signal, &task).unwrap();
        let times: Vec<f64> = (0..=4000)
            .map(|k| o.rest_time * 1.05 * k as f64 / 4000.0)
            .collect();
        let states = plant
            .sample(&values, &drive, &signal, &task, &times)
            .unwrap();
        let mut last = energy(&plant, start, 0.0);
        let mut moved = 0;
        for (t, s) in times.iter().zip(&states) {
            let (theta, omega) = (s.position[0], s.speed[0]);
            assert!(omega.abs() < v_max, "start {start}: speed {omega} at {t}");
            let e = energy(&plant, theta, omega);
            assert!(
                e <= last + 1e-10,
                "start {start}: energy rose from {last} to {e} at t = {t}"
            );
            moved += usize::from(e < last);
            last = e;
        }
        assert!(
            moved > 1000,
            "start {start}: the link swings ({moved} samples lost energy)"
        );
        let end = states.last().unwrap();
        assert_eq!(end.position[0], o.rest_position[0]);
        assert_eq!(end.speed[0], 0.0);
        // It rests where gravity is within static friction.
        let mgl = plant.mass * plant.gravity * plant.com_distance;
        assert!(mgl * o.rest_position[0].sin().abs() <= plant.coulomb_friction + 1e-12);
    }
}

/// Without friction the swing conserves energy to integration accuracy.
#[test]
fn without_friction_energy_is_conserved() {
    let plant = Pendulum {
        coulomb_friction: 0.0,
        viscous_friction: 0.0,
        torque_friction: 0.0,
        ..Pendulum::default()
    };
    let values = nominal(&plant);
    let drive = Current::default();
    let signal = Signal::piecewise_constant(0.5, &[0.0]);
    let task = Task {
        start: Joints::one(1.0),
        ..Task::default()
    };
    let times: Vec<f64> = (0..=5000).map(|k| 5.0 * k as f64 / 5000.0).collect();
    let states = plant
        .sample(&values, &drive, &signal, &task, &times)
        .unwrap();
    let e0 = energy(&plant, 1.0, 0.0);
    let mut turns = 0;
    for (w, s) in states.windows(2).zip(&times[1..]) {
        let e = energy(&plant, w[1].position[0], w[1].speed[0]);
        assert!((e - e0).abs() < 1e-8 * e0, "energy {e} vs {e0} at t = {s}");
        turns += usize::from(w[0].speed[0] * w[1].speed[0] < 0.0);
    }
    // The swing reverses at ±1 rad, period 2π/√(mgl/J)·(1 + …) ≈ 2.8 s.
    assert!(turns >= 3, "{turns} reversals");
    let lowest = states
        .iter()
        .map(|s| s.position[0])
        .fold(f64::INFINITY, f64::min);
    assert!((lowest + 1.0).abs() < 1e-6, "swings to {lowest}");
    // It never rests.
    assert_eq!(
        plant.simulate(&values, &drive, &signal, &task),
        Err(SimError::NoRest { max_duration: 60.0 })
    );
}

#[test]
fn the_holding_command_holds_the_nominal_link_at_the_goal() {
    let plant = Pendulum::default();
    let values = nominal(&plant);
    let drive = Current::default();
    let task = Task {
        start: Joints::one(1.0),
        goal: Joints::one(1.0),
        ..Task::default()
    };
    let hold = plant.holding_command(&values, &drive, &task).unwrap();
    let expected = 0.5 * 9.81 * 0.2 * 1f64.sin() / (54.0 * 0.0267);
    assert!((hold[0] - expected).abs() < 1e-15 && (hold[0] - 0.5725).abs() < 1e-4);
    let mut signal = Signal::piecewise_constant(1.0, &[hold[0]; 4]);
    signal.hold = hold.clone();
    let o = plant.simulate(&values, &drive, &signal, &task).unwrap();
    assert_eq!(o.rest_position[0], 1.0);
    assert_eq!(o.end_of_stroke.speed[0], 0.0);
    assert_eq!(o.rest_time, 1.0);
    // A 20 % heavier link is still held by static friction (the gravity
    // excess, 0.2·m g l_c sin 1 ≈ 0.17 N·m, is below μc + μt|τ| ≈ 0.37 N·m) ...
    let mass = plant
        .parameters()
        .iter()
        .position(|p| p.name == "mass")
        .unwrap();
    let mut heavy = values.clone();
    heavy[mass] *= 1.2;
    let o = plant.simulate(&heavy, &drive, &signal, &task).unwrap();
    assert_eq!(o.rest_position[0], 1.0);
    // ... a twice as heavy one slips and settles below the goal.
    heavy[mass] = 2.0 * values[mass];
    let o = plant.simulate(&heavy, &drive, &signal, &task).unwrap();
    assert!(o.rest_position[0] < 0.9, "rests at {}", o.rest_position[0]);
    assert!(o.rest_time > 1.0);
}

/// A stroke that ends at the goal at rest for the nominal model leaves a
/// heavier variant below the goal: the nominal holding command is too weak.
#[test]
fn a_heavier_variant_ends_below_the_goal_after_a_stroke() {
    let plant = Pendulum::default();
    let values = nominal(&plant);
    let drive = Current::default();
    let task = Task::default();
    let hold = plant.holding_command(&values, &drive, &task).unwrap();
    // Push, then coast to a stop near the goal (bisection on the push).
    let stroke = |push: f64| {
        let mut s = Signal::piecewise_constant(1.0, &[push, push, 0.3, 0.3, 0.3]);
        s.hold = hold.clone();
        s
    };
    let end = |push: f64, v: &[f64]| plant.simulate(v, &drive, &stroke(push), &task).unwrap();
    let (mut lo, mut hi) = (0.8, 1.0);
    assert!(end(lo, &values).rest_position[0] < 1.0 && end(hi, &values).rest_position[0] > 1.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if end(mid, &values).rest_position[0] < 1.0 {
            lo = mid
        } else {
            hi = mid
        }
    }
    let nominal_rest = end(hi, &values).rest_position[0];
    assert!(
        (nominal_rest - 1.0).abs() < 1e-6,
        "nominal rests at {nominal_rest}"
    );
    let mass = plant
        .parameters()
        .iter()
        .position(|p| p.name == "mass")
        .unwrap();
    let mut heavy = values.clone();
    heavy[mass] *= 1.2;
    let o = end(hi, &heavy);
    assert!(
        o.rest_position[0] < 1.0 - 1e-3,
        "heavy rests at {}",
        o.rest_position[0]
    );
}

#[test]
fn a_link_driven_over_the_top_is_a_runaway() {
    let plant = Pendulum::default();
    let values = nominal(&plant);
    let signal = Signal::piecewise_constant(1.0, &[2.0; 5]);
    let err = plant
        .simulate(&values, &Current::default(), &signal, &Task::default())
        .unwrap_err();
    assert!(matches!(err, SimError::Runaway { .. }), "{err}");
}

#[test]
fn validation_names_the_field() {
    let cases: [(Pendulum, &str); 6] = [
        (
            Pendulum {
                mass: -0.5,
                ..Pendulum::default()
            },
            "mass = -0.5",
        ),
        (
            Pendulum {
                inertia: 0.0,
                ..Pendulum::default()
            },
            "inertia = 0",
        ),
        (
            Pendulum {
                torque_friction: 1.0,
                ..Pendulum::default()
            },
            "torque_friction = 1",
        ),
        (
            Pendulum {
                com_distance: f64::NAN,
                ..Pendulum::default()
            },
            "com_distance = NaN",
        ),
        (
            Pendulum {
                gravity: -9.81,
                ..Pendulum::default()
            },
            "gravity = -9.81",
        ),
        (
            Pendulum {
                tolerance: 0.0,
                ..Pendulum::default()
            },
            "tolerance = 0",
        ),
    ];
    for (plant, field) in cases {
        let e = plant.validate().unwrap_err();
        let msg = format!("{} = {}", e.field, e.message);
        assert!(msg.starts_with(field), "{msg:?} should name {field}");
    }
    assert_eq!(Pendulum::default().validate(), Ok(()));
    // Bad values in a simulation name the field too.
    let plant = Pendulum::default();
    let mut values = nominal(&plant);
    values[3] = -1.0;
    let err = plant
        .simulate(
            &values,
            &Current::default(),
            &Signal::piecewise_constant(1.0, &[1.0]),
            &Task::default(),
        )
        .unwrap_err();
    assert_eq!(
        err,
        SimError::InvalidParameter("inertia = -1 must be > 0".into())
    );
    let params = plant.parameters();
    let fixed: Vec<&str> = params
        .iter()
        .filter(|p| !p.may_vary)
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(fixed, ["gravity", "gear_ratio"]);
}
