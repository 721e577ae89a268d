//! Helpers shared by the crate's tests.

use equifinal_core::{Joints, OneJointOutcome, Signal};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The bits of every number of an outcome, to compare two bit for bit.
pub(crate) fn outcome_bits(o: &OneJointOutcome) -> [u64; 6] {
    [
        o.end_of_stroke.0,
        o.end_of_stroke.1,
        o.constraint_state.0,
        o.constraint_state.1,
        o.rest_position,
        o.rest_time,
    ]
    .map(f64::to_bits)
}

/// A random cubic command over `pieces` equal pieces of `[0, stroke]`,
/// its coefficients uniform in `[-scale, scale)`.
pub(crate) fn random_cubic(rng: &mut ChaCha8Rng, stroke: f64, pieces: usize, scale: f64) -> Signal {
    Signal {
        breaks: (0..=pieces)
            .map(|k| stroke * k as f64 / pieces as f64)
            .collect(),
        order: 4,
        channels: 1,
        coefficients: (0..4 * pieces)
            .map(|_| scale * rng.random_range(-1.0..1.0))
            .collect(),
        hold: Joints::one(0.0),
    }
}
