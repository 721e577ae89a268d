//! The plugin against an independent reference: fixed-step RK4 at
//! dt = 1e-5 s with its own bisection of the zero-speed crossing and its
//! own stick, reverse and breakaway logic, written from the model's
//! equations, not from the plugin's code.

use equifinal_core::{Current, Joints, Plant, Signal, SimError, Task};
use equifinal_pendulum::Pendulum;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The pendulum's constants as the reference sees them.
struct Ref {
    mu_c: f64,
    mu_v: f64,
    mu_t: f64,
    j: f64,
    mgl: f64,
    gain: f64,
}

/// What the reference found.
#[derive(Debug)]
struct RefOutcome {
    end_theta: f64,
    end_omega: f64,
    rest: f64,
}

impl Ref {
    fn new(p: &Pendulum) -> Self {
        Ref {
            mu_c: p.coulomb_friction,
            mu_v: p.viscous_friction,
            mu_t: p.torque_friction,
            j: p.inertia,
            mgl: p.mass * p.gravity * p.com_distance,
            gain: p.gear_ratio * p.torque_constant,
        }
    }

    /// (θ', ω') slipping in direction `dir` under current `i`.
    fn f(&self, dir: f64, i: f64, theta: f64, omega: f64) -> (f64, f64) {
        let torque = self.gain * i;
        let friction = dir * (self.mu_c + self.mu_t * torque.abs()) + self.mu_v * omega;
        (omega, (torque - self.mgl * theta.sin() - friction) / self.j)
    }

    fn rk4(&self, dir: f64, i: f64, (th, om): (f64, f64), dt: f64) -> (f64, f64) {
        let k1 = self.f(dir, i, th, om);
        let k2 = self.f(dir, i, th + 0.5 * dt * k1.0, om + 0.5 * dt * k1.1);
        let k3 = self.f(dir, i, th + 0.5 * dt * k2.0, om + 0.5 * dt * k2.1);
        let k4 = self.f(dir, i, th + dt * k3.0, om + dt * k3.1);
        (
            th + dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
            om + dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
        )
    }

    /// At rest at `theta` under current `i`: `None` if static friction
    /// holds (ties hold), else the direction it starts to move in.
    fn breaks_away(&self, i: f64, theta: f64) -> Option<f64> {
        let torque = self.gain * i;
        let net = torque - self.mgl * theta.sin();
        (net.abs() > self.mu_c + self.mu_t * torque.abs()).then(|| net.signum())
    }

    /// Runs `duration` under constant current `i`; returns how long into it
    /// the link stuck, if it did (it then stays stuck: the command is constant).
    fn piece(
        &self,
        state: &mut (f64, f64),
        dir: &mut Option<f64>,
        i: f64,
        duration: f64,
        dt: f64,
    ) -> Option<f64> {
        let mut t = 0.0;
        if dir.is_none() {
            *dir = self.breaks_away(i, state.0);
            if dir.is_none() {
                return Some(0.0);
            }
            state.1 = 0.0;
        }
        while t < duration {
            let s = dir.expect("slipping");
            let h = dt.min(duration - t);
            let next = self.rk4(s, i, *state, h);
            if s * next.1 > 0.0 {
                *state = next;
                t += h;
                continue;
            }
            // The speed reaches zero within this step: bisect its length.
            let (mut lo, mut hi) = (0.0, h);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                if s * self.rk4(s, i, *state, mid).1 > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            *state = (self.rk4(s, i, *state, hi).0, 0.0);
            t += hi;
            *dir = self.breaks_away(i, state.0);
            if dir.is_none() {
                return Some(t);
            }
        }
        None
    }

    fn simulate(&self, levels: &[f64], stroke: f64, hold: f64, start: f64) -> RefOutcome {
        let dt = 1e-5;
        let h = stroke / levels.len() as f64;
        let mut state = (start, 0.0);
        let mut dir = None;
        for &i in levels {
            self.piece(&mut state, &mut dir, i, h, dt);
        }
        let (end_theta, end_omega) = state;
        self.piece(&mut state, &mut dir, hold, 60.0, dt)
            .expect("the reference run-out rests");
        RefOutcome {
            end_theta,
            end_omega,
            rest: state.0,
        }
    }
}

#[test]
fn rest_positions_match_an_independent_rk4_reference() {
    let plant = Pendulum::default();
    let values: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
    let reference = Ref::new(&plant);
    let drive = Current { max_current: 2.0 };
    let task = Task::default();
    let hold = plant.holding_command(&values, &drive, &task).unwrap()[0];
    // Breakaway current from hanging down.
    let i_b = reference.mu_c / ((1.0 - reference.mu_t) * reference.gain);
    let mut rng = ChaCha8Rng::seed_from_u64(2026);
    let (mut stuck_at_start, mut stopped_mid_stroke, mut worst) = (0, 0, 0.0f64);
    let (mut compared, mut runaways) = (0, 0);
    for case in 0.. {
        if compared == 50 {
            break;
        }
        let segments = rng.random_range(2..=10);
        let kind = case % 5;
        let levels: Vec<f64> = (0..segments)
            .map(|k| match kind {
                // Near the breakaway current, either side.
                0 => i_b * rng.random_range(0.9..1.1) * if k % 3 == 2 { -1.0 } else { 1.0 },
                // A push, then nothing: the link stops mid-stroke and swings.
                1 => {
                    if k == 0 {
                        rng.random_range(0.5..2.0)
                    } else {
                        0.0
                    }
                }
                // Below breakaway throughout, then a push.
                2 if k < segments / 2 => i_b * rng.random_range(-0.9..0.9),
                _ => rng.random_range(-2.0..2.0),
            })
            .collect();
        let h = if case % 2 == 0 { hold } else { 0.0 };
        let stroke = if case % 3 == 0 { 0.6 } else { 1.0 };
        let mut signal = Signal::piecewise_constant(stroke, &levels);
        signal.hold = Joints::one(h);
        let o = match plant.simulate(&values, &drive, &signal, &task) {
            Ok(o) => o,
            // A link swung over the top spins up for ever (friction falls
            // with speed, μv < 0; a held torque helps): the reference would not stop.
            Err(SimError::Runaway { .. }) => {
                runaways += 1;
                continue;
            }
            Err(e) => panic!("case {case}: {e} {levels:?} hold {h} stroke {stroke}"),
        };
        compared += 1;
        let r = reference.simulate(&levels, stroke, h, task.start[0]);
        let err = (o.rest_position[0] - r.rest).abs();
        worst = worst.max(err);
        assert!(
            err < 1e-8,
            "case {case}: rest {} vs reference {} ({levels:?}, hold {h})",
            o.rest_position[0],
            r.rest
        );
        assert!(
            (o.end_of_stroke.position[0] - r.end_theta).abs() < 1e-8,
            "case {case}"
        );
        assert!(
            (o.end_of_stroke.speed[0] - r.end_omega).abs() < 1e-7,
            "case {case}"
        );
        stuck_at_start += usize::from(levels[0].abs() < i_b);
        stopped_mid_stroke += usize::from(o.end_of_stroke.speed[0] == 0.0);
    }
    // The cases cover sticking at the start and stops before the stroke ends.
    assert!(
        stuck_at_start >= 5 && stopped_mid_stroke >= 5,
        "stuck at start {stuck_at_start}, stopped mid-stroke {stopped_mid_stroke}, worst {worst:e}"
    );
    assert!(runaways < 25, "{runaways} runaways");
    eprintln!("worst rest-position difference {worst:e}, {runaways} runaways skipped");
}
