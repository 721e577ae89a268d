//! Fig. 3: one command profile and the five motions it causes.

use std::path::{Path, PathBuf};

use equifinal_recipe::Results;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::data::{CaseModel, Motion};
use crate::panels::{CommandPanel, MotionPanel};
use crate::render::{self, Drawn, Figure, bold, padded, short};
use crate::{FIG3_SIZE, Format, PlotError};

/// Samples per motion.
const SAMPLES: usize = 800;

/// Everything Fig. 3 shows, computed from a results file.
pub(crate) struct Fig3 {
    title: String,
    command: Vec<(f64, f64)>,
    set_points: Vec<(f64, f64)>,
    limit: f64,
    command_desc: String,
    motions: Vec<Motion>,
    goal: f64,
    stroke_time: f64,
    t_end: f64,
}

/// Axis description of an actuator's command, e.g. `current I (A)`.
pub(crate) fn command_desc(name: &str, unit: &str) -> String {
    let symbol = match name {
        "current" => " I",
        "voltage" => " U",
        _ => "",
    };
    format!("{name}{symbol} ({unit})")
}

/// The end of the time axis: a little after the last model rests.
pub(crate) fn time_axis_end(last_rest: f64, stroke_time: f64) -> f64 {
    let runout = (last_rest - stroke_time).max(0.1 * stroke_time);
    stroke_time + 1.15 * runout
}

impl Fig3 {
    /// Re-simulates case `name` of `results`.
    pub fn compute(results: &Results, name: &str) -> Result<Self, PlotError> {
        let model = CaseModel::load(results, name)?;
        let task = model.problem.task();
        let t_end = time_axis_end(model.last_rest()?, task.stroke_time);
        let motions = model.motions(t_end, SAMPLES, 0)?;
        let actuator = model.problem.actuator();
        let title = format!(
            "Case {} (E = {} rad): a command and the motions it causes",
            model.case.name,
            short(model.case.objective),
        );
        Ok(Fig3 {
            title,
            command: model.command(t_end, 0),
            set_points: model.set_points(0),
            limit: actuator.limit(),
            command_desc: command_desc(actuator.command_name(), actuator.command_unit()),
            motions,
            goal: task.goal[0],
            stroke_time: task.stroke_time,
            t_end,
        })
    }
}

impl Figure for Fig3 {
    fn size(&self) -> (u32, u32) {
        FIG3_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (head, body) = root.split_vertically(30);
        head.titled(&self.title, bold(16)).drawn()?;
        let (top, bottom) = body.split_vertically(230);
        CommandPanel {
            caption: "(a) command",
            points: &self.command,
            set_points: &self.set_points,
            limit: self.limit,
            y_desc: &self.command_desc,
            stroke_time: self.stroke_time,
            t_end: self.t_end,
            y_label_area: 62,
        }
        .draw(&top)?;
        let (lo, hi) = render::extent(
            self.motions
                .iter()
                .flat_map(|m| m.path.iter().map(|p| p.1))
                .chain([self.goal]),
        );
        MotionPanel {
            caption: &format!(
                "(b) motions of the {} models",
                render::count(self.motions.len())
            ),
            motions: &self.motions,
            goal: self.goal,
            stroke_time: self.stroke_time,
            t_end: self.t_end,
            y: padded(lo, hi, 0.06, 1e-3),
            legend: true,
            inset: false,
            y_label_area: 62,
        }
        .draw(&bottom)
    }
}

/// Draws Fig. 3 for case `case` (e.g. [`crate::DEFAULT_FIG3_CASE`]) of
/// `results`: the case's command profile over the stroke and run-out, and
/// θ(t) of the nominal model and every variant until all are at rest.
///
/// The file is `out` with the format's extension; its path is returned.
///
/// # Errors
/// If the case is absent, its recipe cannot be rebuilt (plant plugin not
/// linked), a model cannot be simulated, or the file cannot be written.
pub fn fig3(
    results: &Results,
    case: &str,
    out: &Path,
    format: Format,
) -> Result<PathBuf, PlotError> {
    render::render(&Fig3::compute(results, case)?, out, format)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_descriptions_name_quantity_and_unit() {
        assert_eq!(command_desc("current", "A"), "current I (A)");
        assert_eq!(command_desc("voltage", "V"), "voltage U (V)");
        assert_eq!(command_desc("duty", "1"), "duty (1)");
    }

    #[test]
    fn the_time_axis_covers_the_last_rest() {
        assert!(time_axis_end(1.3, 1.0) > 1.3);
        // Everything at rest at t_f: still show a little run-out.
        assert!(time_axis_end(1.0, 1.0) > 1.05);
    }
}
