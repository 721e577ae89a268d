//! `equifinal plot` and the book's figures.

use super::out::outln;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use crate::recipe::Results;
use anyhow::Context;
use equifinal_plot::{Format, draw_all, fig4, fig5};

/// Draws every figure `results` supports into `out`.
pub fn plot(results: &Path, out: &Path, formats: &[Format]) -> anyhow::Result<ExitCode> {
    if let Some(t4) = table4_results(results) {
        let base = results.parent().unwrap_or(Path::new("."));
        for f in equifinal_rig::grid::figures(&t4, base, out, formats)? {
            outln!("figure: {}", f.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(cycles) = cycles_results(results) {
        for f in cycles?.figures(out)? {
            outln!("figure: {}", f.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(mc) = monte_carlo_results(results) {
        for f in mc?.figures(out, formats)? {
            outln!("figure: {}", f.display());
        }
        return Ok(ExitCode::SUCCESS);
    }
    let r = super::open_results(results)?;
    if let Some(sh) = r.shard {
        anyhow::bail!(
            "{}: shard {}/{} of a run holds only every {}-th case; merge all the shards with `equifinal merge` first, then plot the merged file",
            results.display(),
            sh.index,
            sh.count,
            sh.count
        );
    }
    let files = draw(&r, out, formats)?;
    if files.is_empty() {
        outln!("{}: no figure applies to these results", results.display());
    }
    Ok(ExitCode::SUCCESS)
}

/// The results of a grid study (Table IV), if `path` holds them: they have
/// a format of their own, with the rig plugin's version.
fn table4_results(path: &Path) -> Option<equifinal_rig::grid::Table4Results> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("rig_version")?;
    serde_json::from_value(v).ok()
}

/// The results of a Monte Carlo study, if `path` holds them (their
/// `study` field says so), read in full.
fn monte_carlo_results(
    path: &Path,
) -> Option<anyhow::Result<equifinal_dispersion::MonteCarloResults>> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    equifinal_dispersion::is_monte_carlo(&v)
        .then(|| equifinal_dispersion::MonteCarloResults::read(path).map_err(Into::into))
}

/// The results of a cycles study, if `path` holds them, read in full.
fn cycles_results(path: &Path) -> Option<anyhow::Result<equifinal_cycles::CyclesResults>> {
    let text = std::fs::read_to_string(path).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    equifinal_cycles::CyclesResults::is_cycles(&v)
        .then(|| equifinal_cycles::CyclesResults::read(path).map_err(Into::into))
}

/// Draws and lists the figures of `results` in `out`.
pub fn draw(results: &Results, out: &Path, formats: &[Format]) -> anyhow::Result<Vec<PathBuf>> {
    let files = draw_all(results, out, formats)
        .with_context(|| format!("drawing the figures of {}", results.recipe_name))?;
    for f in &files {
        outln!("figure: {}", f.display());
    }
    Ok(files)
}

/// The book's figures: Figs. 3–5 from Table II, Fig. 9 (Fig. 4 under voltage
/// control), the multi-parameter bars, and Fig. 8's sweeps.
pub fn book_figures(all: &[(&str, Results)], dir: &Path) -> anyhow::Result<()> {
    let get = |n: &str| {
        &all.iter()
            .find(|(name, _)| *name == n)
            .expect("a book recipe")
            .1
    };
    draw(get("table2"), dir, &Format::ALL)?;
    for (recipe, name) in [("table2-voltage", "fig9"), ("multi-friction", "fig-multi")] {
        for format in Format::ALL {
            let file = fig4(get(recipe), &dir.join(name), format)?;
            outln!("figure: {}", file.display());
        }
    }
    // The new plants: their E bars, and Fig. 5 (a block per joint) for the
    // parameter each chapter discusses.
    for (recipe, parameter) in [("pendulum", "inertia"), ("arm2dof", "coulomb_friction_1")] {
        for format in Format::ALL {
            let bars = fig4(get(recipe), &dir.join(format!("{recipe}-fig4")), format)?;
            let file = fig5(
                get(recipe),
                parameter,
                &dir.join(format!("{recipe}-fig5")),
                format,
            )?;
            outln!("figure: {}\nfigure: {}", bars.display(), file.display());
        }
    }
    let sweeps: Vec<&Results> = ["segments", "distance", "time", "current"]
        .iter()
        .map(|s| get(&format!("fig8-{s}")))
        .collect();
    for format in Format::ALL {
        let file = equifinal_plot::fig8(&sweeps, &dir.join("fig8"), format)?;
        outln!("figure: {}", file.display());
    }
    Ok(())
}
