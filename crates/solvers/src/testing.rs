//! Test problems with published optima: Hock–Schittkowski (HS) problems
//! (Hock & Schittkowski, *Test Examples for Nonlinear Programming Codes*,
//! LNEMS 187, Springer 1981) and Rosenbrock variants.

use equifinal_core::{Nlp, NlpError};

type Scalar = fn(&[f64]) -> f64;
type Vector = fn(&[f64], &mut [f64]);

/// A test problem with hand-written derivatives and its known optimum.
pub(crate) struct TestNlp {
    pub name: &'static str,
    pub n: usize,
    pub m: usize,
    pub lb: Vec<f64>,
    pub ub: Vec<f64>,
    /// The published start point.
    pub x0: Vec<f64>,
    /// The published optimal value.
    pub f_star: f64,
    /// The published optimal point.
    pub x_star: Vec<f64>,
    f: Scalar,
    g: Vector,
    c: Vector,
    j: Vector,
}

impl Nlp for TestNlp {
    fn dim(&self) -> usize {
        self.n
    }
    fn constraint_count(&self) -> usize {
        self.m
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (self.lb.clone(), self.ub.clone())
    }
    fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
        (self.c)(z, c);
        Ok((self.f)(z))
    }
    fn eval_with_gradient(
        &self,
        z: &[f64],
        c: &mut [f64],
        grad: &mut [f64],
        jacobian: &mut [f64],
    ) -> Result<f64, NlpError> {
        (self.g)(z, grad);
        (self.j)(z, jacobian);
        self.eval(z, c)
    }
}

const INF: f64 = f64::INFINITY;

#[allow(clippy::too_many_arguments)]
fn problem(
    name: &'static str,
    bounds: (Vec<f64>, Vec<f64>),
    x0: &[f64],
    f_star: f64,
    x_star: &[f64],
    m: usize,
    f: Scalar,
    g: Vector,
    c: Vector,
    j: Vector,
) -> TestNlp {
    TestNlp {
        name,
        n: x0.len(),
        m,
        lb: bounds.0,
        ub: bounds.1,
        x0: x0.to_vec(),
        f_star,
        x_star: x_star.to_vec(),
        f,
        g,
        c,
        j,
    }
}

fn free(n: usize) -> (Vec<f64>, Vec<f64>) {
    (vec![-INF; n], vec![INF; n])
}

/// HS6: min (1 − x1)² s.t. 10(x2 − x1²) = 0; f* = 0 at (1, 1).
pub(crate) fn hs6() -> TestNlp {
    problem(
        "hs6",
        free(2),
        &[-1.2, 1.0],
        0.0,
        &[1.0, 1.0],
        1,
        |x| (1.0 - x[0]).powi(2),
        |x, g| {
            g[0] = -2.0 * (1.0 - x[0]);
            g[1] = 0.0;
        },
        |x, c| c[0] = 10.0 * (x[1] - x[0] * x[0]),
        |x, j| {
            j[0] = -20.0 * x[0];
            j[1] = 10.0;
        },
    )
}

/// HS7: min ln(1 + x1²) − x2 s.t. (1 + x1²)² + x2² − 4 = 0; f* = −√3 at (0, √3).
pub(crate) fn hs7() -> TestNlp {
    problem(
        "hs7",
        free(2),
        &[2.0, 2.0],
        -(3f64.sqrt()),
        &[0.0, 3f64.sqrt()],
        1,
        |x| (1.0 + x[0] * x[0]).ln() - x[1],
        |x, g| {
            g[0] = 2.0 * x[0] / (1.0 + x[0] * x[0]);
            g[1] = -1.0;
        },
        |x, c| c[0] = (1.0 + x[0] * x[0]).powi(2) + x[1] * x[1] - 4.0,
        |x, j| {
            j[0] = 4.0 * x[0] * (1.0 + x[0] * x[0]);
            j[1] = 2.0 * x[1];
        },
    )
}

/// HS27: min 0.01(x1 − 1)² + (x2 − x1²)² s.t. x1 + x3² + 1 = 0; f* = 0.04 at (−1, 1, 0).
pub(crate) fn hs27() -> TestNlp {
    problem(
        "hs27",
        free(3),
        &[2.0, 2.0, 2.0],
        0.04,
        &[-1.0, 1.0, 0.0],
        1,
        |x| 0.01 * (x[0] - 1.0).powi(2) + (x[1] - x[0] * x[0]).powi(2),
        |x, g| {
            let r = x[1] - x[0] * x[0];
            g[0] = 0.02 * (x[0] - 1.0) - 4.0 * x[0] * r;
            g[1] = 2.0 * r;
            g[2] = 0.0;
        },
        |x, c| c[0] = x[0] + x[2] * x[2] + 1.0,
        |x, j| j.copy_from_slice(&[1.0, 0.0, 2.0 * x[2]]),
    )
}

/// HS28: min (x1 + x2)² + (x2 + x3)² s.t. x1 + 2x2 + 3x3 − 1 = 0; f* = 0 at (½, −½, ½).
pub(crate) fn hs28() -> TestNlp {
    problem(
        "hs28",
        free(3),
        &[-4.0, 1.0, 1.0],
        0.0,
        &[0.5, -0.5, 0.5],
        1,
        |x| (x[0] + x[1]).powi(2) + (x[1] + x[2]).powi(2),
        |x, g| {
            g[0] = 2.0 * (x[0] + x[1]);
            g[1] = 2.0 * (x[0] + x[1]) + 2.0 * (x[1] + x[2]);
            g[2] = 2.0 * (x[1] + x[2]);
        },
        |x, c| c[0] = x[0] + 2.0 * x[1] + 3.0 * x[2] - 1.0,
        |_, j| j.copy_from_slice(&[1.0, 2.0, 3.0]),
    )
}

/// HS39: min −x1 s.t. x2 − x1³ − x3² = 0, x1² − x2 − x4² = 0; f* = −1 at (1, 1, 0, 0).
pub(crate) fn hs39() -> TestNlp {
    problem(
        "hs39",
        free(4),
        &[2.0; 4],
        -1.0,
        &[1.0, 1.0, 0.0, 0.0],
        2,
        |x| -x[0],
        |_, g| g.copy_from_slice(&[-1.0, 0.0, 0.0, 0.0]),
        |x, c| {
            c[0] = x[1] - x[0].powi(3) - x[2] * x[2];
            c[1] = x[0] * x[0] - x[1] - x[3] * x[3];
        },
        |x, j| {
            j.copy_from_slice(&[
                -3.0 * x[0] * x[0],
                1.0,
                -2.0 * x[2],
                0.0,
                2.0 * x[0],
                -1.0,
                0.0,
                -2.0 * x[3],
            ])
        },
    )
}

/// HS40: min −x1x2x3x4 s.t. x1³ + x2² = 1, x1²x4 = x3, x4² = x2;
/// f* = −¼ at (2^(−1/3), 2^(−1/2), 2^(−11/12), 2^(−1/4)).
pub(crate) fn hs40() -> TestNlp {
    let p = |e: f64| 2f64.powf(e);
    problem(
        "hs40",
        free(4),
        &[0.8; 4],
        -0.25,
        &[p(-1.0 / 3.0), p(-0.5), p(-11.0 / 12.0), p(-0.25)],
        3,
        |x| -x[0] * x[1] * x[2] * x[3],
        |x, g| {
            g[0] = -x[1] * x[2] * x[3];
            g[1] = -x[0] * x[2] * x[3];
            g[2] = -x[0] * x[1] * x[3];
            g[3] = -x[0] * x[1] * x[2];
        },
        |x, c| {
            c[0] = x[0].powi(3) + x[1] * x[1] - 1.0;
            c[1] = x[0] * x[0] * x[3] - x[2];
            c[2] = x[3] * x[3] - x[1];
        },
        |x, j| {
            j.copy_from_slice(&[
                3.0 * x[0] * x[0],
                2.0 * x[1],
                0.0,
                0.0,
                2.0 * x[0] * x[3],
                0.0,
                -1.0,
                x[0] * x[0],
                0.0,
                -1.0,
                0.0,
                2.0 * x[3],
            ])
        },
    )
}

/// HS41 (bounds and an equality): min 2 − x1x2x3 s.t. x1 + 2x2 + 2x3 − x4 = 0,
/// 0 ≤ x1, x2, x3 ≤ 1, 0 ≤ x4 ≤ 2; f* = 52/27 at (⅔, ⅓, ⅓, 2).
pub(crate) fn hs41() -> TestNlp {
    problem(
        "hs41",
        (vec![0.0; 4], vec![1.0, 1.0, 1.0, 2.0]),
        &[2.0; 4],
        52.0 / 27.0,
        &[2.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 2.0],
        1,
        |x| 2.0 - x[0] * x[1] * x[2],
        |x, g| {
            g[0] = -x[1] * x[2];
            g[1] = -x[0] * x[2];
            g[2] = -x[0] * x[1];
            g[3] = 0.0;
        },
        |x, c| c[0] = x[0] + 2.0 * x[1] + 2.0 * x[2] - x[3],
        |_, j| j.copy_from_slice(&[1.0, 2.0, 2.0, -1.0]),
    )
}

/// HS48: min (x1 − 1)² + (x2 − x3)² + (x4 − x5)² s.t. Σx = 5,
/// x3 − 2(x4 + x5) = −3; f* = 0 at (1, …, 1).
pub(crate) fn hs48() -> TestNlp {
    problem(
        "hs48",
        free(5),
        &[3.0, 5.0, -3.0, 2.0, -2.0],
        0.0,
        &[1.0; 5],
        2,
        |x| (x[0] - 1.0).powi(2) + (x[1] - x[2]).powi(2) + (x[3] - x[4]).powi(2),
        |x, g| {
            g[0] = 2.0 * (x[0] - 1.0);
            g[1] = 2.0 * (x[1] - x[2]);
            g[2] = -2.0 * (x[1] - x[2]);
            g[3] = 2.0 * (x[3] - x[4]);
            g[4] = -2.0 * (x[3] - x[4]);
        },
        |x, c| {
            c[0] = x.iter().sum::<f64>() - 5.0;
            c[1] = x[2] - 2.0 * (x[3] + x[4]) + 3.0;
        },
        |_, j| j.copy_from_slice(&[1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0, -2.0, -2.0]),
    )
}

/// HS49: min (x1 − x2)² + (x3 − 1)² + (x4 − 1)⁴ + (x5 − 1)⁶ s.t.
/// x1 + x2 + x3 + 4x4 = 7, x3 + 5x5 = 6; f* = 0 at (1, …, 1).
pub(crate) fn hs49() -> TestNlp {
    problem(
        "hs49",
        free(5),
        &[10.0, 7.0, 2.0, -3.0, 0.8],
        0.0,
        &[1.0; 5],
        2,
        |x| {
            (x[0] - x[1]).powi(2)
                + (x[2] - 1.0).powi(2)
                + (x[3] - 1.0).powi(4)
                + (x[4] - 1.0).powi(6)
        },
        |x, g| {
            g[0] = 2.0 * (x[0] - x[1]);
            g[1] = -2.0 * (x[0] - x[1]);
            g[2] = 2.0 * (x[2] - 1.0);
            g[3] = 4.0 * (x[3] - 1.0).powi(3);
            g[4] = 6.0 * (x[4] - 1.0).powi(5);
        },
        |x, c| {
            c[0] = x[0] + x[1] + x[2] + 4.0 * x[3] - 7.0;
            c[1] = x[2] + 5.0 * x[4] - 6.0;
        },
        |_, j| j.copy_from_slice(&[1.0, 1.0, 1.0, 4.0, 0.0, 0.0, 0.0, 1.0, 0.0, 5.0]),
    )
}

/// HS50: min (x1 − x2)² + (x2 − x3)² + (x3 − x4)⁴ + (x4 − x5)² s.t.
/// x_i + 2x_{i+1} + 3x_{i+2} = 6 (i = 1, 2, 3); f* = 0 at (1, …, 1).
pub(crate) fn hs50() -> TestNlp {
    problem(
        "hs50",
        free(5),
        &[35.0, -31.0, 11.0, 5.0, -5.0],
        0.0,
        &[1.0; 5],
        3,
        |x| {
            (x[0] - x[1]).powi(2)
                + (x[1] - x[2]).powi(2)
                + (x[2] - x[3]).powi(4)
                + (x[3] - x[4]).powi(2)
        },
        |x, g| {
            let (a, b, c, d) = (x[0] - x[1], x[1] - x[2], x[2] - x[3], x[3] - x[4]);
            g[0] = 2.0 * a;
            g[1] = -2.0 * a + 2.0 * b;
            g[2] = -2.0 * b + 4.0 * c.powi(3);
            g[3] = -4.0 * c.powi(3) + 2.0 * d;
            g[4] = -2.0 * d;
        },
        |x, c| {
            for i in 0..3 {
                c[i] = x[i] + 2.0 * x[i + 1] + 3.0 * x[i + 2] - 6.0;
            }
        },
        |_, j| {
            j.fill(0.0);
            for i in 0..3 {
                j[i * 5 + i] = 1.0;
                j[i * 5 + i + 1] = 2.0;
                j[i * 5 + i + 2] = 3.0;
            }
        },
    )
}

/// HS52: min (4x1 − x2)² + (x2 + x3 − 2)² + (x4 − 1)² + (x5 − 1)² s.t.
/// x1 + 3x2 = 0, x3 + x4 − 2x5 = 0, x2 − x5 = 0; f* = 1859/349.
pub(crate) fn hs52() -> TestNlp {
    problem(
        "hs52",
        free(5),
        &[2.0; 5],
        1859.0 / 349.0,
        &[
            -33.0 / 349.0,
            11.0 / 349.0,
            180.0 / 349.0,
            -158.0 / 349.0,
            11.0 / 349.0,
        ],
        3,
        |x| {
            (4.0 * x[0] - x[1]).powi(2)
                + (x[1] + x[2] - 2.0).powi(2)
                + (x[3] - 1.0).powi(2)
                + (x[4] - 1.0).powi(2)
        },
        |x, g| {
            let a = 4.0 * x[0] - x[1];
            let b = x[1] + x[2] - 2.0;
            g[0] = 8.0 * a;
            g[1] = -2.0 * a + 2.0 * b;
            g[2] = 2.0 * b;
            g[3] = 2.0 * (x[3] - 1.0);
            g[4] = 2.0 * (x[4] - 1.0);
        },
        |x, c| {
            c[0] = x[0] + 3.0 * x[1];
            c[1] = x[2] + x[3] - 2.0 * x[4];
            c[2] = x[1] - x[4];
        },
        |_, j| {
            j.copy_from_slice(&[
                1.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, -2.0, 0.0, 1.0, 0.0, 0.0, -1.0,
            ])
        },
    )
}

/// HS60: min (x1 − 1)² + (x1 − x2)² + (x2 − x3)⁴ s.t. x1(1 + x2²) + x3⁴ = 4 + 3√2,
/// −10 ≤ x ≤ 10; f* = 0.0325682002513 at (1.104859, 1.196674, 1.535262).
pub(crate) fn hs60() -> TestNlp {
    problem(
        "hs60",
        (vec![-10.0; 3], vec![10.0; 3]),
        &[2.0; 3],
        0.032_568_200_251_3,
        &[1.104_859_024, 1.196_674_194, 1.535_262_257],
        1,
        |x| (x[0] - 1.0).powi(2) + (x[0] - x[1]).powi(2) + (x[1] - x[2]).powi(4),
        |x, g| {
            g[0] = 2.0 * (x[0] - 1.0) + 2.0 * (x[0] - x[1]);
            g[1] = -2.0 * (x[0] - x[1]) + 4.0 * (x[1] - x[2]).powi(3);
            g[2] = -4.0 * (x[1] - x[2]).powi(3);
        },
        |x, c| c[0] = x[0] * (1.0 + x[1] * x[1]) + x[2].powi(4) - 4.0 - 3.0 * 2f64.sqrt(),
        |x, j| j.copy_from_slice(&[1.0 + x[1] * x[1], 2.0 * x[0] * x[1], 4.0 * x[2].powi(3)]),
    )
}

/// HS63: min 1000 − x1² − 2x2² − x3² − x1x2 − x1x3 s.t. 8x1 + 14x2 + 7x3 = 56,
/// x1² + x2² + x3² = 25, x ≥ 0; f* = 961.7151721 at (3.512118, 0.216988, 3.552171).
pub(crate) fn hs63() -> TestNlp {
    problem(
        "hs63",
        (vec![0.0; 3], vec![INF; 3]),
        &[2.0; 3],
        961.715_172_1,
        &[3.512_118_414, 0.216_988_066, 3.552_174_034],
        2,
        |x| 1000.0 - x[0] * x[0] - 2.0 * x[1] * x[1] - x[2] * x[2] - x[0] * x[1] - x[0] * x[2],
        |x, g| {
            g[0] = -2.0 * x[0] - x[1] - x[2];
            g[1] = -4.0 * x[1] - x[0];
            g[2] = -2.0 * x[2] - x[0];
        },
        |x, c| {
            c[0] = 8.0 * x[0] + 14.0 * x[1] + 7.0 * x[2] - 56.0;
            c[1] = x[0] * x[0] + x[1] * x[1] + x[2] * x[2] - 25.0;
        },
        |x, j| j.copy_from_slice(&[8.0, 14.0, 7.0, 2.0 * x[0], 2.0 * x[1], 2.0 * x[2]]),
    )
}

/// HS38 (bounds only): Wood's function on −10 ≤ x ≤ 10; f* = 0 at (1, 1, 1, 1).
pub(crate) fn hs38() -> TestNlp {
    problem(
        "hs38",
        (vec![-10.0; 4], vec![10.0; 4]),
        &[-3.0, -1.0, -3.0, -1.0],
        0.0,
        &[1.0; 4],
        0,
        |x| {
            100.0 * (x[1] - x[0] * x[0]).powi(2)
                + (1.0 - x[0]).powi(2)
                + 90.0 * (x[3] - x[2] * x[2]).powi(2)
                + (1.0 - x[2]).powi(2)
                + 10.1 * ((x[1] - 1.0).powi(2) + (x[3] - 1.0).powi(2))
                + 19.8 * (x[1] - 1.0) * (x[3] - 1.0)
        },
        |x, g| {
            g[0] = -400.0 * x[0] * (x[1] - x[0] * x[0]) - 2.0 * (1.0 - x[0]);
            g[1] = 200.0 * (x[1] - x[0] * x[0]) + 20.2 * (x[1] - 1.0) + 19.8 * (x[3] - 1.0);
            g[2] = -360.0 * x[2] * (x[3] - x[2] * x[2]) - 2.0 * (1.0 - x[2]);
            g[3] = 180.0 * (x[3] - x[2] * x[2]) + 20.2 * (x[3] - 1.0) + 19.8 * (x[1] - 1.0);
        },
        |_, _| {},
        |_, _| {},
    )
}

/// Rosenbrock's function on the box [−2, 2]²; f* = 0 at (1, 1).
pub(crate) fn rosenbrock() -> TestNlp {
    problem(
        "rosenbrock",
        (vec![-2.0; 2], vec![2.0; 2]),
        &[-1.2, 1.0],
        0.0,
        &[1.0, 1.0],
        0,
        |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
        |x, g| {
            g[0] = -400.0 * x[0] * (x[1] - x[0] * x[0]) - 2.0 * (1.0 - x[0]);
            g[1] = 200.0 * (x[1] - x[0] * x[0]);
        },
        |_, _| {},
        |_, _| {},
    )
}

/// Rosenbrock's function on the unit circle x1² + x2² = 1 (box [−2, 2]²);
/// f* = 0.0456748087 at (0.7864151, 0.6176983).
pub(crate) fn rosenbrock_circle() -> TestNlp {
    problem(
        "rosenbrock_circle",
        (vec![-2.0; 2], vec![2.0; 2]),
        &[-1.2, 1.0],
        0.045_674_808_7,
        &[0.786_415_1, 0.617_698_3],
        1,
        |x| 100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2),
        |x, g| {
            g[0] = -400.0 * x[0] * (x[1] - x[0] * x[0]) - 2.0 * (1.0 - x[0]);
            g[1] = 200.0 * (x[1] - x[0] * x[0]);
        },
        |x, c| c[0] = x[0] * x[0] + x[1] * x[1] - 1.0,
        |x, j| j.copy_from_slice(&[2.0 * x[0], 2.0 * x[1]]),
    )
}

/// Every HS problem with equality constraints or bounds above.
pub(crate) fn hock_schittkowski() -> Vec<TestNlp> {
    vec![
        hs6(),
        hs7(),
        hs27(),
        hs28(),
        hs38(),
        hs39(),
        hs40(),
        hs41(),
        hs48(),
        hs49(),
        hs50(),
        hs52(),
        hs60(),
        hs63(),
    ]
}

#[test]
fn derivatives_match_central_differences() {
    let mut all = hock_schittkowski();
    all.push(rosenbrock_circle());
    for p in all {
        let x: Vec<f64> = p.x0.iter().map(|v| 0.7 * v + 0.3).collect();
        let (n, m) = (p.n, p.m);
        let (mut c, mut g, mut j) = (vec![0.0; m], vec![0.0; n], vec![0.0; m * n]);
        p.eval_with_gradient(&x, &mut c, &mut g, &mut j).unwrap();
        for i in 0..n {
            let h = 1e-6 * (1.0 + x[i].abs());
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[i] += h;
            xm[i] -= h;
            let (mut cp, mut cm) = (vec![0.0; m], vec![0.0; m]);
            let fd = (p.eval(&xp, &mut cp).unwrap() - p.eval(&xm, &mut cm).unwrap()) / (2.0 * h);
            assert!(
                (fd - g[i]).abs() <= 1e-5 * (1.0 + g[i].abs()),
                "{} ∂f/∂x{i}",
                p.name
            );
            for r in 0..m {
                let fd = (cp[r] - cm[r]) / (2.0 * h);
                assert!(
                    (fd - j[r * n + i]).abs() <= 1e-5 * (1.0 + fd.abs()),
                    "{} ∂c{r}/∂x{i}",
                    p.name
                );
            }
        }
    }
}
