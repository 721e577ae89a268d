//! Plain-text tables of a results file.

use std::fmt::Write;

use equifinal::recipe::Results;

fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), |x| format!("{x:.6}"))
}

/// The summary table: parameter, E_min, E_max, f, and the reference beside.
pub fn render(results: &Results) -> String {
    let mut s = String::new();
    let has_ref = results.table.iter().any(|r| r.reference.is_some());
    let source = results
        .table
        .iter()
        .find_map(|r| r.reference.as_ref().map(|x| x.source.clone()))
        .unwrap_or_default();
    let w = results
        .table
        .iter()
        .map(|r| r.parameter.len())
        .max()
        .unwrap_or(9)
        .max(9);
    let _ = write!(
        s,
        "{:<w$}  {:>10}  {:>10}  {:>8}",
        "parameter", "E_min/rad", "E_max/rad", "f"
    );
    if has_ref {
        let _ = write!(
            s,
            "  |  {:>10}  {:>10}  {:>8}  ({source})",
            "ref E_min", "ref E_max", "ref f"
        );
    }
    s.push('\n');
    for row in &results.table {
        let _ = write!(
            s,
            "{:<w$}  {:>10}  {:>10}  {:>8}",
            row.parameter,
            num(row.e_min),
            num(row.e_max),
            row.f.map_or("—".into(), |f| format!("{f:.4}"))
        );
        if let Some(r) = &row.reference {
            let _ = write!(
                s,
                "  |  {:>10}  {:>10}  {:>8}",
                r.e_min.map_or("—".into(), |x| format!("{x}")),
                r.e_max.map_or("—".into(), |x| format!("{x}")),
                r.f.map_or("—".into(), |x| format!("{x}"))
            );
        }
        s.push('\n');
    }
    s
}

/// Per-case timing and work: wall time, evaluations, best start.
pub fn timing(results: &Results) -> String {
    let mut s = String::new();
    let w = results
        .cases
        .iter()
        .map(|c| c.name.len())
        .max()
        .unwrap_or(4)
        .max(4);
    let _ = writeln!(
        s,
        "\n{:<w$}  {:>9}  {:>11}  {:>10}  {:>6}  {:>10}",
        "case", "wall/s", "evaluations", "gradients", "best", "residual"
    );
    for c in &results.cases {
        let _ = writeln!(
            s,
            "{:<w$}  {:>9.3}  {:>11}  {:>10}  {:>6}  {:>10.1e}",
            c.name,
            c.wall_time_s,
            c.solver.evaluations,
            c.solver.gradient_evaluations,
            c.solver.best_start,
            c.nominal.max_residual
        );
    }
    let _ = writeln!(
        s,
        "total {:.3} s on {} threads",
        results.timing.total_wall_s, results.timing.threads
    );
    s
}
