//! Exact gradients of the piecewise-constant problem (dual numbers chained
//! through the closed forms and event times) against central finite
//! differences on seeded random profiles, away from event switches.

use equifinal::arm1dof::Arm1Dof;
use equifinal::core::{Actuator, Current, PiecewiseConstant, Problem, Rms, Task, Voltage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const PARAMETERS: [&str; 5] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "torque_constant",
];

fn problem(parameter: &str, actuator: Box<dyn Actuator>) -> Problem {
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        actuator,
        Box::new(PiecewiseConstant { segments: 10 }),
        Box::new(Rms::default()),
        &[parameter],
    )
    .unwrap()
}

/// `[surrogate, residual 0, residual 1]` at `z`, or `None` if it cannot be simulated.
fn values(p: &Problem, z: &[f64]) -> Option<[f64; 3]> {
    let e = p.evaluate(z).ok()?;
    Some([e.surrogate, e.residuals[0], e.residuals[1]])
}

/// Central difference with step `h` along coordinate `i`.
fn central(p: &Problem, z: &[f64], i: usize, h: f64) -> Option<[f64; 3]> {
    let (mut up, mut dn) = (z.to_vec(), z.to_vec());
    up[i] += h;
    dn[i] -= h;
    let (a, b) = (values(p, &up)?, values(p, &dn)?);
    Some([0, 1, 2].map(|k| (a[k] - b[k]) / (2.0 * h)))
}

/// Checks every component; returns (checked, skipped as near a switch).
fn check(p: &Problem, z: &[f64], limit: f64, what: &str) -> (usize, usize) {
    let Ok((_, g)) = p.evaluate_with_gradient(z) else {
        return (0, 0);
    };
    assert!(g.exact, "{what}: the arm provides exact gradients");
    let (mut checked, mut skipped) = (0, 0);
    for i in 0..z.len() {
        let h = 1e-5 * limit;
        let (Some(d1), Some(d2)) = (central(p, z, i, h), central(p, z, i, h / 2.0)) else {
            skipped += 1;
            continue;
        };
        // Richardson: the O(h²) error cancels; a kink within ±h shows as
        // disagreement between the two step sizes.
        let exact = [g.surrogate[i], g.residual_row(0)[i], g.residual_row(1)[i]];
        for k in 0..3 {
            let fd = (4.0 * d2[k] - d1[k]) / 3.0;
            // Below 1e-3 the comparison is absolute: finite differences of O(1)
            // quantities carry ~1e-11 of rounding noise at this step.
            let scale = exact[k].abs().max(fd.abs()).max(1e-3);
            if (d1[k] - d2[k]).abs() > 1e-5 * scale {
                skipped += 1;
                continue;
            }
            assert!(
                (exact[k] - fd).abs() <= 1e-6 * scale,
                "{what}: d[{k}]/dz[{i}] exact {} vs finite differences {fd}",
                exact[k]
            );
            checked += 1;
        }
    }
    (checked, skipped)
}

#[test]
fn exact_gradients_match_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(77);
    let (mut checked, mut skipped) = (0, 0);
    for (drive, limit) in [("current", 2.0), ("voltage", 3.0)] {
        for parameter in PARAMETERS {
            let actuator: Box<dyn Actuator> = if drive == "current" {
                Box::new(Current::default())
            } else {
                Box::new(Voltage::default())
            };
            let p = problem(parameter, actuator);
            for k in 0..6 {
                let z: Vec<f64> = (0..10)
                    .map(|_| rng.random_range(-limit..limit) * 0.7)
                    .collect();
                let (c, s) = check(&p, &z, limit, &format!("{drive}/{parameter}/{k}"));
                checked += c;
                skipped += s;
            }
        }
    }
    assert!(
        checked >= 1000,
        "only {checked} components checked ({skipped} skipped)"
    );
    assert!(skipped * 10 < checked, "{skipped} skipped of {checked}");
}
