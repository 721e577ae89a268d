use super::*;
use crate::testing::{self, TestNlp};
use equifinal_core::Unlimited;

fn solve(p: &TestNlp) -> SolveReport {
    Sqp::default().minimise(p, &p.x0, 0)
}

fn assert_optimal(p: &TestNlp, r: &SolveReport) {
    assert!(
        (r.f - p.f_star).abs() <= 1e-6 * (1.0 + p.f_star.abs()),
        "{}: f = {} but f* = {} ({r:?})",
        p.name,
        r.f,
        p.f_star
    );
    assert!(
        r.max_residual <= 1e-9,
        "{}: residual {}",
        p.name,
        r.max_residual
    );
    let (lb, ub) = p.bounds();
    for i in 0..p.n {
        assert!(
            lb[i] <= r.z[i] && r.z[i] <= ub[i],
            "{}: z[{i}] out of bounds",
            p.name
        );
    }
}

#[test]
fn hock_schittkowski_problems_reach_their_published_optima() {
    for p in testing::hock_schittkowski() {
        let r = solve(&p);
        assert_optimal(&p, &r);
        assert!(r.converged(), "{}: {:?}", p.name, r.status);
        assert!(
            r.max_residual <= 1e-10,
            "{}: residual {}",
            p.name,
            r.max_residual
        );
        // HS49's optimum is flat to fourth order, so x is checked loosely.
        for (i, (z, x)) in r.z.iter().zip(&p.x_star).enumerate() {
            assert!(
                (z - x).abs() <= 1e-4 * (1.0 + x.abs()),
                "{}: z[{i}] = {z}, x* = {x}",
                p.name
            );
        }
        assert!(r.gradient_evaluations >= r.iterations, "{}", p.name);
    }
}

#[test]
fn an_active_bound_is_held_exactly() {
    // HS41's optimum has x4 on its upper bound 2.
    let p = testing::hs41();
    let r = solve(&p);
    assert_optimal(&p, &r);
    assert_eq!(r.z[3], 2.0);
}

#[test]
fn rosenbrock_on_the_circle() {
    let p = testing::rosenbrock_circle();
    // From the right half of the circle SQP finds the global optimum ...
    let r = Sqp::default().minimise(&p, &[0.5, 0.5], 0);
    assert_optimal(&p, &r);
    assert!(r.converged());
    // ... from the published start it converges to the local one on the left.
    let r = solve(&p);
    assert!(r.converged());
    assert!(
        r.z[0] < 0.0 && (r.f - 3.186_378_995_5).abs() < 1e-8,
        "{r:?}"
    );
}

#[test]
fn a_start_that_cannot_be_evaluated_is_reported() {
    struct Broken;
    impl Nlp for Broken {
        fn dim(&self) -> usize {
            1
        }
        fn constraint_count(&self) -> usize {
            0
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-1.0], vec![1.0])
        }
        fn eval(&self, _: &[f64], _: &mut [f64]) -> Result<f64, equifinal_core::NlpError> {
            Err(equifinal_core::NlpError("no".into()))
        }
        fn eval_with_gradient(
            &self,
            z: &[f64],
            c: &mut [f64],
            _: &mut [f64],
            _: &mut [f64],
        ) -> Result<f64, equifinal_core::NlpError> {
            self.eval(z, c)
        }
    }
    let r = Sqp::default().minimise(&Broken, &[5.0], 0);
    assert_eq!(r.status, Status::EvaluationFailed);
    assert_eq!(r.z, vec![1.0]);
    assert_eq!(r.gradient_evaluations, 1 + Sqp::default().start_retries);
}

#[test]
fn failed_trial_points_are_backtracked_over() {
    // f = (z − 3)² on [−10, 10], undefined above z = 1.5: the optimum is
    // the edge of the defined region, approached from below.
    struct Cliff;
    impl Nlp for Cliff {
        fn dim(&self) -> usize {
            1
        }
        fn constraint_count(&self) -> usize {
            0
        }
        fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
            (vec![-10.0], vec![10.0])
        }
        fn eval(&self, z: &[f64], _: &mut [f64]) -> Result<f64, equifinal_core::NlpError> {
            if z[0] > 1.5 {
                Err(equifinal_core::NlpError("cliff".into()))
            } else {
                Ok((z[0] - 3.0).powi(2))
            }
        }
        fn eval_with_gradient(
            &self,
            z: &[f64],
            c: &mut [f64],
            g: &mut [f64],
            _: &mut [f64],
        ) -> Result<f64, equifinal_core::NlpError> {
            g[0] = 2.0 * (z[0] - 3.0);
            self.eval(z, c)
        }
    }
    let r = Sqp::default().minimise(&Cliff, &[0.0], 0);
    assert!(r.z[0] <= 1.5 && r.z[0] > 1.4, "{r:?}");
    assert!(r.f.is_finite());
}

#[test]
fn settings_are_validated_by_name() {
    let bad = Sqp {
        armijo: 0.7,
        ..Sqp::default()
    };
    assert!(
        bad.validate()
            .unwrap_err()
            .to_string()
            .contains("armijo: 0.7")
    );
    let bad = Sqp {
        polish: Polish {
            tolerance: -1.0,
            ..Polish::default()
        },
        ..Sqp::default()
    };
    assert!(bad.validate().unwrap_err().field == "polish.tolerance");
    assert!(Sqp::default().validate().is_ok());
}

#[test]
fn is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Sqp>();
}

#[test]
fn clarabel_alone_and_armijo_backtracking_reach_the_same_optima() {
    let variants = [
        Sqp {
            active_set_iterations: 0,
            ..Sqp::default()
        },
        Sqp {
            wolfe: 0.0,
            ..Sqp::default()
        },
    ];
    for s in variants {
        for p in testing::hock_schittkowski() {
            let r = s.minimise(&p, &p.x0, 0);
            assert_optimal(&p, &r);
            assert!(r.converged(), "{}: {:?}", p.name, r.status);
        }
    }
}

/// The line search differentiates only the trials it may take: the full
/// step, and a shorter one once it passes the Armijo test. On `f = z⁴`
/// from `z = 2` the first QP step (`B = I`) is `d = −32`. The full step to
/// −30 (differentiated at once) and the backtracks to −14, −6 and −2
/// (values only) fail the Armijo test; `z = 0` passes, is differentiated,
/// and the run converges there.
#[test]
fn failed_backtracks_cost_no_derivatives() {
    let quartic = testing::problem(
        "z⁴",
        (vec![-100.0], vec![100.0]),
        &[2.0],
        0.0,
        &[0.0],
        0,
        |z| z[0].powi(4),
        |z, g| g[0] = 4.0 * z[0].powi(3),
        |_, _| {},
        |_, _| {},
    );
    for s in [
        Sqp::default(),
        Sqp {
            wolfe: 0.0,
            ..Sqp::default()
        },
    ] {
        let r = s.minimise(&quartic, &quartic.x0, 0);
        assert!(r.converged() && r.z == [0.0], "{r:?}");
        // The start, the full step and z = 0 with derivatives; the three
        // failed backtracks and z = 0 on values.
        assert_eq!((r.evaluations, r.gradient_evaluations), (4, 3), "{r:?}");
    }
}

/// A run paused and resumed at any iterations reports what one `solve`
/// reports, bit for bit; a run stopped short reports `pruned`.
#[test]
fn a_paused_run_resumes_to_the_same_bits() {
    let sqp = Sqp::default();
    let mut problems = testing::hock_schittkowski();
    problems.push(testing::rosenbrock_circle());
    for p in &problems {
        let whole = sqp.minimise(p, &p.x0, 0);
        for splits in [&[1][..], &[2, 3], &[5, 5, 9], &[0, 40]] {
            let mut run = sqp.begin(p, &p.x0, 0, &Unlimited).expect("SQP pauses");
            for &k in splits {
                run.advance(k);
            }
            while run.advance(usize::MAX) {}
            assert_eq!(run.report(), whole, "{} split at {splits:?}", p.name);
        }
        if whole.iterations > 2 {
            let mut run = sqp.begin(p, &p.x0, 0, &Unlimited).expect("SQP pauses");
            assert!(run.advance(2), "{}: not ended at 2", p.name);
            assert!(run.current().is_finite());
            let r = run.report();
            assert_eq!((r.status, r.iterations), (Status::Pruned, 2), "{}", p.name);
            assert!(r.f.is_finite(), "{}", p.name);
        }
    }
}

/// `|z₀ − 0.3| + 2|z₁ + 0.2| + 0.1‖z‖²` on `[−1, 1]²`: its minimum sits
/// on both kinks, where no gradient vanishes. The smooth test never holds
/// there; the bundle test does, at the minimiser.
#[test]
fn the_bundle_test_stops_at_a_minimum_on_a_kink() {
    let p = testing::problem(
        "kinks",
        (vec![-1.0; 2], vec![1.0; 2]),
        &[0.9, 0.8],
        0.1 * (0.09 + 0.04),
        &[0.3, -0.2],
        0,
        |z| (z[0] - 0.3).abs() + 2.0 * (z[1] + 0.2).abs() + 0.1 * (z[0] * z[0] + z[1] * z[1]),
        |z, g| {
            g[0] = (z[0] - 0.3).signum() + 0.2 * z[0];
            g[1] = 2.0 * (z[1] + 0.2).signum() + 0.2 * z[1];
        },
        |_, _| {},
        |_, _| {},
    );
    let smooth = solve(&p);
    assert_ne!(smooth.status, Status::Converged, "{smooth:?}");
    let bundled = Sqp {
        bundle_size: 5,
        bundle_radius: 1e-3,
        ..Sqp::default()
    }
    .minimise(&p, &p.x0, 0);
    assert_eq!(bundled.status, Status::Converged, "{bundled:?}");
    assert!(
        bundled.iterations < smooth.iterations,
        "{bundled:?} {smooth:?}"
    );
    assert!(
        (bundled.z[0] - 0.3).abs() < 1e-3 && (bundled.z[1] + 0.2).abs() < 1e-3,
        "{bundled:?}"
    );
    // A bundle of one is the smooth test at the bundle's tolerance: it
    // does not hold on a kink.
    let one = Sqp {
        bundle_size: 1,
        ..Sqp::default()
    }
    .minimise(&p, &p.x0, 0);
    assert_ne!(one.status, Status::Converged, "{one:?}");
}

/// A restarted approximation keeps the condition number bounded and the
/// smooth problems' answers.
#[test]
fn a_bounded_condition_number_keeps_the_smooth_answers() {
    let sqp = Sqp {
        max_condition: 1e4,
        ..Sqp::default()
    };
    for p in [
        testing::rosenbrock(),
        testing::hs6(),
        testing::hs27(),
        testing::hs40(),
        testing::hs48(),
    ] {
        let r = sqp.minimise(&p, &p.x0, 0);
        assert_optimal(&p, &r);
    }
    assert!(
        Sqp {
            max_condition: -1.0,
            ..Sqp::default()
        }
        .validate()
        .is_err()
    );
}
