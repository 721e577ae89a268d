//! The paper's hardware experiment (Section IV: Table IV, Figs. 6 and 7) on
//! the emulated rig.
//!
//! 1. [`LoadedTable4`] reads a Table IV recipe (`experiments/table4.toml`):
//!    the model, a three-segment piecewise-constant current profile, the
//!    grid of first set points, the parameter values of Table III and the
//!    emulated rig's settings.
//! 2. [`profiles`] builds the grid: at each first set point the other two
//!    set points are solved by Newton on the exact simulator
//!    (`Problem::evaluate_with_gradient` gives the residuals' exact
//!    Jacobian) so that the *nominal* model ends at the goal at rest,
//!    θ(t_f) = goal and ω(t_f) = 0; values with no solution within the
//!    current limit are skipped.
//! 3. [`run_study`] replays every profile on a fresh emulated EPOS2 (an
//!    in-memory pipe and the recipe's [`EmulatedClock`](crate::EmulatedClock),
//!    by default a [`SimulatedClock`](crate::SimulatedClock), on which the
//!    study repeats bit for bit) at each value of each parameter, one at a
//!    time, and computes per profile E = RMS over the non-nominal values of
//!    the final position minus the nominal replay's final position (as the
//!    paper does), beside the same E of the exact model; then Table IV:
//!    E_min, E_max over the grid and f = 1 − E_min/E_max.

mod figures;
mod kind;
mod recipe;
mod solve;
mod study;

use std::path::{Path, PathBuf};

pub use figures::figures;
pub use recipe::{
    ARM_PARAMETERS, GridStudy, LoadedTable4, RIG_PARAMETERS, RigArm, RigParameter, RigSpec, Span,
    Table4, Table4Reference,
};
pub use solve::{Grid, GridProfile, profiles, profiles_with, solve_at};
pub use study::{
    CurvePoint, Extremes, KeptProfile, ParameterRun, ProfileRun, ProfileStore, Replay,
    StudyProgress, TABLE4_FORMAT, Table4Results, Table4Row, Table4Run, run_study, run_study_with,
};

use crate::RigError;

/// Why a Table IV study could not be loaded or run; every variant names the
/// file or the replay.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Table4Error {
    /// Occurs when a file cannot be read or written.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// Occurs when the TOML (or a results file) is malformed or does not
    /// match its shape.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and field.
        message: String,
    },
    /// Occurs when a value is out of range or inconsistent with another.
    #[error("{path}: {field}: {message}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field's path, e.g. `grid.points`.
        field: String,
        /// What is wrong, with the value.
        message: String,
    },
    /// Occurs when a replay on the emulated rig fails.
    #[error("{context}: {error}")]
    Rig {
        /// Which profile and value.
        context: String,
        /// What the rig reported.
        error: Box<RigError>,
    },
    /// Occurs when a figure cannot be drawn or its data read.
    #[error("{message}")]
    Plot {
        /// What went wrong, with the file.
        message: String,
    },
    /// Occurs when the exact model cannot simulate a replayed profile.
    #[error("{context}: {message}")]
    Simulation {
        /// Which profile and value.
        context: String,
        /// What went wrong.
        message: String,
    },
}

/// Writes `value` as pretty JSON to `path` atomically (a temporary file in
/// the same directory, synced, then renamed).
pub(crate) fn write_json_atomic<T: serde::Serialize>(
    value: &T,
    path: &Path,
) -> Result<(), Table4Error> {
    let err = |error| Table4Error::Io {
        path: path.to_path_buf(),
        error,
    };
    let text = serde_json::to_string_pretty(value).map_err(|e| err(e.into()))? + "\n";
    equifinal_core::fs::write_atomic(path, text.as_bytes()).map_err(err)
}

/// Table IV as text: per parameter E_min, E_max and f on the emulated rig,
/// on the exact model, and the published row.
pub fn render_table(results: &Table4Results) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let g = &results.grid;
    let _ = writeln!(
        s,
        "Table IV ({}): {} grid profiles of 3 set points, first set point {:+.4} … {:+.4} A; {} without a solution within the current limit{}",
        results.recipe_name,
        g.profiles.len(),
        g.range.0,
        g.range.1,
        g.infeasible(),
        g.scan_infeasible.map_or(String::new(), |n| format!(
            " (span = feasible: {n} of {} scanned over {:+} … {:+} A had none)",
            g.profiles.len(),
            g.asked.0,
            g.asked.1
        ))
    );
    let _ = writeln!(
        s,
        "{:<18} {:<14} {:>9} {:>9} {:>7}   {:>9} {:>9} {:>7}   {:>9} {:>9} {:>7}",
        "parameter",
        "values",
        "rig Emin",
        "rig Emax",
        "f",
        "model",
        "model",
        "f",
        "paper",
        "paper",
        "f"
    );
    for r in &results.table {
        let values: Vec<String> = r.values.iter().map(|v| format!("{v}")).collect();
        let (pe, px, pf) = r.reference.as_ref().map_or(
            ("—".to_string(), "—".to_string(), "—".to_string()),
            |x| {
                (
                    format!("{:.3}", x.e_min),
                    format!("{:.3}", x.e_max),
                    format!("{:.3}", x.f),
                )
            },
        );
        let _ = writeln!(
            s,
            "{:<18} {:<14} {:>9.4} {:>9.4} {:>7.3}   {:>9.4} {:>9.4} {:>7.3}   {:>9} {:>9} {:>7}",
            format!("{} ({})", r.symbol, r.unit),
            values.join(", "),
            r.rig.e_min,
            r.rig.e_max,
            r.rig.f,
            r.model.e_min,
            r.model.e_max,
            r.model.f,
            pe,
            px,
            pf
        );
    }
    for r in &results.table {
        let first = |i: usize| {
            results
                .profiles
                .iter()
                .find(|p| p.index == i)
                .map_or(f64::NAN, |p| p.first)
        };
        let _ = writeln!(
            s,
            "{}: rig minimised at first set point {:+.4} A, maximised at {:+.4} A (model: {:+.4}, {:+.4} A); |E_rig − E_model| ≤ {:.2e} rad, |E_rig − E_model at the applied set points| ≤ {:.2e} rad",
            r.symbol,
            first(r.rig.argmin),
            first(r.rig.argmax),
            first(r.model.argmin),
            first(r.model.argmax),
            r.max_rig_vs_model,
            r.max_rig_vs_model_applied
        );
    }
    s
}
