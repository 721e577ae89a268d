//! The rest position's derivative by the start position, for repeated
//! motions (the `cycles` study).
//!
//! Nothing in eq. 2–4 depends on the angle: friction, inertia and the drive
//! see only the speed and the command, and the angle is the start plus the
//! integral of the speed. A stroke started `δ` further along therefore runs
//! the same speed history and rests exactly `δ` further along:
//! `∂ rest / ∂ start = 1`, identically, for every command and variant.

use equifinal_core::{Actuator, Outcome, Plant, Signal, SimError, Task};

/// The outcome of [`Plant::simulate`] and `∂ rest / ∂ start = [1]`.
pub(crate) fn rest_position_by_start(
    plant: &dyn Plant,
    values: &[f64],
    actuator: &dyn Actuator,
    signal: &Signal,
    task: &Task,
) -> Result<(Outcome, Vec<f64>), SimError> {
    let outcome = plant.simulate(values, actuator, signal, task)?;
    Ok((outcome, vec![1.0]))
}

#[cfg(test)]
mod tests {
    use equifinal_core::{Current, Joints, Plant, Signal, Task};

    use crate::Arm1Dof;

    /// Translation invariance, checked by simulation: starting elsewhere
    /// moves the rest position by the same amount (to rounding), so the
    /// derivative 1 is what central differences give.
    #[test]
    fn a_shifted_start_shifts_the_rest_position_by_the_same_amount() {
        let arm = Arm1Dof::default();
        let values: Vec<f64> = arm.parameters().iter().map(|p| p.nominal).collect();
        let drive = Current::default();
        let signal = Signal::piecewise_constant(1.0, &[1.6, 0.9, -0.3, 0.7, -1.2, 0.4]);
        let base = Task::default();
        let rest = |start: f64| {
            let task = Task {
                start: Joints::one(start),
                ..base.clone()
            };
            arm.simulate(&values, &drive, &signal, &task)
                .unwrap()
                .rest_position[0]
        };
        let r0 = rest(0.0);
        for shift in [-3.0, -0.25, 1e-3, 0.5, 7.0] {
            let moved = rest(shift) - r0;
            assert!((moved - shift).abs() < 1e-12, "{shift}: {moved}");
        }
        let h = 1e-4;
        let fd = (rest(h) - rest(-h)) / (2.0 * h);
        let (_, d) = arm
            .rest_position_by_start(&values, &drive, &signal, &base)
            .unwrap()
            .unwrap();
        assert_eq!(d, [1.0]);
        assert!((fd - 1.0).abs() < 1e-9, "{fd}");
    }
}
