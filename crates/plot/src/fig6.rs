//! Fig. 6: measured replays of the grid profiles with the smallest and the
//! largest E, each at the parameter's values: commanded and actual current,
//! measured position, and the end of the motion enlarged.
//!
//! The data come in plain form ([`Fig6Data`]), taken from measurement files
//! by `equifinal rig table4`, so the figure does not depend on the rig plugin.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::render::{self, Drawn, Figure, GUIDE, LABEL, LEGEND, TICK, bold, font};
use crate::{Format, PlotError};

/// Size in pixels (width, height) of Fig. 6.
pub const FIG6_SIZE: (u32, u32) = (800, 1000);

/// One measured replay.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig6Run {
    /// Legend text, e.g. `μc = 0.22 N·m`.
    pub label: String,
    /// Relative change of the parameter from nominal (0 for nominal); picks
    /// the colour (black nominal, warm above, cool below).
    pub change: f64,
    /// The commanded current as a polyline `(s, A)` (steps at the set points).
    pub commanded: Vec<(f64, f64)>,
    /// The actual current read at each sample, `(s, A)`.
    pub actual: Vec<(f64, f64)>,
    /// The measured position at each sample, `(s, rad)`, ending at rest.
    pub position: Vec<(f64, f64)>,
}

/// One profile: its replays at every value.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig6Column {
    /// Heading, e.g. `minimised: I₁ = −0.466 A, E = 0.0011 rad`.
    pub heading: String,
    /// The replays; the nominal one (change 0) is the reference of the enlargement.
    pub runs: Vec<Fig6Run>,
    /// A profile to draw dashed over the current, `(s, A)` (the paper: the
    /// profile optimised in simulation; here the model's own extreme), if any.
    pub simulated: Option<Vec<(f64, f64)>>,
    /// Legend text of `simulated`.
    pub simulated_label: String,
}

/// Everything Fig. 6 shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig6Data {
    /// Title line.
    pub title: String,
    /// The minimised and the maximised profile.
    pub columns: [Fig6Column; 2],
    /// End of the stroke, s.
    pub stroke_time: f64,
    /// The current limit, A.
    pub limit: f64,
    /// The goal, rad from the start.
    pub goal: f64,
}

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart in the house style.
fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
    y_desc: &str,
) -> Result<Chart<'a, DB>, String> {
    let mut c = ChartBuilder::on(area)
        .caption(caption, font(LABEL))
        .margin_top(4)
        .margin_right(14)
        .margin_left(4)
        .x_label_area_size(40)
        .y_label_area_size(62)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .drawn()?;
    c.configure_mesh()
        .x_desc("time t (s)")
        .y_desc(y_desc)
        .label_style(font(TICK))
        .axis_desc_style(font(LABEL))
        .x_labels(7)
        .y_labels(6)
        .x_label_formatter(&|v| render::tick((v * 1e6).round() / 1e6))
        .y_label_formatter(&|v| render::tick((v * 1e6).round() / 1e6))
        .bold_line_style(RGBColor(228, 228, 228))
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK)
        .draw()
        .drawn()?;
    Ok(c)
}

/// The end of the stroke, dashed.
fn stroke_end<DB: DrawingBackend>(
    c: &mut Chart<'_, DB>,
    t: f64,
    y: (f64, f64),
) -> Result<(), String> {
    render::dashed(c, (t, y.0), (t, y.1), GUIDE.stroke_width(1))
}

fn legend<'a, DB: DrawingBackend + 'a>(
    c: &mut Chart<'a, DB>,
    at: SeriesLabelPosition,
) -> Result<(), String> {
    c.configure_series_labels()
        .position(at)
        .margin(6)
        .label_font(font(LEGEND))
        .background_style(WHITE.mix(0.9))
        .border_style(GUIDE)
        .draw()
        .drawn()
}

struct Fig6<'a>(&'a Fig6Data);

impl Fig6<'_> {
    /// Largest |change| among all runs (for the colour scale).
    fn extent(&self) -> f64 {
        self.0
            .columns
            .iter()
            .flat_map(|c| c.runs.iter().map(|r| r.change.abs()))
            .fold(0.0, f64::max)
    }

    fn t_end(&self) -> f64 {
        let (_, t) = render::extent(
            self.0
                .columns
                .iter()
                .flat_map(|c| c.runs.iter())
                .flat_map(|r| r.position.iter().chain(&r.commanded).map(|p| p.0)),
        );
        t.max(self.0.stroke_time * 1.05)
    }

    fn colour(&self, change: f64) -> RGBColor {
        render::change_colour(change, self.extent())
    }

    fn current<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        col: &Fig6Column,
        caption: &str,
    ) -> Result<(), String> {
        let d = self.0;
        // Room above +limit for the legend.
        let y = (-1.12 * d.limit, 1.8 * d.limit);
        let t_end = self.t_end();
        let mut c = chart(area, caption, (0.0, t_end), y, "current I (A)")?;
        stroke_end(&mut c, d.stroke_time, y)?;
        for l in [-d.limit, d.limit] {
            render::dashed(&mut c, (0.0, l), (t_end, l), GUIDE.stroke_width(1))?;
        }
        for (k, r) in col.runs.iter().enumerate() {
            let colour = self.colour(r.change);
            let series = c
                .draw_series(LineSeries::new(
                    r.commanded.iter().copied(),
                    colour.stroke_width(2),
                ))
                .drawn()?;
            if k == 0 {
                series.label("commanded").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
                });
            }
            let dots = c
                .draw_series(
                    r.actual
                        .iter()
                        .map(|&p| Circle::new(p, 2, colour.mix(0.8).filled())),
                )
                .drawn()?;
            if k == 0 {
                dots.label("actual (read back)")
                    .legend(|(x, y)| Circle::new((x + 10, y), 2, BLACK.filled()));
            }
        }
        if let Some(sim) = &col.simulated {
            let grey = RGBColor(110, 110, 110);
            c.draw_series(DashedLineSeries::new(
                sim.iter().copied(),
                7,
                5,
                grey.stroke_width(2),
            ))
            .drawn()?
            .label(col.simulated_label.clone())
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (8, 0)], grey.stroke_width(2))
                    + PathElement::new(vec![(12, 0), (20, 0)], grey.stroke_width(2))
            });
        }
        legend(&mut c, SeriesLabelPosition::UpperRight)
    }

    fn position<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        col: &Fig6Column,
        caption: &str,
        y: (f64, f64),
    ) -> Result<(), String> {
        let d = self.0;
        let t_end = self.t_end();
        let mut c = chart(area, caption, (0.0, t_end), y, "position θ (rad)")?;
        stroke_end(&mut c, d.stroke_time, y)?;
        render::dashed(
            &mut c,
            (0.0, d.goal),
            (t_end, d.goal),
            GUIDE.stroke_width(1),
        )?;
        for r in &col.runs {
            let colour = self.colour(r.change);
            c.draw_series(LineSeries::new(
                r.position.iter().copied(),
                colour.stroke_width(2),
            ))
            .drawn()?
            .label(r.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        }
        // The legend goes in the corner the motions cross least.
        let points: Vec<(f64, f64)> = col
            .runs
            .iter()
            .flat_map(|r| r.position.iter().copied())
            .collect();
        let corner = render::emptiest(&points, (0.0, t_end), y, &render::corners(0.62, 0.3), &[]);
        legend(&mut c, render::legend_position(corner))
    }

    /// The end of each motion relative to the nominal run's final position, mrad.
    fn enlargement<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        col: &Fig6Column,
        caption: &str,
        y: (f64, f64),
    ) -> Result<(), String> {
        let d = self.0;
        let (t0, t_end) = (0.6 * d.stroke_time, self.t_end());
        let mut c = chart(area, caption, (t0, t_end), y, "θ − nominal rest θ (mrad)")?;
        stroke_end(&mut c, d.stroke_time, y)?;
        let reference = reference(col);
        for r in &col.runs {
            let colour = self.colour(r.change);
            let pts: Vec<(f64, f64)> = r
                .position
                .iter()
                .filter(|p| p.0 >= t0)
                .map(|&(t, p)| (t, (p - reference) * 1e3))
                .collect();
            for piece in render::clip(&pts, (t0, t_end), y) {
                c.draw_series(LineSeries::new(piece, colour.stroke_width(2)))
                    .drawn()?;
            }
            if let Some(&(t, p)) = pts.last() {
                c.draw_series(std::iter::once(Circle::new(
                    (t, p.clamp(y.0, y.1)),
                    4,
                    colour.filled(),
                )))
                .drawn()?;
            }
        }
        Ok(())
    }
}

/// The nominal run's final position (the first run's if none is nominal).
fn reference(col: &Fig6Column) -> f64 {
    col.runs
        .iter()
        .find(|r| r.change == 0.0)
        .or(col.runs.first())
        .and_then(|r| r.position.last())
        .map_or(0.0, |p| p.1)
}

impl Figure for Fig6<'_> {
    fn size(&self) -> (u32, u32) {
        FIG6_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let d = self.0;
        let (head, body) = root.split_vertically(30);
        head.titled(&d.title, bold(16)).drawn()?;
        let (heads, body) = body.split_vertically(26);
        let cols = body.split_evenly((1, 2));
        let hcols = heads.split_evenly((1, 2));
        let (lo, hi) = render::extent(
            d.columns
                .iter()
                .flat_map(|c| c.runs.iter())
                .flat_map(|r| r.position.iter().map(|p| p.1))
                .chain([0.0, d.goal]),
        );
        let y_pos = render::padded(lo, hi, 0.06, 1e-3);
        // The enlargement: each column at its own scale, wide enough for
        // its final positions, at least ±1 mrad.
        let zoom = |c: &Fig6Column| {
            let r0 = reference(c);
            let spread = c
                .runs
                .iter()
                .filter_map(|r| r.position.last().map(|p| ((p.1 - r0) * 1e3).abs()))
                .fold(1.0, f64::max);
            let half = 1.3 * spread;
            (-half, half)
        };
        let letters = [["(a)", "(c)", "(e)"], ["(b)", "(d)", "(f)"]];
        for (j, (area, col)) in cols.iter().zip(&d.columns).enumerate() {
            hcols[j].titled(&col.heading, bold(14)).drawn()?;
            let h = area.dim_in_pixel().1;
            let rows = area.split_by_breakpoints([] as [u32; 0], [h * 34 / 100, h * 68 / 100]);
            self.current(&rows[0], col, &format!("{} current", letters[j][0]))?;
            self.position(
                &rows[1],
                col,
                &format!("{} measured position", letters[j][1]),
                y_pos,
            )?;
            self.enlargement(
                &rows[2],
                col,
                &format!("{} end of the motion, enlarged", letters[j][2]),
                zoom(col),
            )?;
        }
        Ok(())
    }
}

/// Draws Fig. 6 into `out` with the format's extension and returns the path:
/// for the minimised (left) and maximised (right) profile, (a, b) the
/// commanded current of each replay with the current read back at every
/// sample and, dashed, the model's profile; (c, d) the measured position;
/// (e, f) the end of each motion relative to the nominal replay's final
/// position, in mrad, each column at its own scale, with the final
/// positions as dots.
///
/// # Errors
/// [`PlotError::NoData`] if a column has no run or a run has no position;
/// [`PlotError::Draw`] or [`PlotError::Io`] if the file cannot be written.
pub fn fig6(data: &Fig6Data, out: &Path, format: Format) -> Result<PathBuf, PlotError> {
    for c in &data.columns {
        if c.runs.is_empty() || c.runs.iter().any(|r| r.position.is_empty()) {
            return Err(PlotError::NoData {
                figure: "fig6",
                message: format!("`{}`: every column needs runs with positions", c.heading),
            });
        }
    }
    render::render(&Fig6(data), out, format)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{check_png, check_svg, temp_dir};

    fn run(change: f64, end: f64) -> Fig6Run {
        let commanded = vec![
            (0.0, 1.5),
            (0.333, 1.5),
            (0.333, -0.8),
            (0.667, -0.8),
            (0.667, -0.2),
            (1.0, -0.2),
            (1.0, 0.0),
            (1.3, 0.0),
        ];
        let ts: Vec<f64> = (0..66).map(|k| k as f64 * 0.02).collect();
        Fig6Run {
            label: format!("change {change}"),
            change,
            actual: ts
                .iter()
                .map(|&t| (t, if t < 1.0 { 0.5 } else { 0.0 }))
                .collect(),
            position: ts
                .iter()
                .map(|&t| (t, end * (1.0 - (-4.0 * t).exp())))
                .collect(),
            commanded,
        }
    }

    fn data() -> Fig6Data {
        let col = |h: &str, spread: f64| Fig6Column {
            heading: h.into(),
            runs: vec![
                run(0.0, 1.0),
                run(0.16, 1.0 - spread),
                run(0.32, 1.0 - 2.0 * spread),
            ],
            simulated: Some(vec![(0.0, 1.4), (0.333, 1.4), (0.333, -0.7), (1.0, -0.7)]),
            simulated_label: "model's minimiser".into(),
        };
        Fig6Data {
            title: "Fig. 6 test".into(),
            columns: [col("minimised", 0.0005), col("maximised", 0.08)],
            stroke_time: 1.0,
            limit: 2.0,
            goal: 1.0,
        }
    }

    #[test]
    fn draws_both_formats_at_its_size() {
        let dir = temp_dir("fig6");
        let png = fig6(&data(), &dir.join("fig6"), Format::Png).unwrap();
        check_png(&png, FIG6_SIZE);
        let svg = fig6(&data(), &dir.join("fig6"), Format::Svg).unwrap();
        let text = check_svg(&svg, FIG6_SIZE);
        assert!(text.contains("measured position"));
        assert!(text.contains("commanded"));
    }

    #[test]
    fn refuses_a_run_without_positions() {
        let mut d = data();
        d.columns[0].runs[1].position.clear();
        let err = fig6(&d, Path::new("/nonexistent/fig6"), Format::Png).unwrap_err();
        assert!(matches!(err, PlotError::NoData { .. }), "{err}");
    }
}
