//! Figs. 6 and 7 of a Table IV results file: the data built from the
//! results and the measurement files beside them, drawn by equifinal-plot.

use std::path::{Path, PathBuf};

use equifinal_plot::{
    ALLOWABLE_ERROR, Fig6Column, Fig6Data, Fig6Run, Fig7Data, Fig7Series, Format, fig6, fig7,
};

use crate::Measurement;
use crate::grid::{LoadedTable4, Table4Error, Table4Results, Table4Row};

fn plot_error(message: String) -> Table4Error {
    Table4Error::Plot { message }
}

/// A step polyline of set points `levels` over `stroke_time`, then 0 until `t_end`.
fn steps(levels: &[f64], stroke_time: f64, t_end: f64) -> Vec<(f64, f64)> {
    let n = levels.len() as f64;
    let mut v = Vec::new();
    for (k, &l) in levels.iter().enumerate() {
        v.push((stroke_time * k as f64 / n, l));
        v.push((stroke_time * (k + 1) as f64 / n, l));
    }
    v.push((stroke_time, 0.0));
    v.push((t_end.max(stroke_time), 0.0));
    v
}

/// One replay of a measurement file, for Fig. 6.
fn fig6_run(m: &Measurement, label: String, change: f64) -> Fig6Run {
    let t_end = m.samples.last().map_or(m.stroke_time, |s| s.t);
    let mut commanded = Vec::new();
    let mut level = 0.0;
    for s in &m.setpoints {
        commanded.push((s.acked, level));
        commanded.push((s.acked, s.commanded));
        level = s.commanded;
    }
    commanded.push((t_end, level));
    let mut position: Vec<(f64, f64)> = m.samples.iter().map(|s| (s.t, s.position)).collect();
    if let (Some(p), Some(last)) = (m.final_position, position.last().copied()) {
        position.push((last.0, p));
    }
    Fig6Run {
        label,
        change,
        commanded,
        actual: m.samples.iter().map(|s| (s.t, s.current)).collect(),
        position,
    }
}

/// Fig. 6 of one parameter's row, from the measurement files beside the results.
fn fig6_data(res: &Table4Results, row: &Table4Row, base: &Path) -> Result<Fig6Data, Table4Error> {
    let recipe = LoadedTable4::from_text(Path::new(&res.recipe_file), res.recipe_text.clone())
        .map_err(|e| plot_error(format!("the recipe in the results: {e}")))?;
    let stroke_time = recipe.loaded.recipe.task.stroke_time;
    let recipe = recipe.view();
    let nominal = recipe.nominal(&row.parameter).unwrap_or(f64::NAN);
    let extremes = [
        ("minimised", row.rig.argmin, row.model.argmin),
        ("maximised", row.rig.argmax, row.model.argmax),
    ];
    let mut columns = Vec::new();
    for (k, (word, index, model_index)) in extremes.into_iter().enumerate() {
        let run = res
            .run(index, &row.parameter)
            .ok_or_else(|| plot_error(format!("grid profile {index} is not in the results")))?;
        let profile = &res
            .profiles
            .iter()
            .find(|p| p.index == index)
            .expect("run found")
            .profile;
        let mut runs = Vec::new();
        let mut t_end: f64 = stroke_time;
        for (file, value) in row.measurements[k].iter().zip(&row.values) {
            let path = base.join(file);
            let m = Measurement::read(&path).map_err(|e| plot_error(e.to_string()))?;
            t_end = t_end.max(m.samples.last().map_or(0.0, |s| s.t));
            let label = format!(
                "{} = {} {}{}",
                row.symbol,
                value,
                row.unit,
                if (value - nominal).abs() < 1e-12 {
                    " (nominal)"
                } else {
                    ""
                }
            );
            runs.push(fig6_run(&m, label, (value - nominal) / nominal));
        }
        let model_profile = &res
            .profiles
            .iter()
            .find(|p| p.index == model_index)
            .ok_or_else(|| plot_error("the model's extreme profile is not in the results".into()))?
            .profile;
        columns.push(Fig6Column {
            heading: format!(
                "{word}: I = {} A, E = {:.4} rad",
                profile
                    .iter()
                    .map(|v| format!("{v:+.3}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                run.e_rig
            ),
            runs,
            simulated: Some(steps(model_profile, stroke_time, t_end)),
            simulated_label: if model_index == index {
                format!("model's {word} (the same)")
            } else {
                format!("model's {word}: I₁ = {:+.3} A", model_profile[0])
            },
        });
    }
    let [a, b]: [Fig6Column; 2] = columns.try_into().expect("two columns");
    Ok(Fig6Data {
        title: format!(
            "Emulated rig, {} varied: the grid profiles of least and most E",
            row.symbol
        ),
        columns: [a, b],
        stroke_time,
        limit: recipe.limit(),
        goal: recipe.loaded.recipe.task.travel(0),
    })
}

/// Fig. 7 from the results.
fn fig7_data(res: &Table4Results) -> Fig7Data {
    let series = res
        .table
        .iter()
        .enumerate()
        .map(|(pi, row)| {
            let runs: Vec<(f64, f64, f64)> = res
                .profiles
                .iter()
                .filter_map(|p| {
                    let r = p.parameters.iter().find(|r| r.parameter == row.parameter)?;
                    Some((p.first, r.e_rig, r.e_model))
                })
                .collect();
            let values: Vec<String> = row.values.iter().map(|v| v.to_string()).collect();
            Fig7Series {
                label: format!("{} ∈ {{{}}} {}", row.symbol, values.join(", "), row.unit),
                rig: runs.iter().map(|r| (r.0, r.1)).collect(),
                model: runs.iter().map(|r| (r.0, r.2)).collect(),
                model_curve: res
                    .model_curve
                    .iter()
                    .filter_map(|c| Some((c.first, c.e.get(pi).copied().flatten()?)))
                    .collect(),
                reference: row.reference.as_ref().map(|x| (x.e_min, x.e_max)),
            }
        })
        .collect();
    let source = res
        .table
        .iter()
        .filter_map(|r| r.reference.as_ref())
        .map(|x| x.source.clone())
        .find(|s| !s.is_empty())
        .unwrap_or_else(|| "reference".into());
    Fig7Data {
        title: format!(
            "E of the {} grid profiles on the emulated rig and the model",
            res.profiles.len()
        ),
        series,
        allowable: Some(ALLOWABLE_ERROR),
        reference_source: source,
    }
}

/// Draws Fig. 6 (one per parameter) and Fig. 7 into `dir` in each of
/// `formats`, reading the measurement files relative to `base` (the results
/// file's directory); returns the files written.
///
/// # Errors
/// [`Table4Error::Plot`] if a measurement cannot be read or a figure drawn.
pub fn figures(
    res: &Table4Results,
    base: &Path,
    dir: &Path,
    formats: &[Format],
) -> Result<Vec<PathBuf>, Table4Error> {
    let mut files = Vec::new();
    for row in &res.table {
        let data = fig6_data(res, row, base)
            .map_err(|e| plot_error(format!("Fig. 6 of {}: {e}", row.parameter)))?;
        for &format in formats {
            files.push(
                fig6(&data, &dir.join(format!("fig6-{}", row.parameter)), format)
                    .map_err(|e| plot_error(e.to_string()))?,
            );
        }
    }
    let data = fig7_data(res);
    for &format in formats {
        files.push(fig7(&data, &dir.join("fig7"), format).map_err(|e| plot_error(e.to_string()))?);
    }
    Ok(files)
}
