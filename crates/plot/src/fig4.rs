//! Fig. 4: for each parameter, the range of E from minimised to maximised.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use equifinal_recipe::{LoadedRecipe, Results};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::joint::{error_unit, paren, with_unit};
use crate::render::{self, ALLOW, Drawn, Figure, LABEL, LEGEND, TICK, bold, font, short};
use crate::{ALLOWABLE_ERROR, Format, PlotError, fig4_size};

/// Colour of this run's bars.
const BAR: RGBColor = RGBColor(40, 100, 180);
/// Colour of the reference bars.
const REFERENCE: RGBColor = RGBColor(165, 165, 165);
/// Smallest error the log axis shows (in E's unit); smaller values sit on
/// the axis.
const FLOOR: f64 = 1e-6;

/// One parameter group's bar.
struct Row {
    label: String,
    e_min: Option<f64>,
    e_max: Option<f64>,
    f: Option<f64>,
    reference: Option<(Option<f64>, Option<f64>)>,
}

/// Everything Fig. 4 shows, taken from a results file's summary table.
pub(crate) struct Fig4 {
    title: String,
    rows: Vec<Row>,
    source: String,
    /// E's unit: the joints' shared position unit, or empty.
    unit: String,
}

/// `name` with its plant symbol when known: `μc  coulomb friction`.
fn row_label(group: &str, symbols: &HashMap<String, String>) -> String {
    let names: Vec<&str> = group.split('+').collect();
    let words = names.join(" + ").replace('_', " ");
    let syms: Option<Vec<&str>> = names
        .iter()
        .map(|n| symbols.get(*n).map(String::as_str))
        .collect();
    match syms {
        Some(s) if names.len() == 1 => format!("{}\u{2002}{words}", s[0]),
        Some(s) => format!("{} together", s.join(" + ")),
        None => words,
    }
}

/// Parameter symbols from the embedded recipe, or none if it cannot be
/// rebuilt (then rows show names only).
fn symbols(results: &Results) -> HashMap<String, String> {
    LoadedRecipe::from_text(Path::new(&results.recipe_file), results.recipe_text.clone())
        .map(|l| {
            l.recipe
                .plant
                .parameters()
                .into_iter()
                .map(|p| (p.name, p.symbol))
                .collect()
        })
        .unwrap_or_default()
}

/// Bounds of the log axis: every positive value of `v` with room beside it
/// (a factor 4 below, 3 above), no lower than [`FLOOR`].
pub(crate) fn log_range(v: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = render::extent(v.into_iter().filter(|x| *x > 0.0));
    if hi <= 0.0 {
        return (1e-4, 1.0);
    }
    // Room for the value labels beside the bars' ends.
    let lo = (lo / 4.0).max(FLOOR);
    let hi = hi * 3.0;
    (lo, if hi > lo { hi } else { lo * 10.0 })
}

/// A log-axis tick: `1`, `0.1`, `0.01`, …, `1e−5` below a millionth.
fn log_tick(v: f64) -> String {
    let e = v.log10().round();
    if (v.log10() - e).abs() > 1e-6 {
        return String::new();
    }
    if e >= 0.0 {
        format!("{}", 10f64.powi(e as i32))
    } else if e >= -4.0 {
        format!("{:.*}", (-e) as usize, v)
    } else {
        format!("1e{}", e as i32).replace('-', "−")
    }
}

impl Fig4 {
    /// Collects the bars of `results`' summary table.
    pub fn compute(results: &Results) -> Result<Self, PlotError> {
        if results.table.is_empty() {
            return Err(PlotError::NoData {
                figure: "fig4",
                message: format!(
                    "results of recipe `{}` have no summary table (a sweep?)",
                    results.recipe_name
                ),
            });
        }
        let symbols = symbols(results);
        let rows = results
            .table
            .iter()
            .map(|r| Row {
                label: row_label(&r.parameter, &symbols),
                e_min: r.e_min,
                e_max: r.e_max,
                f: r.f,
                reference: r.reference.as_ref().map(|x| (x.e_min, x.e_max)),
            })
            .collect();
        let source = results
            .table
            .iter()
            .filter_map(|r| r.reference.as_ref())
            .map(|x| x.source.clone())
            .find(|s| !s.is_empty())
            .unwrap_or_else(|| "reference".into());
        Ok(Fig4 {
            title: format!(
                "Recipe {}: E minimised to E maximised per parameter",
                results.recipe_name
            ),
            rows,
            source,
            unit: error_unit(&results.joints),
        })
    }

    /// The allowable error to draw: the paper's, in rad, only when E is
    /// in rad too.
    fn allowable(&self) -> Option<f64> {
        (self.unit == "rad").then_some(ALLOWABLE_ERROR)
    }

    fn has_reference(&self) -> bool {
        self.rows.iter().any(|r| r.reference.is_some())
    }

    /// Draws the legend strip: this run, the reference, the allowable error.
    fn legend<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let style = font(LEGEND).pos(Pos::new(HPos::Left, VPos::Center));
        let y = 12;
        let mut x = 90;
        let mut item = |swatch: &dyn Fn(i32) -> Result<(), String>, text: &str, width: i32| {
            swatch(x)?;
            area.draw(&Text::new(text.to_string(), (x + 26, y), style.clone()))
                .drawn()?;
            x += width;
            Ok::<(), String>(())
        };
        item(
            &|x| {
                area.draw(&Rectangle::new([(x, y - 6), (x + 20, y + 6)], BAR.filled()))
                    .drawn()
            },
            "this run: E minimised → E maximised",
            290,
        )?;
        if self.has_reference() {
            item(
                &|x| {
                    area.draw(&Rectangle::new(
                        [(x, y - 4), (x + 20, y + 4)],
                        REFERENCE.filled(),
                    ))
                    .drawn()
                },
                &self.source,
                160,
            )?;
        }
        if let Some(allowable) = self.allowable() {
            item(
                &|x| {
                    area.draw(&PathElement::new(
                        vec![(x + 10, y - 8), (x + 10, y + 8)],
                        ALLOW.stroke_width(2),
                    ))
                    .drawn()
                },
                &format!(
                    "allowable error {}",
                    with_unit(&render::tick(allowable), &self.unit)
                ),
                200,
            )?;
        }
        Ok(())
    }
}

impl Figure for Fig4 {
    fn size(&self) -> (u32, u32) {
        fig4_size(self.rows.len())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (head, body) = root.split_vertically(30);
        head.titled(&self.title, bold(16)).drawn()?;
        let (strip, plot) = body.split_vertically(28);
        self.legend(&strip)?;

        let n = self.rows.len();
        let values = self
            .rows
            .iter()
            .flat_map(|r| {
                let (a, b) = r.reference.unwrap_or((None, None));
                [r.e_min, r.e_max, a, b]
            })
            .flatten()
            .chain(self.allowable());
        let (lo, hi) = log_range(values);
        let clamp = |v: f64| v.clamp(lo, hi);
        // Row k sits at y = n − 1 − k so the table's first row is on top.
        let ys: Vec<f64> = (0..n).map(|k| (n - 1 - k) as f64).collect();
        let labels: Vec<String> = self.rows.iter().map(|r| r.label.clone()).collect();
        let widest = labels
            .iter()
            .map(|l| plot.estimate_text_size(l, &font(LABEL)).map(|s| s.0))
            .collect::<Result<Vec<u32>, _>>()
            .drawn()?
            .into_iter()
            .max()
            .unwrap_or(0);
        let label_area = (widest + 20).clamp(100, plot.dim_in_pixel().0 * 2 / 5);
        let mut chart = ChartBuilder::on(&plot)
            .margin_top(4)
            .margin_left(8)
            .margin_right(80)
            .x_label_area_size(46)
            .y_label_area_size(label_area)
            .build_cartesian_2d((lo..hi).log_scale(), -0.6..(n as f64 - 0.4))
            .drawn()?;
        chart
            .configure_mesh()
            .x_desc(format!(
                "final-position error E{}, log scale",
                paren(&self.unit)
            ))
            .label_style(font(TICK))
            .axis_desc_style(font(LABEL))
            .x_label_formatter(&|v| log_tick(*v))
            .y_label_formatter(&|_| String::new())
            .disable_y_mesh()
            .y_labels(0)
            .bold_line_style(RGBColor(228, 228, 228))
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK)
            .draw()
            .drawn()?;

        let base = plot.get_base_pixel();
        let left = chart.plotting_area().get_pixel_range().0.start - base.0;
        for (label, &y) in labels.iter().zip(&ys) {
            let at = chart.backend_coord(&(lo, y));
            plot.draw(&Text::new(
                label.clone(),
                (left - 10, at.1 - base.1),
                font(LABEL).pos(Pos::new(HPos::Right, VPos::Center)),
            ))
            .drawn()?;
        }
        let note = |h: HPos| font(TICK).pos(Pos::new(h, VPos::Center));
        for (row, &y) in self.rows.iter().zip(&ys) {
            if let Some((a, b)) = row.reference {
                match (a, b) {
                    (Some(a), Some(b)) => {
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(clamp(a), y - 0.34), (clamp(b), y - 0.2)],
                                REFERENCE.filled(),
                            )))
                            .drawn()?;
                    }
                    (a, b) => {
                        for v in [a, b].into_iter().flatten() {
                            chart
                                .draw_series(std::iter::once(Circle::new(
                                    (clamp(v), y - 0.27),
                                    4,
                                    REFERENCE.filled(),
                                )))
                                .drawn()?;
                        }
                    }
                }
            }
            match (row.e_min, row.e_max) {
                (Some(a), Some(b)) => {
                    chart
                        .draw_series(std::iter::once(Rectangle::new(
                            [(clamp(a), y - 0.12), (clamp(b), y + 0.22)],
                            BAR.filled(),
                        )))
                        .drawn()?;
                }
                (a, b) => {
                    for v in [a, b].into_iter().flatten() {
                        chart
                            .draw_series(std::iter::once(Circle::new(
                                (clamp(v), y + 0.05),
                                5,
                                BAR.filled(),
                            )))
                            .drawn()?;
                    }
                }
            }
            // E values beside the bar's ends, or inside it (white) where
            // they would run off the plot.
            let (px, _) = chart.plotting_area().get_pixel_range();
            let value = |v: f64, left_end: bool| -> Result<(), String> {
                let text = short(v);
                let at = chart.backend_coord(&(clamp(v), y + 0.05));
                let w = plot.estimate_text_size(&text, &font(TICK)).drawn()?.0 as i32;
                let (x, h, colour) = match (left_end, at.0 - 5 - w < px.start + 2) {
                    (true, false) => (at.0 - 5, HPos::Right, BLACK),
                    (true, true) => (at.0 + 5, HPos::Left, WHITE),
                    (false, _) if at.0 + 5 + w <= px.end => (at.0 + 5, HPos::Left, BLACK),
                    (false, _) => (at.0 - 5, HPos::Right, WHITE),
                };
                plot.draw(&Text::new(
                    text,
                    (x - base.0, at.1 - base.1),
                    note(h).color(&colour),
                ))
                .drawn()
            };
            if let Some(a) = row.e_min {
                value(a, true)?;
            }
            if let Some(b) = row.e_max {
                value(b, false)?;
            }
            if let Some(f) = row.f {
                let at = chart.backend_coord(&(hi, y));
                plot.draw(&Text::new(
                    format!("f = {}", short(f)),
                    (at.0 + 10 - base.0, at.1 - base.1),
                    note(HPos::Left),
                ))
                .drawn()?;
            }
        }
        if let Some(allowable) = self.allowable() {
            let (y0, y1) = (-0.6, n as f64 - 0.4);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(allowable, y0), (allowable, y1)],
                    ALLOW.stroke_width(2),
                )))
                .drawn()?;
        }
        Ok(())
    }
}

/// Draws Fig. 4 from `results`' summary table: per parameter group a bar
/// from E minimised to E maximised on a log-scaled error axis (in the
/// joints' unit when they share one; E covers every joint, so one bar per
/// group whatever the number of joints), the allowable error
/// [`ALLOWABLE_ERROR`] as a vertical line when E is in rad, the reference
/// (published) range as a thin grey bar below each bar when the table has
/// one, and the factor of improvement f at the right.
///
/// Needs no re-simulation; parameter symbols come from the embedded recipe
/// when its plugins are linked, names otherwise. The file is `out` with the
/// format's extension; its path is returned.
///
/// # Errors
/// If the table is empty or the file cannot be written.
pub fn fig4(results: &Results, out: &Path, format: Format) -> Result<PathBuf, PlotError> {
    render::render(&Fig4::compute(results)?, out, format)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_axis_holds_every_value_with_room() {
        let (a, b) = log_range([4.8e-4, 0.35, 0.025]);
        assert!((a - 1.2e-4).abs() < 1e-12 && (b - 1.05).abs() < 1e-12);
        // Zero and tiny values are clamped to the floor.
        assert_eq!(log_range([0.0, 1e-12, 0.1]).0, FLOOR);
        assert_eq!(log_range(Vec::<f64>::new()), (1e-4, 1.0));
        let (a, b) = log_range([0.1]);
        assert!(b > a);
    }

    #[test]
    fn log_ticks_are_plain_decimals() {
        assert_eq!(log_tick(1.0), "1");
        assert_eq!(log_tick(0.01), "0.01");
        assert_eq!(log_tick(1e-4), "0.0001");
        assert_eq!(log_tick(1e-7), "1e−7");
        assert_eq!(log_tick(1e-6), "1e−6");
        assert_eq!(log_tick(0.02), "");
    }

    #[test]
    fn bars_draw_as_png_and_svg_of_the_table_size() {
        let row = |label: &str, a, b, reference| Row {
            label: label.into(),
            e_min: a,
            e_max: b,
            f: a.zip(b).map(|(a, b): (f64, f64)| 1.0 - a / b),
            reference,
        };
        let fig = Fig4 {
            title: "test".into(),
            rows: vec![
                row("a", Some(2e-4), Some(0.1), Some((Some(2e-4), Some(0.12)))),
                // Zero minimum: sits on the axis floor.
                row("b", Some(0.0), Some(0.03), None),
                // Only one direction studied, reference only in part.
                row("c", None, Some(0.2), Some((None, Some(0.25)))),
            ],
            source: "paper Table II".into(),
            unit: "rad".into(),
        };
        let dir = crate::testutil::temp_dir("fig4");
        let png = render::render(&fig, &dir.join("fig4"), Format::Png).unwrap();
        assert_eq!(png, dir.join("fig4.png"));
        crate::testutil::check_png(&png, fig4_size(3));
        let svg = render::render(&fig, &dir.join("fig4"), Format::Svg).unwrap();
        let text = crate::testutil::check_svg(&svg, fig4_size(3));
        assert!(text.contains("paper Table II") && text.contains("f = 0.998"));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn rows_are_labelled_with_symbols_when_known() {
        let mut s = HashMap::new();
        s.insert("coulomb_friction".to_string(), "μc".to_string());
        s.insert("inertia".to_string(), "J".to_string());
        assert_eq!(
            row_label("coulomb_friction", &s),
            "μc\u{2002}coulomb friction"
        );
        assert_eq!(row_label("coulomb_friction+inertia", &s), "μc + J together");
        assert_eq!(row_label("viscous_friction", &s), "viscous friction");
    }
}
