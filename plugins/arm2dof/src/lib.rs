//! A planar two-link arm (shoulder and elbow in the horizontal plane, no
//! gravity), each joint driven through its own gear by the paper's motor,
//! with the paper's stick-slip friction (eq. 3) on both joints.
//!
//! With `a = J_r1 + I1 + I2 + m1 l_c1² + m2 (l1² + l_c2²)`, `b = m2 l1 l_c2`,
//! `d = I2 + m2 l_c2²`, `e = J_r2 + I2 + m2 l_c2²` (q2 relative to link 1):
//!
//! ```text
//! M(q) = [[a + 2b cos q2, d + b cos q2], [d + b cos q2, e]]
//! c(q, q̇) = [−b sin q2 (2 q̇1 q̇2 + q̇2²), b sin q2 q̇1²]
//! M(q) q̈ + c(q, q̇) = τ_m − τ_f,   τ_m,i = gain_i u_i − damping_i q̇_i
//! ```
//!
//! A slipping joint has `τ_f,i = sign(q̇_i)(μc,i + μt,i |τ_m,i|) + μv,i q̇_i`;
//! a joint at zero speed stays stuck while the friction torque that keeps
//! `q̈_i = 0` (given the other joint's motion) is within `μc,i + μt,i
//! |τ_m,i|` (a tie sticks). As M is positive definite exactly one
//! combination of stuck and breaking-away joints is consistent; it is found
//! by checking all of them.
//!
//! There is no closed form: the dynamics are integrated between events by
//! `equifinal-ode` (Dormand–Prince 5(4), tolerance 1e-12). The events are a
//! slipping joint's speed reaching zero, a stuck joint's holding torque
//! reaching its breakaway limit, a motor torque changing sign (voltage
//! drive), and the ends of the command's pieces; at each the mode is solved
//! again. Derivatives come from dual numbers seeded per piece on the state
//! and the piece's two commands, with the integrator's event-time
//! corrections, chained across pieces.
#![warn(missing_docs)]

mod model;
mod simulate;

pub use model::{Forces, Friction, JointMode, Model};
pub use simulate::{MAX_EVENTS, RUNAWAY_FACTOR, TOLERANCE};

use equifinal_core::{
    Actuator, Joint, Joints, MotorConstants, Outcome, OutcomeGradient, Parameter, Plant, Signal,
    SimError, State, Task, ValidationError,
};
use serde::{Deserialize, Serialize};

/// The planar two-link arm. Defaults: links of 0.4 m and 0.3 m, 1.0 kg and
/// 0.5 kg; joint 1's friction the paper's Table I, joint 2's lighter; the
/// paper's motor (kt = 0.0267 N·m/A, n = 54) on each joint. Parameter names
/// (for studies) are the field names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Arm2Dof {
    /// Coulomb friction μc of the shoulder, N·m (default `0.19`).
    pub coulomb_friction_1: f64,
    /// Viscous friction μv of the shoulder, N·m·s/rad (default `-0.05`).
    pub viscous_friction_1: f64,
    /// Torque-dependent friction μt of the shoulder (default `0.22`).
    pub torque_friction_1: f64,
    /// Coulomb friction μc of the elbow, N·m (default `0.10`).
    pub coulomb_friction_2: f64,
    /// Viscous friction μv of the elbow, N·m·s/rad (default `-0.03`).
    pub viscous_friction_2: f64,
    /// Torque-dependent friction μt of the elbow (default `0.22`).
    pub torque_friction_2: f64,
    /// Mass of link 1 m1, kg (default `1.0`).
    pub mass_1: f64,
    /// Mass of link 2 m2, kg (default `0.5`).
    pub mass_2: f64,
    /// Length of link 1 l1, m (default `0.4`).
    pub length_1: f64,
    /// Distance from the shoulder to link 1's centre of mass l_c1, m (default `0.2`).
    pub com_1: f64,
    /// Inertia of link 1 about its centre of mass I1, kg·m² (default `0.0133`).
    pub link_inertia_1: f64,
    /// Length of link 2 l2, m (default `0.3`; it places the tip only, so it
    /// may not vary).
    pub length_2: f64,
    /// Distance from the elbow to link 2's centre of mass l_c2, m (default `0.15`).
    pub com_2: f64,
    /// Inertia of link 2 about its centre of mass I2, kg·m² (default `0.00375`).
    pub link_inertia_2: f64,
    /// Rotor and gear inertia reflected to the shoulder J_r1, kg·m² (default `0.03`).
    pub rotor_inertia_1: f64,
    /// Rotor and gear inertia reflected to the elbow J_r2, kg·m² (default `0.03`).
    pub rotor_inertia_2: f64,
    /// Motor torque constant kt of both motors, N·m/A (default `0.0267`).
    pub torque_constant: f64,
    /// Gear ratio of the shoulder n1 (default `54`; not varied).
    pub gear_ratio_1: f64,
    /// Gear ratio of the elbow n2 (default `54`; not varied).
    pub gear_ratio_2: f64,
}

impl Default for Arm2Dof {
    fn default() -> Self {
        Arm2Dof {
            coulomb_friction_1: 0.19,
            viscous_friction_1: -0.05,
            torque_friction_1: 0.22,
            coulomb_friction_2: 0.10,
            viscous_friction_2: -0.03,
            torque_friction_2: 0.22,
            mass_1: 1.0,
            mass_2: 0.5,
            length_1: 0.4,
            com_1: 0.2,
            link_inertia_1: 0.0133,
            length_2: 0.3,
            com_2: 0.15,
            link_inertia_2: 0.00375,
            rotor_inertia_1: 0.03,
            rotor_inertia_2: 0.03,
            torque_constant: 0.0267,
            gear_ratio_1: 54.0,
            gear_ratio_2: 54.0,
        }
    }
}

/// `(name, symbol, unit, may vary)` of each parameter, in the order of `values`.
const PARAMETERS: [(&str, &str, &str, bool); 19] = [
    ("coulomb_friction_1", "μc1", "N·m", true),
    ("viscous_friction_1", "μv1", "N·m·s/rad", true),
    ("torque_friction_1", "μt1", "1", true),
    ("coulomb_friction_2", "μc2", "N·m", true),
    ("viscous_friction_2", "μv2", "N·m·s/rad", true),
    ("torque_friction_2", "μt2", "1", true),
    ("mass_1", "m1", "kg", true),
    ("mass_2", "m2", "kg", true),
    ("length_1", "l1", "m", true),
    ("com_1", "lc1", "m", true),
    ("link_inertia_1", "I1", "kg·m²", true),
    ("length_2", "l2", "m", false),
    ("com_2", "lc2", "m", true),
    ("link_inertia_2", "I2", "kg·m²", true),
    ("rotor_inertia_1", "Jr1", "kg·m²", true),
    ("rotor_inertia_2", "Jr2", "kg·m²", true),
    ("torque_constant", "kt", "N·m/A", true),
    ("gear_ratio_1", "n1", "1", false),
    ("gear_ratio_2", "n2", "1", false),
];

mod index {
    pub const MU_C: [usize; 2] = [0, 3];
    pub const MU_V: [usize; 2] = [1, 4];
    pub const MU_T: [usize; 2] = [2, 5];
    pub const M1: usize = 6;
    pub const M2: usize = 7;
    pub const L1: usize = 8;
    pub const LC1: usize = 9;
    pub const I1: usize = 10;
    pub const LC2: usize = 12;
    pub const I2: usize = 13;
    pub const JR1: usize = 14;
    pub const JR2: usize = 15;
    pub const KT: usize = 16;
    pub const N: [usize; 2] = [17, 18];
}

impl Arm2Dof {
    /// The parameter values in the order of [`Plant::parameters`].
    pub fn values(&self) -> [f64; 19] {
        [
            self.coulomb_friction_1,
            self.viscous_friction_1,
            self.torque_friction_1,
            self.coulomb_friction_2,
            self.viscous_friction_2,
            self.torque_friction_2,
            self.mass_1,
            self.mass_2,
            self.length_1,
            self.com_1,
            self.link_inertia_1,
            self.length_2,
            self.com_2,
            self.link_inertia_2,
            self.rotor_inertia_1,
            self.rotor_inertia_2,
            self.torque_constant,
            self.gear_ratio_1,
            self.gear_ratio_2,
        ]
    }

    /// The default task of this arm: from (0, 0) to (1.0, 0.5) rad in 1 s.
    pub fn default_task() -> Task {
        Task {
            start: [0.0, 0.0].into(),
            goal: [1.0, 0.5].into(),
            ..Task::default()
        }
    }

    /// The model for parameter `values` and this actuator's torque laws.
    pub fn model(values: &[f64], actuator: &dyn Actuator) -> Result<Model, SimError> {
        use index::*;
        if values.len() != PARAMETERS.len() {
            return Err(SimError::InvalidParameter(format!(
                "the two-link arm has {} parameters, got {} values",
                PARAMETERS.len(),
                values.len()
            )));
        }
        check_values(values)?;
        let v = |i: usize| values[i];
        let motor = |j: usize| MotorConstants {
            torque_constant: v(KT),
            gear_ratio: v(N[j]),
        };
        let (m2, l1, lc2) = (v(M2), v(L1), v(LC2));
        Ok(Model {
            a: v(JR1) + v(I1) + v(I2) + v(M1) * v(LC1).powi(2) + m2 * (l1 * l1 + lc2 * lc2),
            b: m2 * l1 * lc2,
            d: v(I2) + m2 * lc2 * lc2,
            e: v(JR2) + v(I2) + m2 * lc2 * lc2,
            friction: [0, 1].map(|j| Friction {
                coulomb: v(MU_C[j]),
                viscous: v(MU_V[j]),
                torque: v(MU_T[j]),
            }),
            stroke: [0, 1].map(|j| actuator.torque_law(&motor(j))),
            runout: [0, 1].map(|j| actuator.runout_torque_law(&motor(j))),
        })
    }
}

fn check_values(values: &[f64]) -> Result<(), ValidationError> {
    use index::*;
    for ((name, ..), v) in PARAMETERS.iter().zip(values) {
        if !v.is_finite() {
            return Err(ValidationError::new(*name, format!("{v} must be finite")));
        }
    }
    let positive = [M1, M2, L1, LC1, LC2, KT, N[0], N[1], 11];
    for i in positive {
        if values[i] <= 0.0 {
            return Err(ValidationError::new(
                PARAMETERS[i].0,
                format!("{} must be > 0", values[i]),
            ));
        }
    }
    for i in [I1, I2, JR1, JR2].into_iter().chain(MU_C) {
        if values[i] < 0.0 {
            return Err(ValidationError::new(
                PARAMETERS[i].0,
                format!("{} must be ≥ 0", values[i]),
            ));
        }
    }
    for i in MU_T {
        if !(0.0..1.0).contains(&values[i]) {
            return Err(ValidationError::new(
                PARAMETERS[i].0,
                format!("{} must be in [0, 1)", values[i]),
            ));
        }
    }
    // With positive masses and centre distances M is positive definite:
    // det M ≥ (I2 + m2 lc2²)(I1 + m1 lc1² + m2 l1²) − b² > 0.
    Ok(())
}

equifinal_core::register!(plant "arm2dof");

#[typetag::serde(name = "arm2dof")]
impl Plant for Arm2Dof {
    fn joints(&self) -> Vec<Joint> {
        vec![Joint::new("shoulder", "rad"), Joint::new("elbow", "rad")]
    }

    /// Per joint `(μc + μt·|T|)/|μv|` at the joint's motor torque `T`:
    /// faster, the joint's friction (both μv are negative, as the one-joint
    /// arm's) pushes it along.
    fn trusted_speed(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        runout: bool,
        command: &[f64],
        speed: &[f64],
    ) -> Option<Joints> {
        use index::*;
        let m = Self::model(values, actuator).ok()?;
        let laws = if runout { m.runout } else { m.stroke };
        let v: Vec<f64> = (0..2)
            .map(|j| {
                Some(equifinal_core::friction_turn_speed(
                    *values.get(MU_C[j])?,
                    *values.get(MU_V[j])?,
                    *values.get(MU_T[j])?,
                    laws[j].torque(*command.get(j)?, *speed.get(j)?),
                ))
            })
            .collect::<Option<_>>()?;
        v.iter().any(|x| x.is_finite()).then(|| Joints::from(v))
    }

    /// By energy: friction and back-EMF only take energy, the Coriolis
    /// forces do no work, so `dK/dt ≤ G·|q̇|` with `G = limit·|gain|` and
    /// `K = ½ q̇ᵀM q̇ ≥ ½ λ|q̇|²`, which gives `|q̇| ≤ G t/λ` and a travel of
    /// at most `G t_f²/(2λ)` on either joint; `λ ≥ det M/tr M` at the worst
    /// `cos q2 = ±1` bounds M's smallest eigenvalue from below.
    fn travel_bound(&self, values: &[f64], actuator: &dyn Actuator, task: &Task) -> Option<Joints> {
        let m = Self::model(values, actuator).ok()?;
        let g = actuator.limit() * m.stroke[0].gain.hypot(m.stroke[1].gain);
        let det = |c: f64| (m.a + 2.0 * m.b * c) * m.e - (m.d + m.b * c).powi(2);
        let tr = |c: f64| m.a + 2.0 * m.b * c + m.e;
        let lambda = det(-1.0).min(det(1.0)) / tr(-1.0).max(tr(1.0));
        let t = task.stroke_time;
        let bound = g * t * t / (2.0 * lambda);
        (bound.is_finite() && bound > 0.0).then(|| Joints::from_slice(&[bound, bound]))
    }

    fn parameters(&self) -> Vec<Parameter> {
        PARAMETERS
            .iter()
            .zip(self.values())
            .map(|(&(name, symbol, unit, may_vary), nominal)| {
                Parameter::new(name, symbol, nominal, unit, may_vary)
            })
            .collect()
    }

    fn simulate(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Outcome, SimError> {
        simulate::check_signal(signal)?;
        let model = Self::model(values, actuator)?;
        simulate::outcome(&model, signal, task)
    }

    fn simulate_with_gradient(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(Outcome, OutcomeGradient)>, SimError> {
        simulate::check_signal(signal)?;
        let model = Self::model(values, actuator)?;
        simulate::outcome_with_gradient(&model, signal, task).map(Some)
    }

    fn sample(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
        times: &[f64],
    ) -> Result<Vec<State>, SimError> {
        simulate::check_signal(signal)?;
        let model = Self::model(values, actuator)?;
        simulate::sample(&model, signal, task, times)
    }

    /// Exact, by dual numbers through every phase, event and the run-out.
    fn rest_position_by_start(
        &self,
        values: &[f64],
        actuator: &dyn Actuator,
        signal: &Signal,
        task: &Task,
    ) -> Result<Option<(Outcome, Vec<f64>)>, SimError> {
        simulate::check_signal(signal)?;
        let model = Self::model(values, actuator)?;
        simulate::outcome_by_start(&model, signal, task).map(Some)
    }

    fn validate(&self) -> Result<(), ValidationError> {
        check_values(&self.values())
    }
}

#[cfg(test)]
mod travel_bound_tests {
    use super::*;

    #[test]
    fn the_travel_bound_is_finite_and_above_what_the_recipes_ask() {
        let arm = Arm2Dof::default();
        let values: Vec<f64> = arm.parameters().iter().map(|p| p.nominal).collect();
        let b = arm
            .travel_bound(
                &values,
                &equifinal_core::Current::default(),
                &Task::default(),
            )
            .expect("a bound");
        assert!(b[0].is_finite() && b[0] > 1.0 && b[0] < 1e3, "{b:?}");
    }
}

#[cfg(test)]
mod rest_by_start_tests {
    use super::*;

    /// The exact derivatives of the rest positions by the start positions
    /// match central differences (h = 1e-5 rad), and the shoulder's column
    /// is exactly (1, 0): the horizontal arm's dynamics do not depend on
    /// the shoulder angle.
    #[test]
    fn rest_by_start_matches_central_differences() {
        let arm = Arm2Dof::default();
        let drive = equifinal_core::Current::default();
        let task = Task {
            start: Joints::from([0.0, -0.25]),
            goal: Joints::from([1.0, 0.25]),
            ..Task::default()
        };
        let s1 = Signal::piecewise_constant(1.0, &[1.2, 0.8, -0.2, -0.9, 0.1]);
        let s2 = Signal::piecewise_constant(1.0, &[0.6, 0.5, -0.1, -0.4, 0.05]);
        let signal = Signal::stack(&[s1, s2], Joints::from([0.0, 0.0]));
        for mass in [1.0, 1.2] {
            let mut values: Vec<f64> = arm.parameters().iter().map(|p| p.nominal).collect();
            let i = arm
                .parameters()
                .iter()
                .position(|p| p.name == "mass_2")
                .unwrap();
            values[i] *= mass;
            let rest = |start: [f64; 2]| {
                let t = Task {
                    start: Joints::from(start),
                    ..task.clone()
                };
                let o = arm.simulate(&values, &drive, &signal, &t).unwrap();
                [o.rest_position[0], o.rest_position[1]]
            };
            let (o, d) = arm
                .rest_position_by_start(&values, &drive, &signal, &task)
                .unwrap()
                .unwrap();
            assert_eq!(o, arm.simulate(&values, &drive, &signal, &task).unwrap());
            let h = 1e-5;
            for k in 0..2 {
                let (mut up, mut dn) = ([0.0, -0.25], [0.0, -0.25]);
                up[k] += h;
                dn[k] -= h;
                let (ru, rd) = (rest(up), rest(dn));
                for j in 0..2 {
                    let fd = (ru[j] - rd[j]) / (2.0 * h);
                    let exact = d[j * 2 + k];
                    assert!(
                        (exact - fd).abs() < 1e-5 * (1.0 + fd.abs()),
                        "mass_2 × {mass}: ∂rest_{j}/∂start_{k} exact {exact} vs differences {fd}"
                    );
                }
            }
            assert_eq!((d[0], d[2]), (1.0, 0.0), "{d:?}");
        }
    }
}
