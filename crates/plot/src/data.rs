//! What the figures show, recomputed from a results file: the problem of a
//! case, its command, the motions of every model, and sweeps of the final
//! position over a parameter's relative change.

use std::path::Path;

use equifinal_core::{Outcome, Problem, Signal, SimError, Variant};
use equifinal_recipe::{CaseResult, LoadedRecipe, ParameterGroup, Results};

use crate::PlotError;
use crate::render::{change_colour, palette, percent};
use plotters::style::RGBColor;

/// A case of a results file with its problem rebuilt from the embedded recipe.
pub(crate) struct CaseModel<'a> {
    /// The case as stored.
    pub case: &'a CaseResult,
    /// The problem the case was solved on.
    pub problem: Problem,
    /// The case's best command.
    pub signal: Signal,
}

/// One model's motion over the stroke and run-out.
pub(crate) struct Motion {
    /// Legend text: `nominal` or e.g. `μc −20 %`.
    pub label: String,
    /// Line colour.
    pub colour: RGBColor,
    /// `(t, position)` samples, s and the joint's unit.
    pub path: Vec<(f64, f64)>,
    /// When and where it came to rest.
    pub rest: (f64, f64),
}

/// One joint's final-position error over a sweep of relative changes.
pub(crate) struct Sweep {
    /// `(change, θ_rest − goal)` per change that simulated; runs that failed
    /// leave a gap (`None`).
    pub points: Vec<(f64, Option<f64>)>,
    /// How many changes failed to simulate.
    pub skipped: usize,
    /// Why the first of them failed, in a word or two (`runaway`, ...).
    pub reason: Option<&'static str>,
}

/// The names of the cases in `results`, comma separated.
pub(crate) fn case_names(results: &Results) -> String {
    results
        .cases
        .iter()
        .map(|c| c.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The case called `name`, or an error listing the known ones.
pub(crate) fn find_case<'a>(results: &'a Results, name: &str) -> Result<&'a CaseResult, PlotError> {
    results.case(name).ok_or_else(|| PlotError::MissingCase {
        recipe: results.recipe_name.clone(),
        case: name.to_string(),
        known: case_names(results),
    })
}

/// The recipe of `results` (at the case's sweep point, if it has one).
pub(crate) fn recipe_for(results: &Results, case: &CaseResult) -> Result<LoadedRecipe, PlotError> {
    let wrap = |source| PlotError::Recipe {
        file: results.recipe_file.clone(),
        case: case.name.clone(),
        source: Box::new(source),
    };
    let loaded =
        LoadedRecipe::from_text(Path::new(&results.recipe_file), results.recipe_text.clone())
            .map_err(wrap)?;
    if case.sweep_value.is_none() {
        return Ok(loaded);
    }
    let point = loaded
        .sweep_points()
        .into_iter()
        .find(|p| case.name.starts_with(&format!("{p}/")));
    match point {
        Some(p) => loaded.at_point(p.index).map_err(wrap),
        None => Ok(loaded),
    }
}

impl<'a> CaseModel<'a> {
    /// Rebuilds case `name` of `results`.
    pub fn load(results: &'a Results, name: &str) -> Result<Self, PlotError> {
        let case = find_case(results, name)?;
        let loaded = recipe_for(results, case)?;
        let group = match case.parameters.as_slice() {
            [one] => ParameterGroup::One(one.clone()),
            many => ParameterGroup::Together(many.to_vec()),
        };
        let problem = loaded.problem(&group).map_err(|source| PlotError::Recipe {
            file: results.recipe_file.clone(),
            case: case.name.clone(),
            source: Box::new(source),
        })?;
        if case.z.len() != problem.dim() {
            return Err(PlotError::NoData {
                figure: "case",
                message: format!(
                    "case `{}` has {} decision variables; its recipe's parameterisation has {}",
                    case.name,
                    case.z.len(),
                    problem.dim()
                ),
            });
        }
        let signal = problem.signal(&case.z);
        Ok(CaseModel {
            case,
            problem,
            signal,
        })
    }

    /// Number of models: the nominal one and every variant.
    pub fn models(&self) -> usize {
        1 + self.problem.variants().len()
    }

    /// Legend text of model `i` (`0` nominal, `i ≥ 1` variant `i − 1`).
    pub fn label(&self, i: usize) -> String {
        if i == 0 {
            return "nominal".into();
        }
        let params = self.problem.parameters();
        let changes = &self.problem.variants()[i - 1].changes;
        if changes.iter().all(|&(_, c)| c == 0.0) {
            return "no change".into();
        }
        changes
            .iter()
            .map(|&(p, c)| format!("{} {}", params[p].symbol, percent(c)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Colour of model `i`: diverging by the change for one-parameter
    /// variants, categorical otherwise.
    pub fn colour(&self, i: usize) -> RGBColor {
        let variants = self.problem.variants();
        if variants.iter().all(|v| v.changes.len() == 1) {
            let extent = variants
                .iter()
                .map(|v| v.changes[0].1.abs())
                .fold(0.0, f64::max);
            let change = if i == 0 {
                0.0
            } else {
                variants[i - 1].changes[0].1
            };
            change_colour(change, extent)
        } else if i == 0 {
            RGBColor(0, 0, 0)
        } else {
            palette(i - 1)
        }
    }

    /// The symbols of the studied parameters, joined by `, `.
    pub fn symbols(&self) -> String {
        let params = self.problem.parameters();
        self.problem
            .studied()
            .iter()
            .map(|&i| params[i].symbol.clone())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Simulates model `i` to rest.
    pub fn outcome(&self, i: usize) -> Result<Outcome, PlotError> {
        let p = &self.problem;
        p.plant()
            .simulate(&p.values_of(i), p.actuator(), &self.signal, p.task())
            .map_err(|source| self.sim_error(i, source))
    }

    fn sim_error(&self, i: usize, source: SimError) -> PlotError {
        PlotError::Simulation {
            case: self.case.name.clone(),
            model: self.label(i),
            source,
        }
    }

    /// The latest time any model comes to rest, s (at least `t_f`).
    pub fn last_rest(&self) -> Result<f64, PlotError> {
        let mut t = self.problem.task().stroke_time;
        for i in 0..self.models() {
            t = t.max(self.outcome(i)?.rest_time);
        }
        Ok(t)
    }

    /// Number of joints of the plant.
    pub fn joints(&self) -> usize {
        self.problem.joints().len()
    }

    /// Joint `joint`'s goal.
    pub fn goal(&self, joint: usize) -> f64 {
        self.problem.task().goal[joint]
    }

    /// Every model's motion from 0 to `t_end`, sampled at `n` even steps
    /// plus the command's breaks, per joint: `motions(..)[j][i]` is model
    /// `i`'s motion of joint `j`.
    pub fn motions(&self, t_end: f64, n: usize) -> Result<Vec<Vec<Motion>>, PlotError> {
        let mut times: Vec<f64> = (0..=n).map(|k| t_end * k as f64 / n as f64).collect();
        times.extend(self.signal.breaks.iter().copied().filter(|&b| b <= t_end));
        times.sort_by(f64::total_cmp);
        times.dedup();
        let p = &self.problem;
        let mut out: Vec<Vec<Motion>> = (0..self.joints()).map(|_| vec![]).collect();
        for i in 0..self.models() {
            let values = p.values_of(i);
            let states = p
                .plant()
                .sample(&values, p.actuator(), &self.signal, p.task(), &times)
                .map_err(|source| self.sim_error(i, source))?;
            let rest = self.outcome(i)?;
            for (joint, motions) in out.iter_mut().enumerate() {
                motions.push(Motion {
                    label: self.label(i),
                    colour: self.colour(i),
                    path: times
                        .iter()
                        .zip(&states)
                        .map(|(&t, s)| (t, s.position[joint]))
                        .collect(),
                    rest: (rest.rest_time, rest.rest_position[joint]),
                });
            }
        }
        Ok(out)
    }

    /// Joint `joint`'s command as a polyline from 0 to `t_end`: exact steps
    /// for a piecewise-constant signal, 40 samples per piece otherwise, and
    /// the holding command after the stroke.
    pub fn command(&self, t_end: f64, joint: usize) -> Vec<(f64, f64)> {
        let s = &self.signal;
        let mut pts = Vec::new();
        for k in 0..s.pieces() {
            let (a, b) = (s.breaks[k], s.breaks[k + 1]);
            let steps = if s.order == 1 { 1 } else { 40 };
            for j in 0..=steps {
                let tau = (b - a) * j as f64 / steps as f64;
                let v = s
                    .channel_piece(joint, k)
                    .iter()
                    .rev()
                    .fold(0.0, |acc, &c| acc * tau + c);
                pts.push((a + tau, v));
            }
        }
        let (tf, hold) = (s.duration(), s.hold[joint]);
        pts.push((tf, hold));
        pts.push((t_end.max(tf), hold));
        pts
    }

    /// Joint `joint`'s set points `(t_k, u_k)` of a piecewise-constant
    /// command (none for other signals).
    pub fn set_points(&self, joint: usize) -> Vec<(f64, f64)> {
        let s = &self.signal;
        if s.order != 1 {
            return vec![];
        }
        (0..s.pieces())
            .map(|k| (s.breaks[k], s.channel_piece(joint, k)[0]))
            .collect()
    }

    /// Every joint's `θ_rest − goal` when every studied parameter is
    /// changed by each of `changes` (relative), one sweep per joint; runs
    /// that fail are counted and left out.
    pub fn sweeps(&self, changes: &[f64]) -> Vec<Sweep> {
        let p = &self.problem;
        let goal = &p.task().goal;
        let mut values = p.nominal_values().to_vec();
        let mut out: Vec<Sweep> = (0..self.joints())
            .map(|_| Sweep {
                points: Vec::with_capacity(changes.len()),
                skipped: 0,
                reason: None,
            })
            .collect();
        for &c in changes {
            let v = Variant {
                changes: p.studied().iter().map(|&i| (i, c)).collect(),
            };
            v.apply(p.nominal_values(), &mut values);
            let run = p
                .plant()
                .simulate(&values, p.actuator(), &self.signal, p.task());
            for (joint, sweep) in out.iter_mut().enumerate() {
                match &run {
                    Ok(o) => sweep
                        .points
                        .push((c, Some(o.rest_position[joint] - goal[joint]))),
                    Err(e) => {
                        sweep.skipped += 1;
                        sweep.reason.get_or_insert(failure_word(e));
                        sweep.points.push((c, None));
                    }
                }
            }
        }
        out
    }

    /// The sampled models as `(change, θ_rest − goal)` of joint `joint`:
    /// nominal (re-simulated) and every stored variant whose studied
    /// parameters all changed by the same amount.
    pub fn samples(&self, joint: usize) -> Result<Vec<(f64, f64)>, PlotError> {
        let goal = self.goal(joint);
        let n = self.case.parameters.len();
        let mut pts = vec![(0.0, self.outcome(0)?.rest_position[joint] - goal)];
        for v in &self.case.variants {
            let Some(&(_, c)) = v.changes.first() else {
                continue;
            };
            if v.changes.len() == n && v.changes.iter().all(|&(_, x)| x == c) {
                pts.push((c, v.final_position[joint] - goal));
            }
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        // A centre variant repeats nominal; keep the first of equal changes.
        pts.dedup_by(|a, b| a.0 == b.0);
        Ok(pts)
    }
}

/// A simulation failure in a word or two, for a legend.
pub(crate) fn failure_word(e: &SimError) -> &'static str {
    match e {
        SimError::Runaway { .. } => "runaway",
        SimError::NoRest { .. } => "no rest",
        SimError::TooManyEvents { .. } => "chattering",
        SimError::InvalidParameter(_) => "invalid parameter",
        _ => "failed",
    }
}

/// `n` evenly spaced values from `lo` to `hi`, both included.
pub(crate) fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    match n {
        0 => vec![],
        1 => vec![lo],
        _ => (0..n)
            .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linspace_hits_the_paper_samples() {
        let v = linspace(-0.3, 0.3, 121);
        assert_eq!(v.len(), 121);
        for c in [-0.2, -0.1, 0.0, 0.1, 0.2] {
            assert!(v.iter().any(|x| (x - c).abs() < 1e-12), "{c}");
        }
        assert_eq!(linspace(1.0, 2.0, 1), vec![1.0]);
        assert!(linspace(1.0, 2.0, 0).is_empty());
    }
}
