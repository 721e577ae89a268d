//! Fig. 8: the factor of improvement f of every parameter against a swept
//! task value, one panel per sweep.

use std::path::{Path, PathBuf};

use equifinal_recipe::{Results, SweepTable};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::render::{self, Drawn, Figure, LABEL, LEGEND, TICK, font, palette};
use crate::{Format, PlotError};

/// Size in pixels (width, height) of Fig. 8.
pub const FIG8_SIZE: (u32, u32) = (800, 660);

/// One panel: the sweep's field, and per parameter its `(value, f)` points
/// (infeasible values left out).
struct Panel {
    title: String,
    field: String,
    lines: Vec<(String, Vec<(f64, f64)>)>,
    infeasible: Vec<f64>,
}

struct Fig8 {
    panels: Vec<Panel>,
}

fn panel(letter: char, sweep: &SweepTable) -> Panel {
    let params: Vec<String> = sweep
        .points
        .first()
        .map(|p| p.table.iter().map(|r| r.parameter.clone()).collect())
        .unwrap_or_default();
    let lines = params
        .iter()
        .map(|name| {
            let pts = sweep
                .points
                .iter()
                .filter_map(|p| {
                    let row = p.table.iter().find(|r| &r.parameter == name)?;
                    row.f.map(|f| (p.value, f))
                })
                .collect();
            (name.clone(), pts)
        })
        .collect();
    let infeasible = sweep
        .points
        .iter()
        .filter(|p| p.table.iter().any(|r| !r.feasible))
        .map(|p| p.value)
        .collect();
    Panel {
        title: format!("({letter}) {}", sweep.field),
        field: sweep.field.clone(),
        lines,
        infeasible,
    }
}

/// The x axis of a panel with the swept values `xs`: their span padded by
/// 5 % of it on each side (where they are one value, by 5 % of its
/// magnitude, at least 0.05). A panel with no finite value gets `[0, 1]`:
/// plotters finds no end of ticks on an empty or infinite range.
fn x_range(xs: &[f64]) -> (f64, f64) {
    let (lo, hi) = xs
        .iter()
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    if lo > hi {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.05 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// Whether `sweep` has anything for Fig. 8 to show: a factor of
/// improvement, or an infeasible point. A sweep of minimisations alone
/// (`e_max` and `f` absent, as in the all-frictions recipes) has none.
pub(crate) fn has_data(sweep: &SweepTable) -> bool {
    sweep
        .points
        .iter()
        .flat_map(|p| &p.table)
        .any(|r| r.f.is_some() || !r.feasible)
}

/// A readable axis label for a swept field.
fn axis_label(field: &str) -> String {
    match field {
        "parameterisation.segments" => "number of set points N".into(),
        "task.goal" => "distance per stroke (rad)".into(),
        "task.stroke_time" => "time per stroke (s)".into(),
        "actuator.max_current" => "maximum current I_max (A)".into(),
        "actuator.max_voltage" => "maximum voltage V_max (V)".into(),
        other => other.into(),
    }
}

impl Figure for Fig8 {
    fn size(&self) -> (u32, u32) {
        FIG8_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let cells = root.split_evenly((2, 2));
        for (area, p) in cells.iter().zip(&self.panels) {
            let xs: Vec<f64> = p
                .lines
                .iter()
                .flat_map(|(_, pts)| pts.iter().map(|q| q.0))
                .chain(p.infeasible.iter().copied())
                .collect();
            let (lo, hi) = x_range(&xs);
            let mut chart = ChartBuilder::on(area)
                .caption(&p.title, font(LABEL))
                .margin(8)
                .x_label_area_size(40)
                .y_label_area_size(48)
                .build_cartesian_2d(lo..hi, -0.05f64..1.05)
                .drawn()?;
            chart
                .configure_mesh()
                .x_desc(axis_label(&p.field))
                .y_desc("factor of improvement f")
                .label_style(font(TICK))
                .axis_desc_style(font(LABEL))
                .light_line_style(RGBColor(235, 235, 235))
                .draw()
                .drawn()?;
            for (i, (name, pts)) in p.lines.iter().enumerate() {
                let c = palette(i);
                chart
                    .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                    .drawn()?
                    .label(name.clone())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2))
                    });
                chart
                    .draw_series(pts.iter().map(|&q| Circle::new(q, 3, c.filled())))
                    .drawn()?;
            }
            if !p.infeasible.is_empty() {
                chart
                    .draw_series(
                        p.infeasible
                            .iter()
                            .map(|&x| Cross::new((x, 0.0), 5, BLACK.stroke_width(2))),
                    )
                    .drawn()?
                    .label("infeasible")
                    .legend(|(x, y)| Cross::new((x + 9, y), 4, BLACK.stroke_width(2)));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .label_font(font(LEGEND - 2))
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(200, 200, 200))
                .draw()
                .drawn()?;
        }
        Ok(())
    }
}

/// Draws Fig. 8 from up to four sweep results (panels a–d in the order
/// given) into `out` (extension added) and returns the file.
///
/// # Errors
/// If a results file holds no sweep, or the file cannot be written.
pub fn fig8(sweeps: &[&Results], out: &Path, format: Format) -> Result<PathBuf, PlotError> {
    let mut panels = Vec::new();
    for (i, r) in sweeps.iter().take(4).enumerate() {
        let sweep = r.sweep.as_ref().ok_or_else(|| PlotError::NoData {
            figure: "fig8",
            message: format!("results of recipe `{}` hold no sweep", r.recipe_name),
        })?;
        panels.push(panel((b'a' + i as u8) as char, sweep));
    }
    render::render(&Fig8 { panels }, out, format)
}

#[cfg(test)]
mod tests {
    use super::x_range;

    #[test]
    fn the_x_axis_is_finite_and_open_whatever_the_values() {
        assert_eq!(x_range(&[]), (0.0, 1.0));
        assert_eq!(x_range(&[f64::NAN, f64::INFINITY]), (0.0, 1.0));
        let (lo, hi) = x_range(&[10.0, 40.0, 20.0]);
        assert!((lo - 8.5).abs() < 1e-12 && (hi - 41.5).abs() < 1e-12);
        let (lo, hi) = x_range(&[20.0]);
        assert!((lo - 19.0).abs() < 1e-12 && (hi - 21.0).abs() < 1e-12);
        let (lo, hi) = x_range(&[0.0]);
        assert!(lo < 0.0 && hi > 0.0);
    }
}
