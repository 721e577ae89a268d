//! The paper's Table II on the simulation model: for each of the five
//! parameters, the 10-segment current profile that minimises (and the one
//! that maximises) the RMS final-position error E when that parameter is
//! off by −20, −10, +10 and +20 %, with the nominal motion ending at the
//! goal at rest.
//!
//! The search is an [`Elite`] multi-start: [`STARTS`] SQP runs (start 0 is
//! the parameterisation's deterministic half-cosine guess, the others
//! uniform in ±2 A from a ChaCha8 generator seeded with [`SEED`]), then the
//! [`KEEP`] best are refined by basin hopping over SQP. Run in release:
//! `cargo test --release --test table2 -- --nocapture` prints the table.

use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::core::{Direction, Nlp, PiecewiseConstant, Problem, Rms, Solver, Task};
use equifinal_core::{SearchReport, SolveReport};
use equifinal_solvers::{CmaEs, Elite, MultiStart, NelderMead, Sqp};
use rayon::prelude::*;

/// Seed of every case's search.
const SEED: u64 = 2014;
/// SQP starts per case. With [`SEED`] every target is met from 80 starts
/// on; 150 starts with [`KEEP`] = 6 leave a margin: over seeds 1–10 and
/// [`SEED`], 9 of 11 meet all ten targets (6 of 11 at 120 starts, keep 4);
/// each miss is one case at a local optimum next to the target one (μc
/// minimised 0.0001494 rad, μt maximised 0.3964 rad).
const STARTS: usize = 150;
/// Best starts refined by basin hopping.
const KEEP: usize = 6;
/// Starts of the derivative-free solvers' multi-start.
const DF_STARTS: usize = 16;

/// `(parameter, E_min must be ≤, E_max must be ≥)`, in rad.
const TARGETS: [(&str, f64, f64); 5] = [
    ("coulomb_friction", 0.000149, 0.1148),
    ("viscous_friction", 0.00847, 0.0363),
    ("torque_friction", 0.000639, 0.3968),
    ("inertia", 0.1766, 0.2122),
    ("torque_constant", 0.1376, 0.2700),
];

/// The paper's problem with `parameter` varied.
fn problem(parameter: &str) -> Problem {
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current::default()),
        Box::new(PiecewiseConstant { segments: 10 }),
        Box::new(Rms::default()),
        &[parameter],
    )
    .expect("the paper's problem is valid")
}

/// Start 0: the parameterisation's deterministic guess for this task, the
/// half cosine `(I_max/2)·cos(π(k + ½)/10)` (push towards the goal, then
/// brake), the same one recipes use.
fn guess(p: &Problem) -> Vec<f64> {
    p.initial_guess()
}

/// The Table II search.
fn search(starts: usize) -> Elite {
    Elite {
        starts,
        keep: KEEP,
        ..Elite::default()
    }
}

/// One solved case.
struct Case {
    parameter: &'static str,
    direction: Direction,
    /// E at the best point, rad.
    e: f64,
    /// Largest nominal residual at the best point (rad, rad/s).
    residual: f64,
    report: SearchReport,
}

/// Solves all ten cases (in parallel; each case's result is independent of
/// the thread count).
fn table(starts: usize, seed: u64) -> Vec<Case> {
    let cases: Vec<(&'static str, Direction)> = TARGETS
        .iter()
        .flat_map(|&(name, _, _)| [(name, Direction::Minimise), (name, Direction::Maximise)])
        .collect();
    cases
        .into_par_iter()
        .map(|(parameter, direction)| {
            let p = problem(parameter);
            let report = search(starts).run(&p.nlp(direction), &Sqp::default(), &guess(&p), seed);
            let e = p
                .evaluate(&report.best.z)
                .expect("the best point simulates");
            Case {
                parameter,
                direction,
                e: e.value,
                residual: e.residuals[0].abs().max(e.residuals[1].abs()),
                report,
            }
        })
        .collect()
}

fn target(parameter: &str, direction: Direction) -> f64 {
    let (_, lo, hi) = TARGETS.iter().find(|t| t.0 == parameter).unwrap();
    match direction {
        Direction::Minimise => *lo,
        Direction::Maximise => *hi,
    }
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised: cargo test --release --test table2"
)]
fn table2_reaches_every_target_with_feasible_profiles() {
    let cases = table(STARTS, SEED);
    println!(
        "{:18} {:9} {:>10} {:>10} {:>9} {:>8} {:>7} {:>6}",
        "parameter", "direction", "E (rad)", "target", "residual", "evals", "grads", "best"
    );
    let mut failures = Vec::new();
    for c in &cases {
        let t = target(c.parameter, c.direction);
        let ok = match c.direction {
            Direction::Minimise => c.e <= t,
            Direction::Maximise => c.e >= t,
        };
        println!(
            "{:18} {:9} {:10.7} {:10.6} {:9.1e} {:8} {:7} {:6}",
            c.parameter,
            format!("{:?}", c.direction),
            c.e,
            t,
            c.residual,
            c.report.evaluations(),
            c.report.gradient_evaluations(),
            c.report.best_start
        );
        if c.residual > 1e-9 || !ok {
            failures.push(format!(
                "{} {:?}: E = {} (target {t}), residual {:e}",
                c.parameter, c.direction, c.e, c.residual
            ));
        }
        // The reported f is the solver's ±E².
        assert!((c.report.best.f.abs() - c.e * c.e).abs() <= 1e-12 * (1.0 + c.e * c.e));
    }
    for name in TARGETS.map(|t| t.0) {
        let e = |d| {
            cases
                .iter()
                .find(|c| c.parameter == name && c.direction == d)
                .unwrap()
                .e
        };
        let (lo, hi) = (e(Direction::Minimise), e(Direction::Maximise));
        println!(
            "{name:18} E_min {lo:.7}  E_max {hi:.7}  f = 1 − E_min/E_max = {:.4}",
            1.0 - lo / hi
        );
    }
    assert!(
        failures.is_empty(),
        "targets missed:\n{}",
        failures.join("\n")
    );
}

#[test]
fn a_case_is_bit_identical_on_one_and_two_threads() {
    let p = problem("viscous_friction");
    let nlp = p.nlp(Direction::Maximise);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| search(24).run(&nlp, &Sqp::default(), &guess(&p), SEED))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one, two);
    let bits = |r: &SearchReport| r.best.z.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&one), bits(&two));
}

/// The derivative-free solvers, each from [`DF_STARTS`] seeded starts,
/// reach a near-perfect Coulomb-insensitive profile (E ≤ 1 mrad, against
/// ≈ 0.02 rad for a typical feasible profile).
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "minutes unoptimised: cargo test --release --test table2"
)]
fn nelder_mead_and_cma_es_minimise_the_coulomb_case() {
    let p = problem("coulomb_friction");
    let nlp = p.nlp(Direction::Minimise);
    let z0 = guess(&p);
    let solvers: [(&str, Box<dyn Solver>); 2] = [
        ("nelder_mead", Box::new(NelderMead::default())),
        ("cma_es", Box::new(CmaEs::default())),
    ];
    for (name, solver) in solvers {
        let search = MultiStart {
            starts: DF_STARTS,
            ..MultiStart::default()
        };
        let report = search.run(&nlp, &*solver, &z0, SEED);
        let r = SolveReport {
            evaluations: report.evaluations(),
            gradient_evaluations: report.gradient_evaluations(),
            ..report.best
        };
        let e = p.evaluate(&r.z).unwrap();
        let residual = e.residuals[0].abs().max(e.residuals[1].abs());
        println!(
            "{name}: E = {:.6} rad, residual {residual:.1e}, {} evaluations, {} with gradient, {:?}",
            e.value, r.evaluations, r.gradient_evaluations, r.status
        );
        assert!(e.value <= 1e-3, "{name}: E = {}", e.value);
        assert!(residual <= 1e-9, "{name}: residual {residual}");
        assert_eq!(r.max_residual, residual);
        // Derivatives serve only the feasibility polish.
        assert!(
            100 * r.gradient_evaluations < r.evaluations,
            "{name}: {r:?}"
        );
        assert!(r.z.iter().all(|z| (-2.0..=2.0).contains(z)));
        assert_eq!(nlp.dim(), r.z.len());
    }
}
