//! The damped BFGS update of the Lagrangian's Hessian approximation.

use crate::counted::Differentiated;

use super::Run;

impl Run<'_, '_> {
    /// Damped BFGS update of the Lagrangian's Hessian (Powell damping).
    pub(super) fn bfgs(&mut self, at: &Differentiated, next: &Differentiated, lambda: &[f64]) {
        let scratch = &mut self.scratch;
        let mut vectors = [
            std::mem::take(&mut scratch.s),
            std::mem::take(&mut scratch.y),
            std::mem::take(&mut scratch.bs),
            std::mem::take(&mut scratch.r),
        ];
        self.bfgs_with(at, next, lambda, &mut vectors);
        let scratch = &mut self.scratch;
        [scratch.s, scratch.y, scratch.bs, scratch.r] = vectors;
    }

    /// [`Run::bfgs`] with the buffers of `s`, `y`, `Bs` and `r`.
    fn bfgs_with(
        &mut self,
        at: &Differentiated,
        next: &Differentiated,
        lambda: &[f64],
        [s, y, bs, r]: &mut [Vec<f64>; 4],
    ) {
        let (n, m) = (self.cn.n, self.cn.m);
        s.clear();
        s.extend((0..n).map(|i| next.point.z[i] - at.point.z[i]));
        y.clear();
        y.extend((0..n).map(|i| {
            let dj: f64 = (0..m)
                .map(|r| (next.jac[r * n + i] - at.jac[r * n + i]) * lambda[r])
                .sum();
            next.g[i] - at.g[i] + dj
        }));
        let (s, y) = (&s[..], &y[..]);
        let sy = dot(s, y);
        let ss = dot(s, s);
        if ss <= 0.0 || ss.is_nan() {
            return;
        }
        if self.fresh {
            self.fresh = false;
            let yy = dot(y, y);
            if sy > 0.0 && yy > 0.0 && (yy / sy).is_finite() {
                self.hessian = identity(n);
                self.hessian.iter_mut().for_each(|h| *h *= yy / sy);
            }
        }
        let b = &mut self.hessian;
        bs.clear();
        bs.extend((0..n).map(|i| dot(&b[i * n..(i + 1) * n], s)));
        let bs = &bs[..];
        let sbs = dot(s, bs);
        if !(sbs > 0.0 && sbs.is_finite()) {
            return;
        }
        let sigma = self.s.damping;
        let theta = if sy >= sigma * sbs {
            1.0
        } else {
            (1.0 - sigma) * sbs / (sbs - sy)
        };
        r.clear();
        r.extend((0..n).map(|i| theta * y[i] + (1.0 - theta) * bs[i]));
        let r = &r[..];
        let sr = dot(s, r);
        if !(sr > 0.0 && sr.is_finite()) {
            return;
        }
        // B − (Bs)(Bs)ᵀ/sᵀBs + r rᵀ/sᵀr, row after row into the spare buffer.
        let updated = &mut self.spare;
        updated.clear();
        for (i, row) in b.chunks_exact(n).enumerate() {
            let (bsi, ri) = (bs[i], r[i]);
            updated.extend(
                row.iter()
                    .zip(bs.iter().zip(r))
                    .map(|(bk, (bsj, rj))| bk - bsi * bsj / sbs + ri * rj / sr),
            );
        }
        if updated.iter().all(|v| v.is_finite()) {
            std::mem::swap(b, updated);
        }
        // Across kinks the damped updates can shrink B along some
        // directions without bound: past `max_condition`, start afresh
        // from the identity scaled by the last curvature seen.
        let limit = self.s.max_condition;
        if limit > 0.0 {
            let eig = nalgebra::DMatrix::from_row_slice(n, n, b)
                .symmetric_eigen()
                .eigenvalues;
            let (lo, hi) = eig
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, c), v| (a.min(*v), c.max(*v)));
            if !(lo > 0.0 && hi / lo <= limit) {
                let scale = sr / dot(s, s);
                *b = identity(n);
                b.iter_mut().for_each(|h| *h *= scale);
            }
        }
    }
}

pub(super) fn identity(n: usize) -> Vec<f64> {
    (0..n * n)
        .map(|k| if k / n == k % n { 1.0 } else { 0.0 })
        .collect()
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
