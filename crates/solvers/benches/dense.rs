//! nalgebra against faer on the dense linear algebra of one SQP iteration,
//! at the sizes a two-joint arm with 20–30 segments reaches (issue 14,
//! item 5; the book's chapter "Performance").
//!
//! ```text
//! cargo bench -p equifinal-solvers --features faer-bench --bench dense
//! ```
//!
//! Each operation is written the way `src/` does it (row-major slices in,
//! `DMatrix` built per call, `lu()` / `svd(true, true)`), and again with
//! faer (`Mat` built per call, `partial_piv_lu()` / `thin_svd()`, run
//! sequentially: the multi-start already runs one start per core):
//!
//! - `kkt_lu`: the equality-QP's KKT system `[B Jᵀ; J 0]` of size
//!   `n + m` assembled and solved by LU with partial pivoting
//!   (`linalg::solve_square`, called by `qp::Subproblem::equality_qp`);
//! - `qp_step`: the whole of `equality_qp` with a fifth of the variables
//!   held on a bound: right-hand sides, the KKT solve on the free variables,
//!   and the bound multipliers `ν = −(Bd + g + Jᵀλ)`;
//! - `multipliers_svd`: the least-squares multipliers of the stopping test
//!   (`linalg::least_squares_multipliers`: an SVD of the `n × m` `J_Fᵀ`);
//! - `bfgs`: the damped BFGS update (`sqp/bfgs.rs`: plain loops on a
//!   row-major `Vec`: `bfgs/loops`), against the same loops row by row
//!   into a kept buffer (`bfgs/rows`), and the same update on a
//!   nalgebra `DMatrix` (`gemv` and two `ger`s) and on a faer `Mat` (`B s`
//!   and a rank-two `matmul`), each matrix kept between iterations.
//!
//! Sizes: `n = 10, 20, 40, 60` variables with `m = 2` and `m = 4`
//! equality rows. Every faer result is checked against nalgebra's first.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use faer::linalg::matmul::matmul;
use faer::prelude::*;
use faer::{Accum, Mat, Par};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

const SIZES: [(usize, usize); 8] = [
    (10, 2),
    (20, 2),
    (40, 2),
    (60, 2),
    (10, 4),
    (20, 4),
    (40, 4),
    (60, 4),
];

/// One QP's data, row-major like `qp::Subproblem`.
struct Data {
    n: usize,
    m: usize,
    hessian: Vec<f64>,
    g: Vec<f64>,
    jac: Vec<f64>,
    c: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// Every fifth variable on its upper bound.
    side: Vec<i8>,
    /// A BFGS pair with `sᵀy > 0`.
    s: Vec<f64>,
    y: Vec<f64>,
}

fn data(n: usize, m: usize) -> Data {
    let mut rng = ChaCha8Rng::seed_from_u64((n * 100 + m) as u64);
    let mut u = |k: usize| -> Vec<f64> { (0..k).map(|_| rng.random_range(-1.0..1.0)).collect() };
    // B = A Aᵀ / n + I: symmetric positive definite, like a BFGS matrix.
    let a = u(n * n);
    let mut hessian = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            let aa: f64 = (0..n).map(|k| a[i * n + k] * a[j * n + k]).sum();
            hessian[i * n + j] = aa / n as f64 + if i == j { 1.0 } else { 0.0 };
        }
    }
    let (g, jac, c) = (u(n), u(m * n), u(m));
    let s = u(n);
    let mut y = u(n);
    for (yi, si) in y.iter_mut().zip(&s) {
        *yi = 0.3 * *yi + si; // sᵀy > 0
    }
    Data {
        n,
        m,
        hessian,
        g,
        jac,
        c,
        lower: vec![-4.0; n],
        upper: vec![0.5; n],
        side: (0..n).map(|i| if i % 5 == 4 { 1 } else { 0 }).collect(),
        s,
        y,
    }
}

// ---- the dense solves, both ways ----

/// `linalg::solve_square` as `src/` has it.
fn na_solve_square(k: DMatrix<f64>, r: &[f64]) -> Option<Vec<f64>> {
    let x = k.lu().solve(&DVector::from_column_slice(r))?;
    x.iter()
        .all(|v| v.is_finite())
        .then(|| x.as_slice().to_vec())
}

fn fa_solve_square(k: Mat<f64>, r: &[f64]) -> Option<Vec<f64>> {
    let x = k
        .partial_piv_lu()
        .solve(Mat::from_fn(r.len(), 1, |i, _| r[i]));
    let x: Vec<f64> = (0..r.len()).map(|i| x[(i, 0)]).collect();
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// `linalg::least_norm` as `src/` has it.
fn na_least_norm(a: &DMatrix<f64>, b: &[f64]) -> Option<Vec<f64>> {
    let svd = a.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let x = svd
        .solve(&DVector::from_column_slice(b), 1e-12 * smax)
        .ok()?;
    Some(x.as_slice().to_vec())
}

/// The same pseudo-inverse solve through faer's thin SVD.
fn fa_least_norm(a: &Mat<f64>, b: &[f64]) -> Option<Vec<f64>> {
    let svd = a.thin_svd().ok()?;
    let (u, s, v) = (svd.U(), svd.S().column_vector(), svd.V());
    let smax = (0..s.nrows()).fold(0.0f64, |acc, i| acc.max(s[i]));
    let tol = 1e-12 * smax;
    let mut x = vec![0.0; a.ncols()];
    for k in 0..s.nrows() {
        if s[k] > tol {
            let ub: f64 = (0..a.nrows()).map(|i| u[(i, k)] * b[i]).sum::<f64>() / s[k];
            for (j, xj) in x.iter_mut().enumerate() {
                *xj += v[(j, k)] * ub;
            }
        }
    }
    Some(x)
}

/// The least-squares multipliers of `kkt::stationarity` (all variables free).
fn na_multipliers(d: &Data) -> Option<Vec<f64>> {
    let (n, m) = (d.n, d.m);
    let jt = DMatrix::from_fn(m, n, |r, k| d.jac[r * n + k]).transpose();
    let neg: Vec<f64> = d.g.iter().map(|v| -v).collect();
    na_least_norm(&jt, &neg)
}

fn fa_multipliers(d: &Data) -> Option<Vec<f64>> {
    let (n, m) = (d.n, d.m);
    let jt = Mat::from_fn(n, m, |k, r| d.jac[r * n + k]);
    let neg: Vec<f64> = d.g.iter().map(|v| -v).collect();
    fa_least_norm(&jt, &neg)
}

/// The KKT matrix of the all-free equality QP and its right-hand side.
fn kkt_entries(d: &Data) -> (usize, impl Fn(usize, usize) -> f64 + '_, Vec<f64>) {
    let (n, m) = (d.n, d.m);
    let at = move |i: usize, j: usize| match (i < n, j < n) {
        (true, true) => d.hessian[i * n + j],
        (true, false) => d.jac[(j - n) * n + i],
        (false, true) => d.jac[(i - n) * n + j],
        (false, false) => 0.0,
    };
    let rhs =
        d.g.iter()
            .map(|v| -v)
            .chain(d.c.iter().map(|v| -v))
            .collect();
    (n + m, at, rhs)
}

fn na_kkt(d: &Data) -> Option<Vec<f64>> {
    let (size, at, rhs) = kkt_entries(d);
    let mut k = DMatrix::zeros(size, size);
    for i in 0..size {
        for j in 0..size {
            k[(i, j)] = at(i, j);
        }
    }
    na_solve_square(k, &rhs)
}

fn fa_kkt(d: &Data) -> Option<Vec<f64>> {
    let (size, at, rhs) = kkt_entries(d);
    fa_solve_square(Mat::from_fn(size, size, at), &rhs)
}

/// `qp::Subproblem::equality_qp` (the row-dropping test aside: every row
/// is reached here), generic in how the square system is built and solved.
fn equality_qp<K>(
    d: &Data,
    zeros: impl Fn(usize) -> K,
    set: impl Fn(&mut K, usize, usize, f64),
    solve: impl Fn(K, &[f64]) -> Option<Vec<f64>>,
) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let (n, m, side) = (d.n, d.m, &d.side);
    let mut x = vec![0.0; n];
    for (i, xi) in x.iter_mut().enumerate() {
        match side[i] {
            1 => *xi = d.upper[i],
            -1 => *xi = d.lower[i],
            _ => {}
        }
    }
    let free: Vec<usize> = (0..n).filter(|&i| side[i] == 0).collect();
    let nf = free.len();
    let held = |i: usize| side[i] != 0;
    let target: Vec<f64> = (0..m)
        .map(|r| {
            -d.c[r]
                - (0..n)
                    .filter(|&j| held(j))
                    .map(|j| d.jac[r * n + j] * x[j])
                    .sum::<f64>()
        })
        .collect();
    let mut k = zeros(nf + m);
    let mut rhs = vec![0.0; nf + m];
    for (a, &i) in free.iter().enumerate() {
        for (b, &j) in free.iter().enumerate() {
            set(&mut k, a, b, d.hessian[i * n + j]);
        }
        for r in 0..m {
            set(&mut k, a, nf + r, d.jac[r * n + i]);
            set(&mut k, nf + r, a, d.jac[r * n + i]);
        }
        rhs[a] = -d.g[i]
            - (0..n)
                .filter(|&j| held(j))
                .map(|j| d.hessian[i * n + j] * x[j])
                .sum::<f64>();
    }
    rhs[nf..].copy_from_slice(&target);
    let sol = solve(k, &rhs)?;
    for (a, &i) in free.iter().enumerate() {
        x[i] = sol[a];
    }
    let lambda = sol[nf..].to_vec();
    let mut nu = vec![0.0; n];
    for i in (0..n).filter(|&i| held(i)) {
        let bd: f64 = (0..n).map(|j| d.hessian[i * n + j] * x[j]).sum();
        let jl: f64 = (0..m).map(|r| d.jac[r * n + i] * lambda[r]).sum();
        nu[i] = -(bd + d.g[i] + jl);
    }
    Some((x, lambda, nu))
}

fn na_qp_step(d: &Data) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    equality_qp(
        d,
        |s| DMatrix::<f64>::zeros(s, s),
        |k, i, j, v| k[(i, j)] = v,
        na_solve_square,
    )
}

fn fa_qp_step(d: &Data) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    equality_qp(
        d,
        |s| Mat::<f64>::zeros(s, s),
        |k, i, j, v| k[(i, j)] = v,
        fa_solve_square,
    )
}

// ---- the BFGS update ----

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Powell's damping: `(θ-blended r, sᵀBs, sᵀr)` from `Bs`.
fn damped(s: &[f64], y: &[f64], bs: &[f64]) -> (Vec<f64>, f64, f64) {
    let (sy, sbs) = (dot(s, y), dot(s, bs));
    let theta = if sy >= 0.2 * sbs {
        1.0
    } else {
        0.8 * sbs / (sbs - sy)
    };
    let r: Vec<f64> = (0..s.len())
        .map(|i| theta * y[i] + (1.0 - theta) * bs[i])
        .collect();
    let sr = dot(s, &r);
    (r, sbs, sr)
}

/// `sqp/bfgs.rs`'s update as `src/` has it: loops on a row-major `Vec`
/// and a freshly collected result.
fn loops_bfgs(b: &mut Vec<f64>, s: &[f64], y: &[f64]) {
    let n = s.len();
    let bs: Vec<f64> = (0..n).map(|i| dot(&b[i * n..(i + 1) * n], s)).collect();
    let (r, sbs, sr) = damped(s, y, &bs);
    let updated: Vec<f64> = (0..n * n)
        .map(|k| {
            let (i, j) = (k / n, k % n);
            b[k] - bs[i] * bs[j] / sbs + r[i] * r[j] / sr
        })
        .collect();
    if updated.iter().all(|v| v.is_finite()) {
        *b = updated;
    }
}

/// The loops of `sqp/bfgs.rs` rewritten row by row into a scratch buffer
/// kept between iterations (no `k / n`, `k % n`, no allocation): what a
/// change without a new dependency would look like.
fn rows_bfgs(b: &mut Vec<f64>, scratch: &mut Vec<f64>, s: &[f64], y: &[f64]) {
    let n = s.len();
    let bs: Vec<f64> = b.chunks_exact(n).map(|row| dot(row, s)).collect();
    let (r, sbs, sr) = damped(s, y, &bs);
    scratch.resize(n * n, 0.0);
    for (i, (out, row)) in scratch
        .chunks_exact_mut(n)
        .zip(b.chunks_exact(n))
        .enumerate()
    {
        let (p, q) = (bs[i] / sbs, r[i] / sr);
        for j in 0..n {
            out[j] = row[j] - p * bs[j] + q * r[j];
        }
    }
    if scratch.iter().all(|v| v.is_finite()) {
        std::mem::swap(b, scratch);
    }
}

/// The same update on a nalgebra `DMatrix` kept between iterations:
/// `gemv` for `B s` and two rank-one `ger`s.
fn nalgebra_bfgs(b: &mut DMatrix<f64>, s: &[f64], y: &[f64]) {
    let sv = DVector::from_column_slice(s);
    let bsv = &*b * &sv;
    let (r, sbs, sr) = damped(s, y, bsv.as_slice());
    let rv = DVector::from_column_slice(&r);
    let mut updated = b.clone();
    updated.ger(-1.0 / sbs, &bsv, &bsv, 1.0);
    updated.ger(1.0 / sr, &rv, &rv, 1.0);
    if updated.iter().all(|v| v.is_finite()) {
        *b = updated;
    }
}

/// The same update on a faer `Mat`: `B s` and a rank-two `matmul`.
fn faer_bfgs(b: &mut Mat<f64>, s: &[f64], y: &[f64]) {
    let n = s.len();
    let sc = Mat::from_fn(n, 1, |i, _| s[i]);
    let mut bsm = Mat::<f64>::zeros(n, 1);
    matmul(&mut bsm, Accum::Replace, b.as_ref(), &sc, 1.0, Par::Seq);
    let bs: Vec<f64> = (0..n).map(|i| bsm[(i, 0)]).collect();
    let (r, sbs, sr) = damped(s, y, &bs);
    let lhs = Mat::from_fn(n, 2, |i, k| if k == 0 { bs[i] } else { r[i] });
    let rhs = Mat::from_fn(2, n, |k, j| if k == 0 { -bs[j] / sbs } else { r[j] / sr });
    let mut updated = b.clone();
    matmul(&mut updated, Accum::Add, &lhs, &rhs, 1.0, Par::Seq);
    if (0..n).all(|i| (0..n).all(|j| updated[(i, j)].is_finite())) {
        *b = updated;
    }
}

// ---- checks and benches ----

fn close(a: &[f64], b: &[f64], what: &str) {
    let scale = a.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    let err = a
        .iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        a.len() == b.len() && err <= 1e-9 * scale,
        "{what}: faer and nalgebra differ by {err:e}"
    );
}

fn check(d: &Data) {
    close(&na_kkt(d).unwrap(), &fa_kkt(d).unwrap(), "kkt_lu");
    let (x0, l0, n0) = na_qp_step(d).unwrap();
    let (x1, l1, n1) = fa_qp_step(d).unwrap();
    close(&x0, &x1, "qp_step d");
    close(&l0, &l1, "qp_step λ");
    close(&n0, &n1, "qp_step ν");
    close(
        &na_multipliers(d).unwrap(),
        &fa_multipliers(d).unwrap(),
        "multipliers_svd",
    );
    let mut b0 = d.hessian.clone();
    loops_bfgs(&mut b0, &d.s, &d.y);
    let mut b1 = Mat::from_fn(d.n, d.n, |i, j| d.hessian[i * d.n + j]);
    faer_bfgs(&mut b1, &d.s, &d.y);
    let b1: Vec<f64> = (0..d.n * d.n).map(|k| b1[(k / d.n, k % d.n)]).collect();
    close(&b0, &b1, "bfgs");
    let (mut b3, mut scratch) = (d.hessian.clone(), Vec::new());
    rows_bfgs(&mut b3, &mut scratch, &d.s, &d.y);
    close(&b0, &b3, "bfgs (rows)");
    let mut b2 = DMatrix::from_row_slice(d.n, d.n, &d.hessian);
    nalgebra_bfgs(&mut b2, &d.s, &d.y);
    let b2: Vec<f64> = (0..d.n * d.n).map(|k| b2[(k / d.n, k % d.n)]).collect();
    close(&b0, &b2, "bfgs (nalgebra)");
}

fn bench(c: &mut Criterion) {
    faer::set_global_parallelism(Par::Seq);
    let all: Vec<Data> = SIZES.iter().map(|&(n, m)| data(n, m)).collect();
    all.iter().for_each(check);
    let mut group = c.benchmark_group("dense");
    group
        .sample_size(40)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    for d in &all {
        let id = |lib: &str| BenchmarkId::new(lib, format!("n{}m{}", d.n, d.m));
        group.bench_function(id("kkt_lu/nalgebra"), |b| b.iter(|| na_kkt(black_box(d))));
        group.bench_function(id("kkt_lu/faer"), |b| b.iter(|| fa_kkt(black_box(d))));
        group.bench_function(id("qp_step/nalgebra"), |b| {
            b.iter(|| na_qp_step(black_box(d)))
        });
        group.bench_function(id("qp_step/faer"), |b| b.iter(|| fa_qp_step(black_box(d))));
        group.bench_function(id("multipliers_svd/nalgebra"), |b| {
            b.iter(|| na_multipliers(black_box(d)))
        });
        group.bench_function(id("multipliers_svd/faer"), |b| {
            b.iter(|| fa_multipliers(black_box(d)))
        });
        group.bench_function(id("bfgs/loops"), |b| {
            let mut h = d.hessian.clone();
            b.iter(|| {
                h.copy_from_slice(&d.hessian);
                loops_bfgs(&mut h, black_box(&d.s), black_box(&d.y))
            })
        });
        group.bench_function(id("bfgs/rows"), |b| {
            let (mut h, mut scratch) = (d.hessian.clone(), Vec::new());
            b.iter(|| {
                h.copy_from_slice(&d.hessian);
                rows_bfgs(&mut h, &mut scratch, black_box(&d.s), black_box(&d.y))
            })
        });
        group.bench_function(id("bfgs/nalgebra"), |b| {
            let start = DMatrix::from_row_slice(d.n, d.n, &d.hessian);
            let mut h = start.clone();
            b.iter(|| {
                h.copy_from(&start);
                nalgebra_bfgs(&mut h, black_box(&d.s), black_box(&d.y))
            })
        });
        group.bench_function(id("bfgs/faer"), |b| {
            let start = Mat::from_fn(d.n, d.n, |i, j| d.hessian[i * d.n + j]);
            let mut h = start.clone();
            b.iter(|| {
                h.copy_from(&start);
                faer_bfgs(&mut h, black_box(&d.s), black_box(&d.y))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
