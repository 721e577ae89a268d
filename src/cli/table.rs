//! Plain-text tables of a results file.

use std::fmt::Write;

use crate::recipe::{Results, SweepTable, TableRow};

/// The width of a name column: its longest entry, at least 4.
fn column_width(lengths: impl Iterator<Item = usize>) -> usize {
    lengths.max().unwrap_or(4).max(4)
}

fn num(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), |x| format!("{x:.6}"))
}

/// The summary table(s): parameter, E_min, E_max, f, and the reference
/// beside; for a sweep, f per parameter at every value.
pub fn render(results: &Results) -> String {
    if let Some(sweep) = &results.sweep {
        return render_sweep(sweep);
    }
    render_rows(&results.table, &error_unit(results))
}

/// The unit of E: the joints' position unit if they share one, else none.
fn error_unit(results: &Results) -> String {
    let mut units = results.joints.iter().map(|j| j.unit.as_str());
    match units.next() {
        Some(first) if units.all(|u| u == first) => first.to_string(),
        _ => String::new(),
    }
}

fn render_sweep(sweep: &SweepTable) -> String {
    let mut s = String::new();
    let params: Vec<&str> = sweep
        .points
        .first()
        .map(|p| p.table.iter().map(|r| r.parameter.as_str()).collect())
        .unwrap_or_default();
    // f needs both directions; a sweep of one direction shows its E.
    let rows = || sweep.points.iter().flat_map(|p| &p.table);
    let (what, cell): (&str, fn(&TableRow) -> String) = if rows().any(|r| r.f.is_some()) {
        ("f", f_cell)
    } else if rows().any(|r| r.e_min.is_some()) {
        ("E_min", |r| e_cell(r, r.e_min))
    } else {
        ("E_max", |r| e_cell(r, r.e_max))
    };
    let _ = write!(s, "{what} by {:<20}", sweep.field);
    let pad = what.len() + 4;
    for p in &params {
        let _ = write!(s, "  {:>16}", p);
    }
    s.push('\n');
    for point in &sweep.points {
        let _ = write!(s, "{:pad$}{:<20}", "", point.text);
        for row in &point.table {
            let _ = write!(s, "  {:>16}", cell(row));
        }
        s.push('\n');
    }
    s
}

/// An E to six decimals, `infeasible` when its case found no feasible command.
fn e_cell(row: &TableRow, e: Option<f64>) -> String {
    match e {
        Some(e) if row.feasible => format!("{e:.6}"),
        _ if !row.feasible => "infeasible".into(),
        _ => "—".into(),
    }
}

fn render_rows(table: &[TableRow], unit: &str) -> String {
    let mut s = String::new();
    let has_ref = table.iter().any(|r| r.reference.is_some());
    let source = table
        .iter()
        .find_map(|r| r.reference.as_ref().map(|x| x.source.clone()))
        .unwrap_or_default();
    let w = table
        .iter()
        .map(|r| r.parameter.len())
        .max()
        .unwrap_or(9)
        .max(9);
    let (lo, hi) = if unit.is_empty() {
        ("E_min".to_string(), "E_max".to_string())
    } else {
        (format!("E_min/{unit}"), format!("E_max/{unit}"))
    };
    let _ = write!(s, "{:<w$}  {:>10}  {:>10}  {:>8}", "parameter", lo, hi, "f");
    if has_ref {
        let _ = write!(
            s,
            "  |  {:>10}  {:>10}  {:>8}  ({source})",
            "ref E_min", "ref E_max", "ref f"
        );
    }
    s.push('\n');
    for row in table {
        let _ = write!(
            s,
            "{:<w$}  {:>10}  {:>10}  {:>8}",
            row.parameter,
            num(row.e_min),
            num(row.e_max),
            f_cell(row)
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

/// What each case's command does between the samples, for the cases that
/// have range reports: the objective's E (at the samples, for `rms`) beside
/// the RMS and the worst error
/// over the continuous range they span (empty if no case has one).
pub fn between_samples(results: &Results) -> String {
    let mut s = String::new();
    let rows: Vec<_> = results
        .cases
        .iter()
        .flat_map(|c| c.range.iter().map(move |r| (c, r)))
        .collect();
    if rows.is_empty() {
        return s;
    }
    let several = results.cases.iter().any(|c| c.range.len() > 1);
    let label = |c: &crate::recipe::CaseResult, r: &equifinal_core::RangeReport| {
        if several {
            format!("{} ({})", c.name, r.parameter)
        } else {
            c.name.clone()
        }
    };
    let w = column_width(rows.iter().map(|(c, r)| label(c, r).len()));
    let _ = writeln!(
        s,
        "\n{:<w$}  {:>10}  {:>10}  {:>10}  {:>9}  between the samples",
        "case", "E", "E range", "worst", "at"
    );
    for (c, r) in rows {
        let cell = |x: Option<f64>| x.map_or_else(|| "failed".to_string(), |x| format!("{x:.6}"));
        let _ = write!(
            s,
            "{:<w$}  {:>10.6}  {:>10}  {:>10}  {:>+8.2}%",
            label(c, r),
            c.objective,
            cell(r.rms),
            cell(r.worst),
            100.0 * r.worst_at
        );
        if let Some(f) = &r.failure {
            let _ = write!(s, "  ({f})");
        } else if !r.converged {
            let _ = write!(
                s,
                "  (quadrature not converged in {} simulations)",
                r.simulations
            );
        }
        s.push('\n');
    }
    s
}

/// Whether each case's search converged: its certificate (the best
/// start's status, the first-order optimality measured at the returned
/// point, the bounds it holds, how many starts reached the best value),
/// with a note where one start alone found it (empty if no case has one).
pub fn convergence(results: &Results) -> String {
    let mut s = String::new();
    let rows: Vec<_> = results
        .cases
        .iter()
        .filter_map(|c| c.certificate.as_ref().map(|k| (c, k)))
        .collect();
    if rows.is_empty() {
        return s;
    }
    let w = column_width(rows.iter().map(|(c, _)| c.name.len()));
    let _ = writeln!(
        s,
        "\n{:<w$}  {:<15}  {:>12}  {:>9}  {:>6}  {:>8}  convergence",
        "case", "best start", "stationarity", "sampled", "bounds", "at best"
    );
    for (c, k) in rows {
        let status = serde_json::to_value(&k.status)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_else(|| format!("{:?}", k.status));
        let measure = |x: f64| {
            if x.is_finite() {
                format!("{x:.1e}")
            } else {
                "—".to_string()
            }
        };
        let _ = write!(
            s,
            "{:<w$}  {:<15}  {:>12}  {:>9}  {:>6}  {:>8}",
            c.name,
            status,
            measure(k.stationarity),
            measure(k.sampled_stationarity),
            k.bounds_held,
            format!("{}/{}", k.agreeing_starts, k.starts)
        );
        if k.single_start() {
            let _ = write!(s, "  (one start alone found it)");
        }
        if let Some(from) = &c.continued_from {
            let point = from.split('/').next().unwrap_or(from);
            let _ = write!(s, "  (started from {point})");
        }
        s.push('\n');
    }
    s
}

/// The cases whose models move faster than the plant's model is trusted
/// at (its friction law turning negative, [`equifinal_core::speed_report`]):
/// their E is a property of the extrapolated model, not of the arm (empty
/// if no case leaves it).
pub fn beyond_trusted_speed(results: &Results) -> String {
    let mut s = String::new();
    let rows: Vec<_> = results
        .cases
        .iter()
        .filter_map(|c| c.speed.as_ref().filter(|r| r.beyond()).map(|r| (c, r)))
        .collect();
    if rows.is_empty() {
        return s;
    }
    let w = column_width(rows.iter().map(|(c, _)| c.name.len()));
    let _ = writeln!(
        s,
        "\n{:<w$}  {:>20}  {:>14}  {:>7}  beyond the trusted speed",
        "case", "fastest", "× trusted", "models"
    );
    let unit = error_unit(results);
    for (c, r) in rows {
        let cell = |v: &[f64], digits: usize| {
            v.iter()
                .map(|x| format!("{x:.digits$}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            s,
            "{:<w$}  {:>20}  {:>14}  {:>7}",
            c.name,
            format!("{} {unit}/s", cell(&r.max_speed, 2)),
            cell(&r.max_ratio, 2),
            format!("{}/{}", r.models_beyond, r.models)
        );
    }
    s
}

/// Per-case timing and work: wall time (each case's own, start to end;
/// cases overlap), evaluations, best start.
pub fn timing(results: &Results) -> String {
    let mut s = String::new();
    let w = column_width(results.cases.iter().map(|c| c.name.len()));
    let _ = writeln!(
        s,
        "\n{:<w$}  {:>9}  {:>11}  {:>14}  {:>11}  {:>6}  {:>10}",
        "case", "wall/s", "value evals", "gradient evals", "simulations", "best", "residual"
    );
    for c in &results.cases {
        let sims = c
            .solver
            .simulations
            .map_or_else(|| "—".to_string(), |n| n.to_string());
        let _ = writeln!(
            s,
            "{:<w$}  {:>9.3}  {:>11}  {:>14}  {:>11}  {:>6}  {:>10.1e}",
            c.name,
            c.wall_time_s,
            c.solver.value_evaluations,
            c.solver.gradient_evaluations,
            sims,
            c.solver.best_start,
            c.nominal.max_residual
        );
    }
    let sum = |f: fn(&crate::recipe::CaseResult) -> u64| results.cases.iter().map(f).sum::<u64>();
    // Cases run side by side, so their wall times overlap: the run's own
    // is on the line below.
    let _ = writeln!(
        s,
        "{:<w$}  {:>9}  {:>11}  {:>14}  {:>11}",
        "all cases",
        "",
        sum(|c| c.solver.value_evaluations as u64),
        sum(|c| c.solver.gradient_evaluations as u64),
        sum(|c| c.solver.simulations.unwrap_or(0)),
    );
    let infeasible: Vec<&str> = results
        .cases
        .iter()
        .filter(|c| !c.feasible)
        .map(|c| c.name.as_str())
        .collect();
    let _ = writeln!(
        s,
        "total {:.3} s on {} threads{}",
        results.timing.total_wall_s,
        results.timing.threads,
        if infeasible.is_empty() {
            String::new()
        } else {
            format!(
                "; {} infeasible (no command met the nominal constraints): {}",
                infeasible.len(),
                infeasible.join(", ")
            )
        }
    );
    s
}

/// `f` to four decimals, `infeasible` when a case found no feasible command.
fn f_cell(row: &TableRow) -> String {
    match row.f {
        Some(f) => format!("{f:.4}"),
        None if !row.feasible => "infeasible".into(),
        None => "—".into(),
    }
}
