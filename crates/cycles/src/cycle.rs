//! One cycle of a repeated motion and its return map: the forward stroke
//! from rest at some start, then the back stroke from wherever the forward
//! one came to rest, each under the same feedforward whatever the variant.

use equifinal_core::{Actuator, Joints, Plant, Signal, SimError, Task};

/// Step of the central differences of the return map, rad: the check of
/// exact derivatives and the fallback of a plant that has none.
pub const DIFFERENCE_STEP: f64 = 1e-5;

/// The back stroke of `forward`: every coefficient negated, the holding
/// command too.
///
/// It returns the nominal model to the start exactly when the plant is odd
/// under `θ → −θ, u → −u` and the task is symmetric about a position the
/// dynamics do not see: any start and goal for the horizontal one-joint arm
/// (its dynamics do not depend on the angle), `start = −goal` for the
/// pendulum, and `start₂ = −goal₂` (elbow) with any shoulder angles for the
/// two-link arm. The `cycles` study reports the nominal model's drift, so a
/// task for which it does not hold shows.
pub fn negated(forward: &Signal) -> Signal {
    let mut back = forward.clone();
    for c in &mut back.coefficients {
        *c = -*c;
    }
    for h in back.hold.iter_mut() {
        *h = -*h;
    }
    back
}

/// A cycle: plant, drive, the forward task and the two strokes' commands.
#[derive(Debug, Clone, Copy)]
pub struct Cycle<'a> {
    /// The plant.
    pub plant: &'a dyn Plant,
    /// The drive.
    pub actuator: &'a dyn Actuator,
    /// The forward stroke's task; the back stroke's goal is its start.
    pub task: &'a Task,
    /// The forward stroke's command.
    pub forward: &'a Signal,
    /// The back stroke's command.
    pub back: &'a Signal,
}

/// A return map's value and derivative at a point.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPoint {
    /// Where the forward stroke rests (the arrival near the goal).
    pub arrival: Vec<f64>,
    /// Where the back stroke then rests: `P(x)`.
    pub end: Vec<f64>,
    /// `P′(x)`, joints × joints row after row (`∂P_j/∂x_k` at `j·n + k`).
    pub derivative: Vec<f64>,
    /// Whether `derivative` is exact (the plant's
    /// [`Plant::rest_position_by_start`]) or central differences.
    pub exact: bool,
}

/// Every rest position of a run of cycles.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// Rest position after each forward stroke, cycle after cycle.
    pub arrivals: Vec<Vec<f64>>,
    /// Rest position after each back stroke: `x_k = P^k(start)`.
    pub returns: Vec<Vec<f64>>,
}

/// `a · b` of two `n × n` matrices stored row after row.
pub fn matmul(a: &[f64], b: &[f64], n: usize) -> Vec<f64> {
    let mut out = vec![0.0; n * n];
    for j in 0..n {
        for k in 0..n {
            out[j * n + k] = (0..n).map(|l| a[j * n + l] * b[l * n + k]).sum();
        }
    }
    out
}

/// The largest eigenvalue magnitude of an `n × n` matrix stored row after
/// row: exact for `n ≤ 2` (the plants of this repository), by power
/// iteration otherwise.
pub fn spectral_radius(m: &[f64], n: usize) -> f64 {
    match n {
        0 => 0.0,
        1 => m[0].abs(),
        2 => {
            let (tr, det) = (m[0] + m[3], m[0] * m[3] - m[1] * m[2]);
            let disc = tr * tr / 4.0 - det;
            if disc >= 0.0 {
                let r = disc.sqrt();
                (tr / 2.0 + r).abs().max((tr / 2.0 - r).abs())
            } else {
                // A complex pair: |λ|² = det.
                det.abs().sqrt()
            }
        }
        _ => {
            let mut v = vec![1.0; n];
            let mut r = 0.0;
            for _ in 0..500 {
                let w: Vec<f64> = (0..n)
                    .map(|j| (0..n).map(|k| m[j * n + k] * v[k]).sum())
                    .collect();
                r = w.iter().map(|x| x * x).sum::<f64>().sqrt();
                if r == 0.0 {
                    return 0.0;
                }
                v = w.iter().map(|x| x / r).collect();
            }
            r
        }
    }
}

impl Cycle<'_> {
    fn joints(&self) -> usize {
        self.task.joints()
    }

    /// The task of one stroke from rest at `start`: the forward task moved
    /// there, or the back stroke towards the forward task's start.
    pub fn stroke_task(&self, start: &[f64], back: bool) -> Task {
        Task {
            start: Joints::from_slice(start),
            goal: if back {
                self.task.start.clone()
            } else {
                self.task.goal.clone()
            },
            ..self.task.clone()
        }
    }

    /// Where one stroke from rest at `start` comes to rest.
    ///
    /// # Errors
    /// If the simulation fails.
    pub fn stroke(&self, values: &[f64], start: &[f64], back: bool) -> Result<Vec<f64>, SimError> {
        let signal = if back { self.back } else { self.forward };
        let task = self.stroke_task(start, back);
        Ok(self
            .plant
            .simulate(values, self.actuator, signal, &task)?
            .rest_position
            .to_vec())
    }

    /// One stroke's rest position and its derivative by the start: the
    /// plant's exact one, or central differences of [`Cycle::stroke`].
    fn stroke_by_start(
        &self,
        values: &[f64],
        start: &[f64],
        back: bool,
    ) -> Result<(Vec<f64>, Vec<f64>, bool), SimError> {
        let signal = if back { self.back } else { self.forward };
        let task = self.stroke_task(start, back);
        if let Some((o, d)) =
            self.plant
                .rest_position_by_start(values, self.actuator, signal, &task)?
        {
            let n = self.joints();
            if d.len() != n * n {
                return Err(SimError::BadGradient {
                    plant: format!("{:?}", self.plant)
                        .split(|c: char| !c.is_alphanumeric())
                        .next()
                        .unwrap_or_default()
                        .to_string(),
                    message: format!(
                        "∂rest/∂start has {} values; expected {} ({n} × {n})",
                        d.len(),
                        n * n
                    ),
                });
            }
            return Ok((o.rest_position.to_vec(), d, true));
        }
        let rest = self.stroke(values, start, back)?;
        let d = self.differenced(start, |x| self.stroke(values, x, back))?;
        Ok((rest, d, false))
    }

    /// Central differences of `f` at `x`, step [`DIFFERENCE_STEP`], as a
    /// joints × joints matrix row after row.
    fn differenced(
        &self,
        x: &[f64],
        f: impl Fn(&[f64]) -> Result<Vec<f64>, SimError>,
    ) -> Result<Vec<f64>, SimError> {
        let n = self.joints();
        let h = DIFFERENCE_STEP;
        let mut d = vec![0.0; n * n];
        let mut p = x.to_vec();
        for k in 0..n {
            p[k] = x[k] + h;
            let up = f(&p)?;
            p[k] = x[k] - h;
            let dn = f(&p)?;
            p[k] = x[k];
            for j in 0..n {
                d[j * n + k] = (up[j] - dn[j]) / (2.0 * h);
            }
        }
        Ok(d)
    }

    /// `P(x)`: the forward stroke's and the back stroke's rest positions
    /// from rest at `x`.
    ///
    /// # Errors
    /// If a simulation fails.
    pub fn map(&self, values: &[f64], x: &[f64]) -> Result<(Vec<f64>, Vec<f64>), SimError> {
        let arrival = self.stroke(values, x, false)?;
        let end = self.stroke(values, &arrival, true)?;
        Ok((arrival, end))
    }

    /// `P(x)` and `P′(x) = B′(F(x)) · F′(x)`, the chain rule through the
    /// two strokes (each exact where the plant provides
    /// [`Plant::rest_position_by_start`]).
    ///
    /// # Errors
    /// If a simulation fails.
    pub fn map_derivative(&self, values: &[f64], x: &[f64]) -> Result<MapPoint, SimError> {
        let n = self.joints();
        let (arrival, df, e1) = self.stroke_by_start(values, x, false)?;
        let (end, db, e2) = self.stroke_by_start(values, &arrival, true)?;
        Ok(MapPoint {
            arrival,
            end,
            derivative: matmul(&db, &df, n),
            exact: e1 && e2,
        })
    }

    /// `P′(x)` by central differences of [`Cycle::map`], step
    /// [`DIFFERENCE_STEP`].
    ///
    /// # Errors
    /// If a simulation fails.
    pub fn map_differenced(&self, values: &[f64], x: &[f64]) -> Result<Vec<f64>, SimError> {
        self.differenced(x, |p| self.map(values, p).map(|(_, end)| end))
    }

    /// `cycles` cycles from rest at `start`, each stroke starting at rest
    /// where the previous one ended.
    ///
    /// # Errors
    /// If a simulation fails.
    pub fn run(&self, values: &[f64], start: &[f64], cycles: usize) -> Result<Run, SimError> {
        let mut run = Run {
            arrivals: Vec::with_capacity(cycles),
            returns: Vec::with_capacity(cycles),
        };
        let mut x = start.to_vec();
        for _ in 0..cycles {
            let (arrival, end) = self.map(values, &x)?;
            run.arrivals.push(arrival);
            x = end.clone();
            run.returns.push(end);
        }
        Ok(run)
    }

    /// A fixed point `P(x*) = x*` of a one-joint cycle near `x`, by Newton's
    /// method on `P(x) − x` with the exact `P′`: `None` for more than one
    /// joint, when `|P′ − 1| < 1e-9` (a neutral map: every point or none is
    /// fixed), when 30 steps do not bring `|P(x) − x|` below 1e-12 rad, or
    /// when a step leads where a simulation fails.
    ///
    /// # Errors
    /// If a simulation fails.
    pub fn fixed_point(&self, values: &[f64], x: &[f64]) -> Result<Option<MapPoint>, SimError> {
        if self.joints() != 1 {
            return Ok(None);
        }
        let mut p = x.to_vec();
        for step in 0..30 {
            let m = match self.map_derivative(values, &p) {
                Ok(m) => m,
                // A Newton step that leaves where the plant simulates (a
                // runaway, say) finds nothing; the start point's failure is
                // the caller's error.
                Err(_) if step > 0 => return Ok(None),
                Err(e) => return Err(e),
            };
            let (g, slope) = (m.end[0] - p[0], m.derivative[0] - 1.0);
            if slope.abs() < 1e-9 {
                return Ok(None);
            }
            if g.abs() < 1e-12 {
                return Ok(Some(m));
            }
            p[0] -= g / slope;
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spectral_radius_of_small_matrices() {
        assert_eq!(spectral_radius(&[-0.5], 1), 0.5);
        // Triangular: the diagonal.
        assert!((spectral_radius(&[1.0, 0.3, 0.0, 0.2], 2) - 1.0).abs() < 1e-15);
        // A rotation scaled by 0.5: a complex pair of modulus 0.5.
        let (c, s) = (0.5 * 0.3f64.cos(), 0.5 * 0.3f64.sin());
        assert!((spectral_radius(&[c, -s, s, c], 2) - 0.5).abs() < 1e-15);
        let m = [2.0, 0.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, -1.0];
        assert!((spectral_radius(&m, 3) - 2.0).abs() < 1e-12);
    }

    #[test]
    fn matmul_is_row_major() {
        let a = [1.0, 2.0, 3.0, 4.0];
        let b = [0.0, 1.0, 1.0, 0.0];
        assert_eq!(matmul(&a, &b, 2), [2.0, 1.0, 4.0, 3.0]);
    }

    #[test]
    fn negation_flips_coefficients_and_hold() {
        let mut s = Signal::piecewise_constant(1.0, &[1.0, -0.5]);
        s.hold = Joints::one(0.25);
        let b = negated(&s);
        assert_eq!(b.coefficients, [-1.0, 0.5]);
        assert_eq!(b.hold[0], -0.25);
        assert_eq!(b.breaks, s.breaks);
    }

    /// The pendulum's cycle: the chained exact `P′` matches central
    /// differences of `P` (1e-4 relative), and Newton's fixed point is one
    /// (`|P(x*) − x*| < 1e-12` rad).
    #[test]
    fn the_pendulum_cycle_derivative_and_fixed_point() {
        use equifinal_core::{Current, Plant};
        let plant = equifinal_pendulum::Pendulum::default();
        let drive = Current::default();
        let task = Task {
            start: Joints::one(-0.5),
            goal: Joints::one(0.5),
            ..Task::default()
        };
        let nominal: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
        let mut forward =
            Signal::piecewise_constant(1.0, &[1.5, 1.2, 0.8, 0.5, 0.3, 0.2, 0.3, 0.5, 0.6, 0.6]);
        forward.hold = plant.holding_command(&nominal, &drive, &task).unwrap();
        let back = negated(&forward);
        let cycle = Cycle {
            plant: &plant,
            actuator: &drive,
            task: &task,
            forward: &forward,
            back: &back,
        };
        let mut checked = 0;
        for inertia in [0.85, 1.0, 1.15] {
            let mut values = nominal.clone();
            values[3] *= inertia;
            let m = cycle.map_derivative(&values, &[-0.5]).unwrap();
            assert!(m.exact);
            let d = cycle.map_differenced(&values, &[-0.5]).unwrap();
            assert!(
                (m.derivative[0] - d[0]).abs() < 1e-4 * (1.0 + d[0].abs()),
                "J × {inertia}: {} vs {}",
                m.derivative[0],
                d[0]
            );
            if let Some(f) = cycle.fixed_point(&values, &m.end).unwrap() {
                let x = f.end[0];
                let (_, again) = cycle.map(&values, &[x]).unwrap();
                assert!((again[0] - x).abs() < 1e-12, "{} vs {x}", again[0]);
                checked += 1;
            }
        }
        assert!(checked >= 1, "no fixed point found");
    }
}
