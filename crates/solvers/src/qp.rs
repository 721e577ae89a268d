//! The SQP subproblem: a convex QP in the step `d`, solved by clarabel and
//! then refined exactly on the active set clarabel identified.
//!
//! ```text
//! minimise ½ dᵀBd + gᵀd   subject to   J d = −c,   lower ≤ d ≤ upper
//! ```
//!
//! If that QP is infeasible or clarabel fails on it, the elastic QP
//! `J d − p + q = −c, p, q ≥ 0` with `ρ Σ(p + q)` added to the objective
//! is solved instead (always feasible: `d = 0` fits the box).

#![allow(non_snake_case)]

use std::cell::RefCell;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use nalgebra::DMatrix;

use crate::counted::max_abs;
use crate::linalg::{lu_solve, solve_square};

/// The data of one QP; every matrix is row-major.
pub(crate) struct Subproblem<'a> {
    /// Number of variables.
    pub n: usize,
    /// Number of equality rows.
    pub m: usize,
    /// Symmetric positive definite `B`, `n × n`.
    pub hessian: &'a [f64],
    /// Linear term `g`.
    pub g: &'a [f64],
    /// Constraint Jacobian `J`, `m × n`.
    pub jac: &'a [f64],
    /// Constraint values `c`.
    pub c: &'a [f64],
    /// Lower bounds on `d` (`lb − z`, possibly −∞).
    pub lower: &'a [f64],
    /// Upper bounds on `d` (`ub − z`, possibly +∞).
    pub upper: &'a [f64],
}

/// A solved QP: the step and multipliers with `B d + g + Jᵀλ + ν = 0`.
#[derive(Debug, Clone, Default)]
pub(crate) struct Step {
    /// The step.
    pub d: Vec<f64>,
    /// Multipliers of `J d = −c`.
    pub lambda: Vec<f64>,
    /// Bound multipliers (`> 0` at an upper bound, `< 0` at a lower one).
    pub nu: Vec<f64>,
    /// Which bound each component of `d` sits on: `−1` lower, `+1` upper, `0` none.
    pub side: Vec<i8>,
}

/// Buffers the active-set iterations of a thread reuse from solve to solve.
#[derive(Default)]
struct Workspace {
    /// The active set being tried, and the next one.
    side: Vec<i8>,
    next: Vec<i8>,
    free: Vec<usize>,
    held: Vec<usize>,
    target: Vec<f64>,
    rows: Vec<usize>,
    k: Vec<f64>,
    rhs: Vec<f64>,
}

/// Settings handed down from [`Sqp`](crate::Sqp).
pub(crate) struct QpOptions {
    /// clarabel's gap and feasibility tolerances.
    pub tolerance: f64,
    /// clarabel's iteration limit.
    pub max_iterations: u32,
    /// ℓ1 weight ρ on the elastic slacks.
    pub penalty: f64,
    /// Largest number of active-set solves from the guess before clarabel.
    pub active_set_iterations: usize,
}

impl Subproblem<'_> {
    /// [`Self::solve_into`] a new step.
    #[cfg(test)]
    pub fn solve(&self, opts: &QpOptions, guess: Option<&[i8]>) -> Result<Step, String> {
        let mut step = Step::default();
        self.solve_into(opts, guess, &mut step).map(|()| step)
    }

    /// Solves the QP into `step`, trying first the active set `guess` (the
    /// previous iteration's, say: accepted only if its KKT conditions
    /// hold), then clarabel, then the elastic QP. `step`'s vectors are
    /// reused: a QP the active set solves allocates nothing.
    ///
    /// # Errors
    /// clarabel's status when the elastic QP fails as well (`step` then
    /// holds no solution).
    pub fn solve_into(
        &self,
        opts: &QpOptions,
        guess: Option<&[i8]>,
        step: &mut Step,
    ) -> Result<(), String> {
        if let Some(side) = guess
            && self.active_set(side, opts.active_set_iterations, step)
        {
            return Ok(());
        }
        *step = self.fallback(opts)?;
        Ok(())
    }

    /// clarabel, refined on its active set, else the elastic QP.
    fn fallback(&self, opts: &QpOptions) -> Result<Step, String> {
        match self.clarabel(opts, false) {
            Ok((step, true)) => Ok(self.refine(&step.side).unwrap_or(step)),
            // clarabel stopped short: its active set may still be the right one.
            Ok((step, false)) => match self.refine(&step.side) {
                Some(step) => Ok(step),
                None => self.elastic(opts),
            },
            Err(_) => self.elastic(opts),
        }
    }

    fn elastic(&self, opts: &QpOptions) -> Result<Step, String> {
        match self.clarabel(opts, true)? {
            (step, true) => Ok(step),
            (_, false) => Err("clarabel: the elastic QP did not converge".into()),
        }
    }

    /// One clarabel solve; the flag says whether it converged (a step from
    /// an unconverged solve is only a guess of the active set).
    fn clarabel(&self, opts: &QpOptions, elastic: bool) -> Result<(Step, bool), String> {
        let (n, m) = (self.n, self.m);
        let cols = if elastic { n + 2 * m } else { n };
        // P: upper triangle of B (slacks have no quadratic term).
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for j in 0..n {
            for i in 0..=j {
                pi.push(i);
                pj.push(j);
                pv.push(0.5 * (self.hessian[i * n + j] + self.hessian[j * n + i]));
            }
        }
        let P = CscMatrix::new_from_triplets(cols, cols, pi, pj, pv);
        let mut q = self.g.to_vec();
        if elastic {
            q.extend(std::iter::repeat_n(opts.penalty, 2 * m));
        }
        // A and b, rows: equalities | elastic slacks ≥ 0 | upper | lower.
        let (mut ai, mut aj, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut row = 0;
        for r in 0..m {
            for j in 0..n {
                ai.push(row);
                aj.push(j);
                av.push(self.jac[r * n + j]);
            }
            if elastic {
                ai.extend([row, row]);
                aj.extend([n + r, n + m + r]);
                av.extend([-1.0, 1.0]);
            }
            b.push(-self.c[r]);
            row += 1;
        }
        if elastic {
            for k in 0..2 * m {
                ai.push(row);
                aj.push(n + k);
                av.push(-1.0);
                b.push(0.0);
                row += 1;
            }
        }
        let mut upper_rows = vec![None; n];
        let mut lower_rows = vec![None; n];
        for (j, slot) in upper_rows.iter_mut().enumerate() {
            if self.upper[j].is_finite() {
                ai.push(row);
                aj.push(j);
                av.push(1.0);
                b.push(self.upper[j]);
                *slot = Some(row);
                row += 1;
            }
        }
        for (j, slot) in lower_rows.iter_mut().enumerate() {
            if self.lower[j].is_finite() {
                ai.push(row);
                aj.push(j);
                av.push(-1.0);
                b.push(-self.lower[j]);
                *slot = Some(row);
                row += 1;
            }
        }
        if row == 0 {
            return self.unconstrained().map(|s| (s, true));
        }
        let A = CscMatrix::new_from_triplets(row, cols, ai, aj, av);
        let mut cones = Vec::new();
        if m > 0 {
            cones.push(SupportedConeT::ZeroConeT(m));
        }
        if row > m {
            cones.push(SupportedConeT::NonnegativeConeT(row - m));
        }
        let settings = DefaultSettings {
            verbose: false,
            presolve_enable: false,
            max_iter: opts.max_iterations,
            tol_gap_abs: opts.tolerance,
            tol_gap_rel: opts.tolerance,
            tol_feas: opts.tolerance,
            ..DefaultSettings::default()
        };
        let mut solver = DefaultSolver::new(&P, &q, &A, &b, &cones, settings)
            .map_err(|e| format!("clarabel setup: {e}"))?;
        solver.solve();
        let sol = &solver.solution;
        let solved = match sol.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => true,
            SolverStatus::MaxIterations
            | SolverStatus::MaxTime
            | SolverStatus::InsufficientProgress
            | SolverStatus::NumericalError => false,
            s => return Err(format!("clarabel: {s:?}")),
        };
        let d = sol.x[..n].to_vec();
        let lambda = sol.z[..m].to_vec();
        let mut nu = vec![0.0; n];
        let mut side = vec![0i8; n];
        for j in 0..n {
            let (mut zu, mut su, mut zl, mut sl) = (0.0, f64::INFINITY, 0.0, f64::INFINITY);
            if let Some(r) = upper_rows[j] {
                (zu, su) = (sol.z[r], sol.s[r]);
            }
            if let Some(r) = lower_rows[j] {
                (zl, sl) = (sol.z[r], sol.s[r]);
            }
            nu[j] = zu - zl;
            if zu > su {
                side[j] = 1;
            } else if zl > sl {
                side[j] = -1;
            }
        }
        if d.iter().chain(&lambda).chain(&nu).any(|v| !v.is_finite()) {
            return Err("clarabel: non-finite solution".into());
        }
        Ok((
            Step {
                d,
                lambda,
                nu,
                side,
            },
            solved,
        ))
    }

    /// `d = −B⁻¹g` when there are neither equalities nor finite bounds.
    fn unconstrained(&self) -> Result<Step, String> {
        let n = self.n;
        let neg: Vec<f64> = self.g.iter().map(|v| -v).collect();
        let d = solve_square(DMatrix::from_row_slice(n, n, self.hessian), &neg)
            .ok_or("singular Hessian approximation")?;
        Ok(Step {
            d,
            lambda: Vec::new(),
            nu: vec![0.0; n],
            side: vec![0; n],
        })
    }

    /// The solution of the equality-constrained QP with the variables of
    /// `side` held on their bounds: `d` (not yet checked against the
    /// bounds), `λ`, and `ν = −(Bd + g + Jᵀλ)` (zero on the free
    /// variables); `None` if the system is singular.
    fn equality_qp(&self, side: &[i8]) -> Option<Step> {
        let mut step = Step::default();
        self.equality_qp_into(side, &mut step, &mut Workspace::default())
            .then_some(step)
    }

    /// [`Self::equality_qp`] into `step`, with the buffers of `ws`; false
    /// if the system is singular (then `step` holds no solution).
    fn equality_qp_into(&self, side: &[i8], step: &mut Step, ws: &mut Workspace) -> bool {
        let (n, m) = (self.n, self.m);
        let d = &mut step.d;
        d.clear();
        d.resize(n, 0.0);
        for (i, di) in d.iter_mut().enumerate() {
            match side[i] {
                1 => *di = self.upper[i],
                -1 => *di = self.lower[i],
                _ => {}
            }
        }
        if d.iter().any(|v| !v.is_finite()) {
            return false;
        }
        let Workspace {
            free,
            held,
            target,
            rows,
            k,
            rhs,
            ..
        } = ws;
        free.clear();
        free.extend((0..n).filter(|&i| side[i] == 0));
        held.clear();
        held.extend((0..n).filter(|&i| side[i] != 0));
        let nf = free.len();
        // Right-hand sides of J_F d_F = −c − J_H d_H; a row that no free
        // variable reaches (a stuck arm's speed, say) is dropped when it
        // already holds and makes the system inconsistent otherwise.
        let jac_row = |r: usize| &self.jac[r * n..(r + 1) * n];
        let hessian_row = |i: usize| &self.hessian[i * n..(i + 1) * n];
        target.clear();
        target.extend((0..m).map(|r| {
            let row = jac_row(r);
            -self.c[r] - held.iter().map(|&j| row[j] * d[j]).sum::<f64>()
        }));
        let scale = max_abs(self.jac);
        rows.clear();
        for (r, t) in target.iter().enumerate() {
            let row = jac_row(r);
            let reach = free.iter().fold(0.0, |a: f64, &i| a.max(row[i].abs()));
            if reach > 1e-13 * scale {
                rows.push(r);
            } else if t.abs() > 1e-14 {
                return false;
            }
        }
        let mr = rows.len();
        if nf < mr {
            return false;
        }
        // The KKT matrix [B_FF J_RFᵀ; J_RF 0], column after column; every
        // entry is written, so the buffer's old values need no clearing.
        let size = nf + mr;
        k.resize(size * size, 0.0);
        rhs.clear();
        rhs.resize(size, 0.0);
        // (`max(1)`: with every variable held and no row the system is
        // empty, and so are these loops.)
        let (top, bottom) = k.split_at_mut(nf * size);
        for (column, &j) in top.chunks_exact_mut(size.max(1)).zip(free.iter()) {
            let (upper, lower) = column.split_at_mut(nf);
            for (v, &i) in upper.iter_mut().zip(free.iter()) {
                *v = self.hessian[i * n + j];
            }
            for (v, &r) in lower.iter_mut().zip(rows.iter()) {
                *v = jac_row(r)[j];
            }
        }
        for (column, &r) in bottom.chunks_exact_mut(size.max(1)).zip(rows.iter()) {
            let (upper, lower) = column.split_at_mut(nf);
            let row = jac_row(r);
            for (v, &i) in upper.iter_mut().zip(free.iter()) {
                *v = row[i];
            }
            lower.fill(0.0);
        }
        for (v, &i) in rhs.iter_mut().zip(free.iter()) {
            let row = hessian_row(i);
            *v = -self.g[i] - held.iter().map(|&j| row[j] * d[j]).sum::<f64>();
        }
        for (v, &r) in rhs[nf..].iter_mut().zip(rows.iter()) {
            *v = target[r];
        }
        if !lu_solve(k, size, rhs) {
            return false;
        }
        for (&x, &i) in rhs.iter().zip(free.iter()) {
            d[i] = x;
        }
        let lambda = &mut step.lambda;
        lambda.clear();
        lambda.resize(m, 0.0);
        for (&x, &r) in rhs[nf..].iter().zip(rows.iter()) {
            lambda[r] = x;
        }
        let nu = &mut step.nu;
        nu.clear();
        nu.resize(n, 0.0);
        for &i in held.iter() {
            let bd: f64 = hessian_row(i)
                .iter()
                .zip(d.iter())
                .map(|(h, d)| h * d)
                .sum();
            let jl: f64 = (0..m).map(|r| self.jac[r * n + i] * lambda[r]).sum();
            nu[i] = -(bd + self.g[i] + jl);
        }
        step.side.clear();
        step.side.extend_from_slice(side);
        true
    }

    /// The equality-constrained QP of `side`, if it is the QP's solution:
    /// its step within the bounds and its multipliers of the right sign
    /// (to `1e-12` and `1e-8` relative); the step is clipped onto the box.
    fn refine(&self, side: &[i8]) -> Option<Step> {
        let mut step = self.equality_qp(side)?;
        self.verified(&mut step).then_some(step)
    }

    /// Whether `step` satisfies the QP's KKT conditions (see [`Self::refine`]);
    /// clips its `d` onto the bounds when it does.
    fn verified(&self, step: &mut Step) -> bool {
        let n = self.n;
        let scale = 1.0 + max_abs(self.g) + max_abs(&step.nu);
        for i in 0..n {
            if step.side[i] == 0 {
                let slack = 1e-12 * (1.0 + self.upper[i].abs().min(self.lower[i].abs()));
                if step.d[i] > self.upper[i] + slack || step.d[i] < self.lower[i] - slack {
                    return false;
                }
            } else if f64::from(step.side[i]) * step.nu[i] < -1e-8 * scale {
                return false;
            }
        }
        for i in 0..n {
            step.d[i] = step.d[i].clamp(self.lower[i], self.upper[i]);
        }
        true
    }

    /// A primal-dual active-set iteration from `guess`, into `step`: free
    /// variables that leave the box are held at the bound they cross, held
    /// ones with a multiplier of the wrong sign are freed, until the set
    /// repeats. False (and no solution in `step`) if that takes more than
    /// `max_iterations` solves, or a system is singular.
    fn active_set(&self, guess: &[i8], max_iterations: usize, step: &mut Step) -> bool {
        thread_local! {
            static WORKSPACE: RefCell<Workspace> = RefCell::default();
        }
        WORKSPACE.with(|cell| match cell.try_borrow_mut() {
            Ok(mut ws) => self.active_set_with(guess, max_iterations, step, &mut ws),
            Err(_) => self.active_set_with(guess, max_iterations, step, &mut Workspace::default()),
        })
    }

    /// [`Self::active_set`] with the buffers of `ws`.
    fn active_set_with(
        &self,
        guess: &[i8],
        max_iterations: usize,
        step: &mut Step,
        ws: &mut Workspace,
    ) -> bool {
        let (mut side, mut next) = (std::mem::take(&mut ws.side), std::mem::take(&mut ws.next));
        side.clear();
        side.extend_from_slice(guess);
        let found = self.iterate_active_set(&mut side, &mut next, max_iterations, step, ws);
        (ws.side, ws.next) = (side, next);
        found
    }

    /// The iterations of [`Self::active_set`] from `side`, `next` being a
    /// buffer.
    fn iterate_active_set(
        &self,
        side: &mut Vec<i8>,
        next: &mut Vec<i8>,
        max_iterations: usize,
        step: &mut Step,
        ws: &mut Workspace,
    ) -> bool {
        for k in 0..max_iterations {
            let mut solved = self.equality_qp_into(side, step, ws);
            if !solved && k == 0 && side.iter().any(|&s| s != 0) {
                // A guess whose system is singular: start from no bounds held.
                side.fill(0);
                solved = self.equality_qp_into(side, step, ws);
            }
            if !solved {
                return false;
            }
            if self.verified(step) {
                return true;
            }
            next.clear();
            next.extend((0..self.n).map(|i| match side[i] {
                0 if step.d[i] > self.upper[i] => 1,
                0 if step.d[i] < self.lower[i] => -1,
                0 => 0,
                s if f64::from(s) * step.nu[i] < 0.0 => 0,
                s => s,
            }));
            if next == side {
                return false;
            }
            std::mem::swap(side, next);
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn opts() -> QpOptions {
        QpOptions {
            tolerance: 1e-10,
            max_iterations: 100,
            penalty: 1e3,
            active_set_iterations: 10,
        }
    }

    #[test]
    fn box_and_equality_qp_is_solved_exactly() {
        // min ½‖d‖² − d0 − 2 d1 s.t. d0 + d1 + d2 = 1, d ≤ 0.5.
        let b = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let sp = Subproblem {
            n: 3,
            m: 1,
            hessian: &b,
            g: &[-1.0, -2.0, 0.0],
            jac: &[1.0, 1.0, 1.0],
            c: &[-1.0],
            lower: &[-10.0; 3],
            upper: &[0.5; 3],
        };
        let s = sp.solve(&opts(), None).unwrap();
        // d1 is held at 0.5; d0 = 0.5 too (its free optimum is above the bound).
        assert_eq!(s.side, vec![1, 1, 0]);
        assert_eq!(s.d[1], 0.5);
        assert!((s.d[0] + s.d[1] + s.d[2] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn infeasible_linearisation_falls_back_to_elastic() {
        // d0 = 5 but |d0| ≤ 1.
        let sp = Subproblem {
            n: 1,
            m: 1,
            hessian: &[1.0],
            g: &[0.0],
            jac: &[1.0],
            c: &[-5.0],
            lower: &[-1.0],
            upper: &[1.0],
        };
        let s = sp.solve(&opts(), None).unwrap();
        assert!((s.d[0] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn a_warm_guess_is_corrected_by_active_set_changes() {
        // The QP of `box_and_equality_qp_is_solved_exactly`, guessed wrong:
        // everything free, and a bound held that should not be.
        let b = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let sp = Subproblem {
            n: 3,
            m: 1,
            hessian: &b,
            g: &[-1.0, -2.0, 0.0],
            jac: &[1.0, 1.0, 1.0],
            c: &[-1.0],
            lower: &[-10.0; 3],
            upper: &[0.5; 3],
        };
        for guess in [[0, 0, 0], [0, 0, 1], [-1, 1, 1]] {
            let mut s = Step::default();
            assert!(sp.active_set(&guess, 10, &mut s));
            assert_eq!(s.side, vec![1, 1, 0], "from {guess:?}");
            assert_eq!((s.d[0], s.d[1]), (0.5, 0.5));
            assert!(s.d[2].abs() < 1e-15);
            assert!(s.nu[0] > 0.0 && s.nu[1] > 0.0);
        }
    }

    #[test]
    fn a_constraint_row_no_free_variable_reaches_is_dropped_when_it_holds() {
        // Row 2 (a stuck arm's speed, say) is all zeros with c = 0.
        let b = [2.0, 0.0, 0.0, 2.0];
        let sp = Subproblem {
            n: 2,
            m: 2,
            hessian: &b,
            g: &[0.0, 0.0],
            jac: &[1.0, 1.0, 0.0, 0.0],
            c: &[-1.0, 0.0],
            lower: &[-5.0; 2],
            upper: &[5.0; 2],
        };
        let s = sp.solve(&opts(), Some(&[0, 0])).unwrap();
        assert!((s.d[0] - 0.5).abs() < 1e-15 && (s.d[1] - 0.5).abs() < 1e-15);
        assert_eq!(s.lambda[1], 0.0);
        // With c ≠ 0 on that row the linearisation is infeasible.
        let bad = Subproblem {
            c: &[-1.0, 0.3],
            ..sp
        };
        assert!(bad.equality_qp(&[0, 0]).is_none());
    }
}
