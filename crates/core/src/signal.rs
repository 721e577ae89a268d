//! Command signals: what a parameterisation produces and a plant consumes.

use serde::{Deserialize, Serialize};

use crate::Joints;

/// A command over the stroke, piecewise polynomial in time, on one channel
/// per actuated joint, and the constant command that holds after it.
///
/// Piece `k` covers `[breaks[k], breaks[k+1])` on every channel; on channel
/// `j` its value at time `t` is `Σ_m c[(j·pieces + k)·order + m] · (t −
/// breaks[k])^m` with `c = coefficients`, lowest power first. A
/// piecewise-constant signal has `order = 1`. After the last break channel
/// `j` holds `hold[j]` (the plant's holding command; zero for a horizontal
/// arm) through the run-out.
///
/// Who makes and reads it: on every evaluation the [`Problem`](crate::Problem)
/// has its [`Parameterisation`](crate::Parameterisation) write one (one
/// channel per joint, stacked with [`Signal::stack`] for several joints)
/// and sets `hold` to the plant's holding command; the
/// [`Plant`](crate::Plant) simulates it and the
/// [`Objective`](crate::Objective) sees it as
/// [`Ensemble::signal`](crate::Ensemble::signal). Plant derivatives are
/// taken by [`Signal::coefficients`], in their order.
///
/// ```
/// use equifinal_core::{Joints, Signal};
/// let mut s = Signal::piecewise_constant(1.0, &[2.0, -2.0]);
/// s.hold = Joints::one(0.25);
/// assert_eq!((s.pieces(), s.value(0.25), s.value(0.75)), (2, 2.0, -2.0));
/// assert_eq!(s.value(1.0), 0.25); // the holding command after the stroke
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Signal {
    /// Piece boundaries in s, increasing, `breaks[0] = 0`.
    pub breaks: Vec<f64>,
    /// Coefficients per piece (polynomial degree + 1).
    pub order: usize,
    /// Number of channels, one per actuated joint (default 1).
    #[serde(default = "one")]
    pub channels: usize,
    /// All coefficients: channel after channel, piece after piece.
    pub coefficients: Vec<f64>,
    /// The command after the stroke, one per channel (default zero).
    #[serde(default = "zero")]
    pub hold: Joints,
}

fn one() -> usize {
    1
}

fn zero() -> Joints {
    Joints::one(0.0)
}

impl Signal {
    /// `levels.len()` equal pieces over `[0, stroke_time]`, constant on each.
    pub fn piecewise_constant(stroke_time: f64, levels: &[f64]) -> Self {
        let mut s = Signal {
            breaks: Vec::with_capacity(levels.len() + 1),
            order: 1,
            channels: 1,
            coefficients: Vec::with_capacity(levels.len()),
            hold: zero(),
        };
        s.set_piecewise_constant(stroke_time, levels);
        s
    }

    /// Makes this signal [`Signal::piecewise_constant`]`(stroke_time,
    /// levels)`, reusing its buffers; the holding command is left as it was
    /// if it has one channel, else set to zero.
    pub fn set_piecewise_constant(&mut self, stroke_time: f64, levels: &[f64]) {
        let n = levels.len();
        self.breaks.clear();
        self.breaks
            .extend((0..=n).map(|k| stroke_time * k as f64 / n as f64));
        self.order = 1;
        self.channels = 1;
        self.coefficients.clear();
        self.coefficients.extend_from_slice(levels);
        if self.hold.len() != 1 {
            self.hold = zero();
        }
    }

    /// Several single-channel signals with the same breaks and order, one
    /// per channel, as one signal holding `hold` after the stroke.
    ///
    /// # Panics
    /// If the channels differ in breaks or order, or `hold` has another length.
    pub fn stack(channels: &[Signal], hold: Joints) -> Self {
        let first = channels.first().expect("at least one channel");
        assert_eq!(
            hold.len(),
            channels.len(),
            "one holding command per channel"
        );
        let mut out = Signal {
            breaks: first.breaks.clone(),
            order: first.order,
            channels: channels.len(),
            coefficients: Vec::with_capacity(channels.len() * first.coefficients.len()),
            hold,
        };
        for c in channels {
            assert!(c.channels == 1 && c.breaks == first.breaks && c.order == first.order);
            out.coefficients.extend_from_slice(&c.coefficients);
        }
        out
    }

    /// Channel `j` alone, as a single-channel signal holding `hold[j]`.
    pub fn channel(&self, j: usize) -> Signal {
        let n = self.pieces() * self.order;
        Signal {
            breaks: self.breaks.clone(),
            order: self.order,
            channels: 1,
            coefficients: self.coefficients[j * n..(j + 1) * n].to_vec(),
            hold: Joints::one(self.hold.get(j).copied().unwrap_or(0.0)),
        }
    }

    /// An empty signal (no pieces), to be filled by
    /// [`crate::Parameterisation::signal_into`].
    pub fn empty() -> Self {
        Signal {
            breaks: Vec::new(),
            order: 1,
            channels: 1,
            coefficients: Vec::new(),
            hold: zero(),
        }
    }

    /// Number of pieces.
    pub fn pieces(&self) -> usize {
        self.breaks.len().saturating_sub(1)
    }

    /// Polynomial degree of the pieces (0 for piecewise constant).
    pub fn degree(&self) -> usize {
        self.order.saturating_sub(1)
    }

    /// Coefficients of piece `k` of channel 0 (the only channel of a
    /// one-joint command), lowest power first.
    pub fn piece(&self, k: usize) -> &[f64] {
        &self.coefficients[k * self.order..(k + 1) * self.order]
    }

    /// Coefficients of piece `k` of channel `j`, lowest power first.
    pub fn channel_piece(&self, j: usize, k: usize) -> &[f64] {
        let at = (j * self.pieces() + k) * self.order;
        &self.coefficients[at..at + self.order]
    }

    /// Whether the breaks, coefficients and holding commands fit together:
    /// breaks increasing from 0, `order` coefficients per piece and channel,
    /// one holding command per channel.
    #[inline]
    pub fn is_consistent(&self) -> bool {
        let b = self.breaks.as_slice();
        self.order > 0
            && self.channels > 0
            && b.first() == Some(&0.0)
            && b.iter().zip(&b[1..]).all(|(a, c)| a < c)
            && self.coefficients.len() == self.channels * self.pieces() * self.order
            && self.hold.len() == self.channels
    }

    /// End of the commanded stroke in s.
    pub fn duration(&self) -> f64 {
        *self.breaks.last().unwrap_or(&0.0)
    }

    /// Channel 0's command at time `t` (zero before the stroke, the
    /// holding command after it).
    pub fn value(&self, t: f64) -> f64 {
        self.channel_value(0, t)
    }

    /// Channel `j`'s command at time `t` (zero before the stroke, the
    /// holding command after it).
    pub fn channel_value(&self, j: usize, t: f64) -> f64 {
        if t >= self.duration() {
            return self.hold.get(j).copied().unwrap_or(0.0);
        }
        if t < 0.0 || self.pieces() == 0 {
            return 0.0;
        }
        let k = self.breaks.partition_point(|&b| b <= t).saturating_sub(1);
        let k = k.min(self.pieces() - 1);
        let tau = t - self.breaks[k];
        self.channel_piece(j, k)
            .iter()
            .rev()
            .fold(0.0, |acc, &c| acc * tau + c)
    }

    /// The same signal with every coefficient and holding command negated.
    pub fn negated(&self) -> Self {
        Signal {
            coefficients: self.coefficients.iter().map(|x| -x).collect(),
            hold: self.hold.iter().map(|x| -x).collect(),
            ..self.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn piecewise_constant_values() {
        let s = Signal::piecewise_constant(1.0, &[1.0, -2.0, 3.0, 4.0]);
        assert!(s.is_consistent());
        assert_eq!(s.pieces(), 4);
        assert_eq!(s.degree(), 0);
        assert_eq!(s.value(0.0), 1.0);
        assert_eq!(s.value(0.3), -2.0);
        assert_eq!(s.value(0.5), 3.0);
        assert_eq!(s.value(0.99), 4.0);
        assert_eq!(s.value(1.0), 0.0);
        assert_eq!(s.value(-0.1), 0.0);
        assert_eq!(s.negated().value(0.3), 2.0);
    }

    #[test]
    fn polynomial_piece() {
        let s = Signal {
            breaks: vec![0.0, 1.0, 2.0],
            order: 3,
            channels: 1,
            coefficients: vec![1.0, 2.0, 0.0, 0.0, 0.0, 1.0],
            hold: Joints::one(0.0),
        };
        assert!(s.is_consistent());
        assert_eq!(s.degree(), 2);
        assert!((s.value(0.5) - 2.0).abs() < 1e-15);
        assert!((s.value(1.5) - 0.25).abs() < 1e-15);
    }

    #[test]
    fn channels_stack_and_split() {
        let a = Signal::piecewise_constant(1.0, &[1.0, 2.0]);
        let b = Signal::piecewise_constant(1.0, &[3.0, 4.0]);
        let s = Signal::stack(&[a.clone(), b], Joints::from([0.0, 0.5]));
        assert!(s.is_consistent());
        assert_eq!(s.channel_piece(1, 0), &[3.0]);
        assert_eq!(s.channel_value(1, 0.75), 4.0);
        assert_eq!(s.channel_value(1, 1.0), 0.5);
        assert_eq!(s.channel_value(0, 2.0), 0.0);
        assert_eq!(s.channel(0), a);
    }

    #[test]
    fn inconsistent_signals_are_detected() {
        let mut s = Signal::piecewise_constant(1.0, &[1.0, 2.0]);
        s.coefficients.pop();
        assert!(!s.is_consistent());
        let mut s = Signal::piecewise_constant(1.0, &[1.0, 2.0]);
        s.breaks[1] = 0.0;
        assert!(!s.is_consistent());
    }
}
