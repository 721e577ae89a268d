//! The arm's dynamics in each stick/slip mode, and the choice of mode.

use equifinal_core::TorqueLaw;
use equifinal_core::autodiff::Real;

/// What one joint is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JointMode {
    /// At zero speed, held by static friction (`q̇ = q̈ = 0`).
    Stuck,
    /// Slipping in direction `+1` or `−1`: kinetic friction opposes it.
    Slip(i8),
}

/// Friction of one joint, the paper's law (eq. 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// Coulomb friction μc, N·m.
    pub coulomb: f64,
    /// Viscous friction μv, N·m·s/rad.
    pub viscous: f64,
    /// Torque-dependent friction μt (fraction of |τ_m|).
    pub torque: f64,
}

/// The arm with one set of parameter values and the drive's torque laws.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// `M11 = a + 2b cos q2`.
    pub a: f64,
    /// Coupling `b = m2 l1 l_c2`.
    pub b: f64,
    /// `M12 = d + b cos q2`.
    pub d: f64,
    /// `M22 = e`.
    pub e: f64,
    /// Friction of each joint.
    pub friction: [Friction; 2],
    /// Torque law of each joint during the stroke.
    pub stroke: [TorqueLaw; 2],
    /// Torque law of each joint during the run-out.
    pub runout: [TorqueLaw; 2],
}

/// Accelerations and friction torques in one mode.
#[derive(Debug, Clone, Copy)]
pub struct Forces<S> {
    /// `q̈` (zero for a stuck joint).
    pub acc: [S; 2],
    /// The friction torque a stuck joint needs to stay stuck (zero for a
    /// slipping joint).
    pub hold: [S; 2],
    /// Breakaway limit `μc + μt |τ_m|` of each joint.
    pub limit: [S; 2],
    /// Motor torque `τ_m` of each joint.
    pub torque: [S; 2],
    /// The stiffness of each joint's acceleration: the torque per unit
    /// acceleration of that joint with the other in this mode (a Schur
    /// complement of M when the other slips, `M_ii` when it is stuck).
    pub stiffness: [f64; 2],
}

impl Model {
    /// Accelerations and holding torques in `mode` at state `y = (q1, q2,
    /// q̇1, q̇2)` with commands `u` under torque laws `law`.
    #[inline(always)]
    pub fn forces<S: Real>(
        &self,
        law: &[TorqueLaw; 2],
        y: &[S; 4],
        u: &[S; 2],
        mode: [JointMode; 2],
    ) -> Forces<S> {
        let (s2, c2) = y[1].sin_cos();
        let m11 = c2 * (2.0 * self.b) + self.a;
        let m12 = c2 * self.b + self.d;
        let m22 = self.e;
        let (w1, w2) = (y[2], y[3]);
        let bs = s2 * self.b;
        let cor = [-(bs * (w1 * w2 * 2.0 + w2 * w2)), bs * w1 * w1];
        // Built element by element: `[0, 1].map(…)` over dual numbers
        // compiles to a loop with copies that showed in profiles.
        let torque_of = |i: usize| u[i] * law[i].gain - y[2 + i] * law[i].damping;
        let torque = [torque_of(0), torque_of(1)];
        let limit_of = |i: usize| {
            let f = &self.friction[i];
            torque[i].abs() * f.torque + f.coulomb
        };
        let limit = [limit_of(0), limit_of(1)];
        // Net torque on a slipping joint: motor − Coriolis − kinetic friction.
        let net = |i: usize, s: i8| {
            let f = &self.friction[i];
            torque[i] - cor[i] - limit[i] * f64::from(s) - y[2 + i] * f.viscous
        };
        let zero = S::cst(0.0);
        let (m11v, m12v) = (m11.re(), m12.re());
        let det = m11v * m22 - m12v * m12v;
        match mode {
            [JointMode::Slip(s1), JointMode::Slip(s2)] => {
                let (r1, r2) = (net(0, s1), net(1, s2));
                let det = m11 * m22 - m12 * m12;
                Forces {
                    acc: [(r1 * m22 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det],
                    hold: [zero; 2],
                    limit,
                    torque,
                    stiffness: [det.re() / m22, det.re() / m11v],
                }
            }
            [JointMode::Stuck, JointMode::Slip(s2)] => {
                let a2 = net(1, s2) / m22;
                Forces {
                    acc: [zero, a2],
                    hold: [torque[0] - cor[0] - m12 * a2, zero],
                    limit,
                    torque,
                    stiffness: [det / m22, m22],
                }
            }
            [JointMode::Slip(s1), JointMode::Stuck] => {
                let a1 = net(0, s1) / m11;
                Forces {
                    acc: [a1, zero],
                    hold: [zero, torque[1] - cor[1] - m12 * a1],
                    limit,
                    torque,
                    stiffness: [m11v, det / m11v],
                }
            }
            [JointMode::Stuck, JointMode::Stuck] => Forces {
                acc: [zero; 2],
                hold: [torque[0] - cor[0], torque[1] - cor[1]],
                limit,
                torque,
                stiffness: [m11v, m22],
            },
        }
    }

    /// `(q̇1, q̇2, q̈1, q̈2)` in `mode`: a stuck joint neither moves nor accelerates.
    #[inline(always)]
    pub fn rhs<S: Real>(
        &self,
        law: &[TorqueLaw; 2],
        y: &[S; 4],
        u: &[S; 2],
        mode: [JointMode; 2],
    ) -> [S; 4] {
        let f = self.forces(law, y, u, mode);
        let zero = S::cst(0.0);
        let v = |i: usize| match mode[i] {
            JointMode::Stuck => zero,
            JointMode::Slip(_) => y[2 + i],
        };
        [v(0), v(1), f.acc[0], f.acc[1]]
    }

    /// Kinetic energy `½ q̇ᵀ M(q) q̇`.
    pub fn kinetic_energy(&self, y: &[f64; 4]) -> f64 {
        let c2 = y[1].cos();
        let (m11, m12, m22) = (self.a + 2.0 * self.b * c2, self.d + self.b * c2, self.e);
        let (w1, w2) = (y[2], y[3]);
        0.5 * (m11 * w1 * w1 + 2.0 * m12 * w1 * w2 + m22 * w2 * w2)
    }

    /// How far `mode` is from consistent at `y`, in N·m per joint (≤ 0 for
    /// a stuck joint within its limit, < 0 for a joint breaking away in its
    /// direction; joints moving at non-zero speed are 0 if the mode's
    /// direction is theirs).
    pub fn violations(
        &self,
        law: &[TorqueLaw; 2],
        y: &[f64; 4],
        u: &[f64; 2],
        mode: [JointMode; 2],
    ) -> [f64; 2] {
        let f = self.forces(law, y, u, mode);
        [0, 1].map(|i| match mode[i] {
            JointMode::Stuck if y[2 + i] != 0.0 => f64::INFINITY,
            JointMode::Stuck => f.hold[i].abs() - f.limit[i],
            JointMode::Slip(s) if y[2 + i] != 0.0 => {
                if (y[2 + i] > 0.0) == (s > 0) {
                    -1.0
                } else {
                    f64::INFINITY
                }
            }
            JointMode::Slip(s) => -f64::from(s) * f.acc[i] * f.stiffness[i],
        })
    }

    /// Whether `mode` is consistent at `y`: stuck joints within their
    /// limits (a tie sticks), breaking-away joints accelerating their way.
    pub fn consistent(
        &self,
        law: &[TorqueLaw; 2],
        y: &[f64; 4],
        u: &[f64; 2],
        mode: [JointMode; 2],
    ) -> bool {
        let v = self.violations(law, y, u, mode);
        (0..2).all(|i| match mode[i] {
            JointMode::Stuck => v[i] <= 0.0,
            JointMode::Slip(_) => v[i] < 0.0,
        })
    }

    /// The modes a state could be in: joints at zero speed may stick or
    /// break away either way; moving joints slip their way.
    pub fn candidates(y: &[f64; 4]) -> impl Iterator<Item = [JointMode; 2]> {
        let options = |w: f64| -> &'static [JointMode] {
            const AT_ZERO: [JointMode; 3] =
                [JointMode::Stuck, JointMode::Slip(1), JointMode::Slip(-1)];
            if w == 0.0 {
                &AT_ZERO
            } else if w > 0.0 {
                &AT_ZERO[1..2]
            } else {
                &AT_ZERO[2..3]
            }
        };
        let (a, b) = (options(y[2]), options(y[3]));
        a.iter()
            .flat_map(move |&m1| b.iter().map(move |&m2| [m1, m2]))
    }

    /// The mode at `y`: the consistent one (unique, as M is positive
    /// definite); if rounding leaves none or several, the least violated.
    /// `breaking` names a joint whose breakaway event has just fired: it
    /// slips, in the direction of its holding torque.
    pub fn mode(
        &self,
        law: &[TorqueLaw; 2],
        y: &[f64; 4],
        u: &[f64; 2],
        breaking: Option<usize>,
    ) -> [JointMode; 2] {
        let mut best = None;
        let mut best_score = f64::INFINITY;
        for mode in Self::candidates(y) {
            if let Some(i) = breaking
                && mode[i] == JointMode::Stuck
            {
                continue;
            }
            if breaking.is_none() && self.consistent(law, y, u, mode) {
                return mode;
            }
            let v = self.violations(law, y, u, mode);
            let score = v[0].max(0.0) + v[1].max(0.0);
            if score < best_score || best.is_none() {
                best = Some(mode);
                best_score = score;
            }
        }
        best.expect("at least one candidate mode")
    }
}
