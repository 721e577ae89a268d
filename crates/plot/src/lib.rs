//! The paper's figures, drawn from an equifinal results file.
//!
//! A results file holds each case's best command `z` and the recipe text
//! that produced it; the figures rebuild the problem from that recipe and
//! re-simulate the motions, so nothing but the results file is needed:
//!
//! - [`fig3`]: one command profile and the five motions it causes, through
//!   the run-out (under the holding command) until every model is at rest
//!   (the paper's Fig. 3);
//! - [`fig4`]: per parameter, a bar from E minimised to E maximised on a
//!   log axis, the allowable error, and the published values beside
//!   (Fig. 4);
//! - [`fig5`]: for one parameter, the minimising and maximising profiles,
//!   their motions, and the final-position error over a dense sweep of the
//!   parameter (Fig. 5);
//! - Figs. 3 and 5 draw their panels once per joint, stacked in the
//!   plant's order and captioned with the joint's name when there are
//!   several; positions are labelled in each joint's unit (see
//!   [`fig3_size`], [`fig5_size`]);
//! - [`draw_all`] draws every figure a results file supports, and
//!   [`table_markdown`] renders its summary table.
//!
//! Text uses the bundled DejaVu Sans font, so no system font library is
//! needed. Re-simulating needs the plant's plugin linked into the program
//! (`use equifinal_arm1dof as _;`), as for running a recipe.
#![warn(missing_docs)]

mod bitmap;
mod data;
mod dispersion;
mod drift;
mod error;
mod fig3;
mod fig4;
mod fig5;
mod fig6;
mod fig7;
mod fig8;
mod joint;
mod panels;
mod render;
mod table;
#[cfg(test)]
mod testutil;

use std::path::{Path, PathBuf};

use equifinal_recipe::Results;

pub use dispersion::{DISPERSION_SIZE, DispersionData, DispersionSeries, dispersion};
pub use drift::{DriftData, DriftModel, DriftProfile, drift};
pub use error::PlotError;
pub use fig3::fig3;
pub use fig4::fig4;
pub use fig5::fig5;
pub use fig6::{FIG6_SIZE, Fig6Column, Fig6Data, Fig6Run, fig6};
pub use fig7::{FIG7_SIZE, Fig7Data, Fig7Series, fig7};
pub use fig8::{FIG8_SIZE, fig8};
pub use table::table_markdown;

/// Allowable final-position error of the paper, rad: 1 cm at the end of the
/// 0.4 m arm (E_max in Section II-F).
pub const ALLOWABLE_ERROR: f64 = 0.01 / 0.4;

/// The parameter Fig. 3 and Fig. 5 show by default, as in the paper.
pub const DEFAULT_PARAMETER: &str = "coulomb_friction";

/// The case Fig. 3 shows by default: the Coulomb friction minimiser.
pub const DEFAULT_FIG3_CASE: &str = "coulomb_friction/minimise";

/// Relative changes of the dense sweep in Fig. 5e/f: −30 % … +30 % in 121 points.
pub const SWEEP_RANGE: (f64, f64, usize) = (-0.3, 0.3, 121);

/// Image format of a figure file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// Scalable vector graphics; text stays text.
    Svg,
    /// Portable network graphics, one pixel per unit of the figure's size.
    Png,
}

impl Format {
    /// Both formats, SVG first.
    pub const ALL: [Format; 2] = [Format::Svg, Format::Png];

    /// File extension without the dot: `svg` or `png`.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Svg => "svg",
            Format::Png => "png",
        }
    }
}

impl std::fmt::Display for Format {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.extension())
    }
}

impl std::str::FromStr for Format {
    type Err = String;

    /// Parses `svg` or `png` (any case).
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "svg" => Ok(Format::Svg),
            "png" => Ok(Format::Png),
            _ => Err(format!("format {s:?} must be svg or png")),
        }
    }
}

/// Size in pixels (width, height) of Fig. 3 for a one-joint plant.
pub const FIG3_SIZE: (u32, u32) = fig3_size(1);
/// Width in pixels of Fig. 4; its height grows with the number of table rows
/// (see [`fig4_size`]).
pub const FIG4_WIDTH: u32 = 800;
/// Size in pixels (width, height) of Fig. 5 for a one-joint plant.
pub const FIG5_SIZE: (u32, u32) = fig5_size(1);

/// Size in pixels (width, height) of Fig. 3 for a plant of `joints` joints:
/// a 30 px title over a 590 px block (command and motions) per joint.
pub const fn fig3_size(joints: usize) -> (u32, u32) {
    (800, 30 + 590 * at_least_one(joints))
}

/// Size in pixels (width, height) of Fig. 5 for a plant of `joints` joints:
/// a 56 px title and column headings over a 984 px block (commands,
/// motions, sweeps) per joint.
pub const fn fig5_size(joints: usize) -> (u32, u32) {
    (800, 56 + 984 * at_least_one(joints))
}

/// `n` as a pixel multiplier, at least 1.
const fn at_least_one(n: usize) -> u32 {
    if n > 1 { n as u32 } else { 1 }
}

/// Size in pixels (width, height) of Fig. 4 for a table of `rows` rows.
pub fn fig4_size(rows: usize) -> (u32, u32) {
    (FIG4_WIDTH, 130 + 62 * rows.max(1) as u32)
}

/// Draws every figure `results` supports into `out_dir`, once per format,
/// and returns the files written.
///
/// Fig. 3 needs the case [`DEFAULT_FIG3_CASE`], Fig. 4 a non-empty summary
/// table, Fig. 5 both cases of [`DEFAULT_PARAMETER`]; a figure whose data is
/// absent is skipped (a results file without a Coulomb friction case draws
/// Fig. 4 only). A whole sweep's results draw Fig. 8's panel of that sweep
/// (`fig8`; the book's Fig. 8 puts four sweeps side by side), unless it has
/// no factor of improvement and no infeasible point to show. Files are
/// named `fig3`, `fig4`, `fig5` and `fig8` with the format's extension.
///
/// # Errors
/// If the directory cannot be created, a present case cannot be
/// re-simulated, or a file cannot be written.
pub fn draw_all(
    results: &Results,
    out_dir: &Path,
    formats: &[Format],
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(out_dir).map_err(|source| PlotError::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    if results.case(DEFAULT_FIG3_CASE).is_some() {
        let fig = fig3::Fig3::compute(results, DEFAULT_FIG3_CASE)?;
        for &format in formats {
            written.push(render::render(&fig, &out_dir.join("fig3"), format)?);
        }
    }
    if !results.table.is_empty() {
        let fig = fig4::Fig4::compute(results)?;
        for &format in formats {
            written.push(render::render(&fig, &out_dir.join("fig4"), format)?);
        }
    }
    if fig5::has_both_cases(results, DEFAULT_PARAMETER) {
        let fig = fig5::Fig5::compute(results, DEFAULT_PARAMETER)?;
        for &format in formats {
            written.push(render::render(&fig, &out_dir.join("fig5"), format)?);
        }
    }
    if results.sweep.as_ref().is_some_and(fig8::has_data) && results.shard.is_none() {
        // One sweep: Fig. 8's panel of that sweep.
        for &format in formats {
            written.push(fig8::fig8(&[results], &out_dir.join("fig8"), format)?);
        }
    }
    Ok(written)
}
