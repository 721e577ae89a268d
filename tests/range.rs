//! Between the samples: every `min_max` case reports the RMS and the worst
//! final-position error of its command over the continuous range its
//! samples span. Checked here against a brute-force re-simulation on a fine
//! grid (written apart from the report's adaptive quadrature), on Table II's
//! minimisers and on those of `experiments/table2-range.toml`, which
//! optimises the continuous RMS (the `range_rms` objective); and the claims
//! the book makes of them.

use std::process::Command;

use equifinal::arm1dof::{Arm1Dof, Current};
use equifinal::core::{Parameterisation, PiecewiseConstant, Plant, Task};

/// Runs `recipe` through the CLI and returns its results as JSON.
fn run(recipe: &str) -> serde_json::Value {
    let out = std::env::temp_dir().join(format!(
        "equifinal-range-{}-{}",
        std::process::id(),
        recipe.replace('/', "-")
    ));
    let o = Command::new(env!("CARGO_BIN_EXE_equifinal"))
        .args(["run", recipe, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("between the samples"), "{stdout}");
    let name = std::path::Path::new(recipe)
        .file_stem()
        .unwrap()
        .to_str()
        .unwrap();
    let text = std::fs::read_to_string(out.join(format!("{name}.json"))).unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn case<'a>(results: &'a serde_json::Value, name: &str) -> &'a serde_json::Value {
    results["cases"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no case {name}"))
}

/// The error `θ_rest − goal` of the case's command with `parameter`
/// changed by `c`, simulated directly by the plant.
fn error_at(case: &serde_json::Value, parameter: &str, c: f64) -> f64 {
    let plant = Arm1Dof::default();
    let params = plant.parameters();
    let mut values: Vec<f64> = params.iter().map(|p| p.nominal).collect();
    let i = params.iter().position(|p| p.name == parameter).unwrap();
    values[i] *= 1.0 + c;
    let z: Vec<f64> = serde_json::from_value(case["z"].clone()).unwrap();
    let task = Task::default();
    let mut signal = PiecewiseConstant { segments: z.len() }.signal(&z, task.stroke_time);
    signal.hold[0] = case["holding_command"][0].as_f64().unwrap();
    let out = plant
        .simulate(&values, &Current::default(), &signal, &task)
        .unwrap();
    out.rest_position[0] - task.goal[0]
}

/// The brute-force check: RMS by the trapezoid rule and the largest error
/// on `n` equal intervals.
fn grid(case: &serde_json::Value, parameter: &str, low: f64, high: f64, n: usize) -> (f64, f64) {
    let e: Vec<f64> = (0..=n)
        .map(|k| error_at(case, parameter, low + (high - low) * k as f64 / n as f64))
        .collect();
    let sq: f64 = e
        .windows(2)
        .map(|w| 0.5 * (w[0] * w[0] + w[1] * w[1]))
        .sum::<f64>()
        / n as f64;
    (sq.sqrt(), e.iter().fold(0.0f64, |m, x| m.max(x.abs())))
}

/// A case's one range report: (rms, worst, worst_at, low, high).
fn report(case: &serde_json::Value) -> (f64, f64, f64, f64, f64) {
    let r = &case["range"];
    assert_eq!(r.as_array().unwrap().len(), 1, "{}", case["name"]);
    let r = &r[0];
    assert_eq!(r["converged"], true, "{}", case["name"]);
    let x = |k: &str| r[k].as_f64().unwrap();
    (x("rms"), x("worst"), x("worst_at"), x("low"), x("high"))
}

#[test]
fn range_reports_agree_with_a_fine_grid_and_show_what_the_samples_miss() {
    let table2 = run("experiments/table2.toml");
    let ranged = run("experiments/table2-range.toml");
    for (results, label) in [(&table2, "rms"), (&ranged, "range_rms")] {
        for p in [
            "coulomb_friction",
            "viscous_friction",
            "torque_friction",
            "inertia",
            "torque_constant",
        ] {
            let c = case(results, &format!("{p}/minimise"));
            let (rms, worst, at, low, high) = report(c);
            assert_eq!((low, high), (-0.2, 0.2), "{label} {p}: the range");
            // 20 000 intervals, each re-simulated by the plant.
            let (grid_rms, grid_worst) = grid(c, p, low, high, 20_000);
            assert!(
                (rms - grid_rms).abs() <= 1e-4 * grid_rms,
                "{label} {p}: range RMS {rms} against the grid's {grid_rms}"
            );
            // The search is at least as good as the grid and reports a
            // real point.
            assert!(
                worst >= grid_worst * (1.0 - 1e-9),
                "{label} {p}: worst {worst} < grid {grid_worst}"
            );
            let there = error_at(c, p, at).abs();
            assert!(
                (there - worst).abs() <= 1e-12,
                "{label} {p}: worst {worst} at {at}: {there}"
            );
        }
    }
    // The book's comparison: E at the four samples, the range RMS and the
    // worst case of both minimisers of each parameter.
    let at_samples = |c: &serde_json::Value, p: &str| {
        let sq: f64 = [-0.2, -0.1, 0.1, 0.2]
            .iter()
            .map(|&x| error_at(c, p, x).powi(2))
            .sum();
        (sq / 4.0).sqrt()
    };
    eprintln!("| parameter | minimiser | E at the samples | E over the range | worst (at) |");
    eprintln!("|---|---|---|---|---|");
    for p in [
        "coulomb_friction",
        "viscous_friction",
        "torque_friction",
        "inertia",
        "torque_constant",
    ] {
        for (results, label) in [(&table2, "rms"), (&ranged, "range_rms")] {
            let c = case(results, &format!("{p}/minimise"));
            let (rms, worst, at, ..) = report(c);
            eprintln!(
                "| {p} | `{label}` | {:.6} | {rms:.6} | {worst:.6} ({:+.1} %) |",
                at_samples(c, p),
                100.0 * at
            );
        }
        // The samples' minimiser is the better at the samples (it is
        // fitted to them), the range's over the range, within 0.1 % (its
        // objective is a 24-node quadrature of the range RMS, and each is a
        // local search's best).
        let (c, r) = (
            case(&table2, &format!("{p}/minimise")),
            case(&ranged, &format!("{p}/minimise")),
        );
        assert!(
            at_samples(c, p) <= at_samples(r, p) * (1.0 + 1e-6),
            "{p}: at the samples"
        );
        assert!(
            report(r).0 <= report(c).0 * (1.0 + 1e-3),
            "{p}: over the range"
        );
    }
    // What the book says (Reproducing the paper, "Between the samples").
    let mu_c = case(&table2, "coulomb_friction/minimise");
    let (rms, worst, ..) = report(mu_c);
    let e = mu_c["objective"].as_f64().unwrap();
    assert!(
        worst > 8.0 * e,
        "μc: worst {worst} against E {e} at the samples"
    );
    assert!(rms > 2.5 * e, "μc: range RMS {rms} against E {e}");
    // Optimising the range halves μc's range RMS and lowers its worst case.
    let mu_c_ranged = case(&ranged, "coulomb_friction/minimise");
    let (rms_r, worst_r, ..) = report(mu_c_ranged);
    assert!(
        rms_r < 0.6 * rms,
        "μc: range_rms minimiser {rms_r} against rms's {rms}"
    );
    assert!(worst_r < worst, "μc: worst {worst_r} against {worst}");
}
