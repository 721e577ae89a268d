//! The motions of every model, with an optional enlargement of the run-out.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::render::{
    Drawn, Frac, GUIDE, LEGEND, clip, corners, dashed, emptiest, extent, font, legend_position,
    padded,
};

use super::{Chart, chart, inset_area, inset_chart, runout, worth_zooming};
use crate::data::Motion;
use crate::joint::JointAxis;

/// One joint's position over time for every model, with the goal, rest points, an optional legend
/// and an optional enlargement of the run-out.
pub(crate) struct MotionPanel<'a> {
    /// Caption above the plot.
    pub caption: &'a str,
    /// One motion per model, nominal first.
    pub motions: &'a [Motion],
    /// The joint shown: names its axes.
    pub joint: &'a JointAxis,
    /// Goal position, in the joint's unit.
    pub goal: f64,
    /// End of the stroke, s.
    pub stroke_time: f64,
    /// Right end of the time axis, s.
    pub t_end: f64,
    /// Position axis range, in the joint's unit.
    pub y: (f64, f64),
    /// Whether to draw the legend.
    pub legend: bool,
    /// Whether to draw an enlargement of the run-out.
    pub inset: bool,
    /// Width of the y label area, px.
    pub y_label_area: u32,
}

impl MotionPanel<'_> {
    /// Draws the panel onto `area`.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let x = (0.0, self.t_end);
        let mut c = chart(
            area,
            self.caption,
            x,
            self.y,
            "time t (s)",
            &self.joint.position(),
            self.y_label_area,
        )?;
        runout(&mut c, self.stroke_time, self.y)?;
        self.goal_line(&mut c, x)?;
        self.lines(&mut c, true, |th| th)?;

        let all: Vec<(f64, f64)> = self
            .motions
            .iter()
            .flat_map(|m| m.path.iter().copied())
            .collect();
        let legend_box = corners(0.30, 0.06 * self.motions.len() as f64 + 0.04);
        let inset_box = corners(0.47, 0.44);
        let mut taken = vec![];
        if self.inset && worth_zooming(self.zoom().1, self.y) {
            let i = emptiest(&all, x, self.y, &inset_box, &[]);
            taken.push(inset_box[i]);
            self.enlargement(area, &mut c, inset_box[i])?;
        }
        if self.legend {
            let i = emptiest(&all, x, self.y, &legend_box, &taken);
            c.configure_series_labels()
                .position(legend_position(i))
                .margin(8)
                .label_font(font(LEGEND))
                .background_style(WHITE.mix(0.92))
                .border_style(GUIDE)
                .draw()
                .drawn()?;
        }
        Ok(())
    }

    fn goal_line<DB: DrawingBackend>(
        &self,
        c: &mut Chart<'_, DB>,
        x: (f64, f64),
    ) -> Result<(), String> {
        dashed(c, (x.0, self.goal), (x.1, self.goal), GUIDE.stroke_width(1))
    }

    /// The motions, nominal drawn last (on top), with positions mapped by `map`
    /// and clipped to the chart; `labelled` adds legend entries.
    fn lines<DB: DrawingBackend>(
        &self,
        c: &mut Chart<'_, DB>,
        labelled: bool,
        map: impl Fn(f64) -> f64,
    ) -> Result<(), String> {
        let (xr, yr) = (c.x_range(), c.y_range());
        let window = ((xr.start, xr.end), (yr.start, yr.end));
        let order = (1..self.motions.len()).chain(std::iter::once(0));
        for i in order {
            let m = &self.motions[i];
            let colour = m.colour;
            let path: Vec<(f64, f64)> = m.path.iter().map(|&(t, th)| (t, map(th))).collect();
            for (k, piece) in clip(&path, window.0, window.1).into_iter().enumerate() {
                let s = c
                    .draw_series(LineSeries::new(piece, colour.stroke_width(2)))
                    .drawn()?;
                if labelled && k == 0 {
                    s.label(m.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                }
            }
            let rest = (m.rest.0, map(m.rest.1));
            if rest.1 >= window.1.0 && rest.1 <= window.1.1 {
                c.draw_series(std::iter::once(Circle::new(rest, 3, colour.filled())))
                    .drawn()?;
            }
        }
        Ok(())
    }

    /// The enlarged window: the run-out, with the rest positions spread
    /// over the middle half of the height.
    fn zoom(&self) -> ((f64, f64), (f64, f64)) {
        let (lo, hi) = extent(
            self.motions
                .iter()
                .map(|m| m.rest.1)
                .chain(std::iter::once(self.goal)),
        );
        ((self.stroke_time, self.t_end), padded(lo, hi, 0.5, 2e-4))
    }

    /// An enlargement of the run-out in the box `at` of the main plot:
    /// position − goal in thousandths of the unit (mrad for an arm) around
    /// where the models come to rest.
    fn enlargement<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        main: &mut Chart<'_, DB>,
        at: Frac,
    ) -> Result<(), String> {
        let (x, (y0, y1)) = self.zoom();
        for (a, b) in [
            ((x.0, y0), (x.1, y0)),
            ((x.0, y1), (x.1, y1)),
            ((x.0, y0), (x.0, y1)),
        ] {
            dashed(main, a, b, GUIDE.stroke_width(1))?;
        }
        let goal = self.goal;
        let milli = move |th: f64| 1e3 * (th - goal);
        let sub = inset_area(area, main, at);
        sub.fill(&WHITE).drawn()?;
        let y = (milli(y0), milli(y1));
        let mut c = inset_chart(&sub, x, y, "t (s)", &self.joint.offset_milli())?;
        dashed(&mut c, (x.0, 0.0), (x.1, 0.0), GUIDE.stroke_width(1))?;
        self.lines(&mut c, false, milli)?;
        Ok(())
    }
}
