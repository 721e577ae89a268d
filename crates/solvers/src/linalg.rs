//! Small dense linear algebra on row-major slices, through nalgebra.

use nalgebra::{DMatrix, DVector};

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
    if k.nrows() == 0 {
        return Some(Vec::new());
    }
    let x = k.lu().solve(&DVector::from_column_slice(r))?;
    x.iter()
        .all(|v| v.is_finite())
        .then(|| x.as_slice().to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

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
