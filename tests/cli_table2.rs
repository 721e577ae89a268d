//! The README's main command: `equifinal run experiments/table2.toml` meets
//! the Table II targets, and the f column it prints is the results file's.

use std::process::Command;

/// `(parameter, E_min must be ≤, E_max must be ≥)`, rad: values an
/// independent implementation of the same model reached.
const TARGETS: [(&str, f64, f64); 5] = [
    ("coulomb_friction", 0.000149, 0.1148),
    ("viscous_friction", 0.00847, 0.0363),
    ("torque_friction", 0.000639, 0.3968),
    ("inertia", 0.1766, 0.2122),
    ("torque_constant", 0.1376, 0.2700),
];

#[test]
fn table2_from_the_cli_meets_the_targets_and_prints_the_file_s_f() {
    let out = std::env::temp_dir().join(format!("equifinal-cli-table2-{}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_equifinal"))
        .args([
            "run",
            "experiments/table2.toml",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("table2.json")).unwrap()).unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    for case in results["cases"].as_array().unwrap() {
        let r = case["nominal"]["max_residual"].as_f64().unwrap();
        assert!(r <= 1e-9, "{}: nominal residual {r:e}", case["name"]);
    }
    for (name, e_min, e_max) in TARGETS {
        let row = results["table"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["parameter"] == name)
            .unwrap();
        let (lo, hi, f) = (
            row["e_min"].as_f64().unwrap(),
            row["e_max"].as_f64().unwrap(),
            row["f"].as_f64().unwrap(),
        );
        assert!(lo <= e_min, "{name}: E_min {lo} > {e_min}");
        assert!(hi >= e_max, "{name}: E_max {hi} < {e_max}");
        let line = stdout
            .lines()
            .find(|l| l.starts_with(name))
            .unwrap_or_else(|| panic!("no row for {name} in:\n{stdout}"));
        let printed: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(printed[3], format!("{f:.4}"), "{name}: printed f vs file");
        assert_eq!(
            printed[1],
            format!("{lo:.6}"),
            "{name}: printed E_min vs file"
        );
    }
}
