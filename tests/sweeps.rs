//! Section V.B's claims, checked on the Fig. 8 sweeps
//! (`experiments/fig8-*.toml`, run exactly as the CLI runs them).

use std::path::Path;

use equifinal::recipe::{LoadedRecipe, Results};

// Link the plugins so their types are registered.
use equifinal::arm1dof as _;
use equifinal::solvers as _;

const PARAMETERS: [&str; 5] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "torque_constant",
];

fn sweep(name: &str) -> Results {
    let path = format!("experiments/fig8-{name}.toml");
    LoadedRecipe::load(Path::new(&path))
        .unwrap()
        .run(2, None, &())
        .unwrap()
}

/// `(swept value, f)` of one parameter, `None` where the task was infeasible.
fn curve(r: &Results, parameter: &str) -> Vec<(f64, Option<f64>)> {
    r.sweep
        .as_ref()
        .unwrap()
        .points
        .iter()
        .map(|p| {
            let row = p.table.iter().find(|t| t.parameter == parameter).unwrap();
            (p.value, row.f)
        })
        .collect()
}

fn f_at(r: &Results, parameter: &str, value: f64) -> Option<f64> {
    curve(r, parameter)
        .into_iter()
        .find(|(v, _)| *v == value)
        .unwrap()
        .1
}

/// Over the feasible points, f never falls (or, with `rising = false`,
/// never rises) by more than `slack` from one value to the next.
fn monotone(r: &Results, parameter: &str, rising: bool, slack: f64) {
    let fs: Vec<(f64, f64)> = curve(r, parameter)
        .into_iter()
        .filter_map(|(v, f)| f.map(|f| (v, f)))
        .collect();
    for w in fs.windows(2) {
        let step = if rising {
            w[1].1 - w[0].1
        } else {
            w[0].1 - w[1].1
        };
        assert!(
            step >= -slack,
            "{parameter}: f goes {:.4} → {:.4} from {} to {}",
            w[0].1,
            w[1].1,
            w[0].0,
            w[1].0
        );
    }
}

#[test]
fn fig8_claims_hold() {
    // (a) Set points: from about six on, f no longer changes materially; with
    // two, the two constraints leave one command, so f = 0.
    let r = sweep("segments");
    for p in PARAMETERS {
        let f10 = f_at(&r, p, 10.0).unwrap();
        for (n, f) in curve(&r, p) {
            if n >= 6.0 {
                let f = f.unwrap();
                assert!(
                    (f - f10).abs() <= 0.1,
                    "{p}: f({n}) = {f:.4} vs f(10) = {f10:.4}"
                );
            }
        }
        assert!(
            f_at(&r, p, 2.0).unwrap().abs() < 1e-3,
            "{p}: two set points"
        );
    }

    // (b) Distance: too large a distance lowers f.
    let r = sweep("distance");
    for p in PARAMETERS {
        monotone(&r, p, false, 0.05);
        assert!(f_at(&r, p, 2.5).unwrap() < f_at(&r, p, 1.0).unwrap(), "{p}");
    }

    // (c) Stroke time: too short a stroke lowers f (0.5 s is out of reach
    // with 2 A), and f rises with the stroke time.
    let r = sweep("time");
    for p in PARAMETERS {
        assert_eq!(f_at(&r, p, 0.5), None, "{p}: 0.5 s should be infeasible");
        monotone(&r, p, true, 0.05);
        assert!(f_at(&r, p, 3.0).unwrap() > f_at(&r, p, 1.0).unwrap(), "{p}");
    }

    // (d) Current limit: too little current lowers f (0.5 A cannot make the
    // stroke), and f rises with the limit.
    let r = sweep("current");
    for p in PARAMETERS {
        assert_eq!(f_at(&r, p, 0.5), None, "{p}: 0.5 A should be infeasible");
        monotone(&r, p, true, 0.05);
        assert!(f_at(&r, p, 4.0).unwrap() > f_at(&r, p, 1.0).unwrap(), "{p}");
    }
}
