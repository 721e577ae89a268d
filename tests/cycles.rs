//! Repeated motions (`experiments/cycles-*.toml`, the `cycles` study kind),
//! run as the CLI runs them, and the claims of the book's chapter
//! (book/src/repeated-motions.md) checked on their results with the
//! tolerances stated there.

mod common;

use std::path::Path;

use equifinal::core::Executor;
use equifinal::recipe::{LoadedRecipe, StudyResults};
use equifinal_cycles::{Behaviour, CyclesResults, ModelCycles};

use common::TempDir;

// Link the plugins so their types are registered.
use equifinal::arm1dof as _;
use equifinal::arm2dof as _;
use equifinal::pendulum as _;
use equifinal::solvers as _;

/// Runs recipe `text` (as if at `path`), writes its results into `out` and
/// reads them back, as `equifinal run` does.
fn run_text(path: &Path, text: String, out: &Path) -> CyclesResults {
    let loaded = LoadedRecipe::from_text(path, text).unwrap();
    let Ok(StudyResults::Other(output)) =
        loaded.run_study(2, None, &Executor::new(), &(), None, out)
    else {
        panic!(
            "{}: not a study of its own kind, or it failed",
            path.display()
        );
    };
    let file = output.write(out).unwrap();
    let figures = output.figures(out, &out.join("figures")).unwrap();
    assert!(figures.iter().all(|f| f.exists()), "{figures:?}");
    CyclesResults::read(&file).unwrap()
}

/// The recipe `experiments/NAME.toml` with each `(from, to)` edit applied.
fn run(name: &str, edits: &[(&str, &str)], out: &Path) -> CyclesResults {
    let path = format!("experiments/{name}.toml");
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{path} has `{from}`");
        text = text.replacen(from, to, 1);
    }
    run_text(Path::new(&path), text, out)
}

fn model<'a>(r: &'a CyclesResults, profile: &str, label: &str) -> &'a ModelCycles {
    r.profile(profile)
        .unwrap_or_else(|| panic!("no profile {profile}"))
        .models
        .iter()
        .find(|m| m.label == label)
        .unwrap_or_else(|| panic!("no model {label} in {profile}"))
}

/// The one-DOF arm: `P′ = 1` exactly for every command and model; with the
/// negated back stroke every model's drift cancels (below 1e-12 rad over 50
/// cycles) and the arrival error repeats (to 1e-12 rad); with another
/// profile's negation it adds up by the same step every cycle (to 1e-9
/// relative); and the contraction term is the constant 1.
#[test]
fn the_horizontal_arm_is_neutral_cancels_or_adds_up() {
    let dir = TempDir::new("cycles-arm1dof");
    let r = run("cycles-arm1dof", &[], &dir);
    assert_eq!(r.cycles, 50);
    for p in &r.profiles {
        assert_eq!(p.contraction_term, 1.0, "{}", p.label);
        assert!(p.max_residual < 1e-9, "{}: {}", p.label, p.max_residual);
        for m in &p.models {
            assert_eq!(m.p_prime_start, [1.0], "{} {}", p.label, m.label);
            assert_eq!(m.p_prime_end, [1.0], "{} {}", p.label, m.label);
            assert!(m.exact && m.smooth, "{} {}", p.label, m.label);
            let d = m.p_prime_start_differenced[0];
            assert!((d - 1.0).abs() < 1e-6, "{} {}: {d}", p.label, m.label);
            assert!(m.fixed_point_offset.is_none());
        }
    }
    for label in ["inertia", "friction", "contracting"] {
        for m in &r.profile(label).unwrap().models {
            assert_eq!(m.behaviour, Behaviour::Cancels, "{label} {}", m.label);
            assert!(
                m.max_drift() < 1e-12,
                "{label} {}: {}",
                m.label,
                m.max_drift()
            );
            let first = m.arrival_errors[0][0];
            for a in &m.arrival_errors {
                assert!((a[0] - first).abs() < 1e-12, "{label} {}", m.label);
            }
        }
    }
    // The variants' arrival errors are the robust profile's errors: not 0.
    let off = model(&r, "inertia", "inertia +20%");
    assert!(off.arrival_errors[0][0].abs() > 1e-3);
    for m in &r.profile("inertia, back by friction").unwrap().models[1..] {
        assert_eq!(m.behaviour, Behaviour::Accumulates, "{}", m.label);
        let step = m.drift[0][0];
        assert!(step.abs() > 1e-3, "{}: {step}", m.label);
        for (k, d) in m.drift.iter().enumerate() {
            let want = (k + 1) as f64 * step;
            assert!(
                (d[0] - want).abs() <= 1e-9 * want.abs(),
                "{} cycle {}: {} vs {want}",
                m.label,
                k + 1,
                d[0]
            );
        }
    }
    // The term cannot move the optimum: the same E as without it.
    let (with, without) = (
        r.profile("contracting").unwrap(),
        r.profile("inertia").unwrap(),
    );
    assert!((with.objective - without.objective).abs() < 1e-9);
}

/// The pendulum: gravity makes `P′ ≠ 1` (every model off 1 by more than
/// 1e-3); the exact `P′` matches central differences to 1e-4 relative
/// wherever the map is smooth at the start; a model that settles sits on
/// the fixed point Newton's method finds (to 1e-9 rad) with `|P′| < 1`
/// there; and the contraction term lowers the variants' mean `P′²` and
/// their largest drift over the cycles, at a cost in E.
#[test]
fn the_pendulum_settles_or_wanders_and_the_term_contracts_it() {
    let dir = TempDir::new("cycles-pendulum");
    let r = run("cycles-pendulum", &[], &dir);
    let mut smooth = 0;
    let mut settled = 0;
    for p in &r.profiles {
        assert!(p.max_residual < 1e-9, "{}: {}", p.label, p.max_residual);
        for m in &p.models {
            assert!(m.exact);
            let (e, d) = (m.p_prime_start[0], m.p_prime_start_differenced[0]);
            if m.smooth {
                smooth += 1;
                assert!(
                    (e - d).abs() <= 1e-4 * (1.0 + d.abs()),
                    "{}: {e} vs {d}",
                    m.label
                );
            }
            if m.label != "nominal" {
                assert!((d - 1.0).abs() > 1e-3, "{} {}: {d}", p.label, m.label);
            }
            if m.behaviour == Behaviour::Settles {
                if let (Some(x), Some(slope)) = (&m.fixed_point_offset, &m.p_prime_fixed) {
                    settled += 1;
                    let last = m.drift.last().unwrap()[0];
                    assert!(
                        (x[0] - last).abs() < 1e-9,
                        "{}: {} vs {last}",
                        m.label,
                        x[0]
                    );
                    assert!(slope[0].abs() < 1.0, "{}: {}", m.label, slope[0]);
                }
            }
        }
    }
    assert!(smooth >= 10, "{smooth} smooth models");
    assert!(settled >= 3, "{settled} settled models");
    let (robust, contracting) = (
        r.profile("robust").unwrap(),
        r.profile("contracting").unwrap(),
    );
    assert!(contracting.contraction_term < 0.5 * robust.contraction_term);
    let worst = |p: &equifinal_cycles::ProfileResult| {
        p.models[1..]
            .iter()
            .map(ModelCycles::max_drift)
            .fold(0.0, f64::max)
    };
    assert!(
        worst(contracting) < worst(robust),
        "{} vs {}",
        worst(contracting),
        worst(robust)
    );
    let settles = |p: &equifinal_cycles::ProfileResult| {
        p.models[1..]
            .iter()
            .filter(|m| m.behaviour == Behaviour::Settles)
            .count()
    };
    assert!(settles(contracting) > settles(robust));
    assert!(contracting.objective > robust.objective);
}

/// The two-link arm: the shoulder's column of `P′` is exactly (1, 0) for
/// every model (the dynamics do not see the shoulder angle), the elbow's
/// diagonal entry is not 1 (configuration-dependent inertia, off by more
/// than 1e-3), and the exact `P′` matches central differences to 1e-4
/// relative where smooth. Every variant settles, the shoulder too: the
/// elbow comes to the mirror-symmetric orbit (its last arrival error is
/// minus its last drift, to 1e-9 rad), on which the back stroke undoes the
/// shoulder's forward step. The contraction term lowers C and the elbow's
/// `P′₂₂` of every variant, at a cost in E.
#[test]
fn the_two_link_arm_is_neutral_at_the_shoulder_only() {
    let dir = TempDir::new("cycles-arm2dof");
    let r = run("cycles-arm2dof", &[], &dir);
    for p in &r.profiles {
        assert!(p.max_residual < 1e-9, "{}: {}", p.label, p.max_residual);
        for m in &p.models {
            let d = &m.p_prime_start;
            assert_eq!((d[0], d[2]), (1.0, 0.0), "{} {}: {d:?}", p.label, m.label);
            assert!(
                (m.p_prime_start_differenced[3] - 1.0).abs() > 1e-3,
                "{} {}",
                p.label,
                m.label
            );
            if m.smooth {
                for (e, f) in d.iter().zip(&m.p_prime_start_differenced) {
                    assert!(
                        (e - f).abs() <= 1e-4 * (1.0 + f.abs()),
                        "{}: {e} vs {f}",
                        m.label
                    );
                }
            }
            if m.label != "nominal" {
                assert_eq!(m.behaviour, Behaviour::Settles, "{} {}", p.label, m.label);
                let (a, x) = (m.arrival_errors.last().unwrap(), m.drift.last().unwrap());
                assert!(
                    (a[1] + x[1]).abs() < 1e-9,
                    "{} {}: {a:?} {x:?}",
                    p.label,
                    m.label
                );
            } else {
                assert_eq!(m.behaviour, Behaviour::Cancels);
            }
        }
    }
    let (robust, contracting) = (
        r.profile("robust").unwrap(),
        r.profile("contracting").unwrap(),
    );
    assert!(contracting.contraction_term < robust.contraction_term);
    assert!(contracting.objective > robust.objective);
    for (a, b) in robust.models[1..].iter().zip(&contracting.models[1..]) {
        assert!(
            b.p_prime_start[3].abs() < a.p_prime_start[3].abs(),
            "{}: {} vs {}",
            a.label,
            b.p_prime_start[3],
            a.p_prime_start[3]
        );
    }
}

/// A profile stored by a `min_max` run is cycled with its own decision
/// vector; a stored recipe with another task is refused, the error naming
/// the results file and the profile's field; a back stroke naming no
/// earlier profile is refused, naming the field.
#[test]
fn stored_profiles_are_cycled_and_mismatches_refused() {
    let dir = TempDir::new("cycles-stored");
    let table2 = std::fs::read_to_string("experiments/table2.toml").unwrap();
    // Without the published rows, which name parameters this run drops.
    let table2 = table2
        .split("[[reference]]")
        .next()
        .unwrap()
        .replacen("starts = 150", "starts = 4", 1)
        .replacen(
            r#"parameters = ["coulomb_friction", "viscous_friction", "torque_friction", "inertia", "torque_constant"]"#,
            r#"parameters = ["inertia"]"#,
            1,
        )
        .replacen(r#"directions = ["minimise", "maximise"]"#, r#"directions = ["minimise"]"#, 1);
    let stored = dir.join("small.toml");
    let results = LoadedRecipe::from_text(&stored, table2.clone())
        .unwrap()
        .run(2, None, &())
        .unwrap();
    results.write_atomic(&dir.join("small.json")).unwrap();
    let case = results.case("inertia/minimise").unwrap();
    let head = table2.split("[study]").next().unwrap().to_string();
    let study = r#"[study]
type = "cycles"
cycles = 5
parameters = ["inertia"]
variations = [0.2]

[[study.profile]]
label = "stored"
results = "small.json"
case = "inertia/minimise"
"#;
    let cycles = dir.join("cycles.toml");
    let r = run_text(&cycles, format!("{head}{study}"), &dir);
    let p = r.profile("stored").unwrap();
    assert_eq!(p.z, case.z);
    assert_eq!(p.objective, case.objective);
    let m = model(&r, "stored", "inertia +20%");
    assert_eq!(m.p_prime_start, [1.0]);
    assert!(m.max_drift() < 1e-12);

    let other = format!("{head}{study}").replacen("goal = 1.0", "goal = 0.5", 1);
    let loaded = LoadedRecipe::from_text(&cycles, other).unwrap();
    let Err(e) = loaded.run_study(2, None, &Executor::new(), &(), None, &dir) else {
        panic!("a stored profile of another task was cycled");
    };
    let message = e.to_string();
    assert!(message.contains("small.json"), "{message}");
    assert!(message.contains("study.profile[0].results"), "{message}");
    assert!(message.contains("[task]"), "{message}");

    let bad = format!("{head}{study}back = \"nowhere\"\n");
    let e = LoadedRecipe::from_text(&cycles, bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("study.profile[0].back"), "{e}");
    assert!(e.contains("cycles.toml"), "{e}");
}

/// A task the negation does not bring back (the pendulum from 0 to 1 rad,
/// holding commands 0 and 0.57 A): the back stroke is a stored case of the
/// reversed task, used as it is. The nominal cycle closes (drift below 1e-9
/// rad over 50 cycles), the exact `P′` matches central differences to 1e-4
/// relative where smooth, and a settled variant sits on its fixed point
/// with `|P′| < 1` there.
#[test]
fn a_stored_back_stroke_of_the_reversed_task() {
    let dir = TempDir::new("cycles-reversed");
    let base = std::fs::read_to_string("experiments/pendulum.toml")
        .unwrap()
        .replacen("starts = 24", "starts = 3", 1)
        .replacen("refine = 2 ", "refine = 0 ", 1)
        .replacen(
            r#"parameters = ["coulomb_friction", "viscous_friction", "torque_friction", "inertia", "mass"]"#,
            r#"parameters = ["inertia"]"#,
            1,
        )
        .replacen(r#"directions = ["minimise", "maximise"]"#, r#"directions = ["minimise"]"#, 1);
    let reversed =
        base.replacen("start = 0.0 ", "start = 1.0 ", 1)
            .replacen("goal = 1.0 ", "goal = 0.0 ", 1);
    assert_ne!(base, reversed);
    for (name, text) in [("fwd", &base), ("rev", &reversed)] {
        let path = dir.join(format!("{name}.toml"));
        let results = LoadedRecipe::from_text(&path, text.clone())
            .unwrap()
            .run(2, None, &())
            .unwrap();
        results
            .write_atomic(&dir.join(format!("{name}.json")))
            .unwrap();
    }
    let head = base.split("[study]").next().unwrap();
    let study = r#"[study]
type = "cycles"
cycles = 50
parameters = ["inertia", "mass"]
variations = [-0.2, 0.2]

[[study.profile]]
label = "stored"
results = "fwd.json"
case = "inertia/minimise"
back_results = "rev.json"
back_case = "inertia/minimise"
"#;
    let r = run_text(&dir.join("cycles.toml"), format!("{head}{study}"), &dir);
    let p = r.profile("stored").unwrap();
    assert!(!p.back_negated);
    let nominal = model(&r, "stored", "nominal");
    assert!(nominal.max_drift() < 1e-9, "{}", nominal.max_drift());
    let mut settled = 0;
    for m in &p.models {
        assert!(m.exact);
        let (e, d) = (m.p_prime_start[0], m.p_prime_start_differenced[0]);
        if m.smooth {
            assert!(
                (e - d).abs() <= 1e-4 * (1.0 + d.abs()),
                "{}: {e} vs {d}",
                m.label
            );
        }
        if let (Behaviour::Settles, Some(x), Some(slope)) =
            (m.behaviour, &m.fixed_point_offset, &m.p_prime_fixed)
        {
            settled += 1;
            assert!(
                (x[0] - m.drift.last().unwrap()[0]).abs() < 1e-9,
                "{}",
                m.label
            );
            assert!(slope[0].abs() < 1.0, "{}", m.label);
        }
    }
    assert!(settled >= 1);
    // Swapping a stored back stroke for the forward task is refused.
    let wrong = format!("{head}{study}").replacen(
        r#"back_results = "rev.json""#,
        r#"back_results = "fwd.json""#,
        1,
    );
    let loaded = LoadedRecipe::from_text(&dir.join("cycles.toml"), wrong).unwrap();
    let Err(e) = loaded.run_study(2, None, &Executor::new(), &(), None, &dir) else {
        panic!("a back stroke of the forward task was accepted");
    };
    let e = e.to_string();
    assert!(
        e.contains("study.profile[0].back_results") && e.contains("[task]"),
        "{e}"
    );
}
