//! What a command does *between* the sampled variations.
//!
//! An objective scores a command at a few sampled values of each studied
//! parameter (the paper's eq. 5: −20, −10, +10 and +20 %), and an optimiser
//! is free to tune the command so that exactly those models stop on target.
//! [`range_reports`] re-simulates the command over the whole continuous
//! range the samples span and reports the RMS of the final-position error
//! over it and its worst case.
//!
//! # Method
//!
//! For one parameter `p` varied on its own by the relative change `c` over
//! `[low, high]` (the samples' span, 0 included, or the objective's own
//! [`crate::Objective::continuous_range`]), with `ε_j(c)` the final
//! position error of joint `j` among `J`:
//!
//! ```text
//! rms²  = 1/(high − low) ∫ (1/J) Σ_j ε_j(c)² dc
//! worst = max over c and j of |ε_j(c)|
//! ```
//!
//! The integral is taken by adaptive Simpson quadrature from 16 panels:
//! a panel is halved until its two halves agree with the whole to the
//! tolerance (a relative 1e-6 of the first estimate of the integral, or
//! (1e-12 rad)² per unit of `c`), so the quadrature refines itself around
//! the kinks and jumps where a stick-slip event appears or disappears, to a
//! width of 1e-9 of the range, within [`MAX_SIMULATIONS`]. The worst case
//! starts from every point the quadrature evaluated and refines each of
//! the five largest local maxima by golden-section search between its
//! neighbours, to 1e-10 of the range: not a fixed grid that could step over
//! a narrow peak, though a peak narrower than the quadrature's resolution
//! around it can still be missed.
//!
//! Parameters that the objective varies only together with others (the
//! corners of a box) have no report: the range of a box is not covered.

use serde::{Deserialize, Serialize};

use crate::parameter::Variant;
use crate::problem::Problem;

/// Most simulations one range report may take; past it the report says it
/// did not converge.
pub const MAX_SIMULATIONS: usize = 4000;

/// The final-position error of a command over the continuous range of one
/// parameter that an objective's samples span.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RangeReport {
    /// The parameter varied (on its own; the others nominal).
    pub parameter: String,
    /// Lowest relative change of the range (the smallest sample, or 0).
    pub low: f64,
    /// Highest relative change of the range (the largest sample, or 0).
    pub high: f64,
    /// RMS final-position error over the range (uniform in the change, mean
    /// over joints); `None` if a simulation in the range failed.
    pub rms: Option<f64>,
    /// Estimated absolute error of `rms`, from the quadrature.
    pub rms_error: f64,
    /// Largest error of any joint over the range; `None` if a simulation
    /// failed.
    pub worst: Option<f64>,
    /// The relative change where `worst` is.
    pub worst_at: f64,
    /// Models simulated.
    pub simulations: usize,
    /// Whether the quadrature met its tolerance within [`MAX_SIMULATIONS`].
    pub converged: bool,
    /// The first simulation that failed in the range, if any: where and why.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failure: Option<String>,
}

/// A range report for every studied parameter that the problem's objective
/// varies on its own: its samples' span, re-simulated for the command `z`.
pub fn range_reports(problem: &Problem, z: &[f64]) -> Vec<RangeReport> {
    let mut spans: Vec<(usize, f64, f64)> = vec![];
    for v in problem.variants() {
        if let [(p, c)] = v.changes[..] {
            match spans.iter_mut().find(|s| s.0 == p) {
                Some(s) => (s.1, s.2) = (s.1.min(c), s.2.max(c)),
                None => spans.push((p, c.min(0.0), c.max(0.0))),
            }
        }
    }
    if let Some((low, high)) = problem.objective().continuous_range() {
        for s in &mut spans {
            (s.1, s.2) = (low.min(0.0), high.max(0.0));
        }
    }
    spans
        .into_iter()
        .filter(|s| s.2 > s.1)
        .map(|(p, low, high)| report(problem, z, p, low, high))
        .collect()
}

/// `(mean square error over joints, largest error of a joint)` at one change.
type Point = (f64, f64);

/// Simulates the command on one parameter's changes, keeping count, every
/// point's largest error and the first failure.
struct Sampler<'a> {
    problem: &'a Problem,
    signal: crate::Signal,
    parameter: usize,
    values: Vec<f64>,
    simulations: usize,
    seen: Vec<(f64, f64)>,
    failure: Option<String>,
}

impl Sampler<'_> {
    fn at(&mut self, c: f64) -> Point {
        if self.failure.is_some() {
            return (0.0, 0.0);
        }
        self.simulations += 1;
        let (problem, task) = (self.problem, self.problem.task());
        Variant::single(self.parameter, c).apply(problem.nominal_values(), &mut self.values);
        match problem
            .plant()
            .simulate(&self.values, problem.actuator(), &self.signal, task)
        {
            Ok(out) => {
                let (mut sq, mut worst) = (0.0, 0.0f64);
                for j in 0..task.goal.len() {
                    let e = out.rest_position[j] - task.goal[j];
                    sq += e * e;
                    worst = worst.max(e.abs());
                }
                self.seen.push((c, worst));
                (sq / task.goal.len() as f64, worst)
            }
            Err(e) => {
                self.failure = Some(format!("at a change of {c:+} the simulation failed: {e}"));
                (0.0, 0.0)
            }
        }
    }
}

fn report(problem: &Problem, z: &[f64], p: usize, low: f64, high: f64) -> RangeReport {
    let mut s = Sampler {
        problem,
        signal: problem.signal(z),
        parameter: p,
        values: problem.nominal_values().to_vec(),
        simulations: 0,
        seen: vec![],
        failure: None,
    };
    let width = high - low;
    let (integral, error, converged) = simpson(&mut |c| s.at(c), low, high);
    // Worst case: every point seen, then the largest local maxima refined.
    let mut pts = s.seen.clone();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts.dedup_by(|a, b| a.0 == b.0);
    let mut peaks: Vec<usize> = (0..pts.len())
        .filter(|&i| {
            let left = i == 0 || pts[i - 1].1 <= pts[i].1;
            let right = i + 1 == pts.len() || pts[i + 1].1 <= pts[i].1;
            left && right
        })
        .collect();
    peaks.sort_by(|&a, &b| pts[b].1.total_cmp(&pts[a].1));
    let (mut worst, mut worst_at) = (0.0, 0.0);
    for &(c, w) in &pts {
        if w > worst {
            (worst, worst_at) = (w, c);
        }
    }
    for &i in peaks.iter().take(5) {
        let lo = pts[i.saturating_sub(1)].0;
        let hi = pts[(i + 1).min(pts.len() - 1)].0;
        let (c, w) = golden_max(&mut |c| s.at(c).1, lo, hi, 1e-10 * width);
        if w > worst {
            (worst, worst_at) = (w, c);
        }
    }
    let ok = s.failure.is_none();
    let rms = (integral / width).max(0.0).sqrt();
    RangeReport {
        parameter: problem.parameters()[p].name.clone(),
        low,
        high,
        rms: ok.then_some(rms),
        // d sqrt(I/w) = dI / (2 w sqrt(I/w)).
        rms_error: if rms > 0.0 {
            error / (2.0 * width * rms)
        } else {
            (error / width).sqrt()
        },
        worst: ok.then_some(worst),
        worst_at,
        simulations: s.simulations,
        converged: converged && ok,
        failure: s.failure,
    }
}

/// Adaptive Simpson quadrature of the first component of `f` on `[a, b]`
/// (see the module docs); returns the integral, an estimate of its absolute
/// error and whether the tolerance was met within [`MAX_SIMULATIONS`].
fn simpson(f: &mut impl FnMut(f64) -> Point, a: f64, b: f64) -> (f64, f64, bool) {
    const PANELS: usize = 16;
    let h = (b - a) / PANELS as f64;
    let x = |k: usize| {
        if k == 2 * PANELS {
            b
        } else {
            a + 0.5 * h * k as f64
        }
    };
    let fx: Vec<f64> = (0..=2 * PANELS).map(|k| f(x(k)).0).collect();
    let panel = |k: usize| {
        (
            x(2 * k),
            x(2 * k + 2),
            fx[2 * k],
            fx[2 * k + 1],
            fx[2 * k + 2],
        )
    };
    let first: f64 = (0..PANELS)
        .map(|k| {
            let (l, r, fl, fm, fr) = panel(k);
            (r - l) / 6.0 * (fl + 4.0 * fm + fr)
        })
        .sum();
    let tol = (1e-6 * first.abs()).max(1e-24 * (b - a));
    let min_width = 1e-9 * (b - a);
    let mut evaluations = fx.len();
    let (mut total, mut error, mut converged) = (0.0, 0.0, true);
    // (left, right, f(left), f(mid), f(right), whole, tolerance)
    let mut stack: Vec<[f64; 7]> = (0..PANELS)
        .rev()
        .map(|k| {
            let (l, r, fl, fm, fr) = panel(k);
            let whole = (r - l) / 6.0 * (fl + 4.0 * fm + fr);
            [l, r, fl, fm, fr, whole, tol / PANELS as f64]
        })
        .collect();
    while let Some([l, r, fl, fm, fr, whole, t]) = stack.pop() {
        let m = 0.5 * (l + r);
        let out_of_budget = evaluations + 2 > MAX_SIMULATIONS;
        if out_of_budget || r - l < min_width {
            converged &= !out_of_budget;
            total += whole;
            continue;
        }
        let (lm, rm) = (0.5 * (l + m), 0.5 * (m + r));
        let (flm, frm) = (f(lm).0, f(rm).0);
        evaluations += 2;
        let left = (m - l) / 6.0 * (fl + 4.0 * flm + fm);
        let right = (r - m) / 6.0 * (fm + 4.0 * frm + fr);
        let diff = left + right - whole;
        if diff.abs() <= 15.0 * t {
            total += left + right + diff / 15.0;
            error += diff.abs() / 15.0;
        } else {
            stack.push([m, r, fm, frm, fr, right, 0.5 * t]);
            stack.push([l, m, fl, flm, fm, left, 0.5 * t]);
        }
    }
    (total, error, converged)
}

/// Golden-section search for the largest value of `f` on `[lo, hi]`, to a
/// bracket of `tol`; returns its abscissa and value.
fn golden_max(f: &mut impl FnMut(f64) -> f64, lo: f64, hi: f64, tol: f64) -> (f64, f64) {
    const R: f64 = 0.618_033_988_749_894_9;
    let (mut lo, mut hi) = (lo, hi);
    let mut x1 = hi - R * (hi - lo);
    let mut x2 = lo + R * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..80 {
        if hi - lo <= tol {
            break;
        }
        if f1 >= f2 {
            hi = x2;
            (x2, f2) = (x1, f1);
            x1 = hi - R * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            (x1, f1) = (x2, f2);
            x2 = lo + R * (hi - lo);
            f2 = f(x2);
        }
    }
    if f1 >= f2 { (x1, f1) } else { (x2, f2) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simpson_integrates_a_kinked_function_to_its_tolerance() {
        // |c − 0.037|: a kink between the panels' points.
        let mut n = 0;
        let mut f = |c: f64| {
            n += 1;
            ((c - 0.037).abs(), 0.0)
        };
        let (i, err, ok) = simpson(&mut f, -0.2, 0.2);
        let exact = 0.5 * (0.237f64.powi(2) + 0.163f64.powi(2));
        assert!(ok);
        assert!((i - exact).abs() < 1e-6 * exact, "{i} vs {exact}");
        assert!(err < 1e-6 * exact);
        assert!(n < 400, "{n} evaluations");
    }

    #[test]
    fn simpson_sees_a_jump() {
        // A step at an irrational point: its position is found to the
        // minimum width, so the integral is right to about that.
        let step = std::f64::consts::FRAC_1_SQRT_2 / 10.0;
        let mut f = |c: f64| (if c > step { 1.0 } else { 0.0 }, 0.0);
        let (i, _, _) = simpson(&mut f, -0.2, 0.2);
        assert!((i - (0.2 - step)).abs() < 1e-8, "{i}");
    }

    #[test]
    fn golden_max_finds_a_narrow_peak_between_grid_points() {
        let mut f = |c: f64| 1.0 - (c - 0.0123).abs() * 100.0;
        let (c, v) = golden_max(&mut f, 0.0, 0.025, 1e-12);
        assert!((c - 0.0123).abs() < 1e-10 && (v - 1.0).abs() < 1e-8);
    }
}
