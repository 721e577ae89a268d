//! Test problems with published optima: Hock–Schittkowski (HS) problems
//! (Hock & Schittkowski, *Test Examples for Nonlinear Programming Codes*,
//! LNEMS 187, Springer 1981) and Rosenbrock variants.

use equifinal_core::{Nlp, NlpError};

/// Runs `f` on a pool of `k` threads (for determinism across thread counts).
pub(crate) fn on_threads<T: Send>(k: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(k)
        .build()
        .unwrap()
        .install(f)
}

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

pub(crate) const INF: f64 = f64::INFINITY;

mod hs;
pub(crate) use hs::*;

#[allow(clippy::too_many_arguments)]
pub(super) fn problem(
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

pub(super) fn free(n: usize) -> (Vec<f64>, Vec<f64>) {
    (vec![-INF; n], vec![INF; n])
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
