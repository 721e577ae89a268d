//! Command signals: what a parameterisation produces and a plant consumes.

use serde::{Deserialize, Serialize};

/// A command over the stroke, piecewise polynomial in time.
///
/// Piece `k` covers `[breaks[k], breaks[k+1])`; its value at time `t` is
/// `Σ_j c[k·order + j] · (t − breaks[k])^j` with `c = coefficients`, lowest
/// power first. A piecewise-constant signal has `order = 1`. After the last
/// break the command is zero (the run-out).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Signal {
    /// Piece boundaries in s, increasing, `breaks[0] = 0`.
    pub breaks: Vec<f64>,
    /// Coefficients per piece (polynomial degree + 1).
    pub order: usize,
    /// All pieces' coefficients, piece after piece.
    pub coefficients: Vec<f64>,
}

impl Signal {
    /// `levels.len()` equal pieces over `[0, stroke_time]`, constant on each.
    pub fn piecewise_constant(stroke_time: f64, levels: &[f64]) -> Self {
        let mut s = Signal {
            breaks: Vec::with_capacity(levels.len() + 1),
            order: 1,
            coefficients: Vec::with_capacity(levels.len()),
        };
        s.set_piecewise_constant(stroke_time, levels);
        s
    }

    /// Makes this signal [`Signal::piecewise_constant`]`(stroke_time,
    /// levels)`, reusing its buffers.
    pub fn set_piecewise_constant(&mut self, stroke_time: f64, levels: &[f64]) {
        let n = levels.len();
        self.breaks.clear();
        self.breaks
            .extend((0..=n).map(|k| stroke_time * k as f64 / n as f64));
        self.order = 1;
        self.coefficients.clear();
        self.coefficients.extend_from_slice(levels);
    }

    /// An empty signal (no pieces), to be filled by
    /// [`crate::Parameterisation::signal_into`].
    pub fn empty() -> Self {
        Signal {
            breaks: Vec::new(),
            order: 1,
            coefficients: Vec::new(),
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

    /// Coefficients of piece `k`, lowest power first.
    pub fn piece(&self, k: usize) -> &[f64] {
        &self.coefficients[k * self.order..(k + 1) * self.order]
    }

    /// Whether the breaks and coefficients fit together: breaks increasing
    /// from 0 and `order` coefficients per piece.
    pub fn is_consistent(&self) -> bool {
        self.order > 0
            && self.breaks.first() == Some(&0.0)
            && self.breaks.windows(2).all(|w| w[0] < w[1])
            && self.coefficients.len() == self.pieces() * self.order
    }

    /// End of the commanded stroke in s.
    pub fn duration(&self) -> f64 {
        *self.breaks.last().unwrap_or(&0.0)
    }

    /// The command at time `t` (zero outside the stroke).
    pub fn value(&self, t: f64) -> f64 {
        if t < 0.0 || t >= self.duration() || self.pieces() == 0 {
            return 0.0;
        }
        let k = self.breaks.partition_point(|&b| b <= t).saturating_sub(1);
        let k = k.min(self.pieces() - 1);
        let tau = t - self.breaks[k];
        self.piece(k)
            .iter()
            .rev()
            .fold(0.0, |acc, &c| acc * tau + c)
    }

    /// The same signal with every coefficient negated.
    pub fn negated(&self) -> Self {
        Signal {
            coefficients: self.coefficients.iter().map(|x| -x).collect(),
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
            coefficients: vec![1.0, 2.0, 0.0, 0.0, 0.0, 1.0],
        };
        assert!(s.is_consistent());
        assert_eq!(s.degree(), 2);
        assert!((s.value(0.5) - 2.0).abs() < 1e-15);
        assert!((s.value(1.5) - 0.25).abs() < 1e-15);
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
