//! Parameterisations: decision vector → command signal.

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt::Debug;
use std::rc::Rc;

use serde::{Deserialize, Serialize};

use crate::{Signal, ValidationError};

/// Maps a decision vector `z` to a command [`Signal`] over the stroke.
///
/// The map must be linear in `z`, so that bounds on `z` and derivatives with
/// respect to the signal's coefficients carry over exactly.
///
/// An implementation derives `Clone` (which gives the `DynClone`
/// supertrait), so a `Box<dyn Parameterisation>` clones without serialising.
///
/// # Who calls it
///
/// Only the [`Problem`](crate::Problem) and the recipe; solvers see `z`,
/// plants see the [`Signal`]. A multi-joint problem uses the same
/// parameterisation once per joint, on that joint's slice of `z`.
///
/// - [`Parameterisation::validate`] once when a recipe loads and again in
///   [`Problem::new`](crate::Problem::new); [`Parameterisation::dim`] for
///   [`Problem::dim`](crate::Problem::dim) and the recipe's checks.
/// - [`Parameterisation::bounds`] with the actuator's limit for
///   [`Problem::bounds`](crate::Problem::bounds), which the solver and the
///   search read through [`Nlp::bounds`](crate::Nlp::bounds).
/// - [`Parameterisation::initial_guess`] for start 0 of every case, per
///   joint with that joint's travel, unless the recipe's `search` gives an
///   `initial_guess` (also [`Problem::initial_guess`](crate::Problem::initial_guess)).
/// - At the start of every [`Problem::evaluate`](crate::Problem::evaluate)
///   and [`Problem::evaluate_with_gradient`](crate::Problem::evaluate_with_gradient):
///   [`Parameterisation::signal_into`] for a one-joint plant (reusing a
///   per-thread signal), [`Parameterisation::signal`] per joint otherwise;
///   the problem then sets [`Signal::hold`] to the holding command.
/// - After exact plant derivatives, [`Parameterisation::pull_back`] turns
///   each derivative by the signal's coefficients (the surrogate's and
///   each constraint residual's) into one by `z`.
///
/// # Example
///
/// ```
/// use equifinal_core::{Parameterisation, PiecewiseConstant, Spline};
/// let p = PiecewiseConstant { segments: 4 };
/// let s = p.signal(&[1.0, 0.5, -0.5, -1.0], 2.0);
/// assert_eq!(s.breaks, [0.0, 0.5, 1.0, 1.5, 2.0]);
/// assert_eq!(s.value(0.75), 0.5);
/// let mut dz = [0.0; 4];
/// p.pull_back(&[1.0, 2.0, 3.0, 4.0], 2.0, &mut dz); // the identity here
/// assert_eq!(dz, [1.0, 2.0, 3.0, 4.0]);
/// let cubic = Spline { knots: 5, degree: 3 };
/// assert_eq!(cubic.dim(), 8);
/// assert_eq!(cubic.bounds(2.0).1, vec![2.0; 8]);
/// assert!(cubic.initial_guess(2.0, -1.0)[0] < 0.0); // pushes towards a lower goal
/// ```
#[typetag::serde(tag = "type")]
pub trait Parameterisation: Debug + Send + Sync + dyn_clone::DynClone {
    /// Length of the decision vector.
    fn dim(&self) -> usize;
    /// The signal over `[0, stroke_time]` for decision vector `z`.
    fn signal(&self, z: &[f64], stroke_time: f64) -> Signal;
    /// [`Parameterisation::signal`] written into `out`, reusing its buffers
    /// where the parameterisation can (the default allocates anew).
    fn signal_into(&self, z: &[f64], stroke_time: f64, out: &mut Signal) {
        *out = self.signal(z, stroke_time);
    }
    /// Bounds on `z` that keep the whole command within `±limit`.
    fn bounds(&self, limit: f64) -> (Vec<f64>, Vec<f64>) {
        (vec![-limit; self.dim()], vec![limit; self.dim()])
    }
    /// A deterministic first guess, within `±limit`, for one joint that
    /// travels `travel` (goal minus start) from rest to rest: by default the
    /// decision variables sampled from the half cosine
    /// `(limit/2)·cos(π·(k + ½)/n)`, which pushes towards the goal and then
    /// brakes, signed by the direction of travel.
    fn initial_guess(&self, limit: f64, travel: f64) -> Vec<f64> {
        let n = self.dim();
        let s = if travel >= 0.0 { 1.0 } else { -1.0 };
        (0..n)
            .map(|k| s * 0.5 * limit * (std::f64::consts::PI * (k as f64 + 0.5) / n as f64).cos())
            .collect()
    }
    /// Pulls a gradient with respect to the signal's coefficients back to
    /// one with respect to `z` (multiplies by the transposed Jacobian).
    fn pull_back(&self, coefficient_gradient: &[f64], stroke_time: f64, out: &mut [f64]);
    /// Checks every setting; the error names the field and gives its value.
    fn validate(&self) -> Result<(), ValidationError>;
    /// A decision vector for one joint whose command over `[0,
    /// stroke_time]` is exactly `signal` (one channel), if this
    /// parameterisation can express it: how a sweep over the
    /// parameterisation's size starts a finer search from a coarser
    /// optimum (`[sweep] continuation`). By default `None`.
    fn express(&self, signal: &Signal, stroke_time: f64) -> Option<Vec<f64>> {
        let _ = (signal, stroke_time);
        None
    }
}

// `Box<dyn Parameterisation>: Clone`, through each type's own `Clone`.
dyn_clone::clone_trait_object!(Parameterisation);

/// The paper's command: `segments` equal pieces over the stroke, each
/// constant at its own decision variable.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PiecewiseConstant {
    /// Number of equal pieces (the paper's N = 10 set points).
    pub segments: usize,
}

impl Default for PiecewiseConstant {
    fn default() -> Self {
        PiecewiseConstant { segments: 10 }
    }
}

crate::register!(parameterisation "piecewise_constant");

#[typetag::serde(name = "piecewise_constant")]
impl Parameterisation for PiecewiseConstant {
    fn dim(&self) -> usize {
        self.segments
    }

    fn signal(&self, z: &[f64], stroke_time: f64) -> Signal {
        assert_eq!(z.len(), self.segments, "decision vector length");
        Signal::piecewise_constant(stroke_time, z)
    }

    fn signal_into(&self, z: &[f64], stroke_time: f64, out: &mut Signal) {
        assert_eq!(z.len(), self.segments, "decision vector length");
        out.set_piecewise_constant(stroke_time, z);
    }

    fn pull_back(&self, coefficient_gradient: &[f64], _stroke_time: f64, out: &mut [f64]) {
        out.copy_from_slice(coefficient_gradient);
    }

    /// A piecewise-constant `signal` whose every break falls on one of
    /// these segments' (within 1e-9 of the stroke): `N` set points are
    /// expressed exactly by `k·N`, each level repeated `k` times.
    fn express(&self, signal: &Signal, stroke_time: f64) -> Option<Vec<f64>> {
        if signal.order != 1 || signal.channels != 1 || signal.pieces() == 0 {
            return None;
        }
        let n = self.segments as f64;
        let on_a_break = |t: f64| {
            let k = (t / stroke_time * n).round();
            (t - k * stroke_time / n).abs() <= 1e-9 * stroke_time
        };
        if !signal.breaks.iter().all(|&t| on_a_break(t)) {
            return None;
        }
        Some(
            (0..self.segments)
                .map(|k| signal.value((k as f64 + 0.5) * stroke_time / n))
                .collect(),
        )
    }

    fn validate(&self) -> Result<(), ValidationError> {
        if self.segments < 2 {
            return Err(ValidationError::new(
                "segments",
                format!("{} must be at least 2", self.segments),
            ));
        }
        Ok(())
    }
}

/// Largest spline degree [`Spline`] accepts.
pub const MAX_SPLINE_DEGREE: usize = 5;

/// Largest number of knot intervals [`Spline`] accepts.
pub const MAX_SPLINE_KNOTS: usize = 1000;

/// A clamped B-spline command over the stroke; its control points are the
/// decision variables.
///
/// `knots` counts the equal **knot intervals** of the stroke (equivalently
/// the polynomial pieces of the command; there are `knots − 1` interior
/// knots). The knot vector, in units of the interval `h = stroke_time /
/// knots`, is `0` repeated `degree + 1` times, `1, 2, …, knots − 1`, then
/// `knots` repeated `degree + 1` times, so the curve starts at the first
/// control point and ends at the last. The decision vector has
/// `knots + degree` control points.
///
/// The B-spline basis is non-negative and sums to one (partition of unity),
/// so the command at every instant is a convex combination of control
/// points (the convex-hull property): bounding every control point by
/// `±limit`, as [`Parameterisation::bounds`] does, bounds the whole command.
///
/// [`Parameterisation::signal`] gives one polynomial piece per knot interval
/// with `order = degree + 1` power-basis coefficients in local time
/// `τ = t − breaks[k]`; the map from control points to coefficients is linear
/// and constant, and [`Parameterisation::pull_back`] applies its transpose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spline {
    /// Number of equal knot intervals (polynomial pieces) over the stroke,
    /// `1..=MAX_SPLINE_KNOTS`.
    pub knots: usize,
    /// Polynomial degree of every piece, `0..=MAX_SPLINE_DEGREE` (1 linear,
    /// 2 quadratic, 3 cubic).
    pub degree: usize,
}

impl Default for Spline {
    fn default() -> Self {
        Spline {
            knots: 10,
            degree: 3,
        }
    }
}

/// [`Spline`]'s basis functions per knot interval, in the power basis.
type LocalBasis = Vec<Vec<Vec<f64>>>;

impl Spline {
    /// Power-basis coefficients of the basis functions on each knot
    /// interval, in the interval's local coordinate `x = τ/h ∈ [0, 1]`:
    /// entry `[k][l][m]` is the coefficient of `x^m` in basis function
    /// `k + l` (the `l`-th of the `degree + 1` functions alive on interval
    /// `k`).
    ///
    /// Computed once per `(knots, degree)` and thread, then shared: every
    /// evaluation needs it for the signal and three gradient pull-backs.
    fn local_basis(&self) -> Rc<LocalBasis> {
        thread_local! {
            static CACHE: RefCell<HashMap<(usize, usize), Rc<LocalBasis>>> =
                RefCell::new(HashMap::new());
        }
        CACHE.with(|cache| {
            cache
                .borrow_mut()
                .entry((self.knots, self.degree))
                .or_insert_with(|| Rc::new(self.compute_local_basis()))
                .clone()
        })
    }

    fn compute_local_basis(&self) -> LocalBasis {
        let (n, p) = (self.knots, self.degree);
        // Clamped uniform knot vector in units of h.
        let knot = |i: usize| -> f64 { i.saturating_sub(p).min(n) as f64 };
        (0..n)
            .map(|k| {
                let mu = k + p; // knot span: knot(mu) = k, knot(mu + 1) = k + 1
                let origin = k as f64;
                // level[r] holds N_{mu − j + r, j} as a polynomial in x.
                let mut level: Vec<Vec<f64>> = vec![vec![1.0]];
                for j in 1..=p {
                    let mut next = vec![vec![0.0; j + 1]; j + 1];
                    for (r, out) in next.iter_mut().enumerate() {
                        let i = mu - j + r; // basis index
                        // (t − t_i)/(t_{i+j} − t_i) · N_{i, j−1}
                        if r >= 1 {
                            let den = knot(i + j) - knot(i);
                            if den > 0.0 {
                                let (c0, c1) = ((origin - knot(i)) / den, 1.0 / den);
                                for (m, &a) in level[r - 1].iter().enumerate() {
                                    out[m] += c0 * a;
                                    out[m + 1] += c1 * a;
                                }
                            }
                        }
                        // (t_{i+j+1} − t)/(t_{i+j+1} − t_{i+1}) · N_{i+1, j−1}
                        if r < j {
                            let den = knot(i + j + 1) - knot(i + 1);
                            if den > 0.0 {
                                let (c0, c1) = ((knot(i + j + 1) - origin) / den, -1.0 / den);
                                for (m, &a) in level[r].iter().enumerate() {
                                    out[m] += c0 * a;
                                    out[m + 1] += c1 * a;
                                }
                            }
                        }
                    }
                    level = next;
                }
                level
            })
            .collect()
    }

    /// `h^−m` for `m = 0..=degree`: converts `x`-coefficients to `τ`-coefficients.
    fn scales(&self, stroke_time: f64) -> Vec<f64> {
        let h = stroke_time / self.knots as f64;
        (0..=self.degree).map(|m| h.powi(-(m as i32))).collect()
    }
}

crate::register!(parameterisation "spline");

#[typetag::serde(name = "spline")]
impl Parameterisation for Spline {
    fn dim(&self) -> usize {
        self.knots + self.degree
    }

    fn signal(&self, z: &[f64], stroke_time: f64) -> Signal {
        let mut signal = Signal::empty();
        self.signal_into(z, stroke_time, &mut signal);
        signal
    }

    fn signal_into(&self, z: &[f64], stroke_time: f64, out: &mut Signal) {
        assert_eq!(z.len(), self.dim(), "decision vector length");
        let order = self.degree + 1;
        let scale = self.scales(stroke_time);
        out.order = order;
        out.coefficients.clear();
        out.coefficients.resize(self.knots * order, 0.0);
        for (k, basis) in self.local_basis().iter().enumerate() {
            let piece = &mut out.coefficients[k * order..(k + 1) * order];
            for (l, b) in basis.iter().enumerate() {
                for (m, c) in piece.iter_mut().enumerate() {
                    *c += z[k + l] * b[m];
                }
            }
            for (c, s) in piece.iter_mut().zip(&scale) {
                *c *= s;
            }
        }
        out.breaks.clear();
        out.breaks
            .extend((0..=self.knots).map(|k| stroke_time * k as f64 / self.knots as f64));
        // A buffer last used for another signal (several joints, say) is
        // one channel again, holding zero as `Spline::signal` does.
        out.channels = 1;
        if out.hold.len() != 1 {
            out.hold = crate::Joints::one(0.0);
        }
    }

    fn pull_back(&self, coefficient_gradient: &[f64], stroke_time: f64, out: &mut [f64]) {
        let order = self.degree + 1;
        assert_eq!(coefficient_gradient.len(), self.knots * order);
        assert_eq!(out.len(), self.dim());
        let scale = self.scales(stroke_time);
        out.fill(0.0);
        for (k, basis) in self.local_basis().iter().enumerate() {
            let g = &coefficient_gradient[k * order..(k + 1) * order];
            for (l, b) in basis.iter().enumerate() {
                out[k + l] += g
                    .iter()
                    .zip(b)
                    .zip(&scale)
                    .map(|((g, b), s)| g * b * s)
                    .sum::<f64>();
            }
        }
    }

    fn validate(&self) -> Result<(), ValidationError> {
        if !(1..=MAX_SPLINE_KNOTS).contains(&self.knots) {
            return Err(ValidationError::new(
                "knots",
                format!("{} must be in 1..={MAX_SPLINE_KNOTS}", self.knots),
            ));
        }
        if self.degree > MAX_SPLINE_DEGREE {
            return Err(ValidationError::new(
                "degree",
                format!("{} must be in 0..={MAX_SPLINE_DEGREE}", self.degree),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// N set points are expressed exactly by every multiple of N, the same
    /// command at every instant; not by a count that N does not divide, and
    /// not as a spline.
    #[test]
    fn a_coarser_command_is_expressed_exactly_where_it_is_contained() {
        let z: Vec<f64> = (0..10).map(|k| (k as f64 * 0.7).sin()).collect();
        let coarse = PiecewiseConstant { segments: 10 }.signal(&z, 1.3);
        for m in [10, 20, 30, 40] {
            let fine = PiecewiseConstant { segments: m };
            let w = fine.express(&coarse, 1.3).unwrap_or_else(|| panic!("{m}"));
            assert_eq!(w.len(), m);
            for (k, &v) in w.iter().enumerate() {
                assert_eq!(v, z[k / (m / 10)], "{m}: level {k}");
            }
            let again = fine.signal(&w, 1.3);
            for i in 0..1000 {
                let t = 1.3 * (i as f64 + 0.5) / 1000.0;
                assert_eq!(again.value(t), coarse.value(t), "{m} at {t}");
            }
        }
        for m in [15, 25, 7] {
            assert!(
                PiecewiseConstant { segments: m }
                    .express(&coarse, 1.3)
                    .is_none()
            );
        }
        let spline = Spline {
            knots: 10,
            degree: 3,
        };
        assert!(spline.express(&coarse, 1.3).is_none());
        assert!(
            PiecewiseConstant { segments: 20 }
                .express(&spline.signal(&vec![0.1; spline.dim()], 1.3), 1.3)
                .is_none()
        );
    }

    /// A buffer last filled with another signal (two channels, a hold per
    /// joint) comes back as the spline's own one-channel signal.
    #[test]
    fn a_spline_refills_a_buffer_of_another_shape() {
        let sp = Spline {
            knots: 4,
            degree: 3,
        };
        let z: Vec<f64> = (0..sp.dim()).map(|k| 0.1 * k as f64).collect();
        let two = PiecewiseConstant { segments: 3 }.signal(&[1.0, 2.0, 3.0], 1.0);
        let mut buffer = Signal::stack(&[two.clone(), two], crate::Joints::from(vec![0.5, 0.5]));
        sp.signal_into(&z, 1.0, &mut buffer);
        assert_eq!(buffer, sp.signal(&z, 1.0));
    }

    /// A small deterministic generator (xorshift64*) for test data.
    struct Rng(u64);

    impl Rng {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let r = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
            lo + (hi - lo) * (r as f64 / (1u64 << 53) as f64)
        }
    }

    fn splines() -> Vec<Spline> {
        let mut all = Vec::new();
        for degree in 0..=MAX_SPLINE_DEGREE {
            for knots in [1, 2, 3, 5, 8, 10] {
                all.push(Spline { knots, degree });
            }
        }
        all
    }

    /// Dense sample times over `[0, stroke_time)`, including every knot.
    fn dense(stroke_time: f64) -> Vec<f64> {
        (0..2000).map(|i| stroke_time * i as f64 / 2000.0).collect()
    }

    /// The Greville abscissae (knot averages) of the clamped knot vector, in s.
    fn greville(sp: &Spline, stroke_time: f64) -> Vec<f64> {
        let (n, p) = (sp.knots, sp.degree);
        let knot = |i: usize| i.saturating_sub(p).min(n) as f64 * stroke_time / n as f64;
        (0..sp.dim())
            .map(|i| (1..=p).map(|j| knot(i + j)).sum::<f64>() / p as f64)
            .collect()
    }

    #[test]
    fn signal_shape() {
        let sp = Spline {
            knots: 4,
            degree: 3,
        };
        assert_eq!(sp.dim(), 7);
        let s = sp.signal(&[0.0; 7], 2.0);
        assert!(s.is_consistent());
        assert_eq!(s.pieces(), 4);
        assert_eq!(s.order, 4);
        assert_eq!(s.breaks, vec![0.0, 0.5, 1.0, 1.5, 2.0]);
    }

    #[test]
    fn partition_of_unity_and_non_negative_basis() {
        for sp in splines() {
            let t_f = 1.3;
            let ones = sp.signal(&vec![1.0; sp.dim()], t_f);
            for &t in &dense(t_f) {
                assert!((ones.value(t) - 1.0).abs() < 1e-13, "{sp:?} at {t}");
            }
            for i in 0..sp.dim() {
                let mut e = vec![0.0; sp.dim()];
                e[i] = 1.0;
                let b = sp.signal(&e, t_f);
                for &t in &dense(t_f) {
                    assert!(b.value(t) >= -1e-14, "{sp:?}: basis {i} at {t}");
                }
            }
        }
    }

    #[test]
    fn clamped_ends_interpolate_first_and_last_control_points() {
        let mut rng = Rng(7);
        for sp in splines() {
            let z: Vec<f64> = (0..sp.dim()).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let s = sp.signal(&z, 1.0);
            assert!((s.value(0.0) - z[0]).abs() < 1e-13, "{sp:?}");
            let last = s.piece(s.pieces() - 1);
            let h = 1.0 / sp.knots as f64;
            let end: f64 = last.iter().rev().fold(0.0, |acc, &c| acc * h + c);
            assert!((end - z[sp.dim() - 1]).abs() < 1e-12, "{sp:?}");
        }
    }

    #[test]
    fn reproduces_constants_and_linear_functions_exactly() {
        for sp in splines() {
            let t_f = 0.8;
            let c = sp.signal(&vec![-0.37; sp.dim()], t_f);
            for &t in &dense(t_f) {
                assert!((c.value(t) + 0.37).abs() < 1e-14, "{sp:?} at {t}");
            }
            if sp.degree == 0 {
                continue;
            }
            // Control points on the line at the Greville abscissae give the line.
            let (a, b) = (0.25, -1.5);
            let z: Vec<f64> = greville(&sp, t_f).iter().map(|x| a + b * x).collect();
            let line = sp.signal(&z, t_f);
            for &t in &dense(t_f) {
                assert!(
                    (line.value(t) - (a + b * t)).abs() < 1e-13,
                    "{sp:?} at {t}: {} vs {}",
                    line.value(t),
                    a + b * t
                );
            }
            // The pieces are linear: higher coefficients vanish (to rounding,
            // measured by their contribution at the end of the piece).
            let h = t_f / sp.knots as f64;
            for k in 0..line.pieces() {
                for (m, &x) in line.piece(k).iter().enumerate().skip(2) {
                    assert!(
                        (x * h.powi(m as i32)).abs() < 1e-14,
                        "{sp:?}: piece {k} {:?}",
                        line.piece(k)
                    );
                }
            }
        }
    }

    #[test]
    fn convex_hull_bounds_the_whole_command() {
        let mut rng = Rng(42);
        let limit = 2.0;
        for sp in splines() {
            let (lo, hi) = sp.bounds(limit);
            assert!(lo.iter().all(|&x| x == -limit) && hi.iter().all(|&x| x == limit));
            assert_eq!(lo.len(), sp.dim());
            for trial in 0..20 {
                // Random points in the box, some pinned to its corners.
                let z: Vec<f64> = (0..sp.dim())
                    .map(|_| {
                        if trial % 2 == 0 {
                            rng.uniform(-limit, limit)
                        } else if rng.uniform(0.0, 1.0) < 0.5 {
                            -limit
                        } else {
                            limit
                        }
                    })
                    .collect();
                let s = sp.signal(&z, 1.0);
                let (zmin, zmax) = z
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                        (a.min(x), b.max(x))
                    });
                for &t in &dense(1.0) {
                    let v = s.value(t);
                    assert!(v.abs() <= limit * (1.0 + 1e-13), "{sp:?}: {v} at {t}");
                    assert!(v >= zmin - 1e-13 && v <= zmax + 1e-13, "{sp:?} at {t}");
                }
            }
        }
    }

    #[test]
    fn pull_back_is_the_transposed_jacobian() {
        let mut rng = Rng(3);
        for sp in splines() {
            let t_f = 1.7;
            let n = sp.dim();
            let z: Vec<f64> = (0..n).map(|_| rng.uniform(-2.0, 2.0)).collect();
            let m = sp.signal(&z, t_f).coefficients.len();
            let g: Vec<f64> = (0..m).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let mut got = vec![f64::NAN; n];
            sp.pull_back(&g, t_f, &mut got);
            let h = 1e-3;
            for i in 0..n {
                let (mut up, mut dn) = (z.clone(), z.clone());
                up[i] += h;
                dn[i] -= h;
                let (cu, cd) = (sp.signal(&up, t_f), sp.signal(&dn, t_f));
                let want: f64 = (0..m)
                    .map(|r| (cu.coefficients[r] - cd.coefficients[r]) / (2.0 * h) * g[r])
                    .sum();
                assert!(
                    (got[i] - want).abs() <= 1e-9 * (1.0 + want.abs()),
                    "{sp:?}: component {i}: {} vs {want}",
                    got[i]
                );
            }
        }
    }

    #[test]
    fn degree_zero_is_piecewise_constant() {
        let z = [0.3, -1.0, 2.0, 0.0];
        let sp = Spline {
            knots: 4,
            degree: 0,
        };
        assert_eq!(
            sp.signal(&z, 1.0),
            PiecewiseConstant { segments: 4 }.signal(&z, 1.0)
        );
    }

    #[test]
    fn validation_and_serde() {
        assert!(Spline::default().validate().is_ok());
        assert!(
            Spline {
                knots: 0,
                degree: 3
            }
            .validate()
            .unwrap_err()
            .to_string()
            .contains("knots: 0")
        );
        assert!(
            Spline {
                knots: 4,
                degree: 6
            }
            .validate()
            .unwrap_err()
            .to_string()
            .contains("degree: 6")
        );
        let boxed: Box<dyn Parameterisation> = Box::new(Spline {
            knots: 6,
            degree: 2,
        });
        let json = serde_json::to_string(&boxed).unwrap();
        assert_eq!(json, r#"{"type":"spline","knots":6,"degree":2}"#);
        let back: Box<dyn Parameterisation> = serde_json::from_str(&json).unwrap();
        assert_eq!(back.dim(), 8);
        assert!(
            serde_json::from_str::<Box<dyn Parameterisation>>(
                r#"{"type":"spline","knots":6,"degree":2,"extra":1}"#
            )
            .is_err()
        );
    }

    #[test]
    fn default_initial_guess_is_within_bounds() {
        let sp = Spline {
            knots: 8,
            degree: 3,
        };
        let z = sp.initial_guess(2.0, 1.0);
        assert_eq!(z.len(), 11);
        assert!(z.iter().all(|x| x.abs() <= 1.0));
        let s = sp.signal(&z, 1.0);
        assert!(s.value(0.0) > 0.0 && s.value(0.999) < 0.0);
    }
}
