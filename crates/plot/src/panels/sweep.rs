//! The final-position error over a dense sweep of the parameter.

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::render::{
    Drawn, Frac, GUIDE, LEGEND, clip, corners, dashed, emptiest, extent, font, legend_position,
    padded,
};

use super::{Chart, chart, inset_area, inset_chart, worth_zooming};
use crate::data::Sweep;
use crate::joint::JointAxis;

/// One joint's final-position error over a dense sweep of the parameter, with the
/// sampled models as circles and an optional enlargement around nominal.
pub(crate) struct ErrorPanel<'a> {
    /// Caption above the plot.
    pub caption: &'a str,
    /// The dense sweep.
    pub sweep: &'a Sweep,
    /// The sampled models, `(change, error)`.
    pub samples: &'a [(f64, f64)],
    /// Axis description of the change, e.g. `change of μc (%)`.
    pub x_desc: &'a str,
    /// The joint shown: names the error axis.
    pub joint: &'a JointAxis,
    /// Error axis range, in the joint's unit.
    pub y: (f64, f64),
    /// Whether to enlarge the error around nominal (the sampled range).
    pub inset: bool,
    /// Width of the y label area, px.
    pub y_label_area: u32,
}

impl ErrorPanel<'_> {
    /// Draws the panel onto `area`; the change axis is in percent.
    pub fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (lo, hi) = extent(self.sweep.points.iter().map(|p| 100.0 * p.0));
        let x = (lo, hi);
        let mut c = chart(
            area,
            self.caption,
            x,
            self.y,
            self.x_desc,
            &self.joint.error(),
            self.y_label_area,
        )?;
        dashed(&mut c, (x.0, 0.0), (x.1, 0.0), GUIDE.stroke_width(1))?;
        self.curve(&mut c, true, |e| e)?;

        let pts: Vec<(f64, f64)> = self
            .sweep
            .points
            .iter()
            .filter_map(|&(ch, e)| e.map(|e| (100.0 * ch, e)))
            .collect();
        let legend_box = corners(0.62, 0.2);
        let inset_box = corners(0.6, 0.42);
        let mut taken = vec![];
        if self.inset && worth_zooming(self.zoom().1, self.y) {
            let i = emptiest(&pts, x, self.y, &inset_box, &[]);
            taken.push(inset_box[i]);
            self.enlargement(area, &mut c, inset_box[i])?;
        }
        let i = emptiest(&pts, x, self.y, &legend_box, &taken);
        c.configure_series_labels()
            .position(legend_position(i))
            .margin(8)
            .label_font(font(LEGEND))
            .background_style(WHITE.mix(0.92))
            .border_style(GUIDE)
            .draw()
            .drawn()?;
        Ok(())
    }

    /// The sweep as line pieces (gaps where runs failed) and the samples,
    /// errors mapped by `map` and clipped to the chart.
    fn curve<DB: DrawingBackend>(
        &self,
        c: &mut Chart<'_, DB>,
        labelled: bool,
        map: impl Fn(f64) -> f64,
    ) -> Result<(), String> {
        let (xr, yr) = (c.x_range(), c.y_range());
        let window = ((xr.start, xr.end), (yr.start, yr.end));
        let inside = |p: (f64, f64)| {
            p.0 >= window.0.0 && p.0 <= window.0.1 && p.1 >= window.1.0 && p.1 <= window.1.1
        };
        let line = RGBColor(30, 80, 160);
        let mut first = true;
        for run in self.sweep.points.split(|p| p.1.is_none()) {
            let path: Vec<(f64, f64)> = run
                .iter()
                .filter_map(|&(ch, e)| e.map(|e| (100.0 * ch, map(e))))
                .collect();
            for piece in clip(&path, window.0, window.1) {
                let s = c
                    .draw_series(LineSeries::new(piece, line.stroke_width(2)))
                    .drawn()?;
                if labelled && first {
                    let n = self.sweep.points.len();
                    let mut label = format!("dense sweep, {n} points");
                    if self.sweep.skipped > 0 {
                        let why = self.sweep.reason.unwrap_or("failed");
                        label += &format!(" ({} skipped: {why})", self.sweep.skipped);
                    }
                    s.label(label).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], line.stroke_width(2))
                    });
                }
                first = false;
            }
        }
        let s = c
            .draw_series(
                self.samples
                    .iter()
                    .map(|&(ch, e)| (100.0 * ch, map(e)))
                    .filter(|&p| inside(p))
                    .map(|p| Circle::new(p, 5, BLACK.stroke_width(2))),
            )
            .drawn()?;
        if labelled {
            s.label("sampled models (objective)")
                .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.stroke_width(2)));
        }
        Ok(())
    }

    /// The enlarged window: the sampled changes (in %) and a little beside,
    /// and every error there.
    fn zoom(&self) -> ((f64, f64), (f64, f64)) {
        let (s_lo, s_hi) = extent(self.samples.iter().map(|p| p.0));
        let half = 0.1 * (s_hi - s_lo).max(0.1);
        let (x0, x1) = (100.0 * (s_lo - half), 100.0 * (s_hi + half));
        let (lo, hi) = extent(
            self.sweep
                .points
                .iter()
                .filter(|p| 100.0 * p.0 >= x0 && 100.0 * p.0 <= x1)
                .filter_map(|p| p.1)
                .chain(self.samples.iter().map(|p| p.1))
                .chain(std::iter::once(0.0)),
        );
        ((x0, x1), padded(lo, hi, 0.1, 1e-6))
    }

    /// An enlargement over the sampled range in the box `at`, in
    /// thousandths of the unit (mrad for an arm).
    fn enlargement<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        main: &mut Chart<'_, DB>,
        at: Frac,
    ) -> Result<(), String> {
        let ((x0, x1), y) = self.zoom();
        for (a, b) in [
            ((x0, y.0), (x1, y.0)),
            ((x0, y.1), (x1, y.1)),
            ((x0, y.0), (x0, y.1)),
            ((x1, y.0), (x1, y.1)),
        ] {
            dashed(main, a, b, GUIDE.stroke_width(1))?;
        }
        let sub = inset_area(area, main, at);
        sub.fill(&WHITE).drawn()?;
        let mut c = inset_chart(
            &sub,
            (x0, x1),
            (1e3 * y.0, 1e3 * y.1),
            "change (%)",
            &self.joint.error_milli(),
        )?;
        dashed(&mut c, (x0, 0.0), (x1, 0.0), GUIDE.stroke_width(1))?;
        self.curve(&mut c, false, |e| 1e3 * e)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Format;
    use crate::render::{Figure, render};

    struct OnlyErrors(Sweep, Vec<(f64, f64)>, Vec<JointAxis>);

    impl Figure for OnlyErrors {
        fn size(&self) -> (u32, u32) {
            (400, 300)
        }
        fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
            ErrorPanel {
                caption: "(e)",
                sweep: &self.0,
                samples: &self.1,
                x_desc: "change (%)",
                joint: &self.2[0],
                y: (-0.01, 0.01),
                inset: true,
                y_label_area: 56,
            }
            .draw(root)
        }
    }

    #[test]
    fn failed_sweep_points_leave_gaps_and_are_counted() {
        let points = (0..21)
            .map(|k| {
                let c = -0.3 + 0.03 * k as f64;
                let e = if (5..7).contains(&k) {
                    None
                } else {
                    Some(0.02 * c * c)
                };
                (c, e)
            })
            .collect();
        let sweep = Sweep {
            points,
            skipped: 2,
            reason: Some("runaway"),
        };
        let samples = vec![(-0.2, 0.0008), (0.0, 0.0), (0.2, 0.0008)];
        let joints = JointAxis::all(&[equifinal_core::Joint::new("joint", "rad")]);
        let fig = OnlyErrors(sweep, samples, joints);
        let dir = crate::testutil::temp_dir("sweep");
        for format in Format::ALL {
            let path = render(&fig, &dir.join("e"), format).unwrap();
            if format == Format::Svg {
                let text = crate::testutil::check_svg(&path, (400, 300));
                assert!(
                    text.contains("(2 skipped: runaway)"),
                    "legend counts the gaps"
                );
            } else {
                crate::testutil::check_png(&path, (400, 300));
            }
        }
        std::fs::remove_dir_all(dir).unwrap();
    }
}
