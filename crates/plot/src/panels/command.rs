//! A command profile with its limits.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::render::{Drawn, GUIDE, dashed};

use super::{COMMAND, chart, runout};

/// A command profile over `[0, t_end]` with its ±limit.
pub(crate) struct CommandPanel<'a> {
    /// Caption above the plot.
    pub caption: &'a str,
    /// The profile as a polyline.
    pub points: &'a [(f64, f64)],
    /// Set points `(t_k, u_k)` to mark (empty for none).
    pub set_points: &'a [(f64, f64)],
    /// The actuator's limit (drawn dashed at ±).
    pub limit: f64,
    /// Axis description of the command, e.g. `current I (A)`.
    pub y_desc: &'a str,
    /// End of the stroke, s.
    pub stroke_time: f64,
    /// Right end of the time axis, s.
    pub t_end: f64,
    /// Width of the y label area, px.
    pub y_label_area: u32,
}

impl CommandPanel<'_> {
    /// Draws the panel onto `area`.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let y = (-1.15 * self.limit, 1.15 * self.limit);
        let mut c = chart(
            area,
            self.caption,
            (0.0, self.t_end),
            y,
            "time t (s)",
            self.y_desc,
            self.y_label_area,
        )?;
        runout(&mut c, self.stroke_time, y)?;
        for l in [-self.limit, self.limit] {
            dashed(&mut c, (0.0, l), (self.t_end, l), GUIDE.stroke_width(1))?;
        }
        c.draw_series(LineSeries::new(
            self.points.iter().copied(),
            COMMAND.stroke_width(2),
        ))
        .drawn()?;
        c.draw_series(
            self.set_points
                .iter()
                .map(|&p| Circle::new(p, 3, COMMAND.filled())),
        )
        .drawn()?;
        Ok(())
    }
}
