//! Fig. 5: one parameter's minimising and maximising commands, their
//! motions, and the final-position error over a dense parameter sweep.

use std::path::{Path, PathBuf};

use equifinal_recipe::Results;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::data::{CaseModel, Motion, Sweep, find_case, linspace};
use crate::fig3::{command_desc, time_axis_end};
use crate::panels::{CommandPanel, ErrorPanel, MotionPanel};
use crate::render::{self, Drawn, Figure, bold, padded, short};
use crate::{FIG5_SIZE, Format, PlotError, SWEEP_RANGE};

/// Samples per motion.
const SAMPLES: usize = 600;

/// One column of Fig. 5: a case's command, motions and sweep.
struct Column {
    heading: String,
    command: Vec<(f64, f64)>,
    set_points: Vec<(f64, f64)>,
    motions: Vec<Motion>,
    sweep: Sweep,
    samples: Vec<(f64, f64)>,
}

/// Everything Fig. 5 shows.
pub(crate) struct Fig5 {
    title: String,
    columns: [Column; 2],
    limit: f64,
    command_desc: String,
    x_desc: String,
    models: usize,
    goal: f64,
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
        let task = models[0].problem.task().clone();
        let last = models[0].last_rest()?.max(models[1].last_rest()?);
        let t_end = time_axis_end(last, task.stroke_time);
        let (lo, hi, n) = SWEEP_RANGE;
        let changes = linspace(lo, hi, n);
        let column = |m: &CaseModel, word: &str| -> Result<Column, PlotError> {
            Ok(Column {
                heading: format!("{word}: E = {} rad", short(m.case.objective)),
                command: m.command(t_end, 0),
                set_points: m.set_points(0),
                motions: m.motions(t_end, SAMPLES, 0)?,
                sweep: m.sweep(&changes, 0),
                samples: m.samples(0)?,
            })
        };
        let columns = [
            column(&models[0], "minimised")?,
            column(&models[1], "maximised")?,
        ];
        let actuator = models[0].problem.actuator();
        let symbols = models[0].symbols();
        Ok(Fig5 {
            title: if models[0].case.parameters.len() == 1 {
                format!("Parameter {label} ({symbols}): robust and sensitive commands")
            } else {
                format!("Parameters {symbols} varied together: robust and sensitive commands")
            },
            models: models[0].models(),
            columns,
            limit: actuator.limit(),
            command_desc: command_desc(actuator.command_name(), actuator.command_unit()),
            x_desc: format!("change of {symbols} (%)"),
            goal: task.goal[0],
            stroke_time: task.stroke_time,
            t_end,
        })
    }

    /// Position range shared by both motion panels.
    fn motion_range(&self) -> (f64, f64) {
        let (lo, hi) = render::extent(
            self.columns
                .iter()
                .flat_map(|c| c.motions.iter())
                .flat_map(|m| m.path.iter().map(|p| p.1))
                .chain([self.goal]),
        );
        padded(lo, hi, 0.06, 1e-3)
    }

    /// Error range shared by both sweep panels.
    fn error_range(&self) -> (f64, f64) {
        let (lo, hi) = render::extent(
            self.columns
                .iter()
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
        FIG5_SIZE
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let (head, body) = root.split_vertically(30);
        head.titled(&self.title, bold(16)).drawn()?;
        let (heads, body) = body.split_vertically(26);
        let cols = body.split_evenly((1, 2));
        let hcols = heads.split_evenly((1, 2));
        let y_motion = self.motion_range();
        let y_error = self.error_range();
        let letters = [["(a)", "(c)", "(e)"], ["(b)", "(d)", "(f)"]];
        for (j, (col, data)) in cols.iter().zip(&self.columns).enumerate() {
            hcols[j].titled(&data.heading, bold(15)).drawn()?;
            let h = col.dim_in_pixel().1;
            let rows = col.split_by_breakpoints([] as [u32; 0], [h * 27 / 100, h * 62 / 100]);
            let [a, c, e] = [&rows[0], &rows[1], &rows[2]];
            CommandPanel {
                caption: &format!("{} command", letters[j][0]),
                points: &data.command,
                set_points: &data.set_points,
                limit: self.limit,
                y_desc: &self.command_desc,
                stroke_time: self.stroke_time,
                t_end: self.t_end,
                y_label_area: 56,
            }
            .draw(a)?;
            MotionPanel {
                caption: &format!(
                    "{} motions of the {} models",
                    letters[j][1],
                    render::count(self.models)
                ),
                motions: &data.motions,
                goal: self.goal,
                stroke_time: self.stroke_time,
                t_end: self.t_end,
                y: y_motion,
                legend: j == 1,
                inset: j == 0,
                y_label_area: 56,
            }
            .draw(c)?;
            let skipped = if data.sweep.skipped > 0 { " *" } else { "" };
            ErrorPanel {
                caption: &format!("{} final-position error{skipped}", letters[j][2]),
                sweep: &data.sweep,
                samples: &data.samples,
                x_desc: &self.x_desc,
                y: y_error,
                inset: j == 0,
                y_label_area: 56,
            }
            .draw(e)?;
        }
        Ok(())
    }
}

/// Draws Fig. 5 for parameter group `parameter` (e.g.
/// [`crate::DEFAULT_PARAMETER`]) of `results`, which must hold the cases
/// `PARAMETER/minimise` and `PARAMETER/maximise`: (a, b) their command
/// profiles; (c, d) θ(t) of the five models under each, with an enlargement
/// of the run-out of the minimised one; (e, f) the final-position error
/// `θ_rest − goal` over a dense sweep ([`SWEEP_RANGE`]) of the parameter's
/// relative change, with the sampled models as circles and an enlargement
/// around them in (e). Sweep points whose simulation fails (a runaway
/// run-out) are left out and counted in the legend.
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
