//! Small dense linear algebra on row-major slices, through nalgebra.

use nalgebra::{DMatrix, DVector};

/// `a · b`, by the same arithmetic as nalgebra's own product with its `std`
/// feature: through `matrixmultiply::dgemm` when every dimension exceeds 5,
/// nalgebra's loops otherwise. The workspace builds nalgebra without `std`
/// (which would also build simba's SIMD crate `wide`, never used here), and
/// nalgebra's product then always takes its loops, whose sums run in
/// another order: the CMA-ES's iterates would differ in their last bits,
/// and its searches would then go elsewhere.
pub(crate) fn product(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    const SMALL_DIM: usize = 5;
    let (m, k) = a.shape();
    let (k2, n) = b.shape();
    assert_eq!(k, k2, "product: {m}×{k} times {k2}×{n}");
    if !(m > SMALL_DIM && n > SMALL_DIM && k > SMALL_DIM) {
        return a * b;
    }
    let mut c = DMatrix::zeros(m, n);
    let (rsa, csa) = a.strides();
    let (rsb, csb) = b.strides();
    let (rsc, csc) = c.strides();
    // SAFETY: the pointers are those of `a`, `b` and `c`, with their own
    // shapes and strides; `c` is written only, and not aliased.
    unsafe {
        matrixmultiply::dgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            rsa as isize,
            csa as isize,
            b.as_ptr(),
            rsb as isize,
            csb as isize,
            0.0,
            c.as_mut_ptr(),
            rsc as isize,
            csc as isize,
        );
    }
    c
}

/// The columns `free` of the row-major `m × n` matrix `jac`, as an `m × |free|` matrix.
pub(crate) fn columns(jac: &[f64], m: usize, n: usize, free: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(m, free.len(), |r, k| jac[r * n + free[k]])
}

/// The least-norm `x` with `A x = b`, through a pseudo-inverse that drops
/// singular values below `1e-12 · σ_max`; `None` if `A` is empty or zero.
pub(crate) fn least_norm(a: &DMatrix<f64>, b: &[f64]) -> Option<Vec<f64>> {
    if a.ncols() == 0 || a.nrows() == 0 {
        return None;
    }
    let svd = a.clone().svd(true, true);
    let smax = svd.singular_values.max();
    if !(smax > 0.0 && smax.is_finite()) {
        return None;
    }
    let x = svd
        .solve(&DVector::from_column_slice(b), 1e-12 * smax)
        .ok()?;
    x.iter()
        .all(|v| v.is_finite())
        .then(|| x.as_slice().to_vec())
}

/// The `y` minimising `‖Aᵀ y + g‖₂` (least-squares multipliers); `None` if
/// `A` has no columns.
pub(crate) fn least_squares_multipliers(a: &DMatrix<f64>, g: &[f64]) -> Option<Vec<f64>> {
    if a.nrows() == 0 {
        return Some(Vec::new());
    }
    let neg: Vec<f64> = g.iter().map(|v| -v).collect();
    least_norm(&a.transpose(), &neg).or_else(|| Some(vec![0.0; a.nrows()]))
}

/// Solves the square system `K x = r` by LU with partial pivoting; `None`
/// if `K` is singular or the solution is not finite.
pub(crate) fn solve_square(k: DMatrix<f64>, r: &[f64]) -> Option<Vec<f64>> {
    let (n, mut a) = (k.nrows(), k);
    let mut x = r.to_vec();
    lu_solve(a.as_mut_slice(), n, &mut x).then_some(x)
}

/// Solves `A x = b` in place by LU with partial pivoting, `a` being the
/// `n × n` matrix column after column (overwritten by its factors) and `b`
/// becoming `x`; false if `A` is singular or `x` is not finite.
///
/// The arithmetic is nalgebra's `LU::new` and `LU::solve` operation for
/// operation (the first largest pivot, the column scaled by the pivot's
/// inverse, rank-one updates `a_rj ← −a_ij·a_ri + a_rj`, then forward and
/// back substitution), so the bits are the same; without its generic
/// views and the allocations around them it is several times cheaper for
/// the SQP's small systems. The tests hold it to nalgebra bit for bit.
pub(crate) fn lu_solve(a: &mut [f64], n: usize, b: &mut [f64]) -> bool {
    debug_assert!(a.len() == n * n && b.len() == n);
    if n == 0 {
        return true;
    }
    for i in 0..n {
        let (piv, diag) = {
            let column = &a[i * n + i..(i + 1) * n];
            let mut piv = 0;
            let mut max = column[0].abs();
            for (r, v) in column.iter().enumerate().skip(1) {
                if v.abs() > max {
                    max = v.abs();
                    piv = r;
                }
            }
            (i + piv, column[piv])
        };
        if diag == 0.0 {
            continue;
        }
        if piv != i {
            // nalgebra swaps the rows of the columns to the right as it
            // updates them, and applies its swaps to b after the
            // factorisation, in the order made; neither is read before
            // then, so swapping whole rows now gives the same numbers.
            b.swap(i, piv);
            for col in a.chunks_exact_mut(n) {
                col.swap(i, piv);
            }
        }
        let inv = 1.0 / diag;
        let (left, right) = a.split_at_mut((i + 1) * n);
        let pivot_column = &mut left[i * n + i + 1..];
        for v in pivot_column.iter_mut() {
            *v *= inv;
        }
        let pivot_column = &*pivot_column;
        // Two columns at a time, sharing the loads of the pivot column.
        let mut columns = right.chunks_exact_mut(n);
        while let Some(first) = columns.next() {
            let (head, tail) = first.split_at_mut(i + 1);
            match columns.next() {
                Some(second) => {
                    let (head2, tail2) = second.split_at_mut(i + 1);
                    add_scaled_twice(-head[i], -head2[i], pivot_column, tail, tail2);
                }
                None => add_scaled(-head[i], pivot_column, tail),
            }
        }
    }
    for (i, col) in a.chunks_exact(n).enumerate().take(n - 1) {
        let (head, tail) = b.split_at_mut(i + 1);
        add_scaled(-head[i], &col[i + 1..], tail);
    }
    for (i, col) in a.chunks_exact(n).enumerate().rev() {
        let diag = col[i];
        if diag == 0.0 {
            return false;
        }
        let coeff = b[i] / diag;
        b[i] = coeff;
        add_scaled(-coeff, &col[..i], &mut b[..i]);
    }
    b.iter().all(|v| v.is_finite())
}

/// [`add_scaled`] of the same `x` to two vectors: `y_k ← y_k + p·x_k` and
/// `w_k ← w_k + q·x_k`.
#[inline(always)]
fn add_scaled_twice(p: f64, q: f64, x: &[f64], y: &mut [f64], w: &mut [f64]) {
    let len = x.len().min(y.len()).min(w.len());
    let (x, y, w) = (&x[..len], &mut y[..len], &mut w[..len]);
    for k in 0..len {
        let u = x[k];
        y[k] += p * u;
        w[k] += q * u;
    }
}

/// `y_k ← y_k + p·x_k` for each `k` (a product, then a sum: the bits of
/// the plain loop), two at a time, which the compiler keeps in registers
/// better than the plain loop over the short columns of a small system.
#[inline(always)]
fn add_scaled(p: f64, x: &[f64], y: &mut [f64]) {
    let len = x.len().min(y.len());
    let (x, y) = (&x[..len], &mut y[..len]);
    for k in 0..len / 2 {
        let (x, y) = (&x[2 * k..2 * k + 2], &mut y[2 * k..2 * k + 2]);
        let (first, second) = (y[0] + p * x[0], y[1] + p * x[1]);
        y[0] = first;
        y[1] = second;
    }
    if len % 2 == 1 {
        y[len - 1] += p * x[len - 1];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_on_both_sides_of_the_threshold_are_products() {
        for (m, k, n) in [
            (3, 4, 2),
            (5, 5, 5),
            (6, 6, 6),
            (6, 5, 7),
            (10, 10, 10),
            (7, 12, 9),
        ] {
            let a = DMatrix::from_fn(m, k, |i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
            let b = DMatrix::from_fn(k, n, |i, j| 0.25 * ((i * 5 + j * 2) % 13) as f64);
            let p = product(&a, &b);
            assert_eq!(p.shape(), (m, n));
            for i in 0..m {
                for j in 0..n {
                    // Small integers and quarters: every sum is exact.
                    let want: f64 = (0..k).map(|l| a[(i, l)] * b[(l, j)]).sum();
                    assert_eq!(p[(i, j)], want, "{m}×{k}·{k}×{n} at ({i}, {j})");
                }
            }
            // A transposed operand (other strides) as well.
            let pt = product(&b.transpose(), &a.transpose());
            assert_eq!(pt, p.transpose(), "{m}×{k}·{k}×{n} transposed");
        }
    }

    /// nalgebra's LU solve, as `solve_square` was.
    fn nalgebra_solve(k: DMatrix<f64>, r: &[f64]) -> Option<Vec<f64>> {
        if k.nrows() == 0 {
            return Some(Vec::new());
        }
        let x = k.lu().solve(&DVector::from_column_slice(r))?;
        x.iter()
            .all(|v| v.is_finite())
            .then(|| x.as_slice().to_vec())
    }

    /// The hand-written LU gives nalgebra's bits, on random systems with
    /// pivot ties, exact zeros, singular and saddle-point (KKT) matrices.
    #[test]
    fn lu_solve_matches_nalgebra_bit_for_bit() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut singular = 0;
        for case in 0..20000 {
            let n = rng.random_range(0..=14);
            let mut k = DMatrix::from_fn(n, n, |_, _| match rng.random_range(0..8) {
                0 => 0.0,
                1 => 1.0,
                2 => -1.0,
                _ => rng.random_range(-3.0..3.0),
            });
            if case % 3 == 0 && n > 2 {
                // A KKT matrix: symmetric, zero lower-right block.
                let m = rng.random_range(1..n);
                for i in 0..n {
                    for j in 0..i {
                        k[(i, j)] = k[(j, i)];
                    }
                }
                for i in n - m..n {
                    for j in n - m..n {
                        k[(i, j)] = 0.0;
                    }
                }
            }
            if case % 7 == 0 && n > 1 {
                let (i, j) = (rng.random_range(0..n), rng.random_range(0..n));
                let row = k.row(i).into_owned();
                k.set_row(j, &row);
            }
            let r: Vec<f64> = (0..n).map(|_| rng.random_range(-2.0..2.0)).collect();
            let want = nalgebra_solve(k.clone(), &r);
            let got = solve_square(k.clone(), &r);
            singular += usize::from(want.is_none());
            let bits = |x: &Option<Vec<f64>>| {
                x.as_ref()
                    .map(|x| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>())
            };
            assert_eq!(bits(&got), bits(&want), "case {case}: {k}");
        }
        assert!(singular > 500, "singular systems covered: {singular}");
    }

    #[test]
    fn least_norm_solves_an_underdetermined_system() {
        let a = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let x = least_norm(&a, &[2.0]).unwrap();
        assert!((x[0] - 1.0).abs() < 1e-14 && (x[1] - 1.0).abs() < 1e-14);
    }

    #[test]
    fn multipliers_cancel_a_gradient_in_the_row_space() {
        let a = DMatrix::from_row_slice(1, 3, &[1.0, 2.0, 0.0]);
        let y = least_squares_multipliers(&a, &[2.0, 4.0, 0.0]).unwrap();
        assert!((y[0] + 2.0).abs() < 1e-14);
    }
}
