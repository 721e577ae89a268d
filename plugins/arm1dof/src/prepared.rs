//! The arm's simulation of a problem's fixed parameter sets, their models
//! built once ([`Plant::prepare_one_joint`](equifinal_core::Plant::prepare_one_joint)).
//!
//! Each answer takes the steps of the plant's own method with the models
//! that method would build, so it gives the same bits; wherever that
//! method would fail, or the command is not one the models were built
//! for, it answers `None` and the plant's method gives the error.

use equifinal_core::{Actuator, OneJointOutcome, OutcomeGradient, PreparedOneJoint, Signal, Task};

use crate::dynamics::Model;
use crate::{Arm1Dof, NAMES, simulate};

/// The stroke's (and, where the torque law changes, the run-out's) model of
/// every set.
#[derive(Debug)]
pub(crate) struct Prepared {
    /// The bits of the first piece's length, which the models' closed-form
    /// constants were computed for.
    piece: u64,
    models: Vec<(Model, Option<Model>)>,
}

/// The first piece's length, as [`Arm1Dof::models`] reads it.
fn first_piece(signal: &Signal) -> u64 {
    signal.breaks.get(1).copied().unwrap_or(0.0).to_bits()
}

impl Prepared {
    /// The models of `sets` sets of the arm's six values; `None` if any set
    /// is invalid (its every simulation fails, and the plant says why).
    pub(crate) fn new(
        values: &[f64],
        sets: usize,
        actuator: &dyn Actuator,
        signal: &Signal,
    ) -> Option<Self> {
        if sets == 0 || values.len() != NAMES.len() * sets {
            return None;
        }
        let models = values
            .chunks_exact(NAMES.len())
            .map(|v| Arm1Dof::models(v, actuator, signal).ok())
            .collect::<Option<Vec<_>>>()?;
        Some(Prepared {
            piece: first_piece(signal),
            models,
        })
    }

    /// Whether the models fit `signal` and the plant would simulate it.
    fn fits(&self, signal: &Signal) -> bool {
        first_piece(signal) == self.piece && simulate::check_signal(signal).is_ok()
    }
}

impl PreparedOneJoint for Prepared {
    fn simulate_each(
        &self,
        signal: &Signal,
        task: &Task,
        out: &mut [OneJointOutcome],
    ) -> Option<()> {
        if out.len() != self.models.len() || !self.fits(signal) {
            return None;
        }
        let sets = out.len();
        let side_by_side = signal.order == 1
            && (2..=simulate::LANES).contains(&sets)
            && self.models.iter().all(|(m, _)| m.damping == 0.0);
        if side_by_side {
            let lanes: [(&Model, &Model); simulate::LANES] = std::array::from_fn(|i| {
                let (model, runout) = &self.models[i.min(sets - 1)];
                (model, runout.as_ref().unwrap_or(model))
            });
            if simulate::outcomes_side_by_side(&lanes[..sets], signal, task, out).is_ok() {
                return Some(());
            }
        }
        // One set after another, as `Plant::simulate_one_joint`.
        for ((model, runout), o) in self.models.iter().zip(out.iter_mut()) {
            let runout = runout.as_ref().unwrap_or(model);
            *o = if signal.order == 1 {
                simulate::outcome(model, runout, signal, task)
            } else {
                simulate::outcome_poly(model, runout, signal, task)
            }
            .ok()?;
        }
        Some(())
    }

    fn simulate_with_gradient_into(
        &self,
        set: usize,
        signal: &Signal,
        task: &Task,
        gradient: &mut OutcomeGradient,
    ) -> Option<OneJointOutcome> {
        let (model, runout) = self.models.get(set)?;
        if !self.fits(signal) {
            return None;
        }
        let runout = runout.as_ref().unwrap_or(model);
        if signal.order == 1 {
            simulate::outcome_with_gradient_into(model, runout, signal, task, gradient)
        } else {
            simulate::outcome_with_gradient_poly_into(model, runout, signal, task, gradient)
        }
        .ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{outcome_bits as bits, random_cubic};
    use crate::{Current, Voltage};
    use equifinal_core::Plant;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn gradient_bits(g: &OutcomeGradient) -> Vec<u64> {
        [
            &g.rest_position,
            &g.constraint_position,
            &g.constraint_speed,
        ]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()))
        .collect()
    }

    /// A random command over `pieces` equal pieces: set points or cubic.
    fn command(rng: &mut ChaCha8Rng, stroke: f64, pieces: usize, cubic: bool) -> Signal {
        if !cubic {
            let levels: Vec<f64> = (0..pieces)
                .map(|_| match rng.random_range(0..4) {
                    0 => 0.0,
                    1 => rng.random_range(-0.2..0.2),
                    _ => rng.random_range(-2.0..2.0),
                })
                .collect();
            return Signal::piecewise_constant(stroke, &levels);
        }
        let scale = rng.random_range(0.1..3.0);
        random_cubic(rng, stroke, pieces, scale)
    }

    /// Every answer of the prepared simulation is the plant's own, bit for
    /// bit: outcomes of every set, and each set's outcome and derivatives,
    /// on random commands (set points and cubic pieces, stops, reversals,
    /// breakaway) for 1–10 sets under both drives. Where the plant fails,
    /// or the command's pieces differ from the one prepared for, it
    /// answers `None`; a set that is invalid prepares nothing.
    #[test]
    fn prepared_answers_are_the_plants_bit_for_bit() {
        let plant = Arm1Dof::default();
        let nominal: Vec<f64> = plant.parameters().iter().map(|p| p.nominal).collect();
        let task = Task::default();
        let mut rng = ChaCha8Rng::seed_from_u64(47);
        let (mut answered, mut refused, mut unprepared) = (0, 0, 0);
        let mut gradient = OutcomeGradient::default();
        let mut want_gradient = OutcomeGradient::default();
        for case in 0..3000 {
            let actuator: Box<dyn Actuator> = if case % 4 == 0 {
                Box::new(Voltage::default())
            } else {
                Box::new(Current::default())
            };
            let sets = rng.random_range(1..=10);
            let stroke = if case % 3 == 0 { 0.37 } else { 1.0 };
            let cubic = case % 5 == 0;
            let mut values = Vec::new();
            for _ in 0..sets {
                let mut v: Vec<f64> = nominal
                    .iter()
                    .map(|x| x * rng.random_range(0.5..1.5))
                    .collect();
                if rng.random_range(0..60) == 0 {
                    v[crate::index::J] = -v[crate::index::J];
                }
                values.extend(v);
            }
            let pieces = rng.random_range(1..=12);
            let first = command(&mut rng, stroke, pieces, cubic);
            let Some(prepared) = plant.prepare_one_joint(&values, sets, actuator.as_ref(), &first)
            else {
                let invalid = values
                    .chunks_exact(NAMES.len())
                    .any(|v| v[crate::index::J] <= 0.0);
                assert!(invalid, "case {case}: nothing prepared for valid sets");
                unprepared += 1;
                continue;
            };
            // The first command, then another of the same shape (or, one
            // time in four, of any number of pieces).
            let other = if rng.random_range(0..4) == 0 {
                rng.random_range(1..=12)
            } else {
                pieces
            };
            for signal in [first.clone(), command(&mut rng, stroke, other, cubic)] {
                let fits = signal.breaks.get(1) == first.breaks.get(1);
                let mut got = vec![OneJointOutcome::default(); sets];
                let mut want = vec![OneJointOutcome::default(); sets];
                let plants = plant.simulate_one_joint_each(
                    &values,
                    actuator.as_ref(),
                    &signal,
                    &task,
                    &mut want,
                );
                match prepared.simulate_each(&signal, &task, &mut got) {
                    Some(()) => {
                        assert!(plants.is_ok() && fits, "case {case}: {plants:?}");
                        for i in 0..sets {
                            assert_eq!(bits(&got[i]), bits(&want[i]), "case {case}, set {i}");
                        }
                        answered += 1;
                    }
                    None => {
                        assert!(plants.is_err() || !fits, "case {case}: refused");
                        refused += 1;
                    }
                }
                for (set, v) in values.chunks_exact(NAMES.len()).enumerate() {
                    let plants = plant.simulate_one_joint_with_gradient_into(
                        v,
                        actuator.as_ref(),
                        &signal,
                        &task,
                        &mut want_gradient,
                    );
                    match prepared.simulate_with_gradient_into(set, &signal, &task, &mut gradient) {
                        Some(o) => {
                            let w = plants
                                .expect("the plant's simulation")
                                .expect("derivatives");
                            assert!(fits, "case {case}");
                            assert_eq!(bits(&o), bits(&w), "case {case}, set {set}");
                            assert_eq!(
                                gradient_bits(&gradient),
                                gradient_bits(&want_gradient),
                                "case {case}, set {set}"
                            );
                        }
                        None => assert!(plants.is_err() || !fits, "case {case}, set {set}"),
                    }
                }
            }
        }
        // Most commands are answered; some are refused (other pieces, a
        // failure), and some problems have an invalid set.
        assert!(
            answered > 3500 && refused > 500 && unprepared > 100,
            "{answered} answered, {refused} refused, {unprepared} unprepared"
        );
    }
}
