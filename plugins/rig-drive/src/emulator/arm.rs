//! The emulated arm: paper eq. 2–3 integrated with a small fixed step, plus
//! what the model lacks (current-loop lag, I²t, backlash, encoder
//! quantisation, seeded noise).
//!
//! Deliberately independent of the exact simulator in `equifinal-arm1dof`:
//! a fixed-step Heun (RK2) integrator on ω, with the stop located inside
//! the step where ω changes sign, and eq. 3's stick/breakaway test at ω = 0
//! (a tie `|T| = μc + μt|T|` sticks).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Physical settings of the emulated arm. Defaults: the paper's Table I,
/// and documented assumptions for what the paper does not give.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Coulomb friction μc, N·m (default `0.19`).
    pub coulomb_friction: f64,
    /// Viscous friction μv, N·m·s/rad (default `-0.05`).
    pub viscous_friction: f64,
    /// Torque-dependent friction μt (default `0.22`).
    pub torque_friction: f64,
    /// Joint inertia J, kg·m² (default `0.17`).
    pub inertia: f64,
    /// Motor torque constant kt, N·m/A (default `0.0267`).
    pub torque_constant: f64,
    /// Gear ratio n (default `54`).
    pub gear_ratio: f64,
    /// Coulomb friction added by the clamped nylon sleeve (paper Table III:
    /// 0, 0.03 or 0.06 N·m), N·m (default `0`).
    pub extra_coulomb_friction: f64,
    /// Inertia added by end weights (Table III: 0, 0.02 or 0.04 kg·m²) (default `0`).
    pub extra_inertia: f64,
    /// Backlash between the motor-side encoder and the joint, rad at the
    /// joint (default `0.001`; an assumption, the paper does not give it).
    pub backlash: f64,
    /// Encoder pulses per motor turn; counts per joint turn are 4 × pulses ×
    /// n (default `500`, so 108 000 counts per joint turn; an assumption:
    /// the RE30's encoder is UNCONFIRMED).
    pub encoder_pulses: u32,
    /// Time constant of the drive's current loop, s (default `0.0003`).
    pub current_lag: f64,
    /// Standard deviation of the noise on current readings, A (default `0.005`).
    pub measurement_noise: f64,
    /// Standard deviation of the noise on the delivered current, per step, A (default `0`).
    pub process_noise: f64,
    /// Integration step, s (default `0.0001`).
    pub step: f64,
    /// Seed of the noise (default `7`).
    pub seed: u64,
}

impl Default for ArmConfig {
    fn default() -> Self {
        ArmConfig {
            coulomb_friction: 0.19,
            viscous_friction: -0.05,
            torque_friction: 0.22,
            inertia: 0.17,
            torque_constant: 0.0267,
            gear_ratio: 54.0,
            extra_coulomb_friction: 0.0,
            extra_inertia: 0.0,
            backlash: 0.001,
            encoder_pulses: 500,
            current_lag: 0.0003,
            measurement_noise: 0.005,
            process_noise: 0.0,
            step: 1e-4,
            seed: 7,
        }
    }
}

impl ArmConfig {
    /// Encoder counts per joint radian.
    pub fn counts_per_rad(&self) -> f64 {
        4.0 * f64::from(self.encoder_pulses) * self.gear_ratio / std::f64::consts::TAU
    }

    /// Checks the settings; the message names the field.
    ///
    /// # Errors
    /// If a value is not finite or out of its physical range.
    pub fn validate(&self) -> Result<(), equifinal_core::ValidationError> {
        let pos = [
            ("inertia", self.inertia + self.extra_inertia),
            ("torque_constant", self.torque_constant),
            ("gear_ratio", self.gear_ratio),
            ("step", self.step),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(equifinal_core::ValidationError::new(
                    name,
                    format!("{v} must be finite and > 0"),
                ));
            }
        }
        let nonneg = [
            (
                "coulomb_friction",
                self.coulomb_friction + self.extra_coulomb_friction,
            ),
            ("backlash", self.backlash),
            ("current_lag", self.current_lag),
            ("measurement_noise", self.measurement_noise),
            ("process_noise", self.process_noise),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(equifinal_core::ValidationError::new(
                    name,
                    format!("{v} must be finite and ≥ 0"),
                ));
            }
        }
        if !(self.viscous_friction.is_finite() && (0.0..1.0).contains(&self.torque_friction)) {
            return Err(equifinal_core::ValidationError::new(
                "viscous_friction",
                format!(
                    "{} must be finite and torque_friction = {} in [0, 1)",
                    self.viscous_friction, self.torque_friction
                ),
            ));
        }
        if self.encoder_pulses == 0 {
            return Err(equifinal_core::ValidationError::new(
                "encoder_pulses",
                "must be > 0",
            ));
        }
        Ok(())
    }
}

/// The true state of the emulated arm (what no sensor shows directly).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmSnapshot {
    /// Emulator time, s (the shared clock).
    pub t: f64,
    /// Joint angle, rad.
    pub joint: f64,
    /// Motor-side angle at the joint (encoder side of the backlash), rad.
    pub motor: f64,
    /// Joint speed, rad/s.
    pub speed: f64,
    /// Current in the winding, A.
    pub current: f64,
}

/// The arm's dynamics and sensors.
#[derive(Debug, Clone)]
pub struct Arm {
    cfg: ArmConfig,
    t: f64,
    theta: f64,
    omega: f64,
    motor: f64,
    current: f64,
    averaged: f64,
    thermal: f64,
    rng: ChaCha8Rng,
}

/// What the drive asks of the arm for the next interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    /// Current the current loop aims for, A (0 when the power stage is off).
    pub target: f64,
    /// Output current limit, A.
    pub limit: f64,
    /// Continuous current limit (I²t), A.
    pub continuous: f64,
    /// Winding thermal time constant, s.
    pub thermal_tau: f64,
}

impl Arm {
    /// An arm at rest at joint angle 0, at time `t`.
    pub fn new(cfg: ArmConfig, t: f64) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        Arm {
            cfg,
            t,
            theta: 0.0,
            omega: 0.0,
            motor: 0.0,
            current: 0.0,
            averaged: 0.0,
            thermal: 0.0,
            rng,
        }
    }

    /// The settings.
    pub fn config(&self) -> &ArmConfig {
        &self.cfg
    }

    /// The true state now.
    pub fn snapshot(&self) -> ArmSnapshot {
        ArmSnapshot {
            t: self.t,
            joint: self.theta,
            motor: self.motor,
            speed: self.omega,
            current: self.current,
        }
    }

    /// Time the arm has been integrated to, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Whether the I²t model is limiting the current to the continuous limit.
    pub fn i2t_active(&self, drive: &Drive) -> bool {
        self.thermal > drive.continuous * drive.continuous
    }

    fn gauss(&mut self) -> f64 {
        // Box–Muller from two uniforms in (0, 1].
        let u1: f64 = 1.0 - self.rng.random::<f64>();
        let u2: f64 = self.rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }

    /// Integrates up to time `t` with the drive's demand held.
    pub fn advance_to(&mut self, t: f64, drive: &Drive) {
        let settling = self.cfg.current_lag / 20.0;
        while self.t < t {
            // Fine steps while the current loop is still moving, so the
            // torque-dependent friction sees its transient.
            let target = drive.target.clamp(-drive.limit, drive.limit);
            let step = if settling > 0.0 && (target - self.current).abs() > 1e-6 {
                self.cfg.step.min(settling)
            } else {
                self.cfg.step
            };
            let h = step.min(t - self.t);
            self.step(h, drive);
            self.t += h;
        }
    }

    fn step(&mut self, h: f64, drive: &Drive) {
        let c = &self.cfg;
        // Current loop: first-order lag towards the clamped target; I²t
        // limits it to the continuous limit while the winding is "hot".
        let mut target = drive.target.clamp(-drive.limit, drive.limit);
        if self.thermal > drive.continuous * drive.continuous {
            target = target.clamp(-drive.continuous, drive.continuous);
        }
        // Exact over the step: the end value, and the mean that drives the
        // torque (so the result does not depend on where steps fall).
        let i0 = self.current;
        let (i1, mean) = if c.current_lag > 0.0 {
            let e = (-h / c.current_lag).exp();
            (
                target + (i0 - target) * e,
                target + (i0 - target) * c.current_lag / h * (1.0 - e),
            )
        } else {
            (target, target)
        };
        self.current = i1;
        let avg_a = 1.0 - (-h / 0.005f64).exp();
        self.averaged += (self.current - self.averaged) * avg_a;
        if drive.thermal_tau > 0.0 {
            let b = 1.0 - (-h / drive.thermal_tau).exp();
            self.thermal += (self.current * self.current - self.thermal) * b;
        }
        let noise = if c.process_noise > 0.0 {
            c.process_noise * self.gauss()
        } else {
            0.0
        };
        let c = &self.cfg;
        let torque = c.gear_ratio * c.torque_constant * (mean + noise);
        let mu_c = c.coulomb_friction + c.extra_coulomb_friction;
        let (mu_v, mu_t) = (c.viscous_friction, c.torque_friction);
        let j = c.inertia + c.extra_inertia;
        let stick_limit = mu_c + mu_t * torque.abs();
        let mut left = h;
        // At most a stop and a breakaway in one step.
        for _ in 0..3 {
            if left <= 0.0 {
                break;
            }
            let s = if self.omega != 0.0 {
                self.omega.signum()
            } else if torque.abs() > stick_limit {
                // Eq. 3: breakaway, on the branch of the torque.
                torque.signum()
            } else {
                // Eq. 3: stuck (a tie sticks).
                break;
            };
            // Eq. 2 on branch s, Heun's method.
            let f = |w: f64| (torque - mu_v * w - s * stick_limit) / j;
            let k1 = f(self.omega);
            let k2 = f(self.omega + left * k1);
            let w1 = self.omega + 0.5 * left * (k1 + k2);
            if self.omega != 0.0 && w1 * s <= 0.0 {
                // Stops inside the step: locate the zero on the quadratic
                // through ω, its slope k1 and w1, then let eq. 3 decide the rest.
                let frac = stop_fraction(self.omega, left * k1, w1);
                let tau = frac * left;
                let a = (w1 - self.omega - left * k1) / (left * left);
                self.theta += self.omega * tau + 0.5 * k1 * tau * tau + a * tau * tau * tau / 3.0;
                self.omega = 0.0;
                left -= tau;
            } else if self.omega == 0.0 && w1 * s <= 0.0 {
                // Breaks away but would stop again within the step: stay.
                break;
            } else {
                self.theta +=
                    left * (self.omega + 0.5 * left * k1 + (w1 - self.omega - left * k1) / 3.0);
                self.omega = w1;
                left = 0.0;
            }
        }
        // Backlash: the motor side rests against the joint on the side it
        // pushes; with no torque it is dragged along within the gap.
        let half = 0.5 * self.cfg.backlash;
        if self.current.abs() > 0.01 {
            self.motor = self.theta + half * self.current.signum();
        } else if self.motor - self.theta > half {
            self.motor = self.theta + half;
        } else if self.theta - self.motor > half {
            self.motor = self.theta - half;
        }
    }

    /// The encoder reading: the motor-side angle in whole counts.
    pub fn counts(&self) -> i32 {
        (self.motor * self.cfg.counts_per_rad()).round() as i32
    }

    /// The current reading (0x6078) with measurement noise, mA.
    pub fn current_reading(&mut self) -> i16 {
        let n = self.cfg.measurement_noise * self.gauss();
        ((self.current + n) * 1000.0).round() as i16
    }

    /// The averaged current reading (0x2027), mA.
    pub fn averaged_reading(&self) -> i16 {
        (self.averaged * 1000.0).round() as i16
    }

    /// Motor speed, rpm (0x606C).
    pub fn motor_rpm(&self) -> i32 {
        (self.omega * self.cfg.gear_ratio * 60.0 / std::f64::consts::TAU).round() as i32
    }
}

/// The fraction of a step at which ω, following the quadratic
/// `ω(x) = w0 + d·x + (w1 − w0 − d)·x²` on x ∈ [0, 1], first reaches 0.
fn stop_fraction(w0: f64, d: f64, w1: f64) -> f64 {
    let a = w1 - w0 - d;
    let lin = w0 / (w0 - w1);
    if a.abs() < 1e-12 * (w0.abs() + d.abs()) {
        return lin.clamp(0.0, 1.0);
    }
    let disc = d * d - 4.0 * a * w0;
    if disc < 0.0 {
        return lin.clamp(0.0, 1.0);
    }
    let r = disc.sqrt();
    let mut best: f64 = 1.0;
    for x in [(-d - r) / (2.0 * a), (-d + r) / (2.0 * a)] {
        if (0.0..=1.0).contains(&x) {
            best = best.min(x);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive(target: f64) -> Drive {
        Drive {
            target,
            limit: 2.0,
            continuous: 3.0,
            thermal_tau: 16.3,
        }
    }

    #[test]
    fn below_breakaway_it_sticks_and_above_it_moves() {
        let cfg = ArmConfig::default();
        // Breakaway current μc / ((1 − μt)·n·kt) ≈ 0.169 A.
        let mut arm = Arm::new(cfg.clone(), 0.0);
        arm.advance_to(0.5, &drive(0.16));
        assert_eq!(arm.snapshot().joint, 0.0);
        let mut arm = Arm::new(cfg, 0.0);
        arm.advance_to(0.5, &drive(0.2));
        assert!(arm.snapshot().joint > 0.0);
    }

    #[test]
    fn constant_torque_matches_the_closed_form_while_moving() {
        // With ω > 0 and T constant, ω(t) solves ω' = (T − μv ω − μc − μt T)/J.
        let cfg = ArmConfig {
            current_lag: 0.0,
            backlash: 0.0,
            ..ArmConfig::default()
        };
        let i = 1.0;
        let mut arm = Arm::new(cfg.clone(), 0.0);
        arm.advance_to(0.3, &drive(i));
        let t = cfg.gear_ratio * cfg.torque_constant * i;
        let (a, b) = (
            -cfg.viscous_friction / cfg.inertia,
            (t - cfg.coulomb_friction - cfg.torque_friction * t) / cfg.inertia,
        );
        let tt = 0.3;
        let omega = b / a * ((a * tt).exp() - 1.0);
        let theta = b / a * (((a * tt).exp() - 1.0) / a - tt);
        let s = arm.snapshot();
        assert!((s.speed - omega).abs() < 1e-6, "{} vs {omega}", s.speed);
        assert!((s.joint - theta).abs() < 1e-6, "{} vs {theta}", s.joint);
    }

    #[test]
    fn noise_is_seeded() {
        let mut a = Arm::new(ArmConfig::default(), 0.0);
        let mut b = Arm::new(ArmConfig::default(), 0.0);
        let ra: Vec<i16> = (0..20).map(|_| a.current_reading()).collect();
        let rb: Vec<i16> = (0..20).map(|_| b.current_reading()).collect();
        assert_eq!(ra, rb);
        assert!(ra.iter().any(|&x| x != 0));
    }

    #[test]
    fn i2t_clamps_to_the_continuous_limit() {
        let mut arm = Arm::new(ArmConfig::default(), 0.0);
        let d = Drive {
            target: 1.5,
            limit: 2.0,
            continuous: 0.5,
            thermal_tau: 0.05,
        };
        arm.advance_to(0.3, &d);
        assert!(arm.i2t_active(&d));
        assert!(arm.snapshot().current <= 0.5 + 1e-9);
    }
}
