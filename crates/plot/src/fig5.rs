//! Fig. 5: one parameter's minimising and maximising commands, their
//! motions, and the final-position error over a dense parameter sweep, a
//! block of these panels per joint.

use std::path::{Path, PathBuf};

use equifinal_recipe::Results;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::data::{CaseModel, Motion, Sweep, find_case, linspace};
use crate::fig3::{command_desc, hold_note, time_axis_end};
use crate::joint::{JointAxis, error_unit, letter, with_unit};
use crate::panels::{CommandPanel, ErrorPanel, MotionPanel};
use crate::render::{self, Drawn, Figure, bold, padded, short};
use crate::{Format, PlotError, SWEEP_RANGE, fig5_size};

/// Samples per motion.
const SAMPLES: usize = 600;

/// What one column of Fig. 5 shows of one joint: its command, motions and
/// sweep under the column's case.
struct Cell {
    command: Vec<(f64, f64)>,
    set_points: Vec<(f64, f64)>,
    hold_note: Option<String>,
    motions: Vec<Motion>,
    sweep: Sweep,
    samples: Vec<(f64, f64)>,
}

/// One column of Fig. 5: a case, with a cell per joint.
struct Column {
    heading: String,
    cells: Vec<Cell>,
}

/// One joint of Fig. 5: its axes and goal.
struct JointRow {
    axis: JointAxis,
    goal: f64,
}

/// Everything Fig. 5 shows.
pub(crate) struct Fig5 {
    title: String,
    columns: [Column; 2],
    joints: Vec<JointRow>,
    limit: f64,
    command_desc: String,
    x_desc: String,
    models: usize,
    stroke_time: f64,
    t_end: f64,
}

/// The minimise and maximise case names of parameter group `label`.
fn case_names(label: &str) -> [String; 2] {
    [format!("{label}/minimise"), format!("{label}/maximise")]
}

/// Whether `results` holds both cases Fig. 5 needs for `label`.
pub(crate) fn has_both_cases(results: &Results, label: &str) -> bool {
    case_names(label).iter().all(|n| results.case(n).is_some())
}

impl Fig5 {
    /// Re-simulates both cases of parameter group `label` and sweeps them.
    pub fn compute(results: &Results, label: &str) -> Result<Self, PlotError> {
        let [min_name, max_name] = case_names(label);
        // Name the missing case before any simulation.
        find_case(results, &min_name)?;
        find_case(results, &max_name)?;
        let models = [
            CaseModel::load(results, &min_name)?,
            CaseModel::load(results, &max_name)?,
        ];
        let problem = &models[0].problem;
        let task = problem.task().clone();
        let last = models[0].last_rest()?.max(models[1].last_rest()?);
        let t_end = time_axis_end(last, task.stroke_time);
        let (lo, hi, n) = SWEEP_RANGE;
        let changes = linspace(lo, hi, n);
        let actuator = problem.actuator();
        let e_unit = error_unit(problem.joints());
        let column = |m: &CaseModel, word: &str| -> Result<Column, PlotError> {
            let cells = m
                .motions(t_end, SAMPLES)?
                .into_iter()
                .zip(m.sweeps(&changes))
                .enumerate()
                .map(|(j, (motions, sweep))| {
                    Ok(Cell {
                        command: m.command(t_end, j),
                        set_points: m.set_points(j),
                        hold_note: hold_note(m.signal.hold[j], actuator.command_unit()),
                        motions,
                        sweep,
                        samples: m.samples(j)?,
                    })
                })
                .collect::<Result<_, PlotError>>()?;
            Ok(Column {
                heading: format!(
                    "{word}: E = {}",
                    with_unit(&short(m.case.objective), &e_unit)
                ),
                cells,
            })
        };
        let columns = [
            column(&models[0], "minimised")?,
            column(&models[1], "maximised")?,
        ];
        let joints = JointAxis::all(problem.joints())
            .into_iter()
            .enumerate()
            .map(|(j, axis)| JointRow {
                axis,
                goal: task.goal[j],
            })
            .collect();
        let symbols = models[0].symbols();
        Ok(Fig5 {
            title: if models[0].case.parameters.len() == 1 {
                format!("Parameter {label} ({symbols}): robust and sensitive commands")
            } else {
                format!("Parameters {symbols} varied together: robust and sensitive commands")
            },
            models: models[0].models(),
            columns,
            joints,
            limit: actuator.limit(),
            command_desc: command_desc(actuator.command_name(), actuator.command_unit()),
            x_desc: format!("change of {symbols} (%)"),
            stroke_time: task.stroke_time,
            t_end,
        })
    }

    /// The cells of joint `j`, one per column.
    fn cells(&self, j: usize) -> impl Iterator<Item = &Cell> {
        self.columns.iter().map(move |c| &c.cells[j])
    }

    /// Position range shared by both motion panels of joint `j`.
    fn motion_range(&self, j: usize) -> (f64, f64) {
        let (lo, hi) = render::extent(
            self.cells(j)
                .flat_map(|c| c.motions.iter())
                .flat_map(|m| m.path.iter().map(|p| p.1))
                .chain([self.joints[j].goal]),
        );
        padded(lo, hi, 0.06, 1e-3)
    }

    /// Error range shared by both sweep panels of joint `j`.
    fn error_range(&self, j: usize) -> (f64, f64) {
        let (lo, hi) = render::extent(
            self.cells(j)
                .flat_map(|c| {
                    c.sweep
                        .points
                        .iter()
                        .filter_map(|p| p.1)
                        .chain(c.samples.iter().map(|p| p.1))
                })
                .chain([0.0]),
        );
        padded(lo, hi, 0.08, 1e-4)
    }
}

impl Figure for Fig5 {
    fn size(&self) -> (u32, u32) {
        fig5_size(self.joints.len())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (head, body) = root.split_vertically(30);
        head.titled(&self.title, bold(16)).drawn()?;
        let (heads, body) = body.split_vertically(26);
        for (hcol, column) in heads.split_evenly((1, 2)).iter().zip(&self.columns) {
            hcol.titled(&column.heading, bold(15)).drawn()?;
        }
        // A block of three rows per joint, in two columns; panels are
        // lettered along the rows: (a, b) commands, (c, d) motions, ….
        let blocks = body.split_evenly((self.joints.len(), 2));
        for (k, block) in blocks.iter().enumerate() {
            let (j, col) = (k / 2, k % 2);
            let (joint, cell) = (&self.joints[j], &self.columns[col].cells[j]);
            let panel = |row: usize| letter(2 * (3 * j + row) + col);
            let h = block.dim_in_pixel().1;
            let rows = block.split_by_breakpoints([] as [u32; 0], [h * 27 / 100, h * 62 / 100]);
            CommandPanel {
                caption: &joint.axis.caption(&panel(0), "command"),
                points: &cell.command,
                set_points: &cell.set_points,
                limit: self.limit,
                y_desc: &self.command_desc,
                stroke_time: self.stroke_time,
                t_end: self.t_end,
                y_label_area: 56,
                hold_note: cell.hold_note.as_deref(),
            }
            .draw(&rows[0])?;
            let what = format!("motions of the {} models", render::count(self.models));
            MotionPanel {
                caption: &joint.axis.caption(&panel(1), &what),
                motions: &cell.motions,
                joint: &joint.axis,
                goal: joint.goal,
                stroke_time: self.stroke_time,
                t_end: self.t_end,
                y: self.motion_range(j),
                legend: col == 1,
                inset: col == 0,
                y_label_area: 56,
            }
            .draw(&rows[1])?;
            let skipped = if cell.sweep.skipped > 0 { " *" } else { "" };
            ErrorPanel {
                caption: &joint
                    .axis
                    .caption(&panel(2), &format!("final-position error{skipped}")),
                sweep: &cell.sweep,
                samples: &cell.samples,
                x_desc: &self.x_desc,
                joint: &joint.axis,
                y: self.error_range(j),
                inset: col == 0,
                y_label_area: 56,
            }
            .draw(&rows[2])?;
        }
        Ok(())
    }
}

/// Draws Fig. 5 for parameter group `parameter` (e.g.
/// [`crate::DEFAULT_PARAMETER`]) of `results`, which must hold the cases
/// `PARAMETER/minimise` and `PARAMETER/maximise`: (a, b) their command
/// profiles, with the holding command through the run-out; (c, d) θ(t) of
/// the five models under each, with an enlargement of the run-out of the
/// minimised one; (e, f) the final-position error `θ_rest − goal` over a
/// dense sweep ([`SWEEP_RANGE`]) of the parameter's relative change, with
/// the sampled models as circles and an enlargement around them in (e).
/// Sweep points whose simulation fails (a runaway run-out) are left out and
/// counted in the legend. A plant with several joints gets these six panels
/// per joint, stacked in the plant's order and lettered on, each captioned
/// with the joint's name (see [`crate::fig5_size`]).
///
/// For a group of several parameters the sweep changes all of them by the
/// same amount. The file is `out` with the format's extension; its path is
/// returned.
///
/// # Errors
/// If a case is absent, its recipe cannot be rebuilt (plant plugin not
/// linked), a sampled model cannot be simulated, or the file cannot be
/// written.
pub fn fig5(
    results: &Results,
    parameter: &str,
    out: &Path,
    format: Format,
) -> Result<PathBuf, PlotError> {
    render::render(&Fig5::compute(results, parameter)?, out, format)
}
