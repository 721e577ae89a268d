//! Table II's quality over seeds, not bits: `equifinal run
//! experiments/table2.toml --seed K` for K = 1…10, and for every printed
//! entry (E_min, E_max and f of each parameter) the best, median and worst
//! over the ten seeds. Each median, rounded to the digits the paper prints
//! (four decimals of E in rad, four of f), must equal [`MEDIANS`], the
//! medians this test measured when it was written.
//!
//! Bit-identity tests stay for refactors that mean to change nothing; a
//! change that rounds differently (a cheaper gradient, another QP, fewer
//! starts) is judged by this check instead. Run it in release:
//! `cargo test --release --test table2_seeds -- --nocapture` prints the
//! table the book shows (chapter "Reproducing the paper").

use std::process::Command;

/// The seeds every statistic is taken over.
const SEEDS: std::ops::RangeInclusive<u64> = 1..=10;

/// `(parameter, median E_min, median E_max, median f)` over [`SEEDS`], at
/// the paper's digits, as measured at commit 92a7fe5 (Table II is
/// unchanged since 7b53c9e).
const MEDIANS: [(&str, &str, &str, &str); 5] = [
    ("coulomb_friction", "0.0001", "0.1149", "0.9987"),
    ("viscous_friction", "0.0084", "0.0374", "0.7741"),
    ("torque_friction", "0.0006", "0.3969", "0.9984"),
    ("inertia", "0.1765", "0.2123", "0.1685"),
    ("torque_constant", "0.1376", "0.2701", "0.4907"),
];

/// Runs Table II at `seed` and returns its table: `(parameter, E_min, E_max, f)`.
fn table_at(seed: u64) -> Vec<(String, f64, f64, f64)> {
    let out = std::env::temp_dir().join(format!("equifinal-seeds-{}-{seed}", std::process::id()));
    let o = Command::new(env!("CARGO_BIN_EXE_equifinal"))
        .args([
            "run",
            "experiments/table2.toml",
            "--seed",
            &seed.to_string(),
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "seed {seed}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("table2.json")).unwrap();
    std::fs::remove_dir_all(&out).unwrap();
    let results: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        results["seed"].as_u64(),
        Some(seed),
        "the results embed the seed run"
    );
    results["table"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| {
            let x = |k: &str| r[k].as_f64().unwrap();
            (
                r["parameter"].as_str().unwrap().to_string(),
                x("e_min"),
                x("e_max"),
                x("f"),
            )
        })
        .collect()
}

fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

#[test]
fn table2_medians_over_seeds_hold_at_the_papers_digits() {
    let tables: Vec<_> = SEEDS.map(table_at).collect();
    println!("| parameter | entry | best | median | worst | median at 4 decimals |");
    println!("|---|---|---|---|---|---|");
    let mut wrong = vec![];
    for (name, want_lo, want_hi, want_f) in MEDIANS {
        let rows: Vec<_> = tables
            .iter()
            .map(|t| t.iter().find(|r| r.0 == name).unwrap())
            .collect();
        // (entry, values, larger is better, expected median)
        let entries = [
            (
                "E_min",
                rows.iter().map(|r| r.1).collect::<Vec<_>>(),
                false,
                want_lo,
            ),
            ("E_max", rows.iter().map(|r| r.2).collect(), true, want_hi),
            ("f", rows.iter().map(|r| r.3).collect(), true, want_f),
        ];
        for (entry, mut v, larger_better, want) in entries {
            v.sort_by(f64::total_cmp);
            let (lo, hi) = (v[0], v[v.len() - 1]);
            let (best, worst) = if larger_better { (hi, lo) } else { (lo, hi) };
            let m = median(&v);
            let rounded = format!("{m:.4}");
            println!("| {name} | {entry} | {best:.6} | {m:.6} | {worst:.6} | {rounded} |");
            if rounded != want {
                wrong.push(format!(
                    "{name} {entry}: median {m:.6} rounds to {rounded}, want {want}"
                ));
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}
