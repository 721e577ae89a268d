//! The summary table as Markdown.

use equifinal_recipe::Results;

use crate::joint::{error_unit, paren};

/// `v` with four significant digits: fixed-point down to 1e-4, scientific
/// (`1.234e-5`) below; `0` as `0`.
pub(crate) fn number(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-4..1e4).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        let s = format!("{v:.decimals$}");
        // Rounding may carry into a new digit (0.099995 → 0.1000): fine.
        s
    } else {
        format!("{v:.3e}")
    }
}

fn cell(v: Option<f64>) -> String {
    v.map(number).unwrap_or_else(|| "—".into())
}

/// A reference value exactly as the recipe gives it (shortest round trip).
fn reference_cell(v: Option<f64>) -> String {
    v.map(|x| format!("{x}")).unwrap_or_else(|| "—".into())
}

/// Renders `results`' summary table as a Markdown table: parameter group,
/// E minimised and maximised (in the joints' unit, e.g. rad, when they
/// share one) and f from this run, and the reference values beside when
/// the table has any (with their source below).
///
/// This run's numbers have four significant digits; reference values are
/// printed as the recipe gives them. A missing value is `—`. An empty
/// table (a sweep's results) gives a one-line note instead.
pub fn table_markdown(results: &Results) -> String {
    let rows = &results.table;
    if rows.is_empty() {
        return format!("*Recipe `{}` has no summary table.*\n", results.recipe_name);
    }
    let with_ref = rows.iter().any(|r| r.reference.is_some());
    let unit = paren(&error_unit(&results.joints));
    let mut out = format!("| parameter | E_min{unit} | E_max{unit} | f |");
    if with_ref {
        out += &format!(" ref. E_min{unit} | ref. E_max{unit} | ref. f |\n");
        out += "|---|---:|---:|---:|---:|---:|---:|\n";
    } else {
        out += "\n|---|---:|---:|---:|\n";
    }
    for r in rows {
        out += &format!(
            "| `{}` | {} | {} | {} |",
            r.parameter,
            cell(r.e_min),
            cell(r.e_max),
            cell(r.f)
        );
        if with_ref {
            let (a, b, f) = r
                .reference
                .as_ref()
                .map(|x| (x.e_min, x.e_max, x.f))
                .unwrap_or((None, None, None));
            out += &format!(
                " {} | {} | {} |",
                reference_cell(a),
                reference_cell(b),
                reference_cell(f)
            );
        }
        out += "\n";
    }
    if with_ref {
        let mut sources: Vec<&str> = rows
            .iter()
            .filter_map(|r| r.reference.as_ref())
            .map(|x| x.source.as_str())
            .filter(|s| !s.is_empty())
            .collect();
        sources.dedup();
        if !sources.is_empty() {
            out += &format!("\nReference values (ref.): {}.\n", sources.join("; "));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(number(0.1148759563726044), "0.1149");
        assert_eq!(number(0.0004843130491000619), "0.0004843");
        assert_eq!(number(0.9957840346718927), "0.9958");
        assert_eq!(number(1.5e-6), "1.500e-6");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(12.5), "12.50");
        assert_eq!(number(-0.25), "-0.2500");
        assert_eq!(number(f64::NAN), "—");
        for v in [0.123456, 3.3e-5, 0.0271, 0.5, 7.0e-9] {
            let back: f64 = number(v).parse().unwrap();
            assert!((back - v).abs() <= 5e-4 * v.abs(), "{v} → {back}");
        }
    }
}
