//! The paper's hardware experiment (Table IV) on the emulated rig: the grid
//! of three-set-point profiles, E on the rig against E of the model, and
//! the recipe's validation.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use equifinal_arm1dof::{Arm1Dof, Current};
use equifinal_core::{Plant, Signal, Task};
use equifinal_recipe::RecipeError;
use equifinal_rig::Measurement;
use equifinal_rig::grid::{
    LoadedTable4, Span, Table4Results, Table4Run, profiles, render_table, run_study,
};

fn recipe_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/table4.toml")
}

fn recipe() -> LoadedTable4 {
    LoadedTable4::load(&recipe_path()).expect("experiments/table4.toml loads")
}

/// The study of experiments/table4.toml, run once for every test here.
fn study() -> &'static Table4Run {
    static STUDY: OnceLock<Table4Run> = OnceLock::new();
    STUDY.get_or_init(|| {
        let _g = common::serial();
        let r = recipe();
        let grid = profiles(r.view()).expect("grid");
        let started = std::time::Instant::now();
        let s = run_study(r.view(), &grid, &mut |_: usize, _: usize, _: &str| {}).expect("study");
        eprintln!(
            "{}study: {} replays in {:.1} s ({} attempts)",
            render_table(&s.results),
            s.measurements.len(),
            started.elapsed().as_secs_f64(),
            s.results
                .profiles
                .iter()
                .flat_map(|p| &p.parameters)
                .flat_map(|r| &r.replays)
                .map(|x| x.attempts)
                .sum::<u32>()
        );
        s
    })
}

/// The arm's end-of-stroke state for `profile`, simulated afresh.
fn end_of_stroke(profile: &[f64]) -> (f64, f64) {
    let o = Arm1Dof::default()
        .simulate(
            &Arm1Dof::default()
                .parameters()
                .iter()
                .map(|p| p.nominal)
                .collect::<Vec<_>>(),
            &Current::default(),
            &Signal::piecewise_constant(1.0, profile),
            &Task::default(),
        )
        .expect("simulates");
    (o.end_of_stroke.position[0], o.end_of_stroke.speed[0])
}

#[test]
fn the_grid_has_32_profiles_that_meet_the_nominal_constraints() {
    let r = recipe();
    let grid = profiles(r.view()).expect("grid");
    assert_eq!(grid.profiles.len(), 32);
    assert_eq!(grid.span, Span::Feasible);
    let feasible: Vec<_> = grid.feasible().collect();
    assert_eq!(
        feasible.len(),
        32,
        "span = feasible: every grid value has a profile"
    );
    for (g, z) in &feasible {
        assert_eq!(z.len(), 3);
        assert_eq!(z[0], g.first);
        assert!(z.iter().all(|u| u.abs() <= 2.0), "{z:?}");
        let (theta, omega) = end_of_stroke(z);
        assert!(
            (theta - 1.0).abs() <= 1e-9 && omega.abs() <= 1e-9,
            "profile {} {z:?}: θ(t_f) − goal = {:e}, ω(t_f) = {omega:e}",
            g.index,
            theta - 1.0
        );
        assert_eq!(g.solutions, 1, "one solution per grid value: {g:?}");
    }
    // The grid is increasing and its lower end is where the second set
    // point reaches the current limit; the upper end is the limit itself.
    assert!(grid.profiles.windows(2).all(|w| w[0].first < w[1].first));
    assert_eq!(grid.range.1, 2.0);
    let lowest = feasible[0].1;
    assert!((lowest[1] - 2.0).abs() < 1e-6, "{lowest:?}");
    assert_eq!(grid.scan_infeasible, Some(12));
}

#[test]
fn over_plus_minus_2_a_the_low_first_set_points_have_no_solution() {
    let r = recipe();
    let text = r
        .loaded
        .text
        .replace("span = \"feasible\"", "span = \"range\"");
    let r = LoadedTable4::from_text(&recipe_path(), text).expect("loads");
    let grid = profiles(r.view()).expect("grid");
    assert_eq!(grid.profiles.len(), 32);
    assert_eq!(grid.infeasible(), 12);
    let edge = recipe().study.lower.unwrap_or(-2.0);
    for g in &grid.profiles {
        match &g.profile {
            Some(z) => {
                let (theta, omega) = end_of_stroke(z);
                assert!((theta - 1.0).abs() <= 1e-9 && omega.abs() <= 1e-9);
            }
            None => {
                assert!(g.first < -0.548 && g.first >= edge, "{g:?}");
                assert!(g.beyond_limit >= 1, "a solution exists beyond ±2 A: {g:?}");
            }
        }
    }
}

#[test]
fn table_iv_on_the_emulated_rig_compensates_friction_not_inertia() {
    let r = &study().results;
    let mu = r.row("coulomb_friction").expect("μc row");
    let j = r.row("inertia").expect("J row");
    // As in the paper: the Coulomb friction's error can be made nearly zero
    // (f near 1, E_min well below the allowable 0.025 rad) ...
    assert!(mu.rig.f >= 0.9, "f(μc) = {}", mu.rig.f);
    assert!(mu.rig.e_min < 0.025 / 5.0, "E_min(μc) = {}", mu.rig.e_min);
    // ... the inertia's cannot: f is far lower and E_min above the allowable error.
    assert!(
        mu.rig.f - j.rig.f >= 0.5,
        "f(μc) {} vs f(J) {}",
        mu.rig.f,
        j.rig.f
    );
    assert!(j.rig.e_min > 0.025, "E_min(J) = {}", j.rig.e_min);
    // The spread of E over the grid is larger for μc than for J (Section IV-B).
    assert!(mu.rig.e_max - mu.rig.e_min > j.rig.e_max - j.rig.e_min);
    // The rig's extreme profiles are extreme for the model too (neighbours
    // on the grid differ by less than the rig's error, so not necessarily
    // the very same profile).
    for row in [mu, j] {
        let model_at = |i: usize| r.run(i, &row.parameter).expect("run").e_model;
        assert!(model_at(row.rig.argmin) - row.model.e_min < 3e-3, "{row:?}");
        assert!(row.model.e_max - model_at(row.rig.argmax) < 3e-3, "{row:?}");
    }
    assert_eq!(r.profiles.len(), 32);
    assert_eq!(r.model_curve.len(), 161);
}

/// |E_rig − E_model| per profile, where the model is fed the set points as
/// the drive applied them (whole mA, at the drive's times), is bounded by
/// what the model lacks and the rig has:
///
/// - per replay, the encoder reads the motor side of the backlash (at most
///   b/2 from the joint) in whole counts (one count at the start and one at
///   the end, 2c in all): |measured − true joint| ≤ b/2 + 2c;
/// - the current loop's lag moves the true joint by λ from the model's
///   (computed here by running the emulator's arm offline on the applied
///   set points with and without the lag);
///
/// so each final position is off by at most e = b/2 + 2c + |λ|, each
/// difference from the nominal replay by 2e, and E (an RMS of those
/// differences) by at most 2·max e (triangle inequality): the tolerance is
/// b + 4c + 2·max|λ| = 1.23e-3 rad + 2·max|λ| (about 1.3e-3 … 2.2e-3 rad over the grid).
#[test]
fn the_emulated_rig_agrees_with_the_model_within_backlash_quantisation_and_lag() {
    let r = &study().results;
    let loaded = LoadedTable4::from_text(Path::new(&r.recipe_file), r.recipe_text.clone())
        .expect("embedded recipe");
    let b = r.backlash;
    let c = 1.0 / r.counts_per_rad;
    let sensor = 0.5 * b + 2.0 * c;
    let mut worst_ratio: f64 = 0.0;
    let mut worst_pure: f64 = 0.0;
    let (mut tol_lo, mut tol_hi) = (f64::INFINITY, 0.0f64);
    for p in &r.profiles {
        for run in &p.parameters {
            let mut lag_max: f64 = 0.0;
            for x in &run.replays {
                let (dc, dj) = if run.parameter == "inertia" {
                    (0.0, x.extra)
                } else {
                    (x.extra, 0.0)
                };
                let arm = loaded.view().arm_config(dc, dj, 0);
                let signal = common::signal_from(&x.applied);
                let lagged = common::emulated_rest(&arm, &signal);
                let unlagged = common::emulated_rest(
                    &equifinal_rig::emulator::ArmConfig {
                        current_lag: 0.0,
                        ..arm.clone()
                    },
                    &signal,
                );
                let lag = lagged - unlagged;
                lag_max = lag_max.max(lag.abs());
                assert!(
                    (x.final_position - x.true_position).abs() <= sensor,
                    "profile {} {} = {}: measured {} vs true {} (b/2 + 2 counts = {sensor:e})",
                    p.index,
                    run.parameter,
                    x.value,
                    x.final_position,
                    x.true_position
                );
                // The emulated arm is the exact model plus the lag.
                assert!(
                    (x.true_position - x.model_applied - lag).abs() < 1e-6,
                    "profile {} {} = {}: true {} vs model {} + lag {lag:e}",
                    p.index,
                    run.parameter,
                    x.value,
                    x.true_position,
                    x.model_applied
                );
            }
            let tolerance = 2.0 * (sensor + lag_max);
            tol_lo = tol_lo.min(tolerance);
            tol_hi = tol_hi.max(tolerance);
            let diff = (run.e_rig - run.e_model_applied).abs();
            assert!(
                diff <= tolerance,
                "profile {} {}: E_rig {} vs E_model(applied) {} (tolerance {tolerance:e})",
                p.index,
                run.parameter,
                run.e_rig,
                run.e_model_applied
            );
            worst_ratio = worst_ratio.max(diff / tolerance);
            worst_pure = worst_pure.max((run.e_rig - run.e_model).abs());
        }
    }
    eprintln!(
        "tolerance b + 4c + 2·max|λ| = {tol_lo:.2e} … {tol_hi:.2e} rad (b + 4c = {:.2e}); |E_rig − E_model(applied)| reaches {:.0} % of it; |E_rig − E_model(nominal timing, exact currents)| ≤ {worst_pure:.2e} rad",
        2.0 * sensor,
        100.0 * worst_ratio
    );
    // Against the pure model (nominal timing, exact currents) the set-point
    // rounding to whole mA and the host's timing (a set point later than
    // late_margin = 1 ms is rerun; the most sensitive profile moves ~7 mrad
    // per ms) add a little: Table IV's numbers stay within a few mrad.
    for row in &r.table {
        assert!((row.rig.e_min - row.model.e_min).abs() < 5e-3, "{row:?}");
        assert!((row.rig.e_max - row.model.e_max).abs() < 5e-3, "{row:?}");
    }
}

#[test]
fn the_results_and_the_extreme_profiles_measurements_are_written_atomically() {
    let s = study();
    let dir = std::env::temp_dir().join(format!("equifinal-table4-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let path = s.write(&dir).expect("written");
    assert_eq!(path, dir.join("table4.json"));
    let back = Table4Results::read(&path).expect("read back");
    assert!(common::json_close(
        &serde_json::to_value(&back).unwrap(),
        &serde_json::to_value(&s.results).unwrap()
    ));
    for row in &back.table {
        for (files, index) in row
            .measurements
            .iter()
            .zip([row.rig.argmin, row.rig.argmax])
        {
            assert_eq!(files.len(), row.values.len());
            let run = back.run(index, &row.parameter).expect("run");
            for (file, rep) in files.iter().zip(&run.replays) {
                let m = Measurement::read(&dir.join(file)).expect("measurement");
                assert!(m.completed);
                assert_eq!(m.final_position, Some(rep.final_position));
                assert_eq!(m.profile.len(), 3);
            }
        }
    }
    let leftovers = walk(&dir)
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(".tmp"))
        .count();
    assert_eq!(leftovers, 0, "no temporary file is left behind");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = vec![];
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// The recipe with `from` replaced by `to`, loaded; the error's text.
fn error_of(from: &str, to: &str) -> String {
    let text = recipe().loaded.text;
    assert!(text.contains(from), "{from:?} is in the recipe");
    let err = LoadedTable4::from_text(Path::new("t4.toml"), text.replacen(from, to, 1))
        .expect_err("refused");
    assert!(matches!(
        err,
        RecipeError::Invalid { .. } | RecipeError::Parse { .. }
    ));
    err.to_string()
}

#[test]
fn the_recipe_is_validated_strictly_naming_file_and_field() {
    for (from, to, wants) in [
        (
            "segments = 3",
            "segments = 10",
            "t4.toml: parameterisation.segments: 10",
        ),
        (
            "type = \"piecewise_constant\"\nsegments = 3",
            "type = \"spline\"\nknots = 2\ndegree = 1",
            "t4.toml: parameterisation.type: the rig replays set points",
        ),
        (
            "points = 32",
            "points = 1",
            "t4.toml: study.points: 1 must be at least 2",
        ),
        ("lower = -2.0", "lower = -3.0", "t4.toml: study.lower: -3 A"),
        (
            "name = \"coulomb_friction\"\nvalues",
            "name = \"viscous_friction\"\nvalues",
            "t4.toml: study.parameters[0].name: `viscous_friction`",
        ),
        (
            "values = [0.19, 0.22, 0.25]",
            "values = [0.20, 0.22, 0.25]",
            "t4.toml: study.parameters[0].values: [0.2, 0.22, 0.25] must hold the plant's nominal coulomb_friction = 0.19",
        ),
        (
            "values = [0.17, 0.19, 0.21]",
            "values = [0.17, 0.19, 0.19]",
            "t4.toml: study.parameters[1].values[2]: 0.19 is listed twice",
        ),
        (
            "attempts = 20",
            "attempts = 0",
            "t4.toml: study.rig.attempts: 0",
        ),
        (
            "clock = \"simulated\"",
            "clock = \"slow\"",
            "study.rig.clock: unknown variant `slow`, expected `simulated` or `fast`",
        ),
        (
            "backlash = 0.001",
            "backlash = -0.001",
            "t4.toml: study.rig.arm.backlash",
        ),
        (
            "sample_period = 0.02",
            "sample_period = 0.015",
            "study.rig.replay.sample_period",
        ),
        (
            "[study.rig.arm]",
            "[study.rig.arm]\ncoulomb_friction = 0.2",
            "unknown field `coulomb_friction`",
        ),
        (
            "type = \"current\"\nmax_current = 2.0",
            "type = \"voltage\"\nmax_voltage = 24.0",
            "t4.toml: actuator.type",
        ),
        (
            "parameter = \"inertia\"",
            "parameter = \"torque_constant\"",
            "reference[1].parameter",
        ),
    ] {
        let msg = error_of(from, to);
        assert!(msg.contains(wants), "{from} → {to}: {msg}");
        // Only a component's `type` names a plugin that may be missing.
        if !to.starts_with("type") {
            assert!(!msg.contains("not registered"), "{from} → {to}: {msg}");
        }
    }
}

/// The results without what the host's timing or the recipe's place
/// decides: the wall time, the attempts per replay (a reply timeout on the
/// wall clock reruns a replay, with the same outcome), and the recipe's
/// path and text (so that a comment in the recipe is no change).
fn bits(r: &Table4Results) -> serde_json::Value {
    let mut v = serde_json::to_value(r).expect("results serialise");
    let o = v.as_object_mut().expect("an object");
    for key in ["wall_time_s", "recipe_file", "recipe_text"] {
        o.remove(key).expect(key);
    }
    for profile in o["profiles"].as_array_mut().expect("profiles") {
        for parameter in profile["parameters"].as_array_mut().expect("parameters") {
            for replay in parameter["replays"].as_array_mut().expect("replays") {
                replay.as_object_mut().expect("a replay").remove("attempts");
            }
        }
    }
    v
}

/// A measurement without the link's wall-time statistics.
fn measured_bits(m: &Measurement) -> serde_json::Value {
    let mut v = serde_json::to_value(m).expect("measurement serialises");
    let link = v["link"].as_object_mut().expect("link statistics");
    link.remove("total_s").expect("total_s");
    link.remove("max_s").expect("max_s");
    v
}

/// The study of experiments/table4.toml on a grid of `points`, with
/// `clock = "simulated"` replaced by `clock`.
fn small_study(points: u32, clock: &str) -> Table4Run {
    let text = recipe()
        .loaded
        .text
        .replacen("points = 32", &format!("points = {points}"), 1)
        .replacen("clock = \"simulated\"", &format!("clock = \"{clock}\""), 1);
    let r = LoadedTable4::from_text(Path::new("t4.toml"), text).expect("loads");
    let grid = profiles(r.view()).expect("grid");
    let _g = common::serial();
    run_study(r.view(), &grid, &mut |_: usize, _: usize, _: &str| {}).expect("study")
}

#[test]
fn on_the_simulated_clock_the_study_repeats_bit_for_bit() {
    let (a, b) = (small_study(4, "simulated"), small_study(4, "simulated"));
    assert_eq!(bits(&a.results), bits(&b.results));
    assert_eq!(a.measurements.len(), 4 * 6);
    assert_eq!(
        a.measurements.keys().collect::<Vec<_>>(),
        b.measurements.keys().collect::<Vec<_>>()
    );
    for (key, m) in &a.measurements {
        assert_eq!(m.clock, "simulated");
        assert_eq!(
            measured_bits(m),
            measured_bits(&b.measurements[key]),
            "{key:?}"
        );
        // On time but for the clock's whole nanoseconds.
        assert!(
            m.setpoints.iter().all(|s| (0.0..1e-9).contains(&s.late_by)),
            "{key:?}"
        );
    }
    assert!(
        a.results.rig.contains("simulated clock"),
        "{}",
        a.results.rig
    );
}

/// The fast clock still runs the study: the model's side is the same, and
/// the rig's E differs from the simulated clock's by what a set point a
/// fraction of a millisecond late can move (within `late_margin`; 5e-3 rad,
/// as `table4_is_unchanged` allows between two runs on the fast clock).
#[test]
fn the_fast_clock_runs_the_same_study() {
    let (sim, fast) = (small_study(4, "simulated"), small_study(4, "fast"));
    assert!(
        fast.results.rig.contains("fast clock"),
        "{}",
        fast.results.rig
    );
    for (s, f) in sim.results.profiles.iter().zip(&fast.results.profiles) {
        assert_eq!(s.profile, f.profile);
        for (s, f) in s.parameters.iter().zip(&f.parameters) {
            assert_eq!(s.e_model, f.e_model);
            assert!(
                (s.e_rig - f.e_rig).abs() < 5e-3,
                "{} {} {}",
                s.parameter,
                s.e_rig,
                f.e_rig
            );
        }
    }
    assert!(fast.measurements.values().all(|m| m.clock == "fast"));
}

/// Table IV on the simulated clock is the run stored in
/// `tests/data/table4-simulated.json` bit for bit (timing aside, see
/// [`bits`]): every E, final position, applied set point and model curve.
/// A change that moves it on purpose renews the file, with the reason in
/// its commit:
///
/// ```text
/// equifinal run experiments/table4.toml --out /tmp/t4 &&
///     cp /tmp/t4/table4.json plugins/rig/tests/data/table4-simulated.json
/// ```
#[test]
fn table_iv_is_the_stored_run_bit_for_bit() {
    let stored = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/table4-simulated.json");
    let old = Table4Results::read(&stored).expect("the stored run reads");
    let new = &study().results;
    let (old, new) = (bits(&old), bits(new));
    for key in old.as_object().unwrap().keys() {
        assert_eq!(
            new[key], old[key],
            "table4.json: {key} differs from the stored run"
        );
    }
    assert_eq!(new, old);
}
