//! A command profile with its limits.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::render::{Drawn, GUIDE, TICK, dashed, font};

use super::{COMMAND, chart, runout};

/// A command profile over `[0, t_end]` with its ±limit and, in the run-out,
/// the holding command.
pub(crate) struct CommandPanel<'a> {
    /// Caption above the plot.
    pub caption: &'a str,
    /// The profile as a polyline, ending with the holding command held to
    /// `t_end`.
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
    /// Text beside the holding command at the end of the run-out (e.g.
    /// `holding 0.571 A`), if it is worth a note.
    pub hold_note: Option<&'a str>,
}

impl CommandPanel<'_> {
    /// Draws the panel onto `area`.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        // ±limit, widened to any command beyond it.
        let reach = self
            .points
            .iter()
            .map(|p| p.1.abs())
            .fold(self.limit, f64::max);
        let y = (-1.15 * reach, 1.15 * reach);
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
        if let (Some(note), Some(&(t, hold))) = (self.hold_note, self.points.last()) {
            let style = font(TICK)
                .color(&COMMAND)
                .pos(Pos::new(HPos::Right, VPos::Bottom));
            let above = hold + 0.03 * (y.1 - y.0);
            c.draw_series(std::iter::once(Text::new(
                format!("{note} "),
                (t, above),
                style,
            )))
            .drawn()?;
        }
        Ok(())
    }
}
