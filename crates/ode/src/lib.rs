//! An error-controlled ODE integrator with event location, generic over
//! equifinal's [`Real`] scalars, for plants without a closed form.
//!
//! # Method
//!
//! Dormand–Prince 5(4) (Hairer's `DOPRI5` tableau) with first-same-as-last,
//! a standard step-size controller and Shampine's 4th-order dense output.
//! The state is a fixed-size array `[S; D]`; nothing is allocated.
//!
//! # Tolerances
//!
//! The local error estimate is measured on values only (`re()`), in the
//! weighted RMS norm with weights `atol + rtol·max(|yₙ|, |yₙ₊₁|)`, and a step
//! is accepted when that norm is at most 1. Defaults are `rtol = atol =
//! 1e-11`; tolerances down to about `1e-13` work (the integrator is 5th
//! order, so tight tolerances cost steps, not accuracy: a unit oscillator
//! over one second takes about 40 steps at the default and has an error of
//! a few `1e-12`).
//!
//! # Derivatives
//!
//! With `S = Dual<N>` every stage is computed in `S`, so the result is the
//! exact derivative of the discrete scheme — an explicit Runge–Kutta method
//! differentiated is the same method applied to the variational equation,
//! so derivatives are as accurate as values (error control sees values
//! only). Step sizes are `f64` constants chosen from values; the last step
//! to the end uses the exact remaining duration `duration − tₙ` in `S`, so
//! derivatives with respect to a dual `duration` are right too.
//!
//! # Events
//!
//! [`Events`] gives `M` functions `gᵢ(t, y)` with a crossing [`Direction`].
//!
//! **What is guaranteed.** Event `i` fires in a step when
//!
//! 1. `gᵢ` is strictly on the pre-crossing side at the step start and on or
//!    past zero at the step end; or
//! 2. `gᵢ` is *exactly zero* at the step start and moves onto the
//!    pre-crossing side, by its rate `ġᵢ` ([`Events::g_dot`]) or, at the
//!    start of a call, by the side the caller knows
//!    ([`Events::sides_at_zero`]: a joint that starts slipping from rest in
//!    direction `s` is on the positive side of `s·q̇`): it counts as on that
//!    side, so a return through zero within the very first step fires; or
//! 3. `gᵢ` is on the same side at both ends of the step, its rates at the
//!    two ends show that it turned back inside the step (toward zero at the
//!    start, away at the end), and its extremum, found on the dense output
//!    and checked on a re-taken step, lies on or past zero: the pair of
//!    crossings inside one step (+ → − → +) is seen, and whichever of the
//!    two the direction counts fires.
//!
//! At the *start of a call*, a one-way event function that is exactly zero
//! and moves onto its post-crossing side (a stuck joint at a tie whose
//! holding torque keeps growing) fires at once, at time 0.
//!
//! A one-way function that is exactly zero with a zero rate at a step start
//! (a stuck joint at a tie whose holding torque grows as t²) and lies past
//! zero at the step end fires at the step start, unless it was strictly on
//! the pre-crossing side somewhere in between (looked for by halving the
//! step toward its start), in which case the crossing after that point
//! fires.
//!
//! **What is not.** An `Either` function that is zero with a zero rate at
//! the start has no known side until it leaves zero; more than one turn of `gᵢ` inside one
//! step (two pairs of crossings, or a pair at a step where the end rates do
//! not show the turn) is not looked for: bound [`Settings::max_step`] below
//! the shortest such oscillation. Rates come from [`Events::g_dot`] (a
//! 4th-order difference by default), so their signs are only as good as it.
//!
//! The root is bracketed and found on values by the Illinois method, evaluating `gᵢ` on
//! states obtained by re-taking the step with shorter lengths from its start,
//! to within [`Settings::event_time_tol`]; the earliest event of a step
//! wins. Detection and bracketing need no derivatives, so they run on
//! [`Events::g_values`] and [`Rhs::rhs_values`] (plain `f64` where a plant
//! overrides them). At the located time `t*` the state `y*` is recomputed
//! in `S` (one step of length `t* − tₙ` from the step start), and one
//! dual-number Newton correction makes the derivatives exact to first
//! order:
//!
//! ```text
//! Δ    = −(gᵢ(t*, y*) − value of gᵢ(t*, y*)) / ġᵢ     (value 0, derivatives only)
//! time = t* + Δ
//! y    = y* + f(t*, y*)·Δ
//! ```
//!
//! where `ġᵢ = ∂gᵢ/∂t + ∇gᵢ·f`, the rate of `gᵢ` along the flow, is taken in
//! values from [`Events::g_dot`] (by default a 4th-order difference along
//! the tangent line). This is the implicit-function theorem: `dt*/dp =
//! −(dgᵢ/dp)/ġᵢ`. Values are left exactly at `t*` and `y*`.

#![warn(missing_docs)]

use equifinal_core::autodiff::Real;

/// The right-hand side `dy/dt = f(t, y)`; `t` is the time since the start
/// of the integration call. Implemented for closures `Fn(S, &[S; D]) -> [S; D]`.
pub trait Rhs<S: Real, const D: usize> {
    /// `f(t, y)`.
    fn rhs(&self, t: S, y: &[S; D]) -> [S; D];
    /// `f(t, y)` in values, where the integrator needs no derivatives
    /// (re-taking a step to locate an event, the starting step). The
    /// default takes [`Rhs::rhs`] on constants; override it with the same
    /// expressions in `f64` to skip the dual parts. It must give the values
    /// of [`Rhs::rhs`] bit for bit, or a run with derivatives would differ
    /// from one without.
    #[inline]
    fn rhs_values(&self, t: f64, y: &[f64; D]) -> [f64; D] {
        self.rhs(S::cst(t), &y.map(S::cst)).map(Real::re)
    }
}

/// A right-hand side in values: [`Rhs::rhs_values`] of the one it wraps.
struct ValuesOf<'r, R: ?Sized, S>(&'r R, std::marker::PhantomData<fn() -> S>);

impl<S: Real, R: Rhs<S, D> + ?Sized, const D: usize> Rhs<f64, D> for ValuesOf<'_, R, S> {
    #[inline]
    fn rhs(&self, t: f64, y: &[f64; D]) -> [f64; D] {
        self.0.rhs_values(t, y)
    }
}

impl<S: Real, const D: usize, F: Fn(S, &[S; D]) -> [S; D]> Rhs<S, D> for F {
    #[inline]
    fn rhs(&self, t: S, y: &[S; D]) -> [S; D] {
        self(t, y)
    }
}

/// Which zero crossings of an event function count.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From negative to zero or positive.
    Rising,
    /// From positive to zero or negative.
    Falling,
    /// Either way.
    Either,
}

impl Direction {
    /// Whether a step that starts on side `side` (+1 positive, −1 negative,
    /// 0 unknown) and ends at `g1` fires: the start strictly on the
    /// pre-crossing side, `g1` on or past zero.
    fn fires(self, side: f64, g1: f64) -> bool {
        let rising = side < 0.0 && g1 >= 0.0;
        let falling = side > 0.0 && g1 <= 0.0;
        match self {
            Direction::Rising => rising,
            Direction::Falling => falling,
            Direction::Either => rising || falling,
        }
    }

    /// Whether a function at exactly zero and moving onto side `side` is
    /// crossing now: onto the post-crossing side of a one-way event.
    fn leaves_zero_across(self, side: f64) -> bool {
        match self {
            Direction::Rising => side > 0.0,
            Direction::Falling => side < 0.0,
            Direction::Either => false,
        }
    }
}

/// The side of an event function at a step start: its sign, or, exactly at
/// zero, the sign of its rate (the side it moves onto); 0 if both are zero.
fn side_of(g: f64, rate: f64) -> f64 {
    if g != 0.0 {
        g.signum()
    } else if rate != 0.0 && rate.is_finite() {
        rate.signum()
    } else {
        0.0
    }
}

/// The dense-output state values at `θ ∈ [0, 1]` of a step of length `h`
/// from `y0` to `y1` with stages `k` (Shampine's 4th-order interpolant).
fn dense_values<S: Real, const D: usize>(
    y0: &[S; D],
    y1: &[S; D],
    k: &[[S; D]; 7],
    h: f64,
    th: f64,
) -> [f64; D] {
    std::array::from_fn(|i| {
        let k = |j: usize| k[j][i].re();
        let (y0, y1) = (y0[i].re(), y1[i].re());
        let ydiff = y1 - y0;
        let bspl = h * k(0) - ydiff;
        let r4 = ydiff - h * k(6) - bspl;
        let r5 = h
            * (DENSE[0] * k(0)
                + DENSE[2] * k(2)
                + DENSE[3] * k(3)
                + DENSE[4] * k(4)
                + DENSE[5] * k(5)
                + DENSE[6] * k(6));
        y0 + th * (ydiff + (1.0 - th) * (bspl + th * (r4 + (1.0 - th) * r5)))
    })
}

/// Golden-section search for the minimum of `f` on `[0, b]`, to a bracket
/// of `tol` (at most 60 iterations); returns its abscissa.
fn golden_min(f: &mut impl FnMut(f64) -> f64, b: f64, tol: f64) -> f64 {
    const R: f64 = 0.618_033_988_749_894_9;
    let (mut lo, mut hi) = (0.0, b);
    let mut x1 = hi - R * (hi - lo);
    let mut x2 = lo + R * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if hi - lo <= tol {
            break;
        }
        if f1 <= f2 {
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
    if f1 <= f2 { x1 } else { x2 }
}

/// `M` event functions `gᵢ(t, y)`, each with a crossing direction.
pub trait Events<S: Real, const D: usize, const M: usize> {
    /// The crossing direction of each event function.
    fn directions(&self) -> [Direction; M];
    /// The event functions at time `t` (since the start of the call).
    fn g(&self, t: S, y: &[S; D]) -> [S; M];
    /// The event functions in values, which is all that detecting and
    /// bracketing a crossing needs. The default takes [`Events::g`] on
    /// constants; an override must give its values bit for bit.
    #[inline]
    fn g_values(&self, t: f64, y: &[f64; D]) -> [f64; M] {
        self.g(S::cst(t), &y.map(S::cst)).map(Real::re)
    }
    /// For each function that is exactly zero at the start of the call, the
    /// side it is known to move onto: `Some(1.0)` positive, `Some(-1.0)`
    /// negative, or `None` (the default) to take the side its rate
    /// [`Events::g_dot`] moves it onto. The caller knows it where the rate
    /// is zero to first order and its sign is rounding: a joint that breaks
    /// away at a tie starts slipping its way with zero acceleration, so its
    /// speed event `s·q̇` is on the positive side however small `q̈` is.
    fn sides_at_zero(&self) -> [Option<f64>; M] {
        [None; M]
    }
    /// `ġᵢ = ∂gᵢ/∂t + ∇gᵢ·f` in values, at `(t, y)` with `f = f(t, y)`;
    /// `step` is a time scale (the current step size). The default is a
    /// 4th-order central difference of `g` along the tangent line
    /// `(t + s, y + s·f)`, `s = ±step/1000, ±step/500`; override it with the
    /// exact expression when `g` is not smooth there, or when `g` is costly:
    /// the integrator takes the rates at the start of a call and at the end
    /// of every accepted step (they tell the side of a function that is at
    /// zero, and whether it turned back inside a step; see the crate docs).
    fn g_dot(&self, t: f64, y: &[f64; D], f: &[f64; D], step: f64) -> [f64; M] {
        let at = |s: f64| {
            let ys: [f64; D] = std::array::from_fn(|i| y[i] + s * f[i]);
            self.g_values(t + s, &ys)
        };
        let e = 1e-3 * step;
        let (p1, m1, p2, m2) = (at(e), at(-e), at(2.0 * e), at(-2.0 * e));
        std::array::from_fn(|i| (8.0 * (p1[i] - m1[i]) - (p2[i] - m2[i])) / (12.0 * e))
    }
}

/// No event functions.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoEvents;

impl<S: Real, const D: usize> Events<S, D, 0> for NoEvents {
    fn directions(&self) -> [Direction; 0] {
        []
    }
    fn g(&self, _t: S, _y: &[S; D]) -> [S; 0] {
        []
    }
}

/// Event functions from a closure `Fn(S, &[S; D]) -> [S; M]` and directions.
#[derive(Debug, Clone, Copy)]
pub struct EventFns<F, const M: usize> {
    /// The crossing direction of each function.
    pub directions: [Direction; M],
    /// The functions.
    pub g: F,
}

impl<S: Real, const D: usize, const M: usize, F> Events<S, D, M> for EventFns<F, M>
where
    F: Fn(S, &[S; D]) -> [S; M],
{
    fn directions(&self) -> [Direction; M] {
        self.directions
    }
    fn g(&self, t: S, y: &[S; D]) -> [S; M] {
        (self.g)(t, y)
    }
}

/// Integration settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Relative tolerance of the local error (values only).
    pub rtol: f64,
    /// Absolute tolerance of the local error (values only).
    pub atol: f64,
    /// Most step attempts (accepted and rejected) in one call.
    pub max_steps: usize,
    /// Width, in seconds, to which an event time is bracketed.
    pub event_time_tol: f64,
    /// First step size; `None` estimates one (costs one `rhs` call).
    pub initial_step: Option<f64>,
    /// Largest step size (limits events that could cross and re-cross in one step).
    pub max_step: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            rtol: 1e-11,
            atol: 1e-11,
            max_steps: 100_000,
            event_time_tol: 1e-12,
            initial_step: None,
            max_step: f64::INFINITY,
        }
    }
}

impl Settings {
    /// These settings with `rtol = atol = tol`.
    pub fn with_tolerance(self, tol: f64) -> Self {
        Settings {
            rtol: tol,
            atol: tol,
            ..self
        }
    }

    fn validate(&self) -> Result<(), OdeError> {
        let bad = |what| Err(OdeError::InvalidSettings(what));
        if !(self.rtol >= 0.0 && self.atol >= 0.0 && self.rtol + self.atol > 0.0) {
            return bad("rtol and atol must be non-negative and not both zero");
        }
        if !(self.rtol.is_finite() && self.atol.is_finite()) {
            return bad("rtol and atol must be finite");
        }
        if self.event_time_tol.is_nan() || self.event_time_tol <= 0.0 {
            return bad("event_time_tol must be positive");
        }
        if self.max_step.is_nan() || self.max_step <= 0.0 {
            return bad("max_step must be positive");
        }
        if let Some(h) = self.initial_step
            && !(h > 0.0 && h.is_finite())
        {
            return bad("initial_step must be positive and finite");
        }
        Ok(())
    }
}

/// Why an integration stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stop<S> {
    /// Reached the end of the duration.
    End,
    /// Event `index` fired first, at `time` since the start (exact to first
    /// order in the derivatives); the state is the state at that time, on or
    /// just past the crossing (within `event_time_tol`), so an integration
    /// restarted from it does not fire the same event again at once.
    Event {
        /// Which event function.
        index: usize,
        /// When, since the start of the call.
        time: S,
    },
}

/// What went wrong in an integration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum OdeError {
    /// The step limit was reached.
    #[error("step limit of {max_steps} reached at t = {time} s (of {duration} s)")]
    TooManySteps {
        /// The limit, [`Settings::max_steps`].
        max_steps: usize,
        /// Where the integration had got to.
        time: f64,
        /// The requested duration.
        duration: f64,
    },
    /// The step size fell below the resolution of the time.
    #[error("step size underflow at t = {time} s: step {step:e} s (stiff or singular problem?)")]
    StepSizeUnderflow {
        /// Where the integration had got to.
        time: f64,
        /// The rejected step size.
        step: f64,
    },
    /// The state or its rate became infinite or NaN.
    #[error("non-finite {what} at t = {time} s")]
    NonFinite {
        /// "state", "right-hand side" or "right-hand side just after".
        what: &'static str,
        /// When.
        time: f64,
    },
    /// The duration was negative or not finite.
    #[error("invalid duration {0} s: it must be finite and non-negative")]
    InvalidDuration(f64),
    /// A setting was out of range.
    #[error("invalid settings: {0}")]
    InvalidSettings(&'static str),
}

/// An accepted step, for observers: an interpolant of the (f64) state on
/// `[start(), end()]` (end is the event time in the step where one fired).
#[derive(Debug)]
pub struct Step<'a, S, const D: usize> {
    index: usize,
    t0: f64,
    t1: f64,
    h: f64,
    y0: &'a [S; D],
    y1: &'a [S; D],
    k: &'a [[S; D]; 7],
}

impl<S: Real, const D: usize> Step<'_, S, D> {
    /// Which accepted step this is, from 0.
    pub fn index(&self) -> usize {
        self.index
    }
    /// The time at the start of the step.
    pub fn start(&self) -> f64 {
        self.t0
    }
    /// The time up to which the step is valid.
    pub fn end(&self) -> f64 {
        self.t1
    }
    /// The state values at `t` (meant for `start() ≤ t ≤ end()`) by the
    /// 4th-order dense output; exact at both ends of an untruncated step.
    pub fn state_at(&self, t: f64) -> [f64; D] {
        dense_values(self.y0, self.y1, self.k, self.h, (t - self.t0) / self.h)
    }
}

// Dormand–Prince 5(4) tableau.
const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    // = b, the 5th-order weights (FSAL)
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];
/// `b − b̂`: the error estimate's weights.
const E: [f64; 7] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];
/// Shampine's dense-output coefficients (Hairer's `d1 … d7`).
const DENSE: [f64; 7] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// One Dormand–Prince step of length `h` from `(t, y)` with `k[0] = f(t, y)`:
/// fills `k[1..6]` (and `k[6] = f(t + h, y₁)` if `fsal`), returns `y₁`.
#[inline]
fn dp_step<S: Real, R: Rhs<S, D> + ?Sized, const D: usize>(
    rhs: &R,
    t: f64,
    y: &[S; D],
    k: &mut [[S; D]; 7],
    h: S,
    fsal: bool,
) -> [S; D] {
    let mut ys = *y;
    for s in 1..7 {
        for (i, yi) in ys.iter_mut().enumerate() {
            let mut acc = k[0][i] * A[s][0];
            for (j, kj) in k.iter().enumerate().take(s).skip(1) {
                if A[s][j] != 0.0 {
                    acc = acc + kj[i] * A[s][j];
                }
            }
            *yi = y[i] + h * acc;
        }
        if s < 6 || fsal {
            k[s] = rhs.rhs(h * C[s] + t, &ys);
        }
    }
    ys
}

fn values<S: Real, const D: usize>(y: &[S; D]) -> [f64; D] {
    y.map(Real::re)
}

fn all_finite<S: Real, const D: usize>(y: &[S; D]) -> bool {
    y.iter().all(|x| x.re().is_finite())
}

/// Hairer's starting step estimate (`hinit`, order 5).
fn initial_step<S: Real, R: Rhs<S, D> + ?Sized, const D: usize>(
    rhs: &R,
    y: &[S; D],
    f0: &[S; D],
    t_end: f64,
    s: &Settings,
) -> f64 {
    let rms = |v: &dyn Fn(usize) -> f64| {
        let sum: f64 = (0..D)
            .map(|i| (v(i) / (s.atol + s.rtol * y[i].re().abs())).powi(2))
            .sum();
        (sum / D.max(1) as f64).sqrt()
    };
    let d0 = rms(&|i| y[i].re());
    let d1 = rms(&|i| f0[i].re());
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let h0 = h0.min(t_end).min(s.max_step);
    let y1: [f64; D] = std::array::from_fn(|i| y[i].re() + h0 * f0[i].re());
    let f1 = rhs.rhs_values(h0, &y1);
    let d2 = rms(&|i| f1[i] - f0[i].re()) / h0;
    let m = d1.max(d2);
    let h1 = if m > 1e-15 {
        (0.01 / m).powf(0.2)
    } else {
        (h0 * 1e-3).max(1e-6)
    };
    (100.0 * h0).min(h1).min(t_end).min(s.max_step)
}

/// For `g[i]` that starts at zero moving onto side `side` and is on or past
/// zero at `b`: halves from `b` until `g[i]` is strictly on `side`, and
/// returns that point with `g[i]` there and the nearest later point (with
/// all event functions there), which bracket the first crossing. `None` if
/// no such point is found within 60 halvings.
#[allow(clippy::type_complexity)]
fn pre_side_start<const M: usize>(
    eval: &mut impl FnMut(f64) -> [f64; M],
    i: usize,
    side: f64,
    b: f64,
    gbv: [f64; M],
) -> Option<((f64, f64), f64, [f64; M])> {
    let (mut c, mut gcv) = (b, gbv);
    for _ in 0..60 {
        let d = 0.5 * c;
        let gdv = eval(d);
        if side * gdv[i] > 0.0 {
            return Some(((d, gdv[i]), c, gcv));
        }
        (c, gcv) = (d, gdv);
    }
    None
}

/// Brackets the first crossing of `g[i]` in `(a, b]` by the Illinois method
/// until the bracket is narrower than `tol`; returns its post-crossing end
/// and all event functions there. `ga` is `g[i]` at `a` (strictly on the
/// pre-crossing side), `gbv` the event functions at `b` (on or past zero).
fn locate<const M: usize>(
    eval: &mut impl FnMut(f64) -> [f64; M],
    i: usize,
    (a, ga): (f64, f64),
    b: f64,
    gbv: [f64; M],
    tol: f64,
) -> (f64, [f64; M]) {
    let (mut a, mut ga) = (a, ga);
    let (mut b, mut gbv) = (b, gbv);
    let mut gb = gbv[i];
    let mut side = 0i8;
    let mut width = b - a;
    for iter in 1..=400 {
        if gb == 0.0 || b - a <= tol {
            break;
        }
        // Every 4th iteration, bisect unless the bracket has halved since.
        let mut c = if iter % 4 == 0 && b - a > 0.5 * width {
            0.5 * (a + b)
        } else {
            b - gb * (b - a) / (gb - ga)
        };
        if iter % 4 == 0 {
            width = b - a;
        }
        if !c.is_finite() {
            c = 0.5 * (a + b);
        }
        let c = c.clamp(a + 0.5 * tol, b - 0.5 * tol);
        let gcv = eval(c);
        let gc = gcv[i];
        if gc == 0.0 || (gc < 0.0) != (ga < 0.0) {
            (b, gbv, gb) = (c, gcv, gc);
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        } else {
            (a, ga) = (c, gc);
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        }
    }
    (b, gbv)
}

/// Integrates `dy/dt = rhs(t, y)` for `duration` (or until the earliest
/// event), replacing `y` by the final state. See the crate docs.
///
/// ```
/// use equifinal_core::autodiff::{Dual, Real};
/// use equifinal_ode::{Direction, EventFns, Settings, Stop, integrate};
///
/// // x = cos t from x(0) = x0, seeded as a dual; stop where x falls through 0.
/// let rhs = |_t: Dual<1>, y: &[Dual<1>; 2]| [y[1], -y[0]];
/// let ev = EventFns { directions: [Direction::Falling], g: |_t, y: &[Dual<1>; 2]| [y[0]] };
/// let mut y = [Dual::var(1.0, 0), Dual::cst(0.0)];
/// let stop = integrate(&rhs, &ev, &mut y, Dual::cst(3.0), &Settings::default()).unwrap();
/// let Stop::Event { index: 0, time } = stop else { panic!() };
/// assert!((time.re() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
/// assert!(time.d[0].abs() < 1e-9); // the crossing time does not depend on x0
/// assert!((y[1].d[0] + 1.0).abs() < 1e-9); // v* = −x0
/// ```
pub fn integrate<S, R, E, const D: usize, const M: usize>(
    rhs: &R,
    events: &E,
    y: &mut [S; D],
    duration: S,
    settings: &Settings,
) -> Result<Stop<S>, OdeError>
where
    S: Real,
    R: Rhs<S, D> + ?Sized,
    E: Events<S, D, M> + ?Sized,
{
    integrate_observed(rhs, events, y, duration, settings, |_| {})
}

/// [`integrate`], writing the state values at the sorted `times` into
/// `out` (by the dense output); times at or before 0 get the initial state.
/// Returns the stop and how many samples were written: those up to the end
/// or the event time. Panics if `out` is shorter than `times`.
pub fn integrate_sampled<S, R, E, const D: usize, const M: usize>(
    rhs: &R,
    events: &E,
    y: &mut [S; D],
    duration: S,
    settings: &Settings,
    times: &[f64],
    out: &mut [[f64; D]],
) -> Result<(Stop<S>, usize), OdeError>
where
    S: Real,
    R: Rhs<S, D> + ?Sized,
    E: Events<S, D, M> + ?Sized,
{
    assert!(out.len() >= times.len(), "out is shorter than times");
    debug_assert!(times.windows(2).all(|w| w[0] <= w[1]), "times unsorted");
    let mut n = 0;
    while n < times.len() && times[n] <= 0.0 {
        out[n] = values(y);
        n += 1;
    }
    let stop = integrate_observed(rhs, events, y, duration, settings, |step| {
        while n < times.len() && times[n] <= step.end() {
            out[n] = step.state_at(times[n]);
            n += 1;
        }
    })?;
    Ok((stop, n))
}

/// [`integrate`], calling `observer` after each accepted step with an
/// interpolant of the step (the last one truncated at the event, if any).
pub fn integrate_observed<S, R, E, O, const D: usize, const M: usize>(
    rhs: &R,
    events: &E,
    y: &mut [S; D],
    duration: S,
    settings: &Settings,
    mut observer: O,
) -> Result<Stop<S>, OdeError>
where
    S: Real,
    R: Rhs<S, D> + ?Sized,
    E: Events<S, D, M> + ?Sized,
    O: FnMut(&Step<'_, S, D>),
{
    settings.validate()?;
    let t_end = duration.re();
    if !(t_end.is_finite() && t_end >= 0.0) {
        return Err(OdeError::InvalidDuration(t_end));
    }
    if !all_finite(y) {
        return Err(OdeError::NonFinite {
            what: "state",
            time: 0.0,
        });
    }
    let zero = S::cst(0.0);
    let mut k = [[zero; D]; 7];
    k[0] = rhs.rhs(zero, y);
    if !all_finite(&k[0]) {
        return Err(OdeError::NonFinite {
            what: "right-hand side",
            time: 0.0,
        });
    }
    if t_end == 0.0 {
        // Zero value, but a dual duration still moves the end state.
        if duration.constant().is_none() {
            for (yi, fi) in y.iter_mut().zip(k[0]) {
                *yi = *yi + fi * duration;
            }
        }
        return Ok(Stop::End);
    }
    let dirs = events.directions();
    let mut g_prev = events.g_values(0.0, &values(y));
    let mut h = match settings.initial_step {
        Some(h) => h,
        None => initial_step(rhs, y, &k[0], t_end, settings),
    }
    .min(settings.max_step);
    // The rates ġ at the step start: they tell the side of a function that
    // starts at zero, and an extremum inside a step (with the end's rates).
    let rates = |t: f64, y: &[S; D], f: &[S; D], h: f64| {
        if M == 0 {
            [0.0; M]
        } else {
            events.g_dot(t, &values(y), &values(f), h)
        }
    };
    let mut r_prev = rates(0.0, y, &k[0], h);
    // The side of each function where it is exactly zero at a step start:
    // at the call's start the side the caller knows or the rate's, later
    // the rate's.
    let known = events.sides_at_zero();
    let mut zero_side: [f64; M] =
        std::array::from_fn(|i| known[i].map_or_else(|| side_of(0.0, r_prev[i]), f64::signum));
    // A function at exactly zero that moves onto its post-crossing side
    // crosses now: the event fires at the start.
    if let Some(index) =
        (0..M).find(|&i| g_prev[i] == 0.0 && dirs[i].leaves_zero_across(zero_side[i]))
    {
        let g_star = events.g(zero, y)[index];
        let rate = r_prev[index];
        let corr = if rate.is_finite() && rate != 0.0 {
            (g_star - g_star.re()) * (-1.0 / rate)
        } else {
            zero
        };
        for (yi, fi) in y.iter_mut().zip(k[0]) {
            *yi = *yi + fi * corr;
        }
        return Ok(Stop::Event { index, time: corr });
    }
    let mut t = 0.0f64;
    let mut accepted = 0usize;
    let mut rejected_last = false;
    let mut nonfinite_rejection;
    for _ in 0..settings.max_steps {
        let last = 1.01 * h >= t_end - t;
        let h_s = if last { duration - t } else { S::cst(h) };
        let h_val = h_s.re();
        let y1 = dp_step(rhs, t, y, &mut k, h_s, true);
        // Error estimate, on values.
        let mut sum = 0.0;
        for i in 0..D {
            let e: f64 = (0..7).map(|j| E[j] * k[j][i].re()).sum::<f64>() * h_val;
            let sc = settings.atol + settings.rtol * y[i].re().abs().max(y1[i].re().abs());
            sum += (e / sc).powi(2);
        }
        let err = (sum / D.max(1) as f64).sqrt();
        if !(err.is_finite() && all_finite(&y1) && all_finite(&k[6])) {
            nonfinite_rejection = true;
            rejected_last = true;
            h = 0.1 * h_val;
        } else if err > 1.0 {
            nonfinite_rejection = false;
            rejected_last = true;
            h = h_val * (0.9 * err.powf(-0.2)).max(0.2);
        } else {
            let t1 = if last { t_end } else { t + h_val };
            let g1 = events.g_values(t1, &values(&y1));
            let r1 = rates(t1, &y1, &k[6], h_val);
            // Re-taken steps need values only. In plain `f64` they are
            // the steps themselves (one instantiation, inlined as one).
            let (y0v, k0v) = (values(y), values(&k[0]));
            let rhs_v = ValuesOf(rhs, std::marker::PhantomData);
            let (y0s, k0s) = (y0v.map(S::cst), k0v.map(S::cst));
            let mut eval = |d: f64| {
                if S::PLAIN {
                    let mut kk = [k0s; 7];
                    let yd = dp_step(rhs, t, &y0s, &mut kk, S::cst(d), false);
                    events.g_values(t + d, &values(&yd))
                } else {
                    let mut kk = [k0v; 7];
                    let yd = dp_step(&rhs_v, t, &y0v, &mut kk, d, false);
                    events.g_values(t + d, &yd)
                }
            };
            // Earliest firing event: (index, offset from t, g there).
            let mut best: Option<(usize, f64, [f64; M])> = None;
            for i in 0..M {
                let (b, gbv) = match best {
                    None => (h_val, g1),
                    Some((_, b, gbv)) => (b, gbv),
                };
                let side = if g_prev[i] != 0.0 {
                    g_prev[i].signum()
                } else {
                    zero_side[i]
                };
                let bracket = if dirs[i].fires(side, gbv[i]) {
                    if g_prev[i] != 0.0 {
                        Some(((0.0, g_prev[i]), b, gbv))
                    } else {
                        // From zero onto the pre-crossing side and back
                        // within the step: a start strictly on that side
                        // lies before the crossing (halving from the end).
                        pre_side_start(&mut eval, i, side, b, gbv)
                    }
                } else if side * r_prev[i] < 0.0 && side * r1[i] > 0.0 && side * gbv[i] > 0.0 {
                    // The function turns back inside the step: its extremum
                    // toward zero, found on the dense output and checked on
                    // a re-taken step, may lie past zero. Then it crossed
                    // twice: away from `side`, and back.
                    let mut toward = |d: f64| {
                        let yd = dense_values(y, &y1, &k, h_val, d / h_val);
                        side * events.g_values(t + d, &yd)[i]
                    };
                    let d = golden_min(&mut toward, b, settings.event_time_tol);
                    let gdv = eval(d);
                    if dirs[i].fires(side, gdv[i]) {
                        Some(((0.0, g_prev[i]), d, gdv))
                    } else if dirs[i].fires(-side, gbv[i]) && side * gdv[i] < 0.0 {
                        Some(((d, gdv[i]), b, gbv))
                    } else {
                        None
                    }
                } else if side == 0.0
                    && gbv[i] != 0.0
                    && dirs[i].leaves_zero_across(gbv[i].signum())
                {
                    // Zero with a zero rate at the start, past zero at the
                    // end: it first went onto the pre-crossing side (a
                    // crossing inside the step, bracketed by halving), or
                    // it left zero across at the start, which fires there.
                    let found = pre_side_start(&mut eval, i, -gbv[i].signum(), b, gbv);
                    if found.is_none() {
                        best = Some((i, 0.0, g_prev));
                        break;
                    }
                    found
                } else {
                    None
                };
                if let Some((start, c, gcv)) = bracket {
                    let (d, gdv) = locate(&mut eval, i, start, c, gcv, settings.event_time_tol);
                    best = Some((i, d, gdv));
                }
            }
            if let Some((index, d, _)) = best {
                let t_star = t + d;
                let mut kk = k;
                let y_star = dp_step(rhs, t, y, &mut kk, S::cst(d), false);
                let f_star = rhs.rhs(S::cst(t_star), &y_star);
                let g_star = events.g(S::cst(t_star), &y_star)[index];
                let g_dot = events.g_dot(t_star, &values(&y_star), &values(&f_star), h)[index];
                let corr = if g_dot.is_finite() && g_dot != 0.0 {
                    (g_star - g_star.re()) * (-1.0 / g_dot)
                } else {
                    zero
                };
                observer(&Step {
                    index: accepted,
                    t0: t,
                    t1: t_star,
                    h: h_val,
                    y0: y,
                    y1: &y1,
                    k: &k,
                });
                for ((yi, ys), fs) in y.iter_mut().zip(y_star).zip(f_star) {
                    *yi = ys + fs * corr;
                }
                return Ok(Stop::Event {
                    index,
                    time: corr + t_star,
                });
            }
            observer(&Step {
                index: accepted,
                t0: t,
                t1,
                h: h_val,
                y0: y,
                y1: &y1,
                k: &k,
            });
            accepted += 1;
            *y = y1;
            k[0] = k[6];
            g_prev = g1;
            r_prev = r1;
            zero_side = r1.map(|r| side_of(0.0, r));
            t = t1;
            if last {
                return Ok(Stop::End);
            }
            let fac = (0.9 * err.max(1e-10).powf(-0.2)).clamp(0.2, 10.0);
            h = (h_val * if rejected_last { fac.min(1.0) } else { fac }).min(settings.max_step);
            rejected_last = false;
            nonfinite_rejection = false;
        }
        if h <= 4.0 * f64::EPSILON * t.abs().max(t_end) {
            return Err(if nonfinite_rejection {
                OdeError::NonFinite {
                    what: "right-hand side just after",
                    time: t,
                }
            } else {
                OdeError::StepSizeUnderflow { time: t, step: h }
            });
        }
    }
    Err(OdeError::TooManySteps {
        max_steps: settings.max_steps,
        time: t,
        duration: t_end,
    })
}

#[cfg(test)]
mod tests;
