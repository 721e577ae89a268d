//! All three friction parameters wrong at once on the paper's arm (the
//! book's chapter "All frictions at once"): the recipes
//! experiments/all-frictions-2a.toml and -4a.toml, run whole, and the claims
//! the chapter makes about them.

use std::path::Path;

use equifinal::recipe::{CaseResult, LoadedRecipe, Results};

mod common;

use common::TempDir;

/// The paper's allowable final-position error, rad.
const ALLOWANCE: f64 = 0.025;

fn run(name: &str) -> Results {
    let loaded = LoadedRecipe::load(&Path::new("experiments").join(format!("{name}.toml")))
        .expect("the recipe loads");
    loaded.run(2, None, &()).expect("the recipe runs")
}

/// The largest |θ_rest − goal| of any corner (the goal is 1 rad).
fn worst(c: &CaseResult) -> f64 {
    c.variants
        .iter()
        .map(|v| (v.final_position[0] - 1.0).abs())
        .fold(0.0, f64::max)
}

#[test]
fn two_amperes_bring_e_but_not_every_corner_within_the_allowance_and_four_do() {
    let two = run("all-frictions-2a");
    let four = run("all-frictions-4a");
    assert_eq!(two.cases.len(), 4);
    for (a, b) in two.cases.iter().zip(&four.cases) {
        assert_eq!(a.sweep_value, b.sweep_value);
        assert!(a.feasible && b.feasible, "{} / {}", a.name, b.name);
        // 2 A: E (RMS over the 8 corners and the centre) is below the
        // allowance at every N, by 10 % at least; the worst corner is above it.
        assert!(
            a.objective < 0.9 * ALLOWANCE,
            "{}: E = {}",
            a.name,
            a.objective
        );
        assert!(worst(a) > ALLOWANCE, "{}: worst {}", a.name, worst(a));
        // 4 A: every corner is within it, and E at most half of 2 A's.
        assert!(worst(b) < ALLOWANCE, "{}: worst {}", b.name, worst(b));
        assert!(
            b.objective < 0.55 * a.objective,
            "{}: {} vs {}",
            b.name,
            b.objective,
            a.objective
        );
        // The centre is the nominal model: on target.
        let centre = b.variants.iter().find(|v| v.changes.is_empty()).unwrap();
        assert!((centre.final_position[0] - 1.0).abs() < 1e-6);
    }
    // With 4 A more set points help: N = 30 has less than half the error of N = 10.
    assert!(four.cases[2].objective < 0.5 * four.cases[0].objective);
    // A sweep of minimisations alone has no factor of improvement for
    // Fig. 8: plotting it draws nothing, and ends (it once spun for good in
    // plotters' search for ticks on an empty axis).
    // In a thread, so that a relapse fails here instead of hanging the suite.
    let dir = TempDir::new("all-frictions-plot");
    let (tx, rx) = std::sync::mpsc::channel();
    let d = dir.0.clone();
    std::thread::spawn(move || {
        let _ = tx.send(equifinal_plot::draw_all(
            &two,
            &d,
            &[equifinal_plot::Format::Svg],
        ));
    });
    let drawn = rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("plotting a minimisations-only sweep ends");
    assert!(drawn.unwrap().is_empty());
}

/// The two-link arm's runs take minutes, so the book keeps their results in
/// book/src/data/: every stored command is re-simulated here, and the claims
/// the chapter makes are checked on what it gives. Each current is run with
/// SQP's defaults and with the settings for kinked objectives
/// (`-bounded`).
#[test]
fn the_kept_two_link_results_re_simulate_and_show_what_the_book_says() {
    let mut by_file = Vec::new();
    for name in [
        "all-frictions-arm2dof-2a",
        "all-frictions-arm2dof-4a",
        "all-frictions-arm2dof-2a-bounded",
        "all-frictions-arm2dof-4a-bounded",
    ] {
        let path = Path::new("book/src/data").join(format!("{name}.json"));
        let stored = Results::read(&path).expect("kept results");
        let recipe =
            LoadedRecipe::from_text(Path::new(&stored.recipe_file), stored.recipe_text.clone())
                .unwrap();
        // The kept file was made by the recipe in experiments/, unchanged.
        let now = std::fs::read_to_string(format!("experiments/{name}.toml")).unwrap();
        assert_eq!(
            stored.recipe_text, now,
            "{name}: rerun it (see all-frictions.md)"
        );
        let plan = recipe.plan().unwrap();
        let mut rows = Vec::new();
        for case in &stored.cases {
            let planned = plan
                .cases
                .iter()
                .find(|p| p.case.name == case.name)
                .unwrap();
            let problem = plan.recipes[planned.recipe]
                .problem(&planned.case.group)
                .unwrap();
            let eval = problem.evaluate(&case.z).unwrap();
            assert!((eval.value - case.objective).abs() < 1e-9, "{}", case.name);
            let mut worst: f64 = 0.0;
            for (i, v) in case.variants.iter().enumerate() {
                for (j, (&x, &g)) in v.final_position.iter().zip([1.0, 0.5].iter()).enumerate() {
                    assert!((eval.rest_position(i)[j] - x).abs() < 1e-9, "{}", case.name);
                    worst = worst.max((x - g).abs());
                }
            }
            assert!(case.feasible);
            // What the search reached, said by its certificate: the best
            // start did not converge, and one start alone found it.
            let k = case.certificate.as_ref().expect("a certificate");
            assert_ne!(
                k.status,
                equifinal::core::Status::Converged,
                "{}",
                case.name
            );
            assert!(
                k.single_start() && k.stationarity > 1e-6,
                "{}: {k:?}",
                case.name
            );
            // Continued from the coarser point it contains.
            let n = case.sweep_value.unwrap();
            let from = case.continued_from.as_deref();
            let want = match n as usize {
                10 => None,
                20 | 30 => Some("parameterisation.segments=10/"),
                _ => Some(""),
            };
            assert_eq!(
                from.is_some(),
                want.is_some(),
                "{}: continued from {from:?}",
                case.name
            );
            if let (Some(f), Some(w)) = (from, want) {
                assert!(f.starts_with(w), "{}: {f}", case.name);
            }
            rows.push((n, case.objective, worst));
        }
        by_file.push(rows);
    }
    let within = |rows: &[(f64, f64, f64)]| -> Vec<f64> {
        rows.iter()
            .filter(|r| r.1 <= ALLOWANCE)
            .map(|r| r.0)
            .collect()
    };
    let (two, four, two_b, four_b) = (&by_file[0], &by_file[1], &by_file[2], &by_file[3]);
    // With the defaults, E within the allowance: at 2 A only at N = 40, at
    // 4 A from N = 30; with the settings for kinks, from N = 30 at both.
    assert_eq!(within(two), [40.0]);
    assert_eq!(within(four), [30.0, 40.0]);
    assert_eq!(within(two_b), [30.0, 40.0]);
    assert_eq!(within(four_b), [30.0, 40.0]);
    // At 2 A the settings for kinks find a lower E at every N; at 4 A
    // neither setting wins at every N.
    assert!(two_b.iter().zip(two).all(|(b, d)| b.1 < d.1));
    assert!(four_b.iter().zip(four).any(|(b, d)| b.1 > d.1));
    assert!(four_b.iter().zip(four).any(|(b, d)| b.1 < d.1));
    // No run brings every corner within it: the worst corner is 0.03 rad
    // or more.
    assert!(by_file.iter().flatten().all(|r| r.2 > 0.029));
    // Continued over N, E does not rise where the finer command contains
    // the coarser one (20 and 30 contain 10, 40 contains 10 and 20).
    for rows in &by_file {
        let e = |n: f64| rows.iter().find(|r| r.0 == n).unwrap().1;
        for (fine, coarse) in [(20.0, 10.0), (30.0, 10.0), (40.0, 20.0), (40.0, 10.0)] {
            assert!(
                e(fine) <= e(coarse) * (1.0 + 1e-9),
                "E({fine}) = {} > E({coarse}) = {}",
                e(fine),
                e(coarse)
            );
        }
    }
    // Where it does not contain it, the search's limit shows: at 4 A N = 40
    // is worse than N = 30, with either setting.
    assert!(four[3].1 > four[2].1 && four_b[3].1 > four_b[2].1);
}

/// The 2 A study at N = 10 with five times the iterations (kept in
/// book/src/data): E gets below the allowance at 10 set points, and still
/// no start converges; every one stalls.
#[test]
fn more_iterations_bring_ten_set_points_within_the_allowance_at_two_amperes() {
    let name = "all-frictions-arm2dof-2a-long";
    let stored = Results::read(&Path::new("book/src/data").join(format!("{name}.json"))).unwrap();
    let now = std::fs::read_to_string(format!("experiments/{name}.toml")).unwrap();
    assert_eq!(
        stored.recipe_text, now,
        "{name}: rerun it (see all-frictions.md)"
    );
    let recipe =
        LoadedRecipe::from_text(Path::new(&stored.recipe_file), stored.recipe_text.clone())
            .unwrap();
    let plan = recipe.plan().unwrap();
    let [case] = &stored.cases[..] else {
        panic!("{name}: one case")
    };
    let problem = plan.recipes[0].problem(&plan.cases[0].case.group).unwrap();
    assert!((problem.evaluate(&case.z).unwrap().value - case.objective).abs() < 1e-9);
    assert!(
        case.feasible && case.objective < ALLOWANCE,
        "E = {}",
        case.objective
    );
    // Below the 200-iteration runs' E at N = 10 and 20 (0.0284), above
    // those at N = 30 and 40 (0.0196, 0.0144), with the same settings.
    assert!(case.objective < 0.0284 && case.objective > 0.0196);
    assert!(
        case.solver
            .starts
            .iter()
            .all(|s| s.status == equifinal::core::Status::Stalled),
        "{:?}",
        case.solver.starts
    );
    assert!(case.solver.starts.iter().any(|s| s.iterations > 400));
}
