//! The two-link arm's modes, derivatives, energy and validation.

use equifinal_arm2dof::{Arm2Dof, JointMode, Model};
use equifinal_core::{Current, Plant, Signal, SimError, Task, Voltage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn two(levels1: &[f64], levels2: &[f64], t_f: f64) -> Signal {
    Signal::stack(
        &[
            Signal::piecewise_constant(t_f, levels1),
            Signal::piecewise_constant(t_f, levels2),
        ],
        [0.0, 0.0].into(),
    )
}

/// Exactly one mode is consistent, on random states (joints at zero speed
/// or moving), commands, configurations and friction, ties included.
#[test]
fn exactly_one_mode_is_consistent() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let plant = Arm2Dof::default();
    let mut seen = std::collections::HashSet::new();
    for case in 0..20000 {
        let mut values = plant.values();
        for v in values.iter_mut().take(16) {
            *v *= rng.random_range(0.5..1.5);
        }
        let actuator: Box<dyn equifinal_core::Actuator> = if case % 4 == 0 {
            Box::new(Voltage::default())
        } else {
            Box::new(Current::default())
        };
        let model = Arm2Dof::model(&values, actuator.as_ref()).unwrap();
        let speed = |rng: &mut ChaCha8Rng| match rng.random_range(0..3) {
            0 => rng.random_range(-3.0..3.0),
            _ => 0.0,
        };
        let y = [
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.5..3.5),
            speed(&mut rng),
            speed(&mut rng),
        ];
        let limit = actuator.limit();
        let u = [0, 1].map(|_| match rng.random_range(0..4) {
            0 => 0.0,
            1 => rng.random_range(-0.2..0.2) * limit,
            _ => rng.random_range(-1.0..1.0) * limit,
        });
        let law = &model.stroke;
        let consistent: Vec<[JointMode; 2]> = Model::candidates(&y)
            .filter(|&m| model.consistent(law, &y, &u, m))
            .collect();
        assert_eq!(
            consistent.len(),
            1,
            "case {case}: {consistent:?} at {y:?} u {u:?}"
        );
        assert_eq!(model.mode(law, &y, &u, None), consistent[0]);
        seen.insert(format!("{:?}", consistent[0]));
    }
    // Every kind of mode occurred: stuck, breaking away either way, both.
    assert!(seen.len() >= 8, "{seen:?}");
}

/// Derivatives by the 20 coefficients of rest positions and constraint
/// states agree with central differences.
#[test]
fn exact_gradients_match_central_differences() {
    let plant = Arm2Dof::default();
    let values = plant.values();
    let task = Arm2Dof::default_task();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut checked, mut branches) = (0, 0);
    for case in 0..6 {
        let n = 10;
        let (l1, l2): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|k| {
                let shape = if k < n / 2 { 1.0 } else { -0.7 };
                (
                    shape * 0.9 + rng.random_range(-0.3..0.3),
                    shape * 0.3 + rng.random_range(-0.1..0.1),
                )
            })
            .unzip();
        let mut signal = two(&l1, &l2, 1.0);
        // Some cases stop inside the last piece (the constraint branch).
        if case % 2 == 1 {
            let at = plant
                .sample(&values, &Current::default(), &signal, &task, &[0.9])
                .unwrap();
            signal.coefficients[n - 1] = -0.9 * at[0].speed[0].signum();
            signal.coefficients[2 * n - 1] = -0.35 * at[0].speed[1].signum();
        }
        let act = Current::default();
        let (out, grad) = match plant.simulate_with_gradient(&values, &act, &signal, &task) {
            Ok(Some(g)) => g,
            Err(SimError::Runaway { .. }) => continue,
            other => panic!("case {case}: {other:?}"),
        };
        let plain = plant.simulate(&values, &act, &signal, &task).unwrap();
        branches += usize::from(out.constraint_state != out.end_of_stroke);
        assert_eq!(plain, out, "values agree with the gradient path");
        let m = signal.coefficients.len();
        let h = 1e-5;
        for c in 0..m {
            let at = |d: f64| {
                let mut s = signal.clone();
                s.coefficients[c] += d;
                plant.simulate(&values, &act, &s, &task).unwrap()
            };
            let (p, q, p2, q2) = (at(h), at(-h), at(h / 2.0), at(-h / 2.0));
            // Central differences at h and h/2, Richardson-extrapolated: the
            // stick-slip switches make the curvature large.
            let fd = |f: &dyn Fn(&equifinal_core::Outcome) -> f64| {
                let d1 = (f(&p) - f(&q)) / (2.0 * h);
                let d2 = (f(&p2) - f(&q2)) / h;
                (4.0 * d2 - d1) / 3.0
            };
            for j in 0..2 {
                let pairs = [
                    (
                        grad.rest_position[j * m + c],
                        fd(&|o| o.rest_position[j]),
                        "rest",
                    ),
                    (
                        grad.constraint_position[j * m + c],
                        fd(&|o| o.constraint_state.position[j]),
                        "constraint position",
                    ),
                    (
                        grad.constraint_speed[j * m + c],
                        fd(&|o| o.constraint_state.speed[j]),
                        "constraint speed",
                    ),
                ];
                for (exact, fd, what) in pairs {
                    let err = (exact - fd).abs();
                    assert!(
                        err <= 1e-6 * fd.abs().max(1.0),
                        "case {case}, {what} of joint {j} by coefficient {c}: exact {exact} fd {fd}"
                    );
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 400, "{checked}");
    assert!(branches >= 2, "{branches} cases stop in the last piece");
}

/// With friction and zero command the kinetic energy never rises along a
/// run-out; without friction and command it is conserved.
#[test]
fn energy_falls_with_friction_and_is_conserved_without() {
    let plant = Arm2Dof::default();
    let act = Current::default();
    let task = Arm2Dof::default_task();
    let model = Arm2Dof::model(&plant.values(), &act).unwrap();
    // A short kick, then zero command from t = 0.2 s on.
    let signal = two(&[0.8, 0.0, 0.0, 0.0, 0.0], &[-0.4, 0.0, 0.0, 0.0, 0.0], 1.0);
    let times: Vec<f64> = (0..=3000).map(|i| 0.2 + i as f64 * 1e-3).collect();
    let states = plant
        .sample(&plant.values(), &act, &signal, &task, &times)
        .unwrap();
    let energy = |s: &equifinal_core::State| {
        model.kinetic_energy(&[s.position[0], s.position[1], s.speed[0], s.speed[1]])
    };
    let max_speed = states
        .iter()
        .flat_map(|s| s.speed.iter().map(|w| w.abs()))
        .fold(0.0, f64::max);
    // Below where negative μv could make friction negative.
    assert!(max_speed < 0.10 / 0.03, "{max_speed}");
    assert!(energy(&states[0]) > 1e-3);
    for w in states.windows(2) {
        assert!(energy(&w[1]) <= energy(&w[0]) + 1e-12, "{:?}", w);
    }
    assert_eq!(energy(states.last().unwrap()), 0.0, "comes to rest");

    let frictionless = Arm2Dof {
        coulomb_friction_1: 0.0,
        viscous_friction_1: 0.0,
        torque_friction_1: 0.0,
        coulomb_friction_2: 0.0,
        viscous_friction_2: 0.0,
        torque_friction_2: 0.0,
        ..Arm2Dof::default()
    };
    let signal = two(&[1.0, -0.3, 0.0, 0.0], &[0.5, 0.6, 0.0, 0.0], 0.4);
    let times: Vec<f64> = (0..=500).map(|i| 0.2 + i as f64 * 0.01).collect();
    let values = frictionless.values();
    let states = frictionless
        .sample(&values, &act, &signal, &task, &times)
        .unwrap();
    let e0 = energy(&states[0]);
    assert!(e0 > 0.1, "{e0}");
    let drift = states
        .iter()
        .map(|s| (energy(s) - e0).abs() / e0)
        .fold(0.0, f64::max);
    assert!(drift < 1e-8, "relative energy drift {drift:e}");
    // The elbow swings through whole turns: a hard test of the coupling.
    assert!(states.last().unwrap().position[0].abs() > 1.0);
}

/// The nominal default task is reachable well inside ±2 A: a bang-bang-like
/// profile lands near the goal, and the simulation is quick and finite.
#[test]
fn simulates_the_default_task_and_rejects_what_it_cannot() {
    let plant = Arm2Dof::default();
    let task = Arm2Dof::default_task();
    let act = Current::default();
    let s = two(&[1.0, 1.0, -1.0, -1.0], &[0.5, 0.5, -0.5, -0.5], 1.0);
    let o = plant.simulate(&plant.values(), &act, &s, &task).unwrap();
    assert!(o.rest_time >= 1.0 && o.rest_position.iter().all(|x| x.is_finite()));
    let one = Signal::piecewise_constant(1.0, &[1.0, -1.0]);
    let e = plant
        .simulate(&plant.values(), &act, &one, &task)
        .unwrap_err();
    assert!(matches!(e, SimError::Unsupported(m) if m.contains("channel")));
    let mut poly = s.clone();
    poly.order = 2;
    poly.coefficients = vec![0.0; 16];
    let e = plant
        .simulate(&plant.values(), &act, &poly, &task)
        .unwrap_err();
    assert!(matches!(e, SimError::Unsupported(m) if m.contains("order 1")));
    let one_joint = Task::default();
    assert!(
        plant
            .simulate(&plant.values(), &act, &s, &one_joint)
            .is_err()
    );
}

/// A run-out that never ends is reported, not looped on.
#[test]
fn endless_run_outs_are_reported() {
    let plant = Arm2Dof::default();
    let mut task = Arm2Dof::default_task();
    let act = Current::default();
    let s = two(&[2.0, 2.0], &[2.0, 2.0], 1.0);
    let e = plant
        .simulate(&plant.values(), &act, &s, &task)
        .unwrap_err();
    assert!(matches!(e, SimError::Runaway { .. }), "{e}");
    let frictionless = Arm2Dof {
        coulomb_friction_1: 0.0,
        viscous_friction_1: 0.0,
        torque_friction_1: 0.0,
        coulomb_friction_2: 0.0,
        viscous_friction_2: 0.0,
        torque_friction_2: 0.0,
        ..Arm2Dof::default()
    };
    task.runout.max_duration = 2.0;
    let s = two(&[0.3, 0.0], &[0.2, 0.0], 1.0);
    let e = frictionless
        .simulate(&frictionless.values(), &act, &s, &task)
        .unwrap_err();
    assert_eq!(e, SimError::NoRest { max_duration: 2.0 });
}

#[test]
#[allow(clippy::type_complexity)]
fn validation_errors_name_the_field() {
    let cases: [(fn(&mut Arm2Dof), &str); 6] = [
        (|a| a.mass_2 = -1.0, "mass_2 = -1 must be > 0"),
        (|a| a.com_1 = 0.0, "com_1 = 0 must be > 0"),
        (
            |a| a.torque_friction_2 = 1.0,
            "torque_friction_2 = 1 must be in [0, 1)",
        ),
        (
            |a| a.coulomb_friction_1 = -0.1,
            "coulomb_friction_1 = -0.1 must be ≥ 0",
        ),
        (
            |a| a.rotor_inertia_2 = f64::NAN,
            "rotor_inertia_2 = NaN must be finite",
        ),
        (|a| a.gear_ratio_1 = 0.0, "gear_ratio_1 = 0 must be > 0"),
    ];
    for (edit, message) in cases {
        let mut a = Arm2Dof::default();
        edit(&mut a);
        let e = a.validate().unwrap_err();
        assert_eq!(format!("{} = {}", e.field, e.message), message);
    }
    assert!(Arm2Dof::default().validate().is_ok());
    let names: Vec<String> = Arm2Dof::default()
        .parameters()
        .into_iter()
        .map(|p| p.name)
        .collect();
    let json = serde_json::to_value(Arm2Dof::default()).unwrap();
    let fields: Vec<&String> = json.as_object().unwrap().keys().collect();
    assert_eq!(names.len(), fields.len());
    assert!(
        names.iter().all(|n| json.get(n).is_some()),
        "parameter names are the fields"
    );
}
