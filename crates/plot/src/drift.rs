//! The drift figure of repeated motions: `P^k(start) − start` against the
//! cycle `k`, one panel per profile and joint, one line per model.
//!
//! The data come in plain form ([`DriftData`]) so the figure does not
//! depend on the study that produced them.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::render::{self, Drawn, FAMILY, Figure};
use crate::{Format, PlotError};

/// One model's drift after each cycle.
#[derive(Debug, Clone, PartialEq)]
pub struct DriftModel {
    /// Legend text (the nominal model first: it is drawn black and thicker).
    pub label: String,
    /// `P^k(start) − start` after cycle `k = 1, 2, …`, one value per joint.
    pub drift: Vec<Vec<f64>>,
}

/// One profile's column of panels.
#[derive(Debug, Clone, PartialEq)]
pub struct DriftProfile {
    /// Panel caption's first part.
    pub label: String,
    /// The cycle's contraction term `C`, shown in the caption.
    pub contraction_term: f64,
    /// Every model, in legend order.
    pub models: Vec<DriftModel>,
}

/// Everything the drift figure shows.
#[derive(Debug, Clone, PartialEq)]
pub struct DriftData {
    /// Title line.
    pub title: String,
    /// The joints' names: one row of panels each.
    pub joints: Vec<String>,
    /// Cycles per model (the x axis' extent).
    pub cycles: usize,
    /// One column of panels per profile.
    pub profiles: Vec<DriftProfile>,
}

/// Colour of model `i`: the nominal model (`i = 0`) black, then the palette.
fn colour(i: usize) -> RGBColor {
    if i == 0 {
        BLACK
    } else {
        render::palette(i - 1)
    }
}

struct Drift<'a>(&'a DriftData);

impl Figure for Drift<'_> {
    fn size(&self) -> (u32, u32) {
        let d = self.0;
        (
            420 * d.profiles.len().max(1) as u32,
            320 * d.joints.len() as u32 + 40,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let d = self.0;
        let (title, body) = root.split_vertically(40);
        title.titled(&d.title, (FAMILY, 17)).drawn()?;
        let joints = d.joints.len();
        let columns = d.profiles.len();
        let panels = body.split_evenly((joints, columns.max(1)));
        for (p, profile) in d.profiles.iter().enumerate() {
            for j in 0..joints {
                let area = &panels[j * columns + p];
                let k = d.cycles as f64;
                // One scale per joint across the profiles, so that they compare.
                let (lo, hi) = d
                    .profiles
                    .iter()
                    .flat_map(|p| &p.models)
                    .flat_map(|m| m.drift.iter().map(move |x| x[j]))
                    .fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
                let pad = ((hi - lo) * 0.08).max(1e-6);
                let caption = format!(
                    "{} — {} (C = {:.3})",
                    profile.label, d.joints[j], profile.contraction_term
                );
                let mut chart = ChartBuilder::on(area)
                    .caption(caption, (FAMILY, 14))
                    .margin(8)
                    .x_label_area_size(32)
                    .y_label_area_size(62)
                    .build_cartesian_2d(0.0..k, (lo - pad)..(hi + pad))
                    .drawn()?;
                chart
                    .configure_mesh()
                    .x_desc("cycle k")
                    .y_desc("drift, rad")
                    .label_style((FAMILY, 11))
                    .axis_desc_style((FAMILY, 12))
                    .y_label_formatter(&|v| {
                        if v.abs() < 1e-12 {
                            "0".to_string()
                        } else {
                            format!("{v:.1e}")
                        }
                    })
                    .light_line_style(WHITE.mix(0.0))
                    .draw()
                    .drawn()?;
                for (i, m) in profile.models.iter().enumerate() {
                    let line: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
                        .chain(
                            m.drift
                                .iter()
                                .enumerate()
                                .map(|(c, x)| ((c + 1) as f64, x[j])),
                        )
                        .collect();
                    let c = colour(i);
                    let style = ShapeStyle::from(&c).stroke_width(if i == 0 { 2 } else { 1 });
                    let series = chart.draw_series(LineSeries::new(line, style)).drawn()?;
                    if p == 0 && j == 0 {
                        series
                            .label(m.label.clone())
                            .legend(move |(x, y)| PathElement::new([(x, y), (x + 16, y)], c));
                    }
                }
                if p == 0 && j == 0 {
                    chart
                        .configure_series_labels()
                        .background_style(WHITE.mix(0.85))
                        .border_style(BLACK.mix(0.3))
                        .label_font((FAMILY, 11))
                        .position(SeriesLabelPosition::LowerLeft)
                        .draw()
                        .drawn()?;
                }
            }
        }
        Ok(())
    }
}

/// Draws the drift figure into `out` (the format's extension is added).
///
/// # Errors
/// [`PlotError::NoData`] without a joint or a profile; otherwise as any
/// figure.
pub fn drift(data: &DriftData, out: &Path, format: Format) -> Result<PathBuf, PlotError> {
    if data.joints.is_empty() || data.profiles.is_empty() {
        return Err(PlotError::NoData {
            figure: "drift",
            message: "no profile or no joint to show".into(),
        });
    }
    render::render(&Drift(data), out, format)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_svg_and_refuses_empty_data() {
        let dir = std::env::temp_dir().join(format!("drift-{}", std::process::id()));
        let data = DriftData {
            title: "test".into(),
            joints: vec!["joint".into()],
            cycles: 3,
            profiles: vec![DriftProfile {
                label: "robust".into(),
                contraction_term: 0.5,
                models: vec![
                    DriftModel {
                        label: "nominal".into(),
                        drift: vec![vec![0.0]; 3],
                    },
                    DriftModel {
                        label: "inertia-plus".into(),
                        drift: vec![vec![0.01], vec![0.015], vec![0.0175]],
                    },
                ],
            }],
        };
        let file = drift(&data, &dir.join("d"), Format::Svg).unwrap();
        let svg = std::fs::read_to_string(&file).unwrap();
        assert!(svg.contains("inertia-plus") && svg.contains("C = 0.500"));
        let empty = DriftData {
            profiles: vec![],
            ..data
        };
        assert!(drift(&empty, &dir.join("e"), Format::Svg).is_err());
        std::fs::remove_dir_all(dir).ok();
    }
}
