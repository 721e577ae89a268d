//! Forward-mode automatic differentiation: a [`Real`] trait that plant code
//! is written against, implemented for `f64` and for the dual number
//! [`Dual`], so the same closed forms give values and exact derivatives.

use std::fmt::Debug;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The scalar operations a differentiable simulation uses.
pub trait Real:
    Copy
    + Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// Whether the type is plain `f64`, carrying no derivatives (a
    /// constant that generic code can branch on at compile time).
    const PLAIN: bool = false;
    /// A constant (zero derivative).
    fn cst(v: f64) -> Self;
    /// The value, without derivatives.
    fn re(self) -> f64;
    /// `exp(x) − 1`, accurate near zero.
    fn exp_m1(self) -> Self;
    /// `ln(1 + x)`, accurate near zero.
    fn ln_1p(self) -> Self;
    /// The value if the derivatives are all zero (always, for `f64`).
    fn constant(self) -> Option<f64>;
    /// `|x|`, with the derivative of the branch `x` is on (`+` at zero).
    fn abs(self) -> Self {
        if self.re() < 0.0 { -self } else { self }
    }
    /// `sin x`.
    fn sin(self) -> Self;
    /// `cos x`.
    fn cos(self) -> Self;
    /// `(sin x, cos x)`, sharing one evaluation of both.
    fn sin_cos(self) -> (Self, Self);
    /// `√x` (the derivative is infinite at zero).
    fn sqrt(self) -> Self;
    /// `xⁿ` for an integer `n`.
    fn powi(self, n: i32) -> Self;
    /// `eˣ`.
    fn exp(self) -> Self;
    /// `ln x`, the natural logarithm.
    fn ln(self) -> Self;
    /// The four-quadrant angle of the point `(x, self)`, as `f64::atan2`.
    fn atan2(self, x: Self) -> Self;
    /// `√(self² + y²)` without undue overflow (derivative zero at the origin).
    fn hypot(self, y: Self) -> Self;
}

impl Real for f64 {
    const PLAIN: bool = true;
    #[inline]
    fn cst(v: f64) -> Self {
        v
    }
    #[inline]
    fn re(self) -> f64 {
        self
    }
    #[inline]
    fn constant(self) -> Option<f64> {
        Some(self)
    }
    #[inline]
    fn exp_m1(self) -> Self {
        f64::exp_m1(self)
    }
    #[inline]
    fn ln_1p(self) -> Self {
        f64::ln_1p(self)
    }
    #[inline]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline]
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    #[inline]
    fn exp(self) -> Self {
        f64::exp(self)
    }
    #[inline]
    fn ln(self) -> Self {
        f64::ln(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    #[inline]
    fn hypot(self, y: Self) -> Self {
        f64::hypot(self, y)
    }
}

/// A dual number: a value and its derivatives along `N` directions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value.
    pub v: f64,
    /// Derivatives with respect to the `N` seeded inputs.
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// The `i`-th input variable with value `v` (derivative 1 along `i`).
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Dual { v, d }
    }

    #[inline]
    fn chain(self, f: f64, df: f64) -> Self {
        let mut d = self.d;
        for x in &mut d {
            *x *= df;
        }
        Dual { v: f, d }
    }

    /// `f(self, o)` with value `f` and partial derivatives `dfa`, `dfb`.
    #[inline]
    fn chain2(self, o: Self, f: f64, dfa: f64, dfb: f64) -> Self {
        let mut d = [0.0; N];
        for (i, x) in d.iter_mut().enumerate() {
            *x = dfa * self.d[i] + dfb * o.d[i];
        }
        Dual { v: f, d }
    }
}

impl<const N: usize> Real for Dual<N> {
    #[inline]
    fn cst(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }
    #[inline]
    fn re(self) -> f64 {
        self.v
    }
    #[inline]
    fn constant(self) -> Option<f64> {
        self.d.iter().all(|&x| x == 0.0).then_some(self.v)
    }
    #[inline]
    fn exp_m1(self) -> Self {
        let e = self.v.exp_m1();
        self.chain(e, e + 1.0)
    }
    #[inline]
    fn ln_1p(self) -> Self {
        self.chain(self.v.ln_1p(), 1.0 / (1.0 + self.v))
    }
    #[inline]
    fn sin(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.chain(s, c)
    }
    #[inline]
    fn cos(self) -> Self {
        let (s, c) = self.v.sin_cos();
        self.chain(c, -s)
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
    #[inline]
    fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        self.chain(r, 0.5 / r)
    }
    #[inline]
    fn powi(self, n: i32) -> Self {
        match n {
            0 => Dual::cst(1.0),
            _ => self.chain(self.v.powi(n), f64::from(n) * self.v.powi(n - 1)),
        }
    }
    #[inline]
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
    #[inline]
    fn ln(self) -> Self {
        self.chain(self.v.ln(), 1.0 / self.v)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        // d atan2(y, x) = (x dy − y dx)/(x² + y²)
        let r2 = self.v * self.v + x.v * x.v;
        self.chain2(x, self.v.atan2(x.v), x.v / r2, -self.v / r2)
    }
    #[inline]
    fn hypot(self, y: Self) -> Self {
        let h = self.v.hypot(y.v);
        if h == 0.0 {
            return Dual::cst(0.0);
        }
        self.chain2(y, h, self.v / h, y.v / h)
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (x, y) in d.iter_mut().zip(o.d) {
            *x += y;
        }
        Dual { v: self.v + o.v, d }
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (x, y) in d.iter_mut().zip(o.d) {
            *x -= y;
        }
        Dual { v: self.v - o.v, d }
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for (i, x) in d.iter_mut().enumerate() {
            *x = self.d[i] * o.v + self.v * o.d[i];
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        let q = self.v / o.v;
        let mut d = [0.0; N];
        for (i, x) in d.iter_mut().enumerate() {
            *x = (self.d[i] - q * o.d[i]) / o.v;
        }
        Dual { v: q, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.chain(-self.v, -1.0)
    }
}

impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn add(self, o: f64) -> Self {
        Dual {
            v: self.v + o,
            d: self.d,
        }
    }
}

impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn sub(self, o: f64) -> Self {
        Dual {
            v: self.v - o,
            d: self.d,
        }
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: f64) -> Self {
        self.chain(self.v * o, o)
    }
}

impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: f64) -> Self {
        self.chain(self.v / o, 1.0 / o)
    }
}

/// `(e^x − 1)/x`, smooth through `x = 0`.
pub fn phi1<S: Real>(x: S) -> S {
    if x.re().abs() < 0.1 {
        // Σ x^k/(k+1)!, k = 0..=11
        estrin(x, &PHI1_SERIES)
    } else {
        x.exp_m1() / x
    }
}

/// `(e^x − 1 − x)/x²`, smooth through `x = 0`.
pub fn phi2<S: Real>(x: S) -> S {
    if x.re().abs() < 0.1 {
        // Σ x^k/(k+2)!, k = 0..=11
        estrin(x, &PHI2_SERIES)
    } else {
        (x.exp_m1() - x) / (x * x)
    }
}

/// `(φ₁(x), φ₂(x))` in one pass, bit for bit what [`phi1`] and [`phi2`]
/// return: the two series share `x`'s powers and run side by side, and
/// away from zero the two closed forms share one `e^x − 1`. Kept out of
/// line: inlined into the pieces' code it cost instructions
/// (`examples/evaluation_cost.rs`), and in dual numbers the two separate
/// calls are cheaper.
#[inline(never)]
pub fn phi12<S: Real>(x: S) -> (S, S) {
    if x.re().abs() < 0.1 {
        let [p1, p2] = estrin_each(x, [&PHI1_SERIES, &PHI2_SERIES]);
        (p1, p2)
    } else {
        let e = x.exp_m1();
        (e / x, (e - x) / (x * x))
    }
}

/// `ln(1 + x)/x`, smooth through `x = 0`.
pub fn psi<S: Real>(x: S) -> S {
    if x.re().abs() < 0.1 {
        // Σ (−x)^k/(k+1), k = 0..=15
        const C: [f64; 16] = [
            1.0,
            -1.0 / 2.0,
            1.0 / 3.0,
            -1.0 / 4.0,
            1.0 / 5.0,
            -1.0 / 6.0,
            1.0 / 7.0,
            -1.0 / 8.0,
            1.0 / 9.0,
            -1.0 / 10.0,
            1.0 / 11.0,
            -1.0 / 12.0,
            1.0 / 13.0,
            -1.0 / 14.0,
            1.0 / 15.0,
            -1.0 / 16.0,
        ];
        estrin(x, &C)
    } else {
        x.ln_1p() / x
    }
}

const INV_FACT: [f64; 14] = [
    1.0,
    1.0,
    1.0 / 2.0,
    1.0 / 6.0,
    1.0 / 24.0,
    1.0 / 120.0,
    1.0 / 720.0,
    1.0 / 5040.0,
    1.0 / 40320.0,
    1.0 / 362880.0,
    1.0 / 3628800.0,
    1.0 / 39916800.0,
    1.0 / 479001600.0,
    1.0 / 6227020800.0,
];

/// `1/(k + from)!` for `k = 0..N`.
const fn inverse_factorials<const N: usize>(from: usize) -> [f64; N] {
    let mut out = [0.0; N];
    let mut k = 0;
    while k < N {
        out[k] = INV_FACT[k + from];
        k += 1;
    }
    out
}

/// φ₁'s series coefficients, `1/(k + 1)!`, k = 0..=11.
const PHI1_SERIES: [f64; 12] = inverse_factorials(1);
/// φ₂'s series coefficients, `1/(k + 2)!`, k = 0..=11.
const PHI2_SERIES: [f64; 12] = inverse_factorials(2);

/// `Σ c[k] x^k` by Estrin's scheme: pairs `c[2i] + c[2i+1]·x`, then pairs
/// of those with `x²`, `x⁴`, …, so the chain of dependent multiply-adds is
/// `log₂ N` deep instead of Horner's `N` (the stop events wait on these
/// series; N ≤ 16).
#[inline(always)]
fn estrin<S: Real, const N: usize>(x: S, c: &[f64; N]) -> S {
    let [v] = estrin_each(x, [c]);
    v
}

/// [`estrin`] for `K` polynomials of one degree at once, sharing `x`'s
/// powers: each result is computed by the same operations in the same order
/// as alone, so the bits are the same, and the `K` dependent chains
/// interleave.
#[inline(always)]
fn estrin_each<S: Real, const N: usize, const K: usize>(x: S, cs: [&[f64; N]; K]) -> [S; K] {
    const { assert!(N >= 1 && N <= 16) };
    let mut terms = [[S::cst(0.0); 8]; K];
    let mut len = N.div_ceil(2);
    for (t, c) in terms.iter_mut().zip(cs) {
        for (i, t) in t.iter_mut().enumerate().take(len) {
            *t = if 2 * i + 1 < N {
                x * c[2 * i + 1] + c[2 * i]
            } else {
                S::cst(c[2 * i])
            };
        }
    }
    let mut power = x * x;
    while len > 1 {
        let half = len.div_ceil(2);
        for i in 0..half {
            for t in terms.iter_mut() {
                t[i] = if 2 * i + 1 < len {
                    t[2 * i] + t[2 * i + 1] * power
                } else {
                    t[2 * i]
                };
            }
        }
        len = half;
        power = power * power;
    }
    terms.map(|t| t[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_match_direct_forms() {
        // The direct forms lose about ε/|x| (φ₂: 2ε/|x|) to cancellation,
        // which bounds how closely they can confirm the series.
        for &x in &[-0.099, -0.05, -1e-2, 1e-2, 0.02, 0.0999, 0.1, 0.5, -0.5] {
            let p1 = x.exp_m1() / x;
            let p2 = (x.exp_m1() - x) / (x * x);
            let ps = x.ln_1p() / x;
            assert!((phi1(x) - p1).abs() < 1e-14, "phi1({x})");
            assert!((phi2(x) - p2).abs() < 1e-13, "phi2({x})");
            assert!((psi(x) - ps).abs() < 1e-14, "psi({x})");
        }
        // Near zero the series must approach the limits smoothly.
        assert!((phi1(1e-7) - (1.0 + 0.5e-7 + 1e-14 / 6.0)).abs() < 1e-15);
        assert!((phi2(1e-7) - (0.5 + 1e-7 / 6.0)).abs() < 1e-15);
        assert!((psi(1e-7) - (1.0 - 0.5e-7 + 1e-14 / 3.0)).abs() < 1e-15);
        assert_eq!(phi1(0.0), 1.0);
        assert_eq!(phi2(0.0), 0.5);
        assert_eq!(psi(0.0), 1.0);
    }

    #[test]
    fn phi12_gives_the_bits_of_phi1_and_phi2() {
        let bits = |d: Dual<2>| (d.v.to_bits(), d.d.map(f64::to_bits));
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut xs = vec![
            0.0, -0.0, 0.1, -0.1, 0.0999, -0.0999, 1e-300, -1e-12, 3.0, -40.0,
        ];
        for _ in 0..20_000 {
            let scale = [1e-6, 0.05, 0.1, 0.2, 5.0][(next() * 5.0) as usize % 5];
            xs.push((2.0 * next() - 1.0) * scale);
        }
        for &x in &xs {
            let (p1, p2) = phi12(x);
            assert_eq!(p1.to_bits(), phi1(x).to_bits(), "phi1({x})");
            assert_eq!(p2.to_bits(), phi2(x).to_bits(), "phi2({x})");
            let y = Dual::<2> {
                v: x,
                d: [next() - 0.5, 3.0 * next()],
            };
            let (q1, q2) = phi12(y);
            assert_eq!(bits(q1), bits(phi1(y)), "dual phi1({x})");
            assert_eq!(bits(q2), bits(phi2(y)), "dual phi2({x})");
        }
    }

    #[test]
    fn dual_derivatives_match_finite_differences() {
        let f = |x: Dual<2>, y: Dual<2>| phi2(x * y) * psi(x / y) - (x - y).exp_m1() / (x + 3.0);
        let (x0, y0) = (0.3, 0.7);
        let r = f(Dual::var(x0, 0), Dual::var(y0, 1));
        let h = 1e-6;
        let g = |x: f64, y: f64| f(Dual::cst(x), Dual::cst(y)).v;
        let dx = (g(x0 + h, y0) - g(x0 - h, y0)) / (2.0 * h);
        let dy = (g(x0, y0 + h) - g(x0, y0 - h)) / (2.0 * h);
        assert!((r.d[0] - dx).abs() < 1e-8);
        assert!((r.d[1] - dy).abs() < 1e-8);
    }

    /// Checks the dual derivative of a one-argument function against a
    /// 4th-order central difference at `x`, to relative `1e-8`.
    fn check_unary(name: &str, f: impl Fn(Dual<1>) -> Dual<1>, x: f64) {
        let exact = f(Dual::var(x, 0));
        let g = |x: f64| f(Dual::cst(x)).v;
        let h = 1e-3 * x.abs().max(1e-2);
        let fd = (8.0 * (g(x + h) - g(x - h)) - (g(x + 2.0 * h) - g(x - 2.0 * h))) / (12.0 * h);
        let scale = exact.d[0].abs().max(1e-3);
        assert!(
            (exact.d[0] - fd).abs() < 1e-8 * scale,
            "{name}'({x}) = {} but central differences give {fd}",
            exact.d[0]
        );
        assert_eq!(exact.v, g(x), "{name}({x}) value");
    }

    #[test]
    fn elementary_function_derivatives_match_central_differences() {
        let xs = [-2.7, -1.0, -0.3, 0.05, 0.4, 1.3, 3.0, 10.0];
        for &x in &xs {
            check_unary("sin", Real::sin, x);
            check_unary("cos", Real::cos, x);
            check_unary("sin_cos.0", |x| x.sin_cos().0, x);
            check_unary("sin_cos.1", |x| x.sin_cos().1, x);
            check_unary("exp", Real::exp, x.min(5.0));
            check_unary("powi(3)", |x| x.powi(3), x);
            check_unary("powi(-2)", |x| x.powi(-2), x);
            check_unary("powi(1)", |x| x.powi(1), x);
            check_unary("powi(0)", |x| x.powi(0), x);
            check_unary("sqrt", Real::sqrt, x.abs());
            check_unary("ln", Real::ln, x.abs());
            // atan2 and hypot in each argument, away from the branch cut.
            for &other in &[-1.5, 0.7, 2.0] {
                check_unary("atan2(·, x)", |y| y.atan2(Dual::cst(other.abs())), x);
                check_unary("atan2(y, ·)", |x| Dual::cst(other).atan2(x), x);
                check_unary("hypot(·, y)", |x| x.hypot(Dual::cst(other)), x);
                check_unary("hypot(x, ·)", |y| Dual::cst(other).hypot(y), x);
            }
        }
        // sin_cos agrees with sin and cos exactly, values and derivatives.
        let x = Dual::<2>::var(0.9, 1);
        assert_eq!(x.sin_cos(), (x.sin(), x.cos()));
        // f64 versions are the standard library's.
        assert_eq!(Real::atan2(1.0, -2.0), 1f64.atan2(-2.0));
        assert_eq!(Real::hypot(3.0, 4.0), 5.0);
        assert_eq!(Real::powi(1.5, 3), 1.5f64.powi(3));
        // hypot at the origin: zero, with zero (not NaN) derivatives.
        assert_eq!(Dual::<1>::var(0.0, 0).hypot(Dual::cst(0.0)), Dual::cst(0.0));
    }

    #[test]
    fn two_argument_derivatives_seed_both_inputs() {
        let (y0, x0) = (0.8, -1.7);
        let (y, x) = (Dual::<2>::var(y0, 0), Dual::<2>::var(x0, 1));
        let a = y.atan2(x);
        let r = y.hypot(x);
        let r2 = x0 * x0 + y0 * y0;
        assert!((a.d[0] - x0 / r2).abs() < 1e-15 && (a.d[1] + y0 / r2).abs() < 1e-15);
        let h = r2.sqrt();
        assert!((r.d[0] - y0 / h).abs() < 1e-15 && (r.d[1] - x0 / h).abs() < 1e-15);
    }
}
