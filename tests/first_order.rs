//! Issue 15, item 3: first-order desensitisation against the RMS-over-variants
//! minimiser, on a Monte Carlo test at ±5, ±20 and ±40 %.
//!
//! Runs `experiments/first-order.toml` (E₁, the linearised E, minimised at
//! the three ranges) and `experiments/rms-ranges-{05,20,40}.toml` (E itself
//! minimised at each range), exactly as the CLI runs them, then evaluates
//! every minimiser with [`Plant::simulate`] on [`DRAWS`] parameter draws,
//! uniform in `nominal · (1 ± δ)`, from a ChaCha8 generator seeded with
//! [`SEED`]: the studied parameter alone for the one-parameter cases, all
//! five at once (independently) for the group case. Both minimisers of a
//! case see the same draws. The table it produces is written to
//! `book/src/data/first-order.md` (and `.json`), which the chapter
//! `book/src/first-order.md` includes; the assertions are the chapter's
//! claims. Run in release:
//! `cargo test --release --test first_order -- --nocapture`.

use std::path::Path;

use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::core::objective::FirstOrder;
use equifinal::core::{Objective, PiecewiseConstant, Plant, Problem, Rms, Task};
use equifinal::recipe::{CaseResult, LoadedRecipe, Results};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

// Link the plugins so their types are registered.
use equifinal::solvers as _;

/// Seed of the Monte Carlo draws.
const SEED: u64 = 15;
/// Parameter draws per case and range.
const DRAWS: usize = 4000;
/// The five parameters of Table II.
const PARAMETERS: [&str; 5] = [
    "coulomb_friction",
    "viscous_friction",
    "torque_friction",
    "inertia",
    "torque_constant",
];
/// The ranges δ and the RMS recipes run at each.
const RANGES: [(f64, &str); 3] = [(0.05, "05"), (0.2, "20"), (0.4, "40")];

fn run(path: &str) -> Results {
    LoadedRecipe::load(Path::new(path))
        .unwrap()
        .run(2, None, &())
        .unwrap()
}

/// Statistics of the final errors `θ_rest − goal` over the draws, rad.
#[derive(Debug, Clone, Copy, serde::Serialize)]
struct Stats {
    rms: f64,
    p95: f64,
    max: f64,
    /// Draws whose run-out failed (runaway, no rest).
    failed: usize,
}

fn stats(errors: &[Option<f64>]) -> Stats {
    let mut a: Vec<f64> = errors.iter().flatten().map(|e| e.abs()).collect();
    a.sort_by(f64::total_cmp);
    let n = a.len();
    Stats {
        rms: (a.iter().map(|e| e * e).sum::<f64>() / n as f64).sqrt(),
        p95: a[((0.95 * n as f64).ceil() as usize).min(n) - 1],
        max: a[n - 1],
        failed: errors.len() - n,
    }
}

/// One row of the comparison: a case at one range, both minimisers.
#[derive(Debug, Clone, serde::Serialize)]
struct Row {
    range: f64,
    /// The varied parameter, or `all five`.
    parameters: String,
    /// E₁ and E (the four variants) at the first-order minimiser.
    fo_e1: f64,
    fo_e: f64,
    /// E₁ and E at the RMS minimiser.
    rms_e1: f64,
    rms_e: f64,
    /// Monte Carlo at each minimiser.
    fo: Stats,
    rms: Stats,
}

/// E of a case from its recorded variants' final positions.
fn e_of(case: &CaseResult, goal: f64) -> f64 {
    let n = case.variants.len() as f64;
    (case
        .variants
        .iter()
        .map(|v| (v.final_position[0] - goal).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

fn find<'a>(r: &'a Results, range: Option<f64>, parameters: &[String]) -> &'a CaseResult {
    r.cases
        .iter()
        .find(|c| c.sweep_value == range && c.parameters == parameters)
        .unwrap_or_else(|| panic!("no case {parameters:?} at {range:?}"))
}

/// The recipes' problem (the arm, 2 A, 10 segments, the default task)
/// with `objective` and `studied` parameters.
fn arm_problem(objective: Box<dyn Objective>, studied: &[&str]) -> Problem {
    Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current { max_current: 2.0 }),
        Box::new(PiecewiseConstant { segments: 10 }),
        objective,
        studied,
    )
    .unwrap()
}

/// The Monte Carlo errors of the command `z` for draws of `studied`.
fn monte_carlo(z: &[f64], studied: &[usize], range: f64, seed: u64) -> Vec<Option<f64>> {
    // The recipes' problem; the studied parameter only names the problem
    // (its variants are not used here).
    let problem = arm_problem(Box::new(Rms::default()), &["inertia"]);
    let signal = problem.signal(z);
    let nominal = problem.nominal_values().to_vec();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let arm = Arm1Dof::default();
    let task = Task::default();
    (0..DRAWS)
        .map(|_| {
            let mut values = nominal.clone();
            for &i in studied {
                values[i] = nominal[i] * (1.0 + rng.random_range(-range..=range));
            }
            arm.simulate(&values, problem.actuator(), &signal, &task)
                .ok()
                .map(|o| o.rest_position[0] - task.goal[0])
        })
        .collect()
}

/// E₁ of the command `z` with the parameters `group` studied at `range`.
fn e1(z: &[f64], group: &[String], range: f64) -> f64 {
    let names: Vec<&str> = group.iter().map(String::as_str).collect();
    arm_problem(Box::new(FirstOrder { range }), &names)
        .evaluate(z)
        .unwrap()
        .value
}

fn comparison() -> (Vec<Row>, Vec<Probe>, Results, Results) {
    let fo = run("experiments/first-order.toml");
    let goal = Task::default().goal[0];
    let groups: Vec<Vec<String>> = PARAMETERS
        .iter()
        .map(|p| vec![p.to_string()])
        .chain(std::iter::once(
            PARAMETERS.iter().map(|p| p.to_string()).collect(),
        ))
        .collect();
    let mut rows = vec![];
    let mut rms20 = None;
    for (k, &(range, file)) in RANGES.iter().enumerate() {
        let rms = run(&format!("experiments/rms-ranges-{file}.toml"));
        for (g, group) in groups.iter().enumerate() {
            let a = find(&fo, Some(range), group);
            let b = find(&rms, None, group);
            assert!(a.feasible && b.feasible, "{group:?} at {range}");
            let studied: Vec<usize> = group
                .iter()
                .map(|p| PARAMETERS.iter().position(|q| q == p).unwrap())
                .collect();
            // The same draws for both minimisers of a case.
            let seed = SEED + 100 * k as u64 + g as u64;
            rows.push(Row {
                range,
                parameters: if group.len() == 1 {
                    group[0].clone()
                } else {
                    "all five".into()
                },
                fo_e1: a.objective,
                fo_e: e_of(a, goal),
                rms_e1: e1(&b.z, group, range),
                rms_e: b.objective,
                fo: stats(&monte_carlo(&a.z, &studied, range, seed)),
                rms: stats(&monte_carlo(&b.z, &studied, range, seed)),
            });
        }
        if file == "20" {
            rms20 = Some(rms);
        }
    }
    let probes = fo
        .cases
        .iter()
        .filter(|c| c.parameters.len() == 1)
        .map(probe)
        .collect();
    (rows, probes, fo, rms20.unwrap())
}

/// The exact relative sensitivity `p ∂θ_rest/∂p` at a first-order
/// minimiser beside difference quotients of `simulate` in the relative
/// step `h`: central at `h = 10⁻⁷`, forward and backward at `10⁻³`.
#[derive(Debug, Clone, serde::Serialize)]
struct Probe {
    range: f64,
    parameter: String,
    exact: f64,
    central: f64,
    forward: f64,
    backward: f64,
}

fn probe(case: &CaseResult) -> Probe {
    let problem = arm_problem(Box::new(Rms::default()), &["inertia"]);
    let (arm, task) = (Arm1Dof::default(), Task::default());
    let i = PARAMETERS
        .iter()
        .position(|p| *p == case.parameters[0])
        .unwrap();
    let signal = problem.signal(&case.z);
    let v = problem.nominal_values().to_vec();
    let f = |x: f64| {
        let mut w = v.clone();
        w[i] = v[i] * (1.0 + x);
        arm.simulate(&w, problem.actuator(), &signal, &task)
            .unwrap()
            .rest_position[0]
    };
    let exact = arm
        .rest_sensitivity(&v, problem.actuator(), &signal, &task, &[i])
        .unwrap()
        .unwrap()[0]
        * v[i];
    let (h, f0) = (1e-3, f(0.0));
    Probe {
        range: case.sweep_value.unwrap(),
        parameter: case.parameters[0].clone(),
        exact,
        central: (f(1e-7) - f(-1e-7)) / 2e-7,
        forward: (f(h) - f0) / h,
        backward: (f0 - f(-h)) / h,
    }
}

fn probe_markdown(probes: &[Probe]) -> String {
    let mut s = String::from(
        "| ±δ | parameter | exact p ∂θ/∂p | central, h = 1e-7 | forward, h = 1e-3 | backward, h = 1e-3 |\n\
         |---|---|---|---|---|---|\n",
    );
    for p in probes {
        s += &format!(
            "| {:.0} % | {} | {:.3e} | {:.3e} | {:.3e} | {:.3e} |\n",
            100.0 * p.range,
            p.parameter,
            p.exact,
            p.central,
            p.forward,
            p.backward
        );
    }
    s
}

fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| ±δ | varied | E₁ at FO | E₁ at RMS | E at FO | E at RMS | MC RMS, FO | MC RMS, RMS | MC p95, FO | MC p95, RMS | MC max, FO | MC max, RMS |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s += &format!(
            "| {:.0} % | {} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} | {:.5} |\n",
            100.0 * r.range,
            r.parameters,
            r.fo_e1,
            r.rms_e1,
            r.fo_e,
            r.rms_e,
            r.fo.rms,
            r.rms.rms,
            r.fo.p95,
            r.rms.p95,
            r.fo.max,
            r.rms.max,
        );
    }
    s
}

fn row<'a>(rows: &'a [Row], range: f64, parameters: &str) -> &'a Row {
    rows.iter()
        .find(|r| r.range == range && r.parameters == parameters)
        .unwrap()
}

/// The comparison, written for the chapter, and the chapter's claims.
#[test]
fn first_order_against_rms_on_monte_carlo() {
    let (rows, probes, _fo, rms20) = comparison();
    let table = markdown(&rows);
    let probe_table = probe_markdown(&probes);
    println!("{table}\n{probe_table}");
    std::fs::write("book/src/data/first-order.md", &table).unwrap();
    std::fs::write("book/src/data/first-order-probe.md", &probe_table).unwrap();
    std::fs::write(
        "book/src/data/first-order.json",
        serde_json::to_string_pretty(&serde_json::json!({ "rows": rows, "probes": probes }))
            .unwrap()
            + "\n",
    )
    .unwrap();

    // Every draw comes to rest.
    for r in &rows {
        assert_eq!((r.fo.failed, r.rms.failed), (0, 0), "{r:?}");
    }
    // At ±20 % the RMS recipe is Table II's search: its minima are Table
    // II's E_min, bit for bit.
    let table2 = run("experiments/table2.toml");
    for p in PARAMETERS {
        let t = table2.table.iter().find(|t| t.parameter == p).unwrap();
        let here = find(&rms20, None, &[p.to_string()]);
        assert_eq!(Some(here.objective), t.e_min, "{p}");
    }
    // E₁ is linear in δ for one parameter, so its minimiser does not
    // depend on the range: E₁/δ agrees across the three searches (to 1 %).
    for p in ["viscous_friction", "inertia", "torque_constant"] {
        let per: Vec<f64> = RANGES
            .iter()
            .map(|&(d, _)| row(&rows, d, p).fo_e1 / d)
            .collect();
        let (lo, hi) = per
            .iter()
            .fold((f64::MAX, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        assert!(hi / lo < 1.01, "{p}: E₁/δ {per:?}");
    }
    for &(d, _) in &RANGES {
        // Coulomb and torque-dependent friction: the first-order term is
        // cancelled exactly, and what is left is the second-order error the
        // RMS minimiser also weighs: its Monte Carlo RMS is at least 2×
        // smaller.
        for p in ["coulomb_friction", "torque_friction"] {
            let r = row(&rows, d, p);
            assert!(r.fo_e1 < 1e-8, "{p} at {d}: E₁ {}", r.fo_e1);
            assert!(r.fo.rms > 2.0 * r.rms.rms, "{p} at {d}: {r:?}");
        }
        // First order never wins the Monte Carlo RMS by more than 1 %.
        for r in rows.iter().filter(|r| r.range == d) {
            assert!(r.fo.rms >= 0.99 * r.rms.rms, "{r:?}");
        }
    }
    // At ±5 % the minimisers agree where the error cannot be cancelled
    // (viscous friction, inertia): Monte Carlo RMS within 3 %.
    for p in ["viscous_friction", "inertia"] {
        let r = row(&rows, 0.05, p);
        assert!((r.fo.rms / r.rms.rms - 1.0).abs() < 0.03, "{r:?}");
    }
    // At ±40 % the linearisation underestimates E by 5 % or more at its own
    // minimiser, and the RMS minimiser does better on the draws.
    for p in ["viscous_friction", "inertia", "torque_constant"] {
        let r = row(&rows, 0.4, p);
        assert!(r.fo_e > 1.05 * r.fo_e1, "{r:?}");
        assert!(r.fo.rms > r.rms.rms, "{r:?}");
    }
    // The exact sensitivities at the minimisers are the simulation's
    // derivatives: central differences at h = 1e-7 agree to 1e-6.
    for p in &probes {
        assert!(
            (p.exact - p.central).abs() < 1e-6 * (1.0 + p.exact.abs()),
            "{p:?}"
        );
    }
    // The torque-constant minimisers sit next to an event tie: 0.1 % below
    // nominal kt the backward difference is off the derivative by > 5 %.
    for p in probes.iter().filter(|p| p.parameter == "torque_constant") {
        assert!((p.backward - p.exact).abs() > 0.05 * p.exact.abs(), "{p:?}");
    }
}

/// The problem's command gradient of E₁² (exact sensitivities, finite
/// differences by the coefficients) against central differences of its
/// value, on the deterministic first guess.
#[test]
fn the_surrogate_gradient_matches_differences() {
    let problem = arm_problem(
        Box::new(FirstOrder { range: 0.2 }),
        &["inertia", "torque_constant"],
    );
    let z = problem.initial_guess();
    let (e, g) = problem.evaluate_with_gradient(&z).unwrap();
    assert!(g.exact);
    assert!(e.value > 0.0 && e.surrogate == e.value * e.value);
    // The value: the RMS of c · p ∂θ/∂p over c = ±0.2, ±0.1.
    let plant = problem.plant();
    let sig = problem.signal(&z);
    let s = plant
        .rest_sensitivity(
            problem.nominal_values(),
            problem.actuator(),
            &sig,
            problem.task(),
            &[3, 4],
        )
        .unwrap()
        .unwrap();
    let rel = [s[0] * 0.17, s[1] * 0.0267];
    let want = (0.025 * (rel[0] * rel[0] + rel[1] * rel[1]) / 2.0f64).sqrt();
    assert!((e.value - want).abs() < 1e-12 * want, "{} {want}", e.value);
    for i in 0..z.len() {
        let h = 1e-6;
        let (mut up, mut dn) = (z.clone(), z.clone());
        up[i] += h;
        dn[i] -= h;
        let fd = (problem.evaluate(&up).unwrap().surrogate
            - problem.evaluate(&dn).unwrap().surrogate)
            / (2.0 * h);
        assert!(
            (g.surrogate[i] - fd).abs() < 1e-6 * (1.0 + fd.abs()),
            "z[{i}]: {} vs {fd}",
            g.surrogate[i]
        );
    }
}

/// A plant (here: the arm under a spline command) without parameter
/// sensitivities makes an evaluation of E₁ an error, not a panic.
#[test]
fn without_sensitivities_first_order_is_an_error() {
    let problem = Problem::new(
        Task::default(),
        Box::new(Arm1Dof::default()),
        Box::new(Current { max_current: 2.0 }),
        Box::new(equifinal::core::Spline::default()),
        Box::new(FirstOrder::default()),
        &["inertia"],
    )
    .unwrap();
    let e = problem.evaluate(&problem.initial_guess()).unwrap_err();
    assert_eq!(e.variant, 0);
    assert!(e.to_string().contains("gives none"), "{e}");
}

/// An objective that does not ask for sensitivities and checks it gets none.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Unasked;

#[typetag::serde(name = "first_order_test_unasked")]
impl equifinal::core::Objective for Unasked {
    fn variants(
        &self,
        studied: &[usize],
        parameters: &[equifinal::core::Parameter],
    ) -> Result<Vec<equifinal::core::Variant>, String> {
        equifinal::core::Objective::variants(&Rms::default(), studied, parameters)
    }
    fn value(&self, e: &equifinal::core::Ensemble) -> f64 {
        assert!(e.sensitivities.is_empty());
        0.0
    }
    fn surrogate(
        &self,
        e: &equifinal::core::Ensemble,
        _: &mut equifinal::core::EnsembleGradient,
    ) -> f64 {
        assert!(e.sensitivities.is_empty());
        0.0
    }
    fn validate(&self) -> Result<(), equifinal::core::ValidationError> {
        Ok(())
    }
}

/// The per-thread buffers are shared by problems: after a first-order
/// evaluation, an objective that did not ask still sees no sensitivities.
#[test]
fn an_objective_that_does_not_ask_sees_no_sensitivities() {
    let build = |objective: Box<dyn Objective>| arm_problem(objective, &["inertia"]);
    let (fo, other) = (
        build(Box::<FirstOrder>::default()),
        build(Box::new(Unasked)),
    );
    let z = fo.initial_guess();
    assert!(fo.evaluate(&z).unwrap().value > 0.0);
    other.evaluate(&z).unwrap();
    fo.evaluate_with_gradient(&z).unwrap();
    other.evaluate_with_gradient(&z).unwrap();
}
