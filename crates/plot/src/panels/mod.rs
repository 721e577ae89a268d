//! The panels Fig. 3 and Fig. 5 share: a command profile, the motions of
//! the five models, and the final-position error over a parameter sweep.

mod command;
mod motion;
mod sweep;

pub(crate) use command::CommandPanel;
pub(crate) use motion::MotionPanel;
pub(crate) use sweep::ErrorPanel;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::render::{Drawn, Frac, GUIDE, LABEL, TICK, dashed, font, tick};

/// Colour of the command profile.
const COMMAND: RGBColor = RGBColor(30, 80, 160);
/// Fill of the run-out region.
const RUNOUT: RGBColor = RGBColor(242, 242, 242);
/// Grid lines.
const GRID: RGBColor = RGBColor(228, 228, 228);

type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Builds a chart with the house style on `area`.
fn chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
    x_desc: &str,
    y_desc: &str,
    y_label_area: u32,
) -> Result<Chart<'a, DB>, String> {
    let mut builder = ChartBuilder::on(area);
    builder
        .margin_top(6)
        .margin_right(14)
        .margin_left(4)
        .x_label_area_size(42)
        .y_label_area_size(y_label_area);
    if !caption.is_empty() {
        builder.caption(caption, font(LABEL));
    }
    let mut chart = builder.build_cartesian_2d(x.0..x.1, y.0..y.1).drawn()?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(font(TICK))
        .axis_desc_style(font(LABEL))
        .x_labels(8)
        .y_labels(7)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .bold_line_style(GRID)
        .light_line_style(TRANSPARENT)
        .axis_style(BLACK)
        .draw()
        .drawn()?;
    Ok(chart)
}

/// Shades the run-out (after `t_f`) and marks its start.
fn runout<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    stroke_time: f64,
    y: (f64, f64),
) -> Result<(), String> {
    let x1 = chart.x_range().end;
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(stroke_time, y.0), (x1, y.1)],
            RUNOUT.filled(),
        )))
        .drawn()?;
    dashed(
        chart,
        (stroke_time, y.0),
        (stroke_time, y.1),
        GUIDE.stroke_width(1),
    )?;
    let label = font(TICK)
        .color(&RGBColor(110, 110, 110))
        .pos(Pos::new(HPos::Left, VPos::Top));
    chart
        .draw_series(std::iter::once(Text::new(
            " run-out",
            (stroke_time, y.1 - 0.01 * (y.1 - y.0)),
            label,
        )))
        .drawn()?;
    Ok(())
}

/// Whether a window of height `zoom` shows more than the plot of height
/// `main` already does (it is under a quarter of it).
fn worth_zooming(zoom: (f64, f64), main: (f64, f64)) -> bool {
    (zoom.1 - zoom.0) < 0.25 * (main.1 - main.0)
}

/// The part of `area` covering the box `at` of `main`'s plotting area.
fn inset_area<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    main: &Chart<'_, DB>,
    at: Frac,
) -> DrawingArea<DB, Shift> {
    let (px, py) = main.plotting_area().get_pixel_range();
    let base = area.get_base_pixel();
    let w = f64::from(px.end - px.start);
    let h = f64::from(py.end - py.start);
    let left = px.start - base.0 + (at.0 * w) as i32;
    let top = py.start - base.1 + (at.1 * h) as i32;
    let width = ((at.2 - at.0) * w) as u32;
    let height = ((at.3 - at.1) * h) as u32;
    area.clone().shrink((left, top), (width, height))
}

/// A small chart for an enlargement, with its own axes.
fn inset_chart<'a, DB: DrawingBackend>(
    sub: &'a DrawingArea<DB, Shift>,
    x: (f64, f64),
    y: (f64, f64),
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, String> {
    sub.draw(&Rectangle::new(
        [
            (0, 0),
            (
                sub.dim_in_pixel().0 as i32 - 1,
                sub.dim_in_pixel().1 as i32 - 1,
            ),
        ],
        GUIDE.stroke_width(1),
    ))
    .drawn()?;
    let mut c = ChartBuilder::on(sub)
        .margin(6)
        .x_label_area_size(30)
        .y_label_area_size(58)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .drawn()?;
    c.configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(font(TICK - 1))
        .axis_desc_style(font(TICK - 1))
        .x_labels(4)
        .y_labels(4)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .bold_line_style(GRID)
        .light_line_style(TRANSPARENT)
        .draw()
        .drawn()?;
    Ok(c)
}
