//! Exact motion under piecewise-polynomial commands (splines), generic over
//! the scalar so the same code gives values (`f64`) and exact derivatives
//! (`Dual`).
//!
//! # Closed form between events
//!
//! Within one piece the command is a polynomial `u(τ)` in the piece's local
//! time. With the direction `s = sign ω` and the torque sign `σ` fixed, the
//! arm obeys `ω' = b ω + c(t)` with `b` as for constant commands (see
//! [`dynamics`](crate::dynamics)) and the polynomial forcing
//! `c(t) = ga·u(τ₀ + t) − s μc/J`, `ga = g (1 − s σ μt)/J`. With
//! `φ_k(x) = Σ_j x^j/(j + k)!` and `∫₀ᵗ e^{b(t−r)} r^j dr = j! t^{j+1}
//! φ_{j+1}(bt)`, an arc that starts at `(θ₀, ω₀)` with the forcing re-expanded
//! around its start, `c(t) = Σ_j c_j t^j`, is
//!
//! ```text
//! ω(t) = ω₀ + Σ_j γ_j j! t^{j+1} φ_{j+1}(bt),
//! θ(t) = θ₀ + ω₀ t + Σ_j γ_j j! t^{j+2} φ_{j+2}(bt),     γ₀ = c₀ + b ω₀, γ_j = c_j.
//! ```
//!
//! `φ_k` is summed as a series for `|bt| ≤ 3` (its top index, then the stable
//! downward recurrence `φ_k = 1/k! + x φ_{k+1}`) and by the upward recurrence
//! from `φ₁ = (eˣ − 1)/x` beyond, so it is accurate to a few ulps everywhere.
//! No step size or integration tolerance is involved.
//!
//! # Events
//!
//! * **Breakaway** (stuck, ω = 0): the first time the torque at rest
//!   `T = g u(τ)` breaks eq. 3's stick test, `|T| > μc + μt |T|`. `u` is
//!   monotone between the roots of `u'`, so the breakaway is bracketed
//!   exactly and bisected to adjacent floats on the stick test itself (the
//!   arm leaves at the first float where the test fails and the arm really
//!   accelerates, so a tie sticks).
//! * **Speed reaching zero** (moving): `f = s ω(t)` is transcendental, but
//!   `f' = b f + s c(t)`, so `e^{−bt} f` is monotone between the real roots of
//!   the polynomial `c`: each such interval holds at most one zero, found by
//!   a sign test at its ends and refined by safeguarded Newton (bisection
//!   whenever Newton leaves the bracket or stalls) to machine precision on
//!   the exact closed form.
//! * **Torque crossing zero** (moving): `F = g u − d ω` obeys `F' = b F + Q`
//!   with the polynomial `Q = g u' − d c − b g u`, and is located the same
//!   way (for a current drive, `d = 0`, `F` is a polynomial).
//!
//! Polynomial roots are isolated recursively (the roots of `p'` split the
//! interval into monotone pieces) and refined like the others, so every event
//! time is exact to machine precision; there is no tolerance to state beyond
//! floating-point rounding. Sticking is a state with ω exactly 0.
//!
//! # Derivatives
//!
//! Event times are found in `f64` and then given their derivatives by the
//! implicit-function theorem, `t* ← t* − (f(t*) − f(t*)|value)/f'(t*)` in dual
//! arithmetic (one Newton step that keeps the value), so states after events
//! carry exact derivatives with respect to the initial state and every
//! coefficient of the piece. The derivative is undefined where an event is
//! tangential (`f'(t*) = 0`), i.e. exactly at event switches.

use equifinal_core::autodiff::Real;

use crate::dynamics::{ArmState, MAX_EVENTS, Mode, Model, StepEnd, sign};

/// Most coefficients per piece the polynomial path takes (degree 5).
pub(crate) const MAX_ORDER: usize = 6;

/// `1/k!` for `k = 0..=40`.
const INV_FACT: [f64; 41] = {
    let mut t = [1.0; 41];
    let mut k = 1;
    while k < 41 {
        t[k] = t[k - 1] / k as f64;
        k += 1;
    }
    t
};

/// `k!` for `k = 0..MAX_ORDER`.
const FACT: [f64; MAX_ORDER] = [1.0, 1.0, 2.0, 6.0, 24.0, 120.0];

/// `φ_k(x)` and `φ_k'(x)` for `k = 1..=kmax` (entry 0 unused).
#[inline]
fn phis_f64(x: f64, kmax: usize) -> ([f64; MAX_ORDER + 2], [f64; MAX_ORDER + 2]) {
    let mut v = [0.0; MAX_ORDER + 2];
    let mut d = [0.0; MAX_ORDER + 2];
    let ax = x.abs();
    if ax <= 3.0 {
        // φ_K by its series, then downward: φ_k = 1/k! + x φ_{k+1}, whose
        // derivative is φ_k' = φ_{k+1} + x φ_{k+1}'.
        let terms = if ax <= 0.1 {
            10
        } else if ax <= 0.5 {
            15
        } else if ax <= 1.5 {
            22
        } else {
            30
        };
        let c = &INV_FACT[kmax..kmax + terms];
        let mut acc = c[terms - 1];
        let mut dacc = 0.0;
        for &ci in c[..terms - 1].iter().rev() {
            dacc = dacc * x + acc;
            acc = acc * x + ci;
        }
        v[kmax] = acc;
        d[kmax] = dacc;
        for k in (1..kmax).rev() {
            d[k] = d[k + 1] * x + v[k + 1];
            v[k] = v[k + 1] * x + INV_FACT[k];
        }
    } else {
        // Upward from φ₁ = (eˣ − 1)/x: φ_{k+1} = (φ_k − 1/k!)/x, which for
        // |x| > 3 and k ≤ 7 amplifies rounding by at most 7!/3⁶ ≈ 7; and
        // φ₁' = (eˣ − φ₁)/x, φ_{k+1}' = (φ_k' − φ_{k+1})/x.
        let em1 = x.exp_m1();
        v[1] = em1 / x;
        d[1] = (em1 + 1.0 - v[1]) / x;
        for k in 1..kmax {
            v[k + 1] = (v[k] - INV_FACT[k]) / x;
            d[k + 1] = (d[k] - v[k + 1]) / x;
        }
    }
    (v, d)
}

/// The next float above `x ≥ 0`.
#[inline]
fn next_float(x: f64) -> f64 {
    f64::from_bits(x.max(0.0).to_bits() + 1)
}

/// `p(x)`, coefficients lowest power first.
#[inline]
fn horner<S: Real>(p: &[S], x: S) -> S {
    let mut acc = p[p.len() - 1];
    for &c in p[..p.len() - 1].iter().rev() {
        acc = acc * x + c;
    }
    acc
}

/// `p(x)` and `p'(x)`.
#[inline]
fn horner2(p: &[f64], x: f64) -> (f64, f64) {
    let mut v = p[p.len() - 1];
    let mut d = 0.0;
    for &c in p[..p.len() - 1].iter().rev() {
        d = d * x + v;
        v = v * x + c;
    }
    (v, d)
}

/// Coefficients of `p(x₀ + t)` in `t` (the first `p.len()` entries).
#[inline]
fn shift<S: Real>(p: &[S], x0: S) -> [S; MAX_ORDER] {
    let mut a = [S::cst(0.0); MAX_ORDER];
    shift_into(p, x0, &mut a);
    a
}

/// [`shift`] into the first `p.len()` entries of `a`, which the caller
/// keeps (for dual numbers, a new array was a memset and a memcpy).
#[inline]
fn shift_into<S: Real>(p: &[S], x0: S, a: &mut [S; MAX_ORDER]) {
    let n = p.len();
    a[..n].copy_from_slice(p);
    // Repeated synthetic division; the first pass is Horner's rule for p(x₀).
    for i in 0..n.saturating_sub(1) {
        for j in (i..n - 1).rev() {
            a[j] = a[j] + a[j + 1] * x0;
        }
    }
}

/// Coefficients of `p'`.
#[inline]
fn derivative(p: &[f64]) -> ([f64; MAX_ORDER], usize) {
    let mut d = [0.0; MAX_ORDER];
    for j in 1..p.len() {
        d[j - 1] = p[j] * j as f64;
    }
    (d, p.len().saturating_sub(1).max(1))
}

/// Relative margin by which a bound must clear zero (or a threshold) before
/// it settles a test without evaluating: far above the rounding of any
/// evaluation it replaces (a few ulps of the evaluation's scale), so a
/// test settled by a bound gives the answer the evaluations would.
const BOUND_MARGIN: f64 = 1e-9;

/// Bounds of `p(t)` (at most `MAX_ORDER + 2` coefficients) over
/// `t ∈ [0, len]` (`len ≥ 0`) from its Bernstein
/// coefficients, whose hull holds the polynomial there, and the scale
/// `Σ |p_j| len^j` of its evaluations: `(min, max, scale)`.
#[inline]
fn bernstein_bounds(p: &[f64], len: f64) -> (f64, f64, f64) {
    let n = p.len();
    if n == 0 {
        return (0.0, 0.0, 0.0);
    }
    // a_j = p_j len^j / C(n − 1, j), then the binomial transform
    // b_k = Σ_j C(k, j) a_j gives the Bernstein coefficients.
    let mut a = [0.0; MAX_ORDER + 2];
    let mut scale = 0.0;
    let mut lp = 1.0;
    for j in 0..n {
        let v = p[j] * lp;
        scale += v.abs();
        a[j] = v * INV_BINOM[n - 1][j];
        lp *= len;
    }
    let a = &mut a[..n];
    for pass in 1..n {
        for k in (pass..n).rev() {
            a[k] += a[k - 1];
        }
    }
    let (mut lo, mut hi) = (a[0], a[0]);
    for &x in &a[1..] {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    (lo, hi, scale)
}

/// The scale `Σ |p_j| len^j` of the evaluations of `p` on `[0, len]`: the
/// third value of [`bernstein_bounds`], by the same arithmetic, without
/// the bounds' binomial transform.
#[inline]
fn evaluation_scale(p: &[f64], len: f64) -> f64 {
    let mut scale = 0.0;
    let mut lp = 1.0;
    for &c in p {
        let v = c * lp;
        scale += v.abs();
        lp *= len;
    }
    scale
}

/// `1/C(n, j)` for `n < MAX_ORDER + 2`.
const INV_BINOM: [[f64; MAX_ORDER + 2]; MAX_ORDER + 2] = {
    let mut t = [[0.0; MAX_ORDER + 2]; MAX_ORDER + 2];
    let mut n = 0;
    while n < MAX_ORDER + 2 {
        let mut c = 1.0; // C(n, j)
        let mut j = 0;
        while j <= n {
            t[n][j] = 1.0 / c;
            c = c * (n - j) as f64 / (j + 1) as f64;
            j += 1;
        }
        n += 1;
    }
    t
};

/// Whether `p` keeps one strict sign on `[lo, hi]` (`0 ≤ lo ≤ hi`) by its
/// Bernstein bounds, with [`BOUND_MARGIN`] of the evaluations' scale to
/// spare.
#[inline]
fn keeps_sign(p: &[f64], lo: f64, hi: f64) -> bool {
    let (min, max, scale) = if lo == 0.0 {
        bernstein_bounds(p, hi)
    } else {
        // Shifted to lo: the shift rounds on the scale of p at hi.
        let (min, max, scale) = bernstein_bounds(&shift(p, lo)[..p.len()], hi - lo);
        (
            min,
            max,
            scale + evaluation_scale(p, hi.abs().max(lo.abs())),
        )
    };
    let margin = BOUND_MARGIN * scale;
    min > margin || max < -margin
}

/// Sorted points of `(lo, hi)`, at most one per polynomial degree.
#[derive(Debug, Clone, Copy)]
struct Points {
    n: usize,
    x: [f64; MAX_ORDER],
}

impl Points {
    fn new() -> Self {
        Points {
            n: 0,
            x: [0.0; MAX_ORDER],
        }
    }
    fn push(&mut self, x: f64) {
        if self.n < MAX_ORDER && (self.n == 0 || x > self.x[self.n - 1]) {
            self.x[self.n] = x;
            self.n += 1;
        }
    }
    /// The `i`-th point, or `end` for `i = n`.
    fn get(&self, i: usize, end: f64) -> f64 {
        if i < self.n { self.x[i] } else { end }
    }
}

/// Refines a sign change of `f` inside `[a, b]` (`f(a) > 0` iff `a_positive`,
/// and the opposite at `b`) by safeguarded Newton: the bracket shrinks with
/// every evaluation, and a bisection step replaces any Newton step that
/// leaves it or fails to halve the previous step. Returns a point where `f`
/// vanishes to machine precision.
///
/// The first point is `guess` if it lies strictly inside the bracket, else
/// its midpoint.
fn refine(
    f: impl Fn(f64) -> (f64, f64),
    mut a: f64,
    mut b: f64,
    a_positive: bool,
    guess: f64,
) -> f64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    let mut x = if guess > lo && guess < hi {
        guess
    } else {
        0.5 * (a + b)
    };
    let mut last_step = (b - a).abs();
    for _ in 0..200 {
        let (fx, dfx) = f(x);
        if fx == 0.0 {
            return x;
        }
        if (fx > 0.0) == a_positive {
            a = x;
        } else {
            b = x;
        }
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        let newton = x - fx / dfx;
        if (newton - x).abs() <= 2.0 * f64::EPSILON * x.abs().max(f64::MIN_POSITIVE) {
            // Newton no longer moves x: f vanishes there to machine
            // precision (bisecting on would only walk back to it from the
            // far end of the bracket).
            return x;
        }
        let next = if newton > lo && newton < hi && 2.0 * (newton - x).abs() <= last_step {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if next <= lo || next >= hi {
            // The bracket is two adjacent floats.
            return x;
        }
        last_step = (next - x).abs();
        if last_step <= 2.0 * f64::EPSILON * x.abs().max(f64::MIN_POSITIVE) {
            return next;
        }
        x = next;
    }
    x
}

/// The secant point of `(a, fa)` and `(b, fb)` (values of opposite signs):
/// a first guess for [`refine`].
#[inline]
fn secant(a: f64, fa: f64, b: f64, fb: f64) -> f64 {
    a - fa * (b - a) / (fb - fa)
}

/// The real roots of `p₀ + p₁ x + p₂ x²` (`p₂ ≠ 0`), by the formula that
/// avoids cancellation, unordered; `None` without real roots. Only first
/// guesses for [`refine`]: near a double root they may be off by far more
/// than an ulp.
#[inline]
fn quadratic_roots(p: &[f64]) -> Option<(f64, f64)> {
    let (c, b, a) = (p[0], p[1], p[2]);
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return None;
    }
    let q = -0.5 * (b + disc.sqrt().copysign(b));
    if q == 0.0 {
        return Some((0.0, 0.0));
    }
    Some((q / a, c / q))
}

/// The real sign changes of polynomial `p` inside `(lo, hi)`, in order.
fn sign_changes(p: &[f64], lo: f64, hi: f64) -> Points {
    sign_changes_after(p, lo, hi, false)
}

/// [`sign_changes`]; with `bounded`, the caller has already found that
/// `p`'s Bernstein hull on `[lo, hi]` does not keep clear of zero (the
/// test [`keeps_sign`] would make first, by the same arithmetic), so it is
/// not made again.
fn sign_changes_after(p: &[f64], lo: f64, hi: f64, bounded: bool) -> Points {
    let p_len = p.len();
    let mut n = p_len;
    while n > 0 && p[n - 1] == 0.0 {
        n -= 1;
    }
    let p = &p[..n];
    let mut out = Points::new();
    if n <= 1 || lo >= hi {
        return out;
    }
    if n == 2 {
        let r = -p[0] / p[1];
        if r > lo && r < hi {
            out.push(r);
        }
        return out;
    }
    // No sign change where the Bernstein hull keeps clear of zero (then
    // every evaluation below would show the same sign).
    if n > 2 && lo >= 0.0 && !(bounded && n == p_len) && keeps_sign(p, lo, hi) {
        return out;
    }
    let (d, m) = derivative(p);
    let critical = sign_changes(&d[..m], lo, hi);
    // A quadratic's roots by formula seed the refinement.
    let guesses = if n == 3 { quadratic_roots(p) } else { None };
    let (mut a, mut fa) = (lo, horner(p, lo));
    let mut positive = fa > 0.0;
    for i in 0..=critical.n {
        let b = critical.get(i, hi);
        let fb = horner(p, b);
        // An extremum that touches zero exactly is no sign change.
        let pb = if fb == 0.0 && i < critical.n {
            positive
        } else {
            fb > 0.0
        };
        if positive != pb {
            let inside = |r: f64| r > a && r < b;
            let guess = match guesses {
                Some((r1, _)) if inside(r1) => r1,
                Some((_, r2)) if inside(r2) => r2,
                _ => secant(a, fa, b, fb),
            };
            out.push(refine(|x| horner2(p, x), a, b, positive, guess));
        }
        (a, fa, positive) = (b, fb, pb);
    }
    out
}

/// Sets of [`COMMAND_ROOTS`], two entries each: room for more than the
/// pieces of the bundled recipes' spline commands (17 at most), so one
/// evaluation's motions find each other's pieces. A longer command gets the
/// same roots, isolated afresh more often. With one entry per set (a
/// direct-mapped table), pieces of one command that met in a slot (each of
/// 17 shares one with another about one time in five, by the birthday
/// count) evicted each other in every motion: in the benchmark's fine
/// spline, which repeats one command, 30 of an evaluation's 80 lookups
/// missed; with two entries, 16 of 160 000 lookups over 2000 evaluations.
const ROOT_SETS: usize = 64;

/// A piece's command and interval, as the bits of `(from, to, u)`, and its
/// sign changes there with whether `u(from) > 0`.
type RootEntry = ([u64; MAX_ORDER + 2], usize, Points, bool);

/// The entries of [`COMMAND_ROOTS`], two per set, and which of each set's
/// two was filled or used last (the other is evicted next).
struct RootTable {
    entries: [[Option<RootEntry>; 2]; ROOT_SETS],
    newest: [u8; ROOT_SETS],
}

thread_local! {
    /// The sign changes of the commands of the pieces simulated last on
    /// this thread. The nominal model and every variant of one evaluation
    /// run the same command, so all but the first motion find each piece's
    /// roots here instead of isolating them again.
    static COMMAND_ROOTS: std::cell::RefCell<RootTable> = const {
        std::cell::RefCell::new(RootTable {
            entries: [[None; 2]; ROOT_SETS],
            newest: [0; ROOT_SETS],
        })
    };
}

/// The sign changes of the command `u` inside `(from, to)` and whether
/// `u(from) > 0`: [`sign_changes`] and [`horner`], or the same values
/// from [`COMMAND_ROOTS`] when this thread met the same piece recently.
fn command_roots(u: &[f64], from: f64, to: f64) -> (Points, bool) {
    let mut key = [0u64; MAX_ORDER + 2];
    key[0] = from.to_bits();
    key[1] = to.to_bits();
    for (k, c) in key[2..].iter_mut().zip(u) {
        *k = c.to_bits();
    }
    // FNV-style mixing of the key's words.
    let hash = key.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &w| {
        (h ^ w).wrapping_mul(0x0100_0000_01b3)
    });
    let set =
        ((hash ^ (hash >> 31)).wrapping_mul(0xbf58_476d_1ce4_e5b9) >> 32) as usize % ROOT_SETS;
    COMMAND_ROOTS.with(|cache| {
        let mut table = cache.borrow_mut();
        let newest = table.newest[set] as usize;
        for way in [newest, 1 - newest] {
            if let Some((k, n, roots, positive)) = &table.entries[set][way] {
                if *n == u.len() && *k == key {
                    let found = (*roots, *positive);
                    table.newest[set] = way as u8;
                    return found;
                }
            }
        }
        let found = (sign_changes(u, from, to), horner(u, from) > 0.0);
        let oldest = 1 - newest;
        table.entries[set][oldest] = Some((key, u.len(), found.0, found.1));
        table.newest[set] = oldest as u8;
        found
    })
}

/// The first time in `[0, end)` at which `f` falls from positive to `≤ 0`,
/// where `f' = b f + q` with the polynomial `q`: `e^{−bt} f` is monotone
/// between the sign changes of `q`, so each such interval holds at most one
/// fall. `f0 = f(0)`. A fall at `t = 0` is reported only if `at_start`.
///
/// Where `q > 0` throughout by its Bernstein bounds (with [`BOUND_MARGIN`]
/// to spare), `e^{−bt} f` rises throughout, no interval is falling, and the
/// answer (none) is given without isolating roots.
fn first_fall(
    f: impl Fn(f64) -> f64,
    f0: f64,
    q: &[f64],
    b: f64,
    end: f64,
    at_start: bool,
) -> Option<f64> {
    if end <= 0.0 {
        return None;
    }
    let parts = monotone_parts(q, end)?;
    let (mut a, mut fa) = (0.0, f0);
    for i in 0..=parts.n {
        let r = parts.get(i, end);
        let falling = horner(q, 0.5 * (a + r)) < 0.0;
        let fr = f(r);
        if falling {
            if fa <= 0.0 {
                if a > 0.0 || at_start {
                    return Some(a);
                }
            } else if fr <= 0.0 {
                let root = refine(
                    |t| {
                        let v = f(t);
                        (v, b * v + horner(q, t))
                    },
                    a,
                    r,
                    true,
                    secant(a, fa, r, fr),
                );
                return Some(root);
            }
        }
        (a, fa) = (r, fr);
    }
    None
}

/// [`first_fall`]'s parts of `[0, end]`: the sign changes of `q` there,
/// or `None` where `q > 0` throughout by its Bernstein bounds (with
/// [`BOUND_MARGIN`] to spare).
///
/// These bounds are the ones [`sign_changes`] tests first for a `q` of
/// degree 2 or more without a trailing zero, so they are not computed
/// twice: here `q` does not keep a positive sign, and where it keeps a
/// negative one it has no sign change.
fn monotone_parts(q: &[f64], end: f64) -> Option<Points> {
    let (q_min, q_max, q_scale) = bernstein_bounds(q, end);
    if q_min > BOUND_MARGIN * q_scale {
        return None;
    }
    let untrimmed = q.len() > 2 && q.last().is_some_and(|&c| c != 0.0);
    Some(if untrimmed && q_max < -BOUND_MARGIN * q_scale {
        Points::new()
    } else {
        sign_changes_after(q, 0.0, end, true)
    })
}

/// Speed and position after time `t` along an arc with `ω' = b ω + c(t)`
/// from `(θ₀, ω₀)` (see the module docs).
///
/// Both are linear in `(θ₀, ω₀, γ)` with coefficients that depend on `t`
/// only: `θ = θ₀ + ω₀ t + Σ_j γ_j K_j(t)`, `ω = ω₀ + Σ_j γ_j L_j(t)` with
/// `L_j = j! t^{j+1} φ_{j+1}(bt)`, `K_j = j! t^{j+2} φ_{j+2}(bt)`. These are
/// computed in `f64` at the value of `t`; a dual `t = t₀ + δ` then adds the
/// time derivatives to first order, `θ̇(t₀) δ` and `ω̇(t₀) δ` with
/// `K_j' = L_j`, `L_j' = M_j = j! t^j φ_j(bt)` (`φ₀ = eˣ`), which dual
/// numbers hold exactly. So no derivative is carried through the series.
#[inline]
fn arc<S: Real>(theta0: S, omega0: S, c: &[S], b: f64, t: S) -> (S, S) {
    let n = c.len();
    let tc = t.re();
    let x = tc * b;
    let phi = phis_f64(x, n + 1).0;
    let mut theta = theta0 + omega0 * tc;
    let mut omega = omega0;
    let (mut theta_dot, mut omega_dot) = (omega0.re(), 0.0);
    let mut tp = 1.0; // t^j
    for j in 0..n {
        let gamma = if j == 0 { c[0] + omega0 * b } else { c[j] };
        let m = FACT[j] * tp;
        let l = m * tc * phi[j + 1];
        let k = m * tc * tc * phi[j + 2];
        theta = theta + gamma * k;
        omega = omega + gamma * l;
        let phi_j = if j == 0 { 1.0 + x * phi[1] } else { phi[j] };
        theta_dot += gamma.re() * l;
        omega_dot += gamma.re() * m * phi_j;
        tp *= tc;
    }
    if t.constant().is_none() {
        let dt = t - S::cst(tc);
        theta = theta + dt * theta_dot;
        omega = omega + dt * omega_dot;
    }
    (theta, omega)
}

/// Whether the polynomial `p` plus any remainder bounded by `rem` stays
/// positive on `(0, end]`, clear of zero by [`BOUND_MARGIN`] of its
/// evaluations' scale (so that every evaluation there is positive too),
/// by the Bernstein bounds of `p`; or, when `p(0) = p₀ ≥ 0` is too small
/// for that, of `(p − p₀)/t` against `rem_over_t`, a bound on the remainder
/// divided by `t`. The value at `t = 0` must be positive in the first case,
/// and is only `≥ 0` in the second.
#[inline]
fn stays_positive(p: &[f64], rem: f64, rem_over_t: f64, end: f64) -> bool {
    if crude_bound_holds(p, rem, end) {
        return true;
    }
    // Both Bernstein tests bound p from below by its Bernstein
    // coefficients, the last of which is p(end) (in the second,
    // (p(end) − p₀)/end against rem/end, with p₀ ≥ 0): where p(end) does
    // not clear rem, neither can hold, and their binomial transforms are
    // spared. (A `false` only sends the caller to the exact search, which
    // then finds what it would have found anyway.)
    if horner(p, end) <= rem {
        return false;
    }
    bernstein_bounds_hold(p, rem, rem_over_t, end)
}

/// [`stays_positive`]'s first test: the crude bound
/// `p(t) ≥ p₀ − Σ_{j≥1} |p_j| end^j`.
#[inline]
fn crude_bound_holds(p: &[f64], rem: f64, end: f64) -> bool {
    let mut spread = 0.0;
    let mut tj = 1.0;
    for &pj in &p[1..] {
        tj *= end;
        spread += pj.abs() * tj;
    }
    p[0] - spread - rem > BOUND_MARGIN * (p[0].abs() + spread + rem)
}

/// [`stays_positive`]'s Bernstein tests, of `p` against `rem` where
/// `p₀ > 0`, else of `(p − p₀)/t` against `rem_over_t` where `p₀ ≥ 0`.
#[inline]
fn bernstein_bounds_hold(p: &[f64], rem: f64, rem_over_t: f64, end: f64) -> bool {
    let (min, _, scale) = bernstein_bounds(p, end);
    if p[0] > 0.0 && min - rem > BOUND_MARGIN * (scale + rem) {
        return true;
    }
    if p[0] >= 0.0 && p.len() > 1 {
        let (min, _, scale) = bernstein_bounds(&p[1..], end);
        return min - rem_over_t > BOUND_MARGIN * (scale + rem_over_t);
    }
    false
}

/// Whether the speed in direction `s`, `s ω(t)` along the arc with
/// `ω' = b ω + c(t)` from `ω₀` (see [`arc`]), provably stays positive on
/// `(0, end]`: then [`first_fall`] finds no stop, and the test spares its
/// root isolation. `s ω` is enclosed by the polynomial with `φ_k(x)`
/// replaced by its first two terms `1/k! + x/(k+1)!`, whose remainder is at
/// most `x² e^{|x|}/(k+2)!`.
#[inline]
fn speed_stays_positive(s: f64, omega0: f64, c: &[f64], b: f64, end: f64) -> bool {
    let n = c.len();
    let mut p = [0.0; MAX_ORDER + 2];
    p[0] = s * omega0;
    // Σ_j |γ_j| j! t^{j+1} (bt)² e^{|bt|}/(j+3)! at t = end, over t.
    let mut rem_over_t = 0.0;
    // e^y ≤ 1/(1 − y) for 0 ≤ y < 1.
    let y = b.abs() * end;
    let x2 = (b * end) * (b * end) * if y < 0.5 { 1.0 / (1.0 - y) } else { y.exp() };
    let mut tj = 1.0; // end^j
    for j in 0..n {
        let gamma = s * if j == 0 { c[0] + omega0 * b } else { c[j] };
        // γ_j j! t^{j+1} (1/(j+1)! + b t/(j+2)!)
        let k = (j + 1) as f64;
        p[j + 1] += gamma / k;
        p[j + 2] += gamma * b / (k * (k + 1.0));
        rem_over_t += gamma.abs() * tj * FACT[j] * INV_FACT[j + 3];
        tj *= end;
    }
    let rem_over_t = rem_over_t * x2;
    stays_positive(&p[..n + 2], rem_over_t * end, rem_over_t, end)
}

/// Speed only, in `f64`: the speed part of [`arc`], the same arithmetic.
#[inline]
fn arc_speed(omega0: f64, c: &[f64], b: f64, t: f64) -> f64 {
    let n = c.len();
    let phi = phis_f64(t * b, n + 1).0;
    let mut omega = omega0;
    let mut tp = 1.0; // t^j
    for j in 0..n {
        let gamma = if j == 0 { c[0] + omega0 * b } else { c[j] };
        let m = FACT[j] * tp;
        omega += gamma * (m * t * phi[j + 1]);
        tp *= t;
    }
    omega
}

/// What ended a moving arc early.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Event {
    /// The speed reached zero.
    Stop,
    /// The torque changed sign.
    Torque,
}

impl Model {
    /// Whether the arm at rest breaks away under command value `v`, and the
    /// direction it goes: eq. 3's stick test fails and the regime really
    /// accelerates the arm in direction `sign(T)` (a tie that rounds
    /// otherwise sticks; the same test as for constant commands).
    #[inline]
    fn breaks_away(&self, v: f64) -> Option<f64> {
        let t0 = self.gain * v;
        let s0 = sign(t0);
        let (ga, _) = self.regime_coefficients(s0, s0);
        (!self.sticks(t0) && s0 * (v * ga - s0 * self.mu_c_over_j()) > 0.0).then_some(s0)
    }

    /// The first local time in `[from, to]` at which the arm at rest breaks
    /// away under `u`, its direction, and whether it is a root (a crossing of
    /// the breakaway torque after `from`) rather than `from` itself.
    fn breakaway(&self, u: &[f64], from: f64, to: f64) -> Option<(f64, f64, bool)> {
        if self.holds_throughout(u, from, to) {
            return None;
        }
        if let Some(s0) = self.breaks_away(horner(u, from)) {
            return Some((from, s0, false));
        }
        if from >= to {
            return None;
        }
        // u is monotone between the sign changes of u', so the set where the
        // arm breaks away meets each such interval at one end.
        let (du, m) = derivative(u);
        let parts = sign_changes(&du[..m], from, to);
        let mut a = from;
        for i in 0..=parts.n {
            let r = parts.get(i, to);
            if self.breaks_away(horner(u, r)).is_some() {
                let (mut lo, mut hi) = (a, r);
                loop {
                    let mid = 0.5 * (lo + hi);
                    if mid <= lo || mid >= hi {
                        break;
                    }
                    if self.breaks_away(horner(u, mid)).is_some() {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                }
                return self.breaks_away(horner(u, hi)).map(|s0| (hi, s0, true));
            }
            a = r;
        }
        None
    }

    /// Whether the stick test holds for `u` throughout `[from, to]`
    /// (`0 ≤ from ≤ to`) by the Bernstein bounds of `u`, with
    /// [`BOUND_MARGIN`] to spare: then no evaluation in
    /// [`Model::breakaway`] would break away.
    #[inline]
    fn holds_throughout(&self, u: &[f64], from: f64, to: f64) -> bool {
        let (g, mu_t) = (self.gain, self.mu_t);
        if !(g > 0.0 && mu_t < 1.0 && from >= 0.0 && from <= to) {
            return false;
        }
        // |g u| ≤ μc + μt |g u|  ⟺  |u| ≤ μc / ((1 − μt) g).
        let limit = self.mu_c / ((1.0 - mu_t) * g);
        let n = u.len();
        let (min, max, scale) = bernstein_bounds(&shift(u, from)[..n], to - from);
        let scale = scale + evaluation_scale(u, to) + limit;
        min.abs().max(max.abs()) < limit - BOUND_MARGIN * scale
    }

    /// The torque sign to integrate with from an arc start: the sign of `T`
    /// there. Where `T` vanishes to rounding: the sign it took on the arc
    /// that led here (`pinned`: the far side of a located crossing, or the
    /// previous piece), else the sign it takes just after, that of its first
    /// Taylor coefficient that does not vanish (with a voltage drive, of
    /// `T'`). The rounding scales are the coefficients of `|u|` (`u_abs`,
    /// unshifted) shifted to `tau_abs`, the arc start's `|τ|`. A wrong guess
    /// is corrected at once by a torque event at the arc start.
    fn arc_sigma(
        &self,
        ut: &[f64],
        u_abs: &[f64],
        tau_abs: f64,
        w0: f64,
        s: f64,
        pinned: Option<f64>,
    ) -> f64 {
        let (g, d) = (self.gain, self.damping);
        let f0 = g * ut[0] - d * w0;
        // The shift's constant coefficient is Horner's value, bit for bit;
        // the others are needed only where T vanishes to rounding.
        if f0.abs() > 1e-12 * (g * horner(u_abs, tau_abs) + d * w0.abs()) {
            return sign(f0);
        }
        if let Some(sigma) = pinned {
            return sigma;
        }
        let scale = &shift(u_abs, tau_abs)[..u_abs.len()];
        if d == 0.0 {
            return ut
                .iter()
                .zip(scale)
                .skip(1)
                .find(|(u, sc)| u.abs() > 1e-12 * **sc)
                .map_or(1.0, |(u, _)| sign(*u));
        }
        // T' = g u' − d ω', and ω' is the same in both regimes where T = 0.
        let accel = (f0 - self.mu_v * w0 - s * self.mu_c) / self.inertia();
        let (u1, s1) = if ut.len() > 1 {
            (ut[1], scale[1])
        } else {
            (0.0, 0.0)
        };
        let f1 = g * u1 - d * accel;
        let scale1 = g * s1 + d * accel.abs();
        if scale1 > 0.0 && f1.abs() > 1e-12 * scale1 {
            sign(f1)
        } else {
            1.0
        }
    }

    /// `Q = g u' − d c − b g u` (unsigned) for the torque event in the
    /// regime `(s, σ)`, with `u` already shifted to the arc start.
    fn torque_q(&self, ut: &[f64], s: f64, sigma: f64) -> ([f64; MAX_ORDER], usize) {
        let n = ut.len();
        let (ga, b) = self.regime_coefficients(s, sigma);
        let (g, d) = (self.gain, self.damping);
        let mut q = [0.0; MAX_ORDER];
        for j in 0..n {
            let du = if j + 1 < n {
                ut[j + 1] * (j + 1) as f64
            } else {
                0.0
            };
            let c = ut[j] * ga - if j == 0 { s * self.mu_c_over_j() } else { 0.0 };
            q[j] = g * du - d * c - b * g * ut[j];
        }
        (q, n)
    }

    /// Advances `state` through one polynomial piece with coefficients `u`
    /// (lowest power first, in the piece's local time) from local time
    /// `from` to `to`.
    ///
    /// With `through_stops` the arm keeps the branch it is on when its speed
    /// reaches zero (the smooth continuation used for constraints) instead of
    /// sticking or reversing.
    pub fn advance_poly<S: Real>(
        &self,
        state: &mut ArmState<S>,
        u: &[S],
        from: S,
        to: f64,
        through_stops: bool,
    ) -> Result<StepEnd, usize> {
        self.advance_poly_checkpointed(state, u, from, to, through_stops, None)
    }

    /// The constraint branch of a piece from `state` (local time `from` to
    /// `to`): the motion itself, unless the arm ends the piece stuck after a
    /// stop inside it; then the motion continued through that final stop in
    /// the regime it was moving in, as if it had not stuck.
    ///
    /// Unlike a continuation through every stop from the piece's start, this
    /// cannot return to zero speed after the stop: while the true arm stays
    /// stuck its command is below breakaway, and then the continuation's
    /// speed in the direction of motion, `v = s ω`, obeys `v' ≤ K |v|` once
    /// negative (`K ≥ 0` from viscous friction and the back-EMF): it can
    /// decay towards zero but never reach it. So a branch that ends at rest
    /// ends where the arm does: a smooth command cannot satisfy the
    /// constraints on a branch the arm does not follow.
    pub fn branch_poly<S: Real>(
        &self,
        state: &ArmState<S>,
        u: &[S],
        from: S,
        to: f64,
    ) -> Result<ArmState<S>, usize> {
        let mut motion = *state;
        let mut checkpoint = None;
        let end =
            self.advance_poly_checkpointed(&mut motion, u, from, to, false, Some(&mut checkpoint))?;
        match (end, checkpoint) {
            (StepEnd::Rest { .. }, Some((mut branch, tau))) => {
                self.advance_poly(&mut branch, u, tau, to, true)?;
                Ok(branch)
            }
            _ => Ok(motion),
        }
    }

    /// [`Model::advance_poly`]; with `checkpoint`, also the state and local
    /// time at the start of the arc that ended in the last stop, cleared by
    /// any later breakaway.
    fn advance_poly_checkpointed<S: Real>(
        &self,
        state: &mut ArmState<S>,
        u: &[S],
        from: S,
        to: f64,
        through_stops: bool,
        mut checkpoint: Option<&mut Option<(ArmState<S>, S)>>,
    ) -> Result<StepEnd, usize> {
        let n = u.len();
        debug_assert!((1..=MAX_ORDER).contains(&n));
        let mut uf = [0.0; MAX_ORDER];
        for (x, v) in uf.iter_mut().zip(u) {
            *x = v.re();
        }
        let uf = &uf[..n];
        let mut u_abs = [0.0; MAX_ORDER];
        for (x, v) in u_abs.iter_mut().zip(uf) {
            *x = v.abs();
        }
        let mu_c_j = self.mu_c_over_j();
        let from_f = from.re();
        // The sign changes of u in (from, to) and whether u > 0 at `from`,
        // once needed (torque events under a current drive).
        let mut u_roots: Option<(Points, bool)> = None;
        let mut tau = from;
        let mut rested_at = from.re();
        // Consecutive events that did not move the local time on (an event
        // closer than an ulp): the next breakaway must come later, and after
        // two such, torque events are ignored for the arc, so the loop always
        // makes progress.
        let mut stalled = 0;
        // The command shifted to the arc's start and the forcing, refilled
        // (their first n entries) at every arc.
        let mut ut = [S::cst(0.0); MAX_ORDER];
        let mut c = [S::cst(0.0); MAX_ORDER];
        for _ in 0..MAX_EVENTS {
            let (s, pinned) = match state.mode {
                Mode::Stuck => {
                    state.omega = S::cst(0.0);
                    let search_from = if stalled > 0 {
                        next_float(tau.re())
                    } else {
                        tau.re()
                    };
                    let found = if search_from <= to {
                        self.breakaway(uf, search_from, to)
                    } else {
                        None
                    };
                    let Some((tb, s0, root)) = found else {
                        return Ok(StepEnd::Rest {
                            after: rested_at - from.re(),
                        });
                    };
                    if !root {
                        // At once (or an ulp later, after a stalled event).
                        tau = tau + (tb - tau.re());
                    } else {
                        // The breakaway time carries the derivative of the
                        // root of the acceleration at rest, ga·u − s μc/J.
                        let (ga, _) = self.regime_coefficients(s0, s0);
                        let p = horner(u, S::cst(tb)) * ga - s0 * mu_c_j;
                        let dp = horner2(uf, tb).1 * ga;
                        tau = if dp != 0.0 && dp.is_finite() {
                            S::cst(tb) - (p - S::cst(p.re())) / dp
                        } else {
                            S::cst(tb)
                        };
                    }
                    state.mode = Mode::Moving { s: s0, sigma: None };
                    if let Some(cp) = checkpoint.as_mut() {
                        **cp = None;
                    }
                    (s0, None)
                }
                Mode::Moving { s, sigma } => (s, sigma),
            };
            if tau.re() >= to {
                return Ok(StepEnd::Moving);
            }
            let end = S::cst(to) - tau;
            let end_f = end.re();
            shift_into(u, tau, &mut ut);
            let mut utf = [0.0; MAX_ORDER];
            for (x, v) in utf.iter_mut().zip(&ut[..n]) {
                *x = v.re();
            }
            let utf = &utf[..n];
            let w0 = state.omega.re();
            let sigma = self.arc_sigma(utf, &u_abs[..n], tau.re().abs(), w0, s, pinned);
            let (ga, b) = self.regime_coefficients(s, sigma);
            // The forcing c(t) of ω' = b ω + c(t), in S and f64.
            let mut cf = [0.0; MAX_ORDER];
            for j in 0..n {
                c[j] = ut[j] * ga;
                if j == 0 {
                    c[0] = c[0] - s * mu_c_j;
                }
                cf[j] = c[j].re();
            }
            let (c, cf) = (&c[..n], &cf[..n]);
            let arc_start = checkpoint.is_some().then_some((*state, tau));
            if !through_stops && s * w0 <= 0.0 && s * (b * w0 + cf[0]) <= 0.0 {
                // At zero speed and not pushed on in direction s: a stop, now.
                if let (Some(cp), Some(start)) = (checkpoint.as_mut(), arc_start) {
                    **cp = Some(start);
                }
                state.omega = S::cst(0.0);
                state.stops += 1;
                state.mode = Mode::Stuck;
                rested_at = tau.re();
                continue;
            }

            // The earliest event: the speed reaching zero, the torque
            // changing sign.
            let mut event: Option<(f64, Event)> = None;
            if !through_stops && !speed_stays_positive(s, w0, cf, b, end_f) {
                let mut q = [0.0; MAX_ORDER];
                for j in 0..n {
                    q[j] = s * cf[j];
                }
                let f = |t: f64| s * arc_speed(w0, cf, b, t);
                event = first_fall(f, s * w0, &q[..n], b, end_f, true).map(|t| (t, Event::Stop));
            }
            {
                let (g, d) = (self.gain, self.damping);
                let f = |t: f64| {
                    let mut v = g * horner(utf, t);
                    if d != 0.0 {
                        v -= d * arc_speed(w0, cf, b, t);
                    }
                    sigma * v
                };
                let f0 = sigma * (g * utf[0] - d * w0);
                let limit = event.map_or(end_f, |(t, _)| t);
                let found = if stalled >= 2 {
                    None
                } else if d == 0.0 && g > 0.0 && f0 > 0.0 {
                    // A current drive, T = g u: σ u falls at the next root of
                    // u after τ where it goes from the sign of σ to the other.
                    // The roots of the piece's u are isolated once per call,
                    // and shared with the other motions of the evaluation.
                    let (roots, positive_first) =
                        *u_roots.get_or_insert_with(|| command_roots(uf, from_f, to));
                    let tau_f = tau.re();
                    (0..roots.n)
                        .find(|&i| {
                            let positive_before = positive_first != (i % 2 == 1);
                            roots.x[i] > tau_f && positive_before == (sigma > 0.0)
                        })
                        .map(|i| roots.x[i] - tau_f)
                        .filter(|&t| t < limit)
                } else {
                    // Any other drive: T obeys T' = b T + Q (see `torque_q`).
                    let (mut q, m) = self.torque_q(utf, s, sigma);
                    for x in &mut q[..m] {
                        *x *= sigma;
                    }
                    first_fall(f, f0, &q[..m], b, limit, true)
                };
                if let Some(t) = found {
                    if event.is_none_or(|(te, _)| t < te) {
                        event = Some((t, Event::Torque));
                    }
                }
            }
            let Some((t, kind)) = event.filter(|&(t, _)| t < end_f) else {
                let (theta, omega) = arc(state.theta, state.omega, c, b, end);
                state.theta = theta;
                state.omega = omega;
                state.mode = Mode::Moving {
                    s,
                    sigma: Some(sigma),
                };
                return Ok(StepEnd::Moving);
            };
            // The event time carries its derivatives (implicit-function
            // theorem), and the state there follows to first order, which
            // dual numbers hold exactly: x(t* + δ) = x(t*) + ẋ(t*) δ for the
            // derivative part δ = td − t*, so one arc serves both.
            let (td, theta, omega) = if t > 0.0 {
                let tc = S::cst(t);
                let (theta_c, w) = arc(state.theta, state.omega, c, b, tc);
                let wdot = b * w.re() + horner(cf, t);
                let (fd, slope) = match kind {
                    Event::Stop => (w * s, s * wdot),
                    Event::Torque => {
                        let du = horner2(utf, t).1;
                        let fd = (horner(&ut[..n], tc) * self.gain - w * self.damping) * sigma;
                        (fd, sigma * (self.gain * du - self.damping * wdot))
                    }
                };
                if slope != 0.0 && slope.is_finite() {
                    let delta = (S::cst(fd.re()) - fd) / slope;
                    (tc + delta, theta_c + delta * w.re(), w + delta * wdot)
                } else {
                    (tc, theta_c, w)
                }
            } else {
                let td = S::cst(0.0);
                let (theta, omega) = arc(state.theta, state.omega, c, b, td);
                (td, theta, omega)
            };
            state.theta = theta;
            let before = tau.re();
            tau = tau + td;
            stalled = if tau.re() == before { stalled + 1 } else { 0 };
            match kind {
                Event::Stop => {
                    if let (Some(cp), Some(start)) = (checkpoint.as_mut(), arc_start) {
                        **cp = Some(start);
                    }
                    state.omega = S::cst(0.0);
                    state.stops += 1;
                    state.mode = Mode::Stuck;
                    rested_at = tau.re();
                }
                Event::Torque => {
                    state.omega = omega;
                    state.mode = Mode::Moving {
                        s,
                        sigma: Some(-sigma),
                    };
                }
            }
        }
        Err(MAX_EVENTS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use equifinal_core::autodiff::Dual;

    /// φ_k(x) by its defining series, all terms up to 1/40! (|x| ≤ 3.5).
    fn phi_series(x: f64, k: usize) -> f64 {
        (0..=40 - k)
            .map(|j| x.powi(j as i32) * INV_FACT[j + k])
            .sum::<f64>()
    }

    #[test]
    fn phis_match_definitions() {
        for &x in &[
            0.0, 1e-9, -1e-9, 0.05, -0.05, 0.3, -0.3, 1.0, -1.0, 1.99, -1.99, 2.01, -2.01, 2.99,
            -2.99, 3.01, -3.01, -7.5, 6.0,
        ] {
            let p = phis_f64(x, 7).0;
            // φ₁ against expm1; all against the full series (|x| ≤ 3.5) or the
            // direct form (eˣ − Σ_{j<k} x^j/j!)/x^k (large |x|).
            if x != 0.0 {
                let e = x.exp_m1() / x;
                assert!((p[1] - e).abs() <= 4e-16 * e.abs(), "φ1({x})");
            }
            for (k, &got) in p.iter().enumerate().take(8).skip(1) {
                let want = if x.abs() <= 3.5 {
                    phi_series(x, k)
                } else {
                    let s: f64 = (0..k).map(|j| x.powi(j as i32) * INV_FACT[j]).sum();
                    (x.exp() - s) / x.powi(k as i32)
                };
                let tol = if x.abs() <= 3.5 { 1e-14 } else { 1e-11 };
                assert!(
                    (got - want).abs() <= tol * want.abs(),
                    "φ{k}({x}): {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn phi_derivatives_match_differences() {
        for &x in &[
            0.0, 1e-9, 0.05, -0.05, 0.3, -0.3, 1.0, -1.0, 2.99, -2.99, 3.01, -3.01, -7.5, 6.0,
        ] {
            let (_, d) = phis_f64(x, 7);
            let h = 1e-6;
            let (vp, _) = phis_f64(x + h, 7);
            let (vm, _) = phis_f64(x - h, 7);
            for k in 1..=7 {
                let want = (vp[k] - vm[k]) / (2.0 * h);
                assert!(
                    (d[k] - want).abs() <= 1e-8 * (1.0 + want.abs()),
                    "φ{k}'({x}): {} vs {want}",
                    d[k]
                );
            }
        }
    }

    #[test]
    fn arc_solves_the_ode() {
        // ω' = b ω + c(t) checked by a centred difference of the closed form,
        // and θ' = ω.
        let c = [0.3, -1.2, 0.7, 2.0];
        for &b in &[0.0, 0.29, -15.0, 3.0] {
            let (w0, th0) = (0.4, -0.1);
            for &t in &[0.01, 0.1, 0.35] {
                let h = 1e-5;
                let (tp, wp) = arc(th0, w0, &c, b, t + h);
                let (tm, wm) = arc(th0, w0, &c, b, t - h);
                let (_, w) = arc(th0, w0, &c, b, t);
                let wdot = (wp - wm) / (2.0 * h);
                let want = b * w + horner(&c, t);
                assert!(
                    (wdot - want).abs() < 1e-7 * (1.0 + want.abs()),
                    "b {b} t {t}"
                );
                assert!(((tp - tm) / (2.0 * h) - w).abs() < 1e-7 * (1.0 + w.abs()));
            }
            let (th, w) = arc(th0, w0, &c, b, 0.0);
            assert_eq!((th, w), (th0, w0));
        }
    }

    #[test]
    fn shift_is_taylor_expansion() {
        let p = [1.0, -2.0, 0.5, 3.0];
        let a = shift(&p, 0.7);
        for &t in &[0.0, 0.1, -0.4, 1.3] {
            assert!((horner(&a[..4], t) - horner(&p, 0.7 + t)).abs() < 1e-13);
        }
    }

    #[test]
    fn the_bound_tests_shortcuts_change_no_answer() {
        // `stays_positive` gives up at once where p(end) does not clear the
        // remainder, and `first_fall`'s parts do not make `sign_changes`'
        // first bound test again: against the full tests and the plain
        // sign changes.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x5eed_0014);
        // The tests in full: the crude bound, then both Bernstein bounds.
        let full = |p: &[f64], rem: f64, rem_over_t: f64, end: f64| {
            crude_bound_holds(p, rem, end) || bernstein_bounds_hold(p, rem, rem_over_t, end)
        };
        let (mut held, mut cut) = (0, 0);
        for _ in 0..200_000 {
            let n = rng.random_range(2..=MAX_ORDER + 2);
            let mut p: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            if rng.random_bool(0.3) {
                p[0] = 0.0;
            } else if rng.random_bool(0.5) {
                p[0] = p[0].abs() * 3.0;
            }
            let end = rng.random_range(1e-3..1.0);
            let rem_over_t = if rng.random_bool(0.5) {
                0.0
            } else {
                rng.random_range(0.0..0.1)
            };
            let (rem, want) = (
                rem_over_t * end,
                full(&p, rem_over_t * end, rem_over_t, end),
            );
            assert_eq!(
                stays_positive(&p, rem, rem_over_t, end),
                want,
                "{p:?} {end}"
            );
            held += usize::from(want);
            cut += usize::from(!want && horner(&p, end) <= rem);
        }
        assert!(
            held > 10_000 && cut > 10_000,
            "{held} held, {cut} cut short"
        );
        for _ in 0..100_000 {
            let n = rng.random_range(1..=MAX_ORDER);
            let q: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let end = rng.random_range(1e-3..1.0);
            let (min, _, scale) = bernstein_bounds(&q, end);
            let Some(got) = monotone_parts(&q, end) else {
                assert!(min > BOUND_MARGIN * scale, "{q:?} {end}");
                continue;
            };
            let want = sign_changes(&q, 0.0, end);
            assert_eq!(got.n, want.n, "{q:?} {end}");
            for (g, w) in got.x[..got.n].iter().zip(&want.x[..want.n]) {
                assert_eq!(g.to_bits(), w.to_bits());
            }
        }
    }

    #[test]
    fn shift_constant_term_and_scale_are_bit_for_bit_what_they_replace() {
        // `arc_sigma` reads the shifted |u|'s constant term by Horner, and
        // the bound tests take the scale alone: both must be the bits of
        // the values they replace, so that every decision stays the same.
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0x2545_f491);
        let mut draw = || rng.random_range(-2.0..2.0);
        for n in 1..=MAX_ORDER {
            for _ in 0..2000 {
                let p: Vec<f64> = (0..n).map(|_| draw()).collect();
                let (x0, len) = (draw().abs(), draw().abs());
                assert_eq!(shift(&p, x0)[0].to_bits(), horner(&p, x0).to_bits());
                assert_eq!(
                    evaluation_scale(&p, len).to_bits(),
                    bernstein_bounds(&p, len).2.to_bits()
                );
            }
        }
    }

    #[test]
    fn sign_changes_find_all_roots() {
        // (x − 0.1)(x − 0.45)(x − 0.8)(x + 2) = expanded
        let roots = [0.1, 0.45, 0.8, -2.0];
        let mut p = vec![1.0];
        for r in roots {
            let mut q = vec![0.0; p.len() + 1];
            for (i, &a) in p.iter().enumerate() {
                q[i] -= r * a;
                q[i + 1] += a;
            }
            p = q;
        }
        let got = sign_changes(&p, 0.0, 1.0);
        assert_eq!(got.n, 3);
        for (g, w) in got.x[..3].iter().zip([0.1, 0.45, 0.8]) {
            assert!((g - w).abs() < 1e-15, "{g} vs {w}");
        }
        // A double root is no sign change.
        let touch = [0.25, -1.0, 1.0]; // (x − ½)²
        assert_eq!(sign_changes(&touch, 0.0, 1.0).n, 0);
        assert_eq!(sign_changes(&[0.0, 0.0], 0.0, 1.0).n, 0);
    }

    #[test]
    fn command_roots_are_the_sign_changes_whatever_the_cache_holds() {
        // More pieces than entries, each met twice in a row and again after
        // all the others, with lengths and intervals that differ in the last
        // bit: every answer must be the one computed afresh.
        let pieces: Vec<(Vec<f64>, f64, f64)> = (0..6 * ROOT_SETS)
            .map(|i| {
                let x = i as f64;
                let p = [0.3 - 0.01 * x, -2.0 + 0.05 * x, 1.5, -0.4 + 0.001 * x];
                let p = p[..2 + i % 3].to_vec();
                let to = if i % 2 == 0 { 1.0 } else { next_float(1.0) };
                (p, 0.0, to)
            })
            .collect();
        let fresh = |(p, lo, hi): &(Vec<f64>, f64, f64)| {
            let r = sign_changes(p, *lo, *hi);
            (r.x[..r.n].to_vec(), horner(p, *lo) > 0.0)
        };
        let cached = |(p, lo, hi): &(Vec<f64>, f64, f64)| {
            let (r, positive) = command_roots(p, *lo, *hi);
            (r.x[..r.n].to_vec(), positive)
        };
        for _ in 0..2 {
            for piece in &pieces {
                assert_eq!(cached(piece), fresh(piece), "{piece:?}");
                assert_eq!(cached(piece), fresh(piece), "{piece:?}, again");
            }
        }
        assert!(pieces.iter().any(|p| !fresh(p).0.is_empty()));
    }

    #[test]
    fn first_fall_of_transcendental_speed() {
        // ω' = b ω + c with c = −1 + 0 t: ω(t) = (ω0 + c/b) e^{bt} − c/b.
        let (w0, b, c) = (1.0, 0.5, [-1.0]);
        let f = |t: f64| arc_speed(w0, &c, b, t);
        let t = first_fall(f, w0, &c, b, 10.0, true).unwrap();
        let want = (1.0 / (1.0 - w0 * b)).ln() / b; // (ω0 − 2) e^{bt} + 2 = 0
        assert!((t - want).abs() < 1e-15, "{t} vs {want}");
        assert!(first_fall(f, w0, &c, b, want * 0.99, true).is_none());
    }

    #[test]
    fn stuck_arm_breaks_away_at_the_stick_test() {
        let m = Model::new(0.19, -0.05, 0.22, 0.17, 54.0 * 0.0267, 0.0, 0.1);
        let i_b = m.mu_c / ((1.0 - m.mu_t) * m.gain);
        // u = 2 t: breakaway at t = i_b / 2.
        let (tb, s, _) = m.breakaway(&[0.0, 2.0], 0.0, 1.0).unwrap();
        assert_eq!(s, 1.0);
        assert!((tb - i_b / 2.0).abs() < 1e-15);
        assert!(m.holds(2.0 * tb * (1.0 - 1e-15)) && !m.holds(2.0 * tb));
        // Never above breakaway: no breakaway.
        assert!(m.breakaway(&[0.5 * i_b, 0.0, -0.1], 0.0, 1.0).is_none());
        // Dips below −breakaway late: breaks away backwards.
        let (tb, s, _) = m.breakaway(&[0.0, 0.0, -1.0], 0.0, 1.0).unwrap();
        assert_eq!(s, -1.0);
        assert!((tb - i_b.sqrt()).abs() < 1e-15);
    }

    #[test]
    fn ramp_from_rest_matches_closed_form() {
        // u = k t with b = 0 (μv = 0): the arm breaks away at t_b and then
        // ω' = ga k (t − t_b), so θ − θ₀ = ga k (t − t_b)³ / 6.
        let m = Model::new(0.19, 0.0, 0.22, 0.17, 54.0 * 0.0267, 0.0, 1.0);
        let k = 1.5;
        let mut st = ArmState {
            theta: 0.0,
            omega: 0.0,
            mode: Mode::Stuck,
            stops: 0,
        };
        m.advance_poly(&mut st, &[0.0, k], 0.0, 1.0, false).unwrap();
        let ga = m.gain * (1.0 - m.mu_t) / 0.17;
        let tb = m.mu_c / ((1.0 - m.mu_t) * m.gain * k);
        let dt = 1.0 - tb;
        assert!((st.omega - ga * k * dt * dt / 2.0).abs() < 1e-14);
        assert!((st.theta - ga * k * dt * dt * dt / 6.0).abs() < 1e-14);
        // And its derivative with respect to k (seeded as coefficient 1).
        let mut sd = ArmState {
            theta: Dual::<2>::cst(0.0),
            omega: Dual::cst(0.0),
            mode: Mode::Stuck,
            stops: 0,
        };
        m.advance_poly(
            &mut sd,
            &[Dual::var(0.0, 0), Dual::var(k, 1)],
            Dual::cst(0.0),
            1.0,
            false,
        )
        .unwrap();
        // θ = ga k (1 − c/k)³/6 with c = μc/((1 − μt) g): dθ/dk = ga/6 (1 − c/k)² (1 + 2c/k).
        let c = tb * k;
        let want = ga / 6.0 * (1.0 - c / k).powi(2) * (1.0 + 2.0 * c / k);
        assert!(
            (sd.theta.d[1] - want).abs() < 1e-12,
            "{} vs {want}",
            sd.theta.d[1]
        );
    }
}
