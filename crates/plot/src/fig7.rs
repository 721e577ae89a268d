//! Fig. 7: E of every profile of the hardware grid, against the grid's
//! first set point, for each parameter varied on the rig, with the exact
//! model's E beside.
//!
//! The data come in plain form ([`Fig7Data`]) so the figure does not depend
//! on the rig plugin; `equifinal rig table4` fills it from its results.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::render::{self, ALLOW, Drawn, Figure, LABEL, LEGEND, TICK, bold, font};
use crate::{Format, PlotError};

/// Size in pixels (width, height) of Fig. 7.
pub const FIG7_SIZE: (u32, u32) = (800, 600);

/// One parameter's E over the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig7Series {
    /// Legend text, e.g. `μc ∈ {0.19, 0.22, 0.25} N·m`.
    pub label: String,
    /// `(first set point (A), E on the rig (rad))`, one star per profile.
    pub rig: Vec<(f64, f64)>,
    /// `(first set point (A), E of the model (rad))` at the same profiles.
    pub model: Vec<(f64, f64)>,
    /// A denser model curve, drawn as a line if not empty (else `model` is).
    pub model_curve: Vec<(f64, f64)>,
    /// The published `(E_min, E_max)` to mark at the right edge, if any.
    pub reference: Option<(f64, f64)>,
}

/// Everything Fig. 7 shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig7Data {
    /// Title line.
    pub title: String,
    /// One series per parameter (the paper: μc and J).
    pub series: Vec<Fig7Series>,
    /// The allowable error to draw, rad (the paper's 0.025), if any.
    pub allowable: Option<f64>,
    /// Where the published values come from, e.g. `paper Table IV`.
    pub reference_source: String,
}

/// Colours of the series: blue, red, then the palette.
fn colour(i: usize) -> RGBColor {
    match i {
        0 => RGBColor(25, 85, 185),
        1 => RGBColor(200, 45, 30),
        k => render::palette(k),
    }
}

/// The points of a five-pointed star of outer radius `r` px, centred on 0.
fn star(r: f64) -> Vec<(i32, i32)> {
    (0..10)
        .map(|k| {
            let a = std::f64::consts::PI * (k as f64 / 5.0 - 0.5);
            let rr = if k % 2 == 0 { r } else { 0.45 * r };
            ((rr * a.cos()).round() as i32, (rr * a.sin()).round() as i32)
        })
        .collect()
}

struct Fig7<'a>(&'a Fig7Data);

impl Figure for Fig7<'_> {
    fn size(&self) -> (u32, u32) {
        FIG7_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let d = self.0;
        let (head, body) = root.split_vertically(30);
        head.titled(&d.title, bold(16)).drawn()?;
        let (strip, body) = body.split_vertically(10 + 22 * d.series.len() as u32);
        self.legend(&strip)?;
        let points: Vec<(f64, f64)> = d
            .series
            .iter()
            .flat_map(|s| s.rig.iter().chain(&s.model).chain(&s.model_curve).copied())
            .collect();
        let (x0, x1) = render::extent(points.iter().map(|p| p.0));
        let x = render::padded(x0, x1, 0.03, 0.1);
        let (_, y1) = render::extent(
            points
                .iter()
                .map(|p| p.1)
                .chain(d.allowable)
                .chain(d.series.iter().filter_map(|s| s.reference.map(|r| r.1))),
        );
        let y = (0.0, (y1 * 1.08).max(1e-3));
        let has_reference = d.series.iter().any(|s| s.reference.is_some());
        let mut chart = ChartBuilder::on(&body)
            .margin_top(8)
            .margin_right(if has_reference { 150 } else { 24 })
            .margin_left(8)
            .x_label_area_size(46)
            .y_label_area_size(66)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
            .drawn()?;
        chart
            .configure_mesh()
            .x_desc("first set point I₁ of the profile (A)")
            .y_desc("final-position error E (rad)")
            .label_style(font(TICK))
            .axis_desc_style(font(LABEL))
            .x_labels(10)
            .y_labels(8)
            .x_label_formatter(&|v| render::tick(*v))
            .y_label_formatter(&|v| render::tick((v * 1e6).round() / 1e6))
            .bold_line_style(RGBColor(228, 228, 228))
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK)
            .draw()
            .drawn()?;
        if let Some(a) = d.allowable {
            render::dashed(&mut chart, (x.0, a), (x.1, a), ALLOW.stroke_width(1))?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("allowable error {} rad", render::tick(a)),
                    (x.0 + 0.01 * (x.1 - x.0), a + 0.012 * (y.1 - y.0)),
                    font(TICK)
                        .color(&ALLOW)
                        .pos(Pos::new(HPos::Left, VPos::Bottom)),
                )))
                .drawn()?;
        }
        for (i, s) in d.series.iter().enumerate() {
            let c = colour(i);
            let curve = if s.model_curve.is_empty() {
                &s.model
            } else {
                &s.model_curve
            };
            chart
                .draw_series(LineSeries::new(
                    curve.iter().copied(),
                    c.mix(0.5).stroke_width(2),
                ))
                .drawn()?;
            let shape = star(7.0);
            chart
                .draw_series(
                    s.rig
                        .iter()
                        .map(|&p| EmptyElement::at(p) + Polygon::new(shape.clone(), c.filled())),
                )
                .drawn()?;
        }
        // The published E_min and E_max: ticks and labels right of the plot.
        let base = body.get_base_pixel();
        for (i, s) in d.series.iter().enumerate() {
            let Some((lo, hi)) = s.reference else {
                continue;
            };
            let c = colour(i);
            for (v, word) in [(lo, "E_min"), (hi, "E_max")] {
                let (px, py) = chart.backend_coord(&(x.1, v.clamp(y.0, y.1)));
                let (px, py) = (px - base.0, py - base.1);
                body.draw(&PathElement::new(
                    vec![(px, py), (px + 12, py)],
                    c.stroke_width(3),
                ))
                .drawn()?;
                body.draw(&Text::new(
                    format!("{word} {}", render::tick(v)),
                    (px + 16, py),
                    font(TICK).color(&c).pos(Pos::new(HPos::Left, VPos::Center)),
                ))
                .drawn()?;
            }
        }
        if has_reference {
            let (px, py) = chart.backend_coord(&(x.1, y.1));
            body.draw(&Text::new(
                d.reference_source.clone(),
                (px - base.0 + 4, py - base.1 - 2),
                font(TICK).pos(Pos::new(HPos::Left, VPos::Bottom)),
            ))
            .drawn()?;
        }
        Ok(())
    }
}

impl Fig7<'_> {
    /// One legend line per series: its stars (rig) and its line (model).
    fn legend<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let style = font(LEGEND).pos(Pos::new(HPos::Left, VPos::Center));
        for (i, s) in self.0.series.iter().enumerate() {
            let c = colour(i);
            let y = 12 + 22 * i as i32;
            let x = 80;
            area.draw(&(EmptyElement::at((x + 10, y)) + Polygon::new(star(7.0), c.filled())))
                .drawn()?;
            area.draw(&Text::new(
                format!("{}: emulated rig, one star per profile", s.label),
                (x + 24, y),
                style.clone(),
            ))
            .drawn()?;
            let x2 = x + 420;
            area.draw(&PathElement::new(
                vec![(x2, y), (x2 + 24, y)],
                c.mix(0.5).stroke_width(2),
            ))
            .drawn()?;
            area.draw(&Text::new(
                "exact model".to_string(),
                (x2 + 30, y),
                style.clone(),
            ))
            .drawn()?;
        }
        Ok(())
    }
}

/// Draws Fig. 7 into `out` with the format's extension and returns the path:
/// for each series one star per grid profile (E on the rig against the
/// profile's first set point), the model's E as a line (its dense curve if
/// given), the allowable error dashed, and the published E_min/E_max as
/// ticks beside the right edge.
///
/// # Errors
/// [`PlotError::NoData`] if there is no series or a series has no star;
/// [`PlotError::Draw`] or [`PlotError::Io`] if the file cannot be written.
pub fn fig7(data: &Fig7Data, out: &Path, format: Format) -> Result<PathBuf, PlotError> {
    if data.series.is_empty() || data.series.iter().any(|s| s.rig.is_empty()) {
        return Err(PlotError::NoData {
            figure: "fig7",
            message: "no grid profile to show (every series needs at least one rig E)".into(),
        });
    }
    render::render(&Fig7(data), out, format)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{check_png, check_svg, temp_dir};

    fn data() -> Fig7Data {
        let xs: Vec<f64> = (0..32).map(|k| -0.55 + 2.55 * k as f64 / 31.0).collect();
        let mu: Vec<(f64, f64)> = xs
            .iter()
            .map(|&x| (x, 0.15 * (x + 0.47).abs().min(1.0)))
            .collect();
        let j: Vec<(f64, f64)> = xs.iter().map(|&x| (x, 0.165 + 0.01 * x)).collect();
        Fig7Data {
            title: "Fig. 7 test".into(),
            series: vec![
                Fig7Series {
                    label: "μc".into(),
                    rig: mu.clone(),
                    model: mu.iter().map(|p| (p.0, p.1 + 0.002)).collect(),
                    model_curve: vec![],
                    reference: Some((0.001, 0.092)),
                },
                Fig7Series {
                    label: "J".into(),
                    rig: j.clone(),
                    model: j,
                    model_curve: vec![],
                    reference: Some((0.040, 0.073)),
                },
            ],
            allowable: Some(0.025),
            reference_source: "paper".into(),
        }
    }

    #[test]
    fn draws_both_formats_at_its_size() {
        let dir = temp_dir("fig7");
        let png = fig7(&data(), &dir.join("fig7"), Format::Png).unwrap();
        check_png(&png, FIG7_SIZE);
        let svg = fig7(&data(), &dir.join("fig7"), Format::Svg).unwrap();
        let text = check_svg(&svg, FIG7_SIZE);
        assert!(text.contains("first set point"));
        assert!(text.contains("emulated rig"));
    }

    #[test]
    fn refuses_an_empty_series() {
        let mut d = data();
        d.series[1].rig.clear();
        let err = fig7(&d, Path::new("/nonexistent/fig7"), Format::Png).unwrap_err();
        assert!(matches!(err, PlotError::NoData { .. }), "{err}");
    }
}
