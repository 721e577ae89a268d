//! Fig. 3: one command profile and the five motions it causes, a command
//! panel and a motion panel per joint.

use std::path::{Path, PathBuf};

use equifinal_recipe::Results;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::data::{CaseModel, Motion};
use crate::joint::{JointAxis, error_unit, letter, with_unit};
use crate::panels::{CommandPanel, MotionPanel};
use crate::render::{self, Drawn, Figure, bold, padded, short};
use crate::{Format, PlotError, fig3_size};

/// Samples per motion.
const SAMPLES: usize = 800;

/// What Fig. 3 shows of one joint: its command and its motions.
struct JointPanels {
    axis: JointAxis,
    command: Vec<(f64, f64)>,
    set_points: Vec<(f64, f64)>,
    hold_note: Option<String>,
    motions: Vec<Motion>,
    goal: f64,
}

/// Everything Fig. 3 shows, computed from a results file.
pub(crate) struct Fig3 {
    title: String,
    limit: f64,
    command_desc: String,
    joints: Vec<JointPanels>,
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

/// The note beside a nonzero holding command, e.g. `holding 0.571 A`
/// (none for the zero of a horizontal arm).
pub(crate) fn hold_note(hold: f64, unit: &str) -> Option<String> {
    (hold != 0.0).then(|| format!("holding {}", with_unit(&short(hold), unit)))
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
        let actuator = model.problem.actuator();
        let joints = JointAxis::all(model.problem.joints())
            .into_iter()
            .zip(model.motions(t_end, SAMPLES)?)
            .enumerate()
            .map(|(j, (axis, motions))| JointPanels {
                axis,
                command: model.command(t_end, j),
                set_points: model.set_points(j),
                hold_note: hold_note(model.signal.hold[j], actuator.command_unit()),
                motions,
                goal: model.goal(j),
            })
            .collect();
        let e = with_unit(
            &short(model.case.objective),
            &error_unit(model.problem.joints()),
        );
        Ok(Fig3 {
            title: format!(
                "Case {} (E = {e}): a command and the motions it causes",
                model.case.name
            ),
            limit: actuator.limit(),
            command_desc: command_desc(actuator.command_name(), actuator.command_unit()),
            joints,
            stroke_time: task.stroke_time,
            t_end,
        })
    }
}

impl Figure for Fig3 {
    fn size(&self) -> (u32, u32) {
        fig3_size(self.joints.len())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (head, body) = root.split_vertically(30);
        head.titled(&self.title, bold(16)).drawn()?;
        let blocks = body.split_evenly((self.joints.len(), 1));
        for (j, (block, data)) in blocks.iter().zip(&self.joints).enumerate() {
            let (top, bottom) = block.split_vertically(230);
            CommandPanel {
                caption: &data.axis.caption(&letter(2 * j), "command"),
                points: &data.command,
                set_points: &data.set_points,
                limit: self.limit,
                y_desc: &self.command_desc,
                stroke_time: self.stroke_time,
                t_end: self.t_end,
                y_label_area: 62,
                hold_note: data.hold_note.as_deref(),
            }
            .draw(&top)?;
            let (lo, hi) = render::extent(
                data.motions
                    .iter()
                    .flat_map(|m| m.path.iter().map(|p| p.1))
                    .chain([data.goal]),
            );
            let what = format!(
                "motions of the {} models",
                render::count(data.motions.len())
            );
            MotionPanel {
                caption: &data.axis.caption(&letter(2 * j + 1), &what),
                motions: &data.motions,
                joint: &data.axis,
                goal: data.goal,
                stroke_time: self.stroke_time,
                t_end: self.t_end,
                y: padded(lo, hi, 0.06, 1e-3),
                legend: j == 0,
                inset: false,
                y_label_area: 62,
            }
            .draw(&bottom)?;
        }
        Ok(())
    }
}

/// Draws Fig. 3 for case `case` (e.g. [`crate::DEFAULT_FIG3_CASE`]) of
/// `results`: per joint, the case's command profile over the stroke and
/// the holding command through the run-out, and the joint's position over
/// time for the nominal model and every variant until all are at rest.
/// Joints are stacked from the top in the plant's order (see
/// [`crate::fig3_size`]).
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
    fn only_a_nonzero_holding_command_gets_a_note() {
        assert_eq!(hold_note(0.0, "A"), None);
        assert_eq!(hold_note(0.5711, "A").as_deref(), Some("holding 0.571 A"));
    }

    #[test]
    fn the_time_axis_covers_the_last_rest() {
        assert!(time_axis_end(1.3, 1.0) > 1.3);
        // Everything at rest at t_f: still show a little run-out.
        assert!(time_axis_end(1.0, 1.0) > 1.05);
    }
}
