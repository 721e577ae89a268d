//! The Monte Carlo study end to end, through the binary: the recipes of
//! experiments/ that the book's chapter "Monte Carlo dispersion" shows, run
//! into one output directory, and the claims the chapter makes about them.

mod common;

use std::path::Path;
use std::process::Command;

use common::TempDir;
use equifinal::dispersion::MonteCarloResults;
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
    MonteCarloResults::read(&dir.join("monte-carlo-friction.json")).unwrap()
}

fn profile<'a>(r: &'a MonteCarloResults, label: &str) -> &'a equifinal::dispersion::ProfileResult {
    r.profiles
        .iter()
        .find(|p| p.label == label)
        .unwrap_or_else(|| panic!("no profile {label}"))
}

#[test]
fn the_friction_study_ranks_the_profiles_as_the_book_says() {
    let dir = TempDir::new("mc-friction");
    let r = friction_study(&dir);
    assert_eq!(r.draws.len(), 1000);
    assert_eq!(
        r.parameters,
        ["coulomb_friction", "viscous_friction", "torque_friction"]
    );
    // Every draw is inside the ±20 % box and every profile saw all of them.
    assert!(r.draws.iter().flatten().all(|c| c.abs() <= 0.2));
    for p in &r.profiles {
        assert!(p.feasible, "{} is not feasible", p.label);
        assert_eq!(p.rest_positions.len(), 1000);
        assert_eq!(p.summary.failures, 0);
    }
    let rms = |l: &str| profile(&r, l).summary.rms;
    let nominal = rms("nominal only (smallest effort)");
    let corners = rms("multi-parameter (box corners)");
    let expected = rms("expected error (64 draws)");
    // The chapter's claims, each with the margin it is stated with.
    // 1. Any robust profile beats the nominal-only one; the single-friction
    //    Table II minimisers by at least 2×, the multi-parameter ones by 8×.
    for l in [
        "Table II μc minimiser",
        "Table II μv minimiser",
        "Table II μt minimiser",
    ] {
        assert!(rms(l) < nominal / 2.0, "{l}: {} vs {nominal}", rms(l));
        assert!(rms(l) > corners, "{l} beats the multi-parameter minimiser");
    }
    assert!(corners < nominal / 8.0 && expected < nominal / 8.0);
    // 2. Out of sample, the expected-error minimiser has the smaller RMS
    //    (by at least 5 %) and the corners minimiser the smaller maximum
    //    (by at least 20 %): it is the worst corners it was fitted on.
    assert!(expected < 0.95 * corners, "{expected} vs {corners}");
    let max = |l: &str| profile(&r, l).summary.max;
    assert!(
        max("multi-parameter (box corners)") < 0.8 * max("expected error (64 draws)"),
        "max {} vs {}",
        max("multi-parameter (box corners)"),
        max("expected error (64 draws)")
    );
    // 3. The in-sample E of the expected-error minimiser (its objective on
    //    its own 64 draws) is lower than on fresh draws: the sample average
    //    flatters its own minimiser. Within 25 %.
    let stored = Results::read(&dir.join("expected-error.json")).unwrap();
    let in_sample = stored.cases[0].objective;
    assert!(
        in_sample < expected && expected < 1.25 * in_sample,
        "in-sample {in_sample}, out-of-sample {expected}"
    );
    // 4. Within the paper's 0.025 rad: most draws for the two multi-parameter
    //    profiles (≥ 95 %), a minority for the nominal-only one (< 30 %).
    let within = |l: &str| profile(&r, l).summary.within_allowable.unwrap();
    assert!(within("multi-parameter (box corners)") >= 0.95);
    assert!(within("expected error (64 draws)") >= 0.95);
    assert!(within("nominal only (smallest effort)") < 0.3);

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

    // A second run gives the same file, but for the wall time.
    let again = run(Path::new("experiments/monte-carlo-friction.toml"), &dir);
    assert!(again.contains("RMS/rad"));
    let mut r2 = MonteCarloResults::read(&dir.join("monte-carlo-friction.json")).unwrap();
    r2.wall_time_s = r.wall_time_s;
    assert_eq!(r2, r);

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
