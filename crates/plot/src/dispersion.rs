//! The Monte Carlo dispersion figure: the empirical distribution (CDF) of
//! the final-position error of several command profiles, each run on the
//! same seeded parameter draws, on one logarithmic axis.
//!
//! The data come in plain form ([`DispersionData`]) so the figure does not
//! depend on the study that produced them.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::render::{self, ALLOW, Drawn, Figure, LABEL, LEGEND, TICK, bold, font};
use crate::{Format, PlotError};

/// Size in pixels (width, height) of the dispersion figure.
pub const DISPERSION_SIZE: (u32, u32) = (800, 560);

/// One profile's errors on every draw.
#[derive(Debug, Clone, PartialEq)]
pub struct DispersionSeries {
    /// Legend text.
    pub label: String,
    /// `|θ_rest − goal|` on each draw, rad (any order; non-finite values
    /// count as beyond the axis).
    pub errors: Vec<f64>,
}

/// Everything the dispersion figure shows.
#[derive(Debug, Clone, PartialEq)]
pub struct DispersionData {
    /// Title line.
    pub title: String,
    /// One curve per profile.
    pub series: Vec<DispersionSeries>,
    /// The allowable error to mark, rad (the paper's 0.025), if any.
    pub allowable: Option<f64>,
}

struct Dispersion<'a>(&'a DispersionData);

/// A tick of the logarithmic axis: `0.01`, `1`, or `1e-5` below a thousandth.
fn decade(v: f64) -> String {
    let k = v.log10().round() as i32;
    if (v - 10f64.powi(k)).abs() > 1e-9 * v {
        render::short(v)
    } else if k >= 0 {
        format!("{}", 10f64.powi(k))
    } else if k >= -3 {
        format!("{:.*}", (-k) as usize, 10f64.powi(k))
    } else {
        format!("1e{k}").replace('-', "−")
    }
}

/// The sorted finite errors of a series, floored at `floor`, and how many
/// draws it had.
fn sorted(s: &DispersionSeries, floor: f64) -> (Vec<f64>, usize) {
    let mut e: Vec<f64> = s
        .errors
        .iter()
        .filter(|e| e.is_finite())
        .map(|e| e.abs().max(floor))
        .collect();
    e.sort_by(f64::total_cmp);
    (e, s.errors.len())
}

impl Figure for Dispersion<'_> {
    fn size(&self) -> (u32, u32) {
        DISPERSION_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let d = self.0;
        let (head, body) = root.split_vertically(30);
        head.titled(&d.title, bold(16)).drawn()?;
        let mut finite: Vec<f64> = d
            .series
            .iter()
            .flat_map(|s| s.errors.iter().copied())
            .filter(|e| e.is_finite() && *e > 0.0)
            .collect();
        finite.sort_by(f64::total_cmp);
        // Whole decades from the 1st percentile of every error (smaller
        // ones sit on the left edge) to past the largest, at least two.
        let lo = finite.get(finite.len() / 100).copied().unwrap_or(1e-3);
        let hi = finite
            .last()
            .copied()
            .unwrap_or(1.0)
            .max(d.allowable.unwrap_or(0.0));
        let x0 = 10f64.powf(lo.max(1e-12).log10().floor());
        let x1 = 10f64.powf(hi.max(x0 * 100.0).log10().ceil());
        let mut chart = ChartBuilder::on(&body)
            .margin_top(8)
            .margin_right(24)
            .margin_left(8)
            .x_label_area_size(46)
            .y_label_area_size(56)
            .build_cartesian_2d((x0..x1).log_scale(), 0.0..1.0)
            .drawn()?;
        chart
            .configure_mesh()
            .x_desc("final-position error |θ_rest − goal| (rad), logarithmic")
            .y_desc("fraction of draws with a smaller error")
            .label_style(font(TICK))
            .axis_desc_style(font(LABEL))
            .x_label_formatter(&|v| decade(*v))
            .y_label_formatter(&|v| render::tick(*v))
            .bold_line_style(RGBColor(228, 228, 228))
            .light_line_style(TRANSPARENT)
            .axis_style(BLACK)
            .draw()
            .drawn()?;
        if let Some(a) = d.allowable {
            render::dashed(&mut chart, (a, 0.0), (a, 1.0), ALLOW.stroke_width(1))?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("allowable {} rad", render::tick(a)),
                    (a * 1.08, 0.04),
                    font(TICK)
                        .color(&ALLOW)
                        .pos(Pos::new(HPos::Left, VPos::Bottom)),
                )))
                .drawn()?;
        }
        for (i, s) in d.series.iter().enumerate() {
            let c = render::palette(i);
            let (e, n) = sorted(s, x0);
            // A staircase: the fraction jumps by 1/n at each error.
            let mut path = Vec::with_capacity(2 * e.len() + 1);
            path.push((x0, 0.0));
            for (k, &x) in e.iter().enumerate() {
                path.push((x, k as f64 / n as f64));
                path.push((x, (k + 1) as f64 / n as f64));
            }
            path.push((x1, e.len() as f64 / n as f64));
            chart
                .draw_series(LineSeries::new(path, c.stroke_width(2)))
                .drawn()?
                .label(s.label.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(font(LEGEND))
            .background_style(WHITE.mix(0.9))
            .border_style(RGBColor(200, 200, 200))
            .draw()
            .drawn()?;
        Ok(())
    }
}

/// Draws the dispersion figure into `out` (the format's extension is added).
///
/// # Errors
/// [`PlotError::NoData`] without a series or with a series without draws;
/// otherwise as any figure.
pub fn dispersion(data: &DispersionData, out: &Path, format: Format) -> Result<PathBuf, PlotError> {
    if data.series.is_empty() || data.series.iter().any(|s| s.errors.is_empty()) {
        return Err(PlotError::NoData {
            figure: "dispersion",
            message: "no profile with draws to show".into(),
        });
    }
    render::render(&Dispersion(data), out, format)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_svg_and_refuses_empty_data() {
        let dir = std::env::temp_dir().join(format!("dispersion-{}", std::process::id()));
        let data = DispersionData {
            title: "test".into(),
            series: vec![
                DispersionSeries {
                    label: "alpha-curve".into(),
                    errors: vec![1e-4, 3e-3, 0.02, f64::NAN],
                },
                DispersionSeries {
                    label: "beta-curve".into(),
                    errors: vec![0.1, 0.2, 0.0],
                },
            ],
            allowable: Some(0.025),
        };
        let file = dispersion(&data, &dir.join("d"), Format::Svg).unwrap();
        let svg = std::fs::read_to_string(&file).unwrap();
        assert!(
            svg.contains("allowable") && svg.contains("beta-curve"),
            "{svg}"
        );
        let empty = DispersionData {
            series: vec![],
            ..data
        };
        assert!(dispersion(&empty, &dir.join("e"), Format::Svg).is_err());
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn decades_read_as_plain_numbers() {
        assert_eq!(decade(0.01), "0.01");
        assert_eq!(decade(1.0), "1");
        assert_eq!(decade(1e-5), "1e−5");
    }

    #[test]
    fn the_staircase_counts_failed_draws_as_beyond_the_axis() {
        let s = DispersionSeries {
            label: String::new(),
            errors: vec![0.3, f64::INFINITY, 1e-9, 0.1],
        };
        let (e, n) = sorted(&s, 1e-6);
        assert_eq!(n, 4);
        assert_eq!(e, vec![1e-6, 0.1, 0.3]);
    }
}
