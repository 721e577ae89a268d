//! The drift figure: `P^k(s) − s` against the cycle `k`, one panel per
//! profile and joint, one line per model (SVG, with the bundled font).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use equifinal_recipe::RecipeError;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::study::CyclesResults;

const FAMILY: &str = "sans-serif";

fn fonts() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "the bundled DejaVu Sans font does not parse".to_string())
    })
    .clone()
}

/// Colour of model `i` (the nominal model, `i = 0`, is black).
fn colour(i: usize) -> RGBColor {
    const P: [RGBColor; 8] = [
        RGBColor(0, 0, 0),
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
    ];
    P[i % P.len()]
}

/// Draws `figures/NAME.svg`; its path.
///
/// # Errors
/// If the file cannot be written.
pub(crate) fn drift(results: &CyclesResults, figures: &Path) -> Result<PathBuf, RecipeError> {
    let path = figures.join(format!("{}.svg", results.recipe_name));
    let fail = |message: String| RecipeError::Study {
        path: path.clone(),
        message: format!("the drift figure: {message}"),
    };
    fonts().map_err(fail)?;
    std::fs::create_dir_all(figures).map_err(|source| RecipeError::Io {
        path: figures.to_path_buf(),
        source,
    })?;
    let joints = results.joints.len();
    let columns = results.profiles.len().max(1);
    let size = (420 * columns as u32, 320 * joints as u32 + 40);
    draw(results, &path, size).map_err(fail)?;
    Ok(path)
}

fn draw(results: &CyclesResults, path: &Path, size: (u32, u32)) -> Result<(), String> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (title, body) = root.split_vertically(40);
    title
        .titled(
            &format!(
                "{}: drift after k cycles, P^k(start) − start",
                results.recipe_name
            ),
            (FAMILY, 17),
        )
        .map_err(|x| e(&x))?;
    let joints = results.joints.len();
    let panels = body.split_evenly((joints, results.profiles.len().max(1)));
    for (p, profile) in results.profiles.iter().enumerate() {
        for j in 0..joints {
            let area = &panels[j * results.profiles.len() + p];
            let k = results.cycles as f64;
            // One scale per joint across the profiles, so that they compare.
            let values = results
                .profiles
                .iter()
                .flat_map(|p| &p.models)
                .flat_map(|m| m.drift.iter().map(move |d| d[j]));
            let (lo, hi) = values.fold((0.0f64, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
            let pad = ((hi - lo) * 0.08).max(1e-6);
            let caption = format!(
                "{} — {} (C = {:.3})",
                profile.label, results.joints[j], profile.contraction_term
            );
            let mut chart = ChartBuilder::on(area)
                .caption(caption, (FAMILY, 14))
                .margin(8)
                .x_label_area_size(32)
                .y_label_area_size(62)
                .build_cartesian_2d(0.0..k, (lo - pad)..(hi + pad))
                .map_err(|x| e(&x))?;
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
                .map_err(|x| e(&x))?;
            for (i, m) in profile.models.iter().enumerate() {
                let line: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
                    .chain(
                        m.drift
                            .iter()
                            .enumerate()
                            .map(|(c, d)| ((c + 1) as f64, d[j])),
                    )
                    .collect();
                let style = ShapeStyle::from(&colour(i)).stroke_width(if i == 0 { 2 } else { 1 });
                let series = chart
                    .draw_series(LineSeries::new(line, style))
                    .map_err(|x| e(&x))?;
                if p == 0 && j == 0 {
                    let c = colour(i);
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
                    .map_err(|x| e(&x))?;
            }
        }
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}
