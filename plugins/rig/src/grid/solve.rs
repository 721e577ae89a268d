//! The grid of profiles: for each first set point, Newton on the exact
//! simulator for the two others so that the nominal motion ends at the goal
//! at rest.

use equifinal_core::{
    Control, Direction, Nlp, NlpError, Problem, ProblemNlp, Rms, Solver, Unlimited,
};
use serde::{Deserialize, Serialize};

use crate::grid::Table4Error;
use crate::grid::recipe::{Span, Table4};

/// One grid value and what the solve found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridProfile {
    /// Index in the grid (0-based, increasing first set point).
    pub index: usize,
    /// The first set point, A.
    pub first: f64,
    /// The three set points, A, if a solution within the current limit was found.
    pub profile: Option<Vec<f64>>,
    /// True end-of-stroke residuals of the nominal model at `profile`:
    /// `[θ(t_f) − goal (rad), ω(t_f) (rad/s)]`.
    pub residuals: Option<[f64; 2]>,
    /// Newton iterations of the accepted start.
    pub iterations: usize,
    /// Distinct solutions within the current limit found from all starts
    /// (more than one: the one nearest the neighbour's is kept).
    pub solutions: usize,
    /// Distinct converged solutions beyond the current limit.
    pub beyond_limit: usize,
    /// Why there is no profile, if there is none.
    pub note: String,
}

/// A converged Newton run.
#[derive(Debug, Clone)]
struct Root {
    x: [f64; 2],
    iterations: usize,
}

/// The nominal constraints with the first set point fixed at `u1`: the
/// system in `(u2, u3)` that the recipe's solver solves (its objective is
/// zero), inside ±`box_` A.
struct FixedFirst<'a> {
    nlp: ProblemNlp<'a>,
    u1: f64,
    box_: f64,
}

impl Nlp for FixedFirst<'_> {
    fn dim(&self) -> usize {
        2
    }
    fn constraint_count(&self) -> usize {
        2
    }
    fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        (vec![-self.box_; 2], vec![self.box_; 2])
    }
    fn eval(&self, z: &[f64], c: &mut [f64]) -> Result<f64, NlpError> {
        self.nlp.eval(&[self.u1, z[0], z[1]], c)?;
        Ok(0.0)
    }
    fn eval_with_gradient(
        &self,
        z: &[f64],
        c: &mut [f64],
        grad: &mut [f64],
        jacobian: &mut [f64],
    ) -> Result<f64, NlpError> {
        let (mut g, mut j) = ([0.0; 3], [0.0; 6]);
        self.nlp
            .eval_with_gradient(&[self.u1, z[0], z[1]], c, &mut g, &mut j)?;
        grad.fill(0.0);
        jacobian.copy_from_slice(&[j[1], j[2], j[4], j[5]]);
        Ok(0.0)
    }
}

/// The grid: its range, how it was found, and every grid value's profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// How the range was used.
    pub span: Span,
    /// The range asked for, A.
    pub asked: (f64, f64),
    /// With `span = feasible`: how many of the scan's `points` values over
    /// `asked` had no solution within the current limit.
    pub scan_infeasible: Option<usize>,
    /// The range of the grid, A.
    pub range: (f64, f64),
    /// One entry per grid value, in increasing first set point.
    pub profiles: Vec<GridProfile>,
}

impl Grid {
    /// The profiles that were found, with their grid entries.
    pub fn feasible(&self) -> impl Iterator<Item = (&GridProfile, &[f64])> {
        self.profiles
            .iter()
            .filter_map(|p| p.profile.as_deref().map(|z| (p, z)))
    }

    /// How many grid values have no profile.
    pub fn infeasible(&self) -> usize {
        self.profiles.iter().filter(|p| p.profile.is_none()).count()
    }
}

/// `n` equally spaced values from `lo` to `hi`, ends included.
pub(crate) fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|k| {
            if n == 1 {
                lo
            } else if k + 1 == n {
                hi
            } else {
                lo + (hi - lo) * k as f64 / (n - 1) as f64
            }
        })
        .collect()
}

/// The grid's nominal solves for one recipe: the nominal problem, the
/// recipe's solver, the coarse starts and the control every solve reports to.
struct GridSolve<'a> {
    recipe: Table4<'a>,
    problem: Problem,
    coarse: Vec<[f64; 2]>,
    control: &'a dyn Control,
}

impl<'a> GridSolve<'a> {
    fn new(recipe: Table4<'a>, control: &'a dyn Control) -> Result<Self, Table4Error> {
        let limit = recipe.limit();
        let k = recipe.study.starts_per_axis;
        let axis = linspace(-limit, limit, k);
        let coarse = if k == 1 {
            vec![[0.0, 0.0]]
        } else {
            axis.iter()
                .flat_map(|&a| axis.iter().map(move |&b| [a, b]))
                .collect()
        };
        Ok(GridSolve {
            recipe,
            problem: nominal_problem(recipe)?,
            coarse,
            control,
        })
    }

    fn solver(&self) -> &dyn Solver {
        &*self.recipe.loaded.recipe.solver
    }

    /// The recipe's solver on the nominal constraints at `u1` from `start`;
    /// a root if it converged.
    fn newton(&self, u1: f64, start: [f64; 2]) -> Option<Root> {
        let nlp = FixedFirst {
            nlp: self.problem.nlp(Direction::Minimise),
            u1,
            box_: 3.0 * self.recipe.limit(),
        };
        let r = self.solver().solve(&nlp, &start, 0, self.control);
        r.converged().then(|| Root {
            x: [r.z[0], r.z[1]],
            iterations: r.iterations,
        })
    }

    fn within(&self, r: &Root) -> bool {
        r.x.iter().all(|v| v.abs() <= self.recipe.limit())
    }

    /// The true end-of-stroke residuals at `z`, if feasible.
    fn feasible(&self, z: &[f64]) -> Option<[f64; 2]> {
        let e = self.problem.evaluate(z).ok()?;
        let s = e.stroke_residuals(self.problem.task());
        let s = [s[0], s[1]];
        (s[0].abs().max(s[1].abs()) <= self.recipe.study.feasibility_tolerance).then_some(s)
    }

    /// Whether first set point `u1` has a feasible solution from `start`
    /// alone (the bisection's test), and that solution.
    fn quick(&self, u1: f64, start: [f64; 2]) -> Option<[f64; 2]> {
        let r = self.newton(u1, start)?;
        (self.within(&r) && self.feasible(&[u1, r.x[0], r.x[1]]).is_some()).then_some(r.x)
    }

    /// Every start at `u1`; the kept solution is the nearest to `previous`.
    fn solve(&self, index: usize, u1: f64, previous: Option<[f64; 2]>) -> GridProfile {
        let limit = self.recipe.limit();
        let mut roots: Vec<Root> = Vec::new();
        for start in previous.iter().chain(self.coarse.iter()) {
            if let Some(root) = self.newton(u1, *start)
                && !roots
                    .iter()
                    .any(|q| (q.x[0] - root.x[0]).abs().max((q.x[1] - root.x[1]).abs()) < 1e-7)
            {
                roots.push(root);
            }
        }
        let beyond_limit = roots.iter().filter(|r| !self.within(r)).count();
        let mut feasible: Vec<(Root, [f64; 2])> = roots
            .into_iter()
            .filter(|r| self.within(r))
            .filter_map(|r| {
                let s = self.feasible(&[u1, r.x[0], r.x[1]])?;
                Some((r, s))
            })
            .collect();
        let solutions = feasible.len();
        let key = |r: &Root| match previous {
            Some(p) => (r.x[0] - p[0]).hypot(r.x[1] - p[1]),
            None => r.x[0].abs().max(r.x[1].abs()),
        };
        feasible.sort_by(|a, b| key(&a.0).total_cmp(&key(&b.0)));
        match feasible.into_iter().next() {
            Some((root, s)) => GridProfile {
                index,
                first: u1,
                profile: Some(vec![u1, root.x[0], root.x[1]]),
                residuals: Some(s),
                iterations: root.iterations,
                solutions,
                beyond_limit,
                note: String::new(),
            },
            None => GridProfile {
                index,
                first: u1,
                profile: None,
                residuals: None,
                iterations: 0,
                solutions: 0,
                beyond_limit,
                note: if beyond_limit > 0 {
                    format!(
                        "the nominal constraints need a set point beyond ±{limit} A ({beyond_limit} solution(s) found there)"
                    )
                } else {
                    format!("no solution found within ±{limit} A")
                },
            },
        }
    }

    /// Solves every value of `firsts`, continuing from each solution to the next.
    fn sweep(&self, firsts: &[f64]) -> Vec<GridProfile> {
        let mut previous: Option<[f64; 2]> = None;
        firsts
            .iter()
            .enumerate()
            .map(|(i, &u1)| {
                let p = self.solve(i, u1, previous);
                previous = p.profile.as_ref().map(|z| [z[1], z[2]]);
                p
            })
            .collect()
    }

    /// Bisection between a feasible `inside` (with its solution) and an
    /// infeasible `outside` first set point: the feasible end, to 1e-10 A.
    fn edge(&self, mut inside: f64, mut solution: [f64; 2], mut outside: f64) -> f64 {
        while (inside - outside).abs() > 1e-10 {
            let mid = 0.5 * (inside + outside);
            match self.quick(mid, solution) {
                Some(x) => {
                    inside = mid;
                    solution = x;
                }
                None => outside = mid,
            }
        }
        inside
    }
}

/// The grid of profiles: at each first set point, the other two set points
/// solved by Newton on the exact simulator so that the nominal motion ends
/// at the goal at rest ([`GridProfile`]); values with no solution within
/// the current limit have `profile = None`.
///
/// Starts: the neighbouring grid value's solution, then a coarse grid of
/// `starts_per_axis²` points in the current box. Every start is run, so
/// several solutions are counted; the one nearest the neighbour's is kept
/// (continuity along the grid), or, without a neighbour, the one with the
/// smallest peak current. With `span = feasible` the range is first
/// scanned and narrowed to where solutions exist (see [`Span`]).
///
/// # Errors
/// [`Table4Error::Invalid`] if the problem cannot be assembled, or if
/// `span = feasible` and no scanned value is feasible.
pub fn profiles(recipe: Table4<'_>) -> Result<Grid, Table4Error> {
    profiles_with(recipe, &Unlimited)
}

/// [`profiles`] with every solve reporting to `control` (cancellation).
///
/// # Errors
/// As [`profiles`].
pub fn profiles_with(recipe: Table4<'_>, control: &dyn Control) -> Result<Grid, Table4Error> {
    let solver = GridSolve::new(recipe, control)?;
    let g = recipe.study;
    let limit = recipe.limit();
    let asked = recipe.range();
    let scan = solver.sweep(&linspace(asked.0, asked.1, g.points));
    if g.span == Span::Range {
        return Ok(Grid {
            span: g.span,
            asked,
            scan_infeasible: None,
            range: asked,
            profiles: scan,
        });
    }
    let ok: Vec<usize> = scan
        .iter()
        .filter(|p| p.profile.is_some())
        .map(|p| p.index)
        .collect();
    let (Some(&i0), Some(&i1)) = (ok.first(), ok.last()) else {
        return Err(recipe.invalid(
            "study.span",
            format!(
                "feasible: none of the {} first set points in [{}, {}] A has a solution within ±{limit} A",
                g.points, asked.0, asked.1
            ),
        ));
    };
    let sol = |i: usize| {
        let z = scan[i].profile.as_ref().expect("feasible");
        [z[1], z[2]]
    };
    let lo = if i0 > 0 {
        solver.edge(scan[i0].first, sol(i0), scan[i0 - 1].first)
    } else {
        asked.0
    };
    let hi = if i1 + 1 < scan.len() {
        solver.edge(scan[i1].first, sol(i1), scan[i1 + 1].first)
    } else {
        asked.1
    };
    Ok(Grid {
        span: g.span,
        asked,
        scan_infeasible: Some(scan.len() - ok.len()),
        range: (lo, hi),
        profiles: solver.sweep(&linspace(lo, hi, g.points)),
    })
}

/// The profiles at the given first set points (increasing), solved as
/// [`profiles`] does, without narrowing the range: e.g. a dense model curve.
///
/// # Errors
/// [`Table4Error::Invalid`] if the problem cannot be assembled.
pub fn solve_at(
    recipe: Table4<'_>,
    firsts: &[f64],
    control: &dyn Control,
) -> Result<Vec<GridProfile>, Table4Error> {
    Ok(GridSolve::new(recipe, control)?.sweep(firsts))
}

/// The nominal problem Newton runs on (its objective's variants are
/// irrelevant here; one +10 % Coulomb variant keeps it cheap).
fn nominal_problem(recipe: Table4<'_>) -> Result<Problem, Table4Error> {
    let r = &recipe.loaded.recipe;
    Problem::new(
        r.task.clone(),
        r.plant.clone(),
        r.actuator.clone(),
        r.parameterisation.clone(),
        Box::new(Rms {
            variations: vec![0.1],
            ..Rms::default()
        }),
        &["coulomb_friction"],
    )
    .map_err(|e| recipe.invalid("plant", e.to_string()))
}
