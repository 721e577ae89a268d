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
}

impl Real for f64 {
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
    const { assert!(N >= 1 && N <= 16) };
    let mut terms = [S::cst(0.0); 8];
    let mut len = N.div_ceil(2);
    for (i, t) in terms.iter_mut().enumerate().take(len) {
        *t = if 2 * i + 1 < N {
            x * c[2 * i + 1] + c[2 * i]
        } else {
            S::cst(c[2 * i])
        };
    }
    let mut power = x * x;
    while len > 1 {
        let half = len.div_ceil(2);
        for i in 0..half {
            terms[i] = if 2 * i + 1 < len {
                terms[2 * i] + terms[2 * i + 1] * power
            } else {
                terms[2 * i]
            };
        }
        len = half;
        power = power * power;
    }
    terms[0]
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
}
