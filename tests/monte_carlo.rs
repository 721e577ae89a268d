//! The Monte Carlo study end to end, through the binary: the recipes of
//! experiments/ that the book's chapter "Monte Carlo dispersion" shows, run
//! into one output directory, and the claims the chapter makes about them.

mod common;

use std::path::Path;
use std::process::Command;

use common::TempDir;
use equifinal::dispersion::{MonteCarloResults, Paired, StandardErrors};
use equifinal::recipe::{LoadedRecipe, Results};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_equifinal"))
}

/// `equifinal run RECIPE --out OUT`, which must succeed.
fn run(recipe: &Path, out: &Path) -> String {
    let o = bin()
        .arg("run")
        .arg(recipe)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "{}: {}",
        recipe.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// One output directory with Table II, the multi-parameter and the
/// expected-error minimisers, and the friction Monte Carlo study run on them.
fn friction_study(dir: &Path) -> MonteCarloResults {
    for r in ["table2", "multi-friction", "expected-error"] {
        run(&Path::new("experiments").join(format!("{r}.toml")), dir);
    }
    let text = run(Path::new("experiments/monte-carlo-friction.toml"), dir);
    assert!(text.contains("RMS/rad") && text.contains("expected error (64 draws)"));
    // Each statistic with its standard error, and the paired comparisons.
    assert!(
        text.contains(" ± ") && text.contains("holds: |B − A| > 2 SE"),
        "{text}"
    );
    MonteCarloResults::read(&dir.join("monte-carlo-friction.json")).unwrap()
}

fn profile<'a>(r: &'a MonteCarloResults, label: &str) -> &'a equifinal::dispersion::ProfileResult {
    r.profiles
        .iter()
        .find(|p| p.label == label)
        .unwrap_or_else(|| panic!("no profile {label}"))
}

/// The bootstrap standard errors of a profile's statistics.
fn se<'a>(r: &'a MonteCarloResults, label: &str) -> &'a StandardErrors {
    profile(r, label).summary.standard_errors.as_ref().unwrap()
}

/// `b`'s statistic minus `a`'s on the same draws, with its paired standard
/// error: `(rms, p95)`, whichever order the file lists the pair in.
fn paired(r: &MonteCarloResults, a: &str, b: &str) -> (Paired, Paired) {
    let c = r
        .comparisons
        .iter()
        .find(|c| (c.first == a && c.second == b) || (c.first == b && c.second == a))
        .unwrap_or_else(|| panic!("no comparison of {a} and {b}"));
    let orient = |d: &Paired| Paired {
        difference: if c.first == a {
            d.difference
        } else {
            -d.difference
        },
        ..d.clone()
    };
    (orient(&c.rms), orient(&c.p95))
}

/// The standard errors and comparisons every study file carries: one per
/// profile, positive and finite, and every pair of profiles once.
fn check_bootstrap(r: &MonteCarloResults) {
    assert_eq!(r.format, equifinal::dispersion::FORMAT);
    assert_eq!(r.resamples, equifinal::dispersion::RESAMPLES);
    let n = r.profiles.len();
    assert_eq!(r.comparisons.len(), n * (n - 1) / 2);
    for p in &r.profiles {
        let se = p.summary.standard_errors.as_ref().unwrap();
        for (what, x) in [
            ("rms", se.rms),
            ("mean", se.mean),
            ("p95", se.p95),
            ("share", se.within_allowable.unwrap()),
        ] {
            assert!(x.is_finite() && x > 0.0, "{}: SE of {what} {x}", p.label);
        }
        // A few tenths of a per cent of the RMS at 20000 draws.
        let relative = se.rms / p.summary.rms;
        assert!((0.002..0.02).contains(&relative), "{}: {relative}", p.label);
    }
    for c in &r.comparisons {
        for d in [&c.rms, &c.p95] {
            assert!(d.se.is_finite() && d.se > 0.0);
            assert_eq!(d.holds, d.difference.abs() > 2.0 * d.se);
        }
    }
}

const NOMINAL: &str = "nominal only (smallest effort)";
const CORNERS: &str = "multi-parameter (box corners)";
const EXPECTED: &str = "expected error (64 draws)";

#[test]
fn the_friction_study_ranks_the_profiles_as_the_book_says() {
    let dir = TempDir::new("mc-friction");
    let r = friction_study(&dir);
    let draws = 20_000;
    assert_eq!(r.draws.len(), draws);
    assert_eq!(
        r.parameters,
        ["coulomb_friction", "viscous_friction", "torque_friction"]
    );
    // Every draw is inside the ±20 % box and every profile saw all of them.
    assert!(r.draws.iter().flatten().all(|c| c.abs() <= 0.2));
    for p in &r.profiles {
        assert!(p.feasible, "{} is not feasible", p.label);
        assert_eq!(p.rest_positions.len(), draws);
        assert_eq!(p.summary.failures, 0);
    }
    check_bootstrap(&r);
    let rms = |l: &str| profile(&r, l).summary.rms;
    let nominal = rms(NOMINAL);
    let corners = rms(CORNERS);
    let expected = rms(EXPECTED);
    // The chapter's claims, each with the margin it is stated with.
    // 1. Any robust profile beats the nominal-only one; the single-friction
    //    Table II minimisers by at least 2×, the multi-parameter ones by 9×.
    //    Each single-friction minimiser is beaten by the multi-parameter
    //    one beyond the paired error.
    for l in [
        "Table II μc minimiser",
        "Table II μv minimiser",
        "Table II μt minimiser",
    ] {
        assert!(rms(l) < nominal / 2.0, "{l}: {} vs {nominal}", rms(l));
        let (d, p95) = paired(&r, l, CORNERS);
        assert!(d.difference < 0.0 && d.holds, "{l}: {d:?}");
        assert!(p95.difference < 0.0 && p95.holds, "{l}: {p95:?}");
    }
    assert!(corners < nominal / 9.0 && expected < nominal / 9.0);
    // Every pair of profiles is ordered beyond its error, in RMS and at the
    // 95th percentile, but the expected-error and corners minimisers at the
    // 95th percentile.
    for c in &r.comparisons {
        assert!(c.rms.holds, "{} vs {}: {:?}", c.first, c.second, c.rms);
        let tie = c.first == CORNERS && c.second == EXPECTED;
        assert_eq!(
            c.p95.holds, !tie,
            "{} vs {}: {:?}",
            c.first, c.second, c.p95
        );
    }
    // 2. Out of sample, the expected-error minimiser has the smaller RMS,
    //    by 2-7 % (4.2 % measured) and beyond its paired error; at the 95th
    //    percentile the order reverses (the expected error's is higher), but
    //    within the paired error: no winner. The corners minimiser has the
    //    smaller maximum (by at least 20 %): it is the worst corners it was
    //    fitted on.
    let (d, p95) = paired(&r, CORNERS, EXPECTED);
    assert!(d.difference < 0.0 && d.holds, "{d:?}");
    let gain = -d.difference / corners;
    assert!((0.02..0.07).contains(&gain), "RMS gain {gain}");
    assert!(p95.difference > 0.0 && !p95.holds, "p95 {p95:?}");
    let max = |l: &str| profile(&r, l).summary.max;
    assert!(
        max(CORNERS) < 0.8 * max(EXPECTED),
        "max {} vs {}",
        max(CORNERS),
        max(EXPECTED)
    );
    // 3. The in-sample E of the expected-error minimiser (its objective on
    //    its own 64 draws) is lower than on fresh draws: the sample average
    //    flatters its own minimiser, here by 19 % (15-25 %), far beyond the
    //    sampling error of the fresh RMS (more than 5 SE).
    let stored = Results::read(&dir.join("expected-error.json")).unwrap();
    let in_sample = stored.cases[0].objective;
    let ratio = expected / in_sample;
    assert!(
        (1.15..1.25).contains(&ratio),
        "in-sample {in_sample}, out-of-sample {expected}"
    );
    assert!(expected - in_sample > 5.0 * se(&r, EXPECTED).rms);
    // 4. Within the paper's 0.025 rad: at least 95 % of the draws for the
    //    two multi-parameter profiles, beyond two standard errors, fewer
    //    than 30 % for the nominal-only one.
    let within = |l: &str| profile(&r, l).summary.within_allowable.unwrap();
    let share_se = |l: &str| se(&r, l).within_allowable.unwrap();
    for l in [CORNERS, EXPECTED] {
        assert!(within(l) - 2.0 * share_se(l) >= 0.95, "{l}: {}", within(l));
    }
    assert!(within(NOMINAL) + 2.0 * share_se(NOMINAL) < 0.3);

    // The stored rest positions are the plant's: re-simulate one draw of
    // one profile directly.
    let recipe = LoadedRecipe::load(Path::new("experiments/table2.toml")).unwrap();
    let table2 = Results::read(&dir.join("table2.json")).unwrap();
    let problem = recipe
        .problem(&equifinal::recipe::ParameterGroup::One(
            "coulomb_friction".into(),
        ))
        .unwrap();
    let z = &table2.case("coulomb_friction/minimise").unwrap().z;
    let plant = &recipe.recipe.plant;
    let params = plant.parameters();
    let k = 417;
    let mut values: Vec<f64> = params.iter().map(|p| p.nominal).collect();
    for (name, c) in r.parameters.iter().zip(&r.draws[k]) {
        let i = params.iter().position(|p| &p.name == name).unwrap();
        values[i] *= 1.0 + c;
    }
    let o = plant
        .simulate(
            &values,
            recipe.recipe.actuator.as_ref(),
            &problem.signal(z),
            &recipe.recipe.task,
        )
        .unwrap();
    assert_eq!(
        profile(&r, "Table II μc minimiser").rest_positions[k]
            .as_ref()
            .unwrap()[0],
        o.rest_position[0]
    );

    // A second run, on one thread, gives the same file, bootstrap included,
    // but for the wall time.
    let o = bin()
        .arg("run")
        .arg("experiments/monte-carlo-friction.toml")
        .arg("--out")
        .arg(&*dir)
        .args(["--threads", "1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut r2 = MonteCarloResults::read(&dir.join("monte-carlo-friction.json")).unwrap();
    r2.wall_time_s = r.wall_time_s;
    assert_eq!(r2, r);

    // On the first 1250 of the same draws (a sixteenth), every standard
    // error is about four times as large: they shrink as 1/√K.
    let small = std::fs::read_to_string("experiments/monte-carlo-friction.toml")
        .unwrap()
        .replace("\ndraws = 20000\n", "\ndraws = 1250\n")
        .replace(
            "name = \"monte-carlo-friction\"",
            "name = \"monte-carlo-small\"",
        );
    let small_recipe = dir.join("small.toml");
    std::fs::write(&small_recipe, small).unwrap();
    run(&small_recipe, &dir);
    let s = MonteCarloResults::read(&dir.join("monte-carlo-small.json")).unwrap();
    assert_eq!(s.draws[..], r.draws[..1250]);
    for (p, q) in s.profiles.iter().zip(&r.profiles) {
        let (a, b) = (
            p.summary.standard_errors.as_ref().unwrap(),
            q.summary.standard_errors.as_ref().unwrap(),
        );
        for (what, ratio, range) in [
            ("rms", a.rms / b.rms, 3.3..4.8),
            ("mean", a.mean / b.mean, 3.3..4.8),
            (
                "share",
                a.within_allowable.unwrap() / b.within_allowable.unwrap(),
                3.0..5.0,
            ),
            ("p95", a.p95 / b.p95, 2.5..5.5),
        ] {
            assert!(range.contains(&ratio), "{}: SE of {what} ×{ratio}", p.label);
        }
    }
    for (c, d) in s.comparisons.iter().zip(&r.comparisons) {
        let ratio = c.rms.se / d.rms.se;
        assert!(
            (3.3..4.8).contains(&ratio),
            "{} vs {}: ×{ratio}",
            c.first,
            c.second
        );
    }

    // Every subcommand that opens results handles the file: plot draws its
    // figure, simulate says what it is.
    let figs = dir.join("figs");
    let o = bin()
        .arg("plot")
        .arg(dir.join("monte-carlo-friction.json"))
        .arg("--out")
        .arg(&figs)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(figs.join("monte-carlo-friction-dispersion.svg").exists());
    let o = bin()
        .arg("simulate")
        .arg(dir.join("monte-carlo-friction.json"))
        .args(["--case", "x"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("`monte_carlo` study"));
}

#[test]
fn with_all_five_parameters_wrong_no_profile_comes_near_the_allowance() {
    let dir = TempDir::new("mc-all");
    for r in ["table2", "multi-friction", "expected-error-all"] {
        run(&Path::new("experiments").join(format!("{r}.toml")), &dir);
    }
    let text = run(Path::new("experiments/monte-carlo-all.toml"), &dir);
    assert!(text.contains(" ± ") && text.contains("holds"), "{text}");
    let r = MonteCarloResults::read(&dir.join("monte-carlo-all.json")).unwrap();
    assert_eq!(r.draws.len(), 20_000);
    check_bootstrap(&r);
    let kt = "Table II Kt minimiser";
    let corners = "multi-parameter (friction box corners)";
    let expected = "expected error, all five (64 draws)";
    // No profile's RMS is below 0.15 rad, nor its share within 0.025 rad
    // above 15 %.
    for p in &r.profiles {
        assert!(p.summary.rms > 0.15, "{}: {}", p.label, p.summary.rms);
        assert!(p.summary.within_allowable.unwrap() < 0.15, "{}", p.label);
    }
    // Table II's Kt minimiser is the best, in RMS and at the 95th
    // percentile, beyond the paired error against every other profile.
    for p in r.profiles.iter().filter(|p| p.label != kt) {
        let (d, p95) = paired(&r, kt, &p.label);
        assert!(d.difference > 0.0 && d.holds, "{}: {d:?}", p.label);
        assert!(p95.difference > 0.0 && p95.holds, "{}: {p95:?}", p.label);
    }
    // The expected-error minimiser over this very distribution is beaten
    // out of sample by the friction-corners one too, beyond the paired
    // error; its fresh RMS is 10 % (7-13 %) above its in-sample E.
    let (d, p95) = paired(&r, corners, expected);
    assert!(d.difference > 0.0 && d.holds, "{d:?}");
    assert!(p95.difference > 0.0 && p95.holds, "{p95:?}");
    let stored = Results::read(&dir.join("expected-error-all.json")).unwrap();
    let ratio = profile(&r, expected).summary.rms / stored.cases[0].objective;
    assert!((1.07..1.13).contains(&ratio), "{ratio}");
    // The pairs that do not hold: μc and μt, μv and the expected-error
    // minimiser (in RMS and at the 95th percentile), μv and the corners at
    // the 95th percentile.
    let mu = |s: &str| format!("Table II {s} minimiser");
    let ties = [
        (mu("μc"), mu("μt"), true),
        (mu("μv"), expected.to_string(), true),
        (mu("μv"), corners.to_string(), false),
    ];
    for c in &r.comparisons {
        let tie = ties
            .iter()
            .find(|(a, b, _)| *a == c.first && *b == c.second);
        assert_eq!(
            c.p95.holds,
            tie.is_none(),
            "{} vs {}: {:?}",
            c.first,
            c.second,
            c.p95
        );
        let rms_tie = tie.is_some_and(|t| t.2);
        assert_eq!(
            c.rms.holds, !rms_tie,
            "{} vs {}: {:?}",
            c.first, c.second, c.rms
        );
    }
}

#[test]
fn a_profile_from_another_model_or_a_missing_file_is_refused_naming_the_field() {
    let dir = TempDir::new("mc-refused");
    let mc = std::fs::read_to_string("experiments/monte-carlo-friction.toml").unwrap();
    let recipe = dir.join("mc.toml");
    let fail = |text: &str| {
        std::fs::write(&recipe, text).unwrap();
        let o = bin()
            .arg("run")
            .arg(&recipe)
            .arg("--out")
            .arg(&*dir)
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = fail(&mc);
    assert!(
        e.contains("study.profiles[1].results") && e.contains("table2.json"),
        "{e}"
    );
    // A results file made for a 4 A actuator is not this recipe's model.
    let four = std::fs::read_to_string("experiments/multi-friction.toml")
        .unwrap()
        .replace("max_current = 2.0", "max_current = 4.0")
        .replace("starts = 16", "starts = 1");
    std::fs::write(dir.join("four.toml"), four).unwrap();
    run(&dir.join("four.toml"), &dir);
    let only = "[[study.profiles]]\nlabel = \"four\"\nresults = \"multi-friction.json\"\ncase = \"coulomb_friction/minimise\"\n";
    let head = &mc[..mc.find("[[study.profiles]]").unwrap()];
    let e = fail(&format!("{head}{only}"));
    assert!(
        e.contains("study.profiles[0]") && e.contains("another actuator"),
        "{e}"
    );
    // A case the file does not have.
    let e = fail(&format!(
        "{head}{}",
        only.replace("coulomb_friction/minimise", "nope")
    ));
    assert!(
        e.contains("study.profiles[0].case") && e.contains("no case `nope`"),
        "{e}"
    );
    // A distribution naming a parameter the plant lacks, at check time.
    std::fs::write(
        &recipe,
        mc.replace("viscous_friction = { law", "viscous = { law"),
    )
    .unwrap();
    let o = bin().arg("check").arg(&recipe).output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(e.contains("study.distribution.viscous"), "{e}");
}
