//! Several parameters varied at once: the paper's first item of future work.

use serde::{Deserialize, Serialize};

use super::{Ensemble, EnsembleGradient, Objective, PAPER_VARIATIONS, check_variations};
use crate::{Parameter, ValidationError, Variant};

/// How the box of parameter changes is sampled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Design {
    /// Every combination of the variation levels (and 0), nominal excluded:
    /// `(L + 1)^k − 1` variants for `L` levels and `k` parameters.
    Grid,
    /// The `2^k` corners of the box `[min, max]^k` of the variations.
    Corners,
    /// `samples` points of a seeded, randomly shifted Halton sequence in the box.
    Sample,
}

/// How the variants' errors become one number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reduction {
    /// Root mean square (as eq. 5).
    Rms,
    /// Largest magnitude.
    WorstCase,
}

/// All studied parameters varied together, sampled by a [`Design`] and
/// reduced by RMS or worst case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MultiParameter {
    /// The sampling of the box (default `corners`).
    pub design: Design,
    /// Relative variations: the grid's levels, or the box `[min, max]`
    /// (default the paper's −20 %, −10 %, +10 %, +20 %).
    pub variations: Vec<f64>,
    /// Also simulate the box's centre, the nominal model (default `false`).
    /// Its error is zero wherever the nominal constraint holds.
    pub centre: bool,
    /// Also add the one-at-a-time variations on each axis (default `false`).
    pub axes: bool,
    /// Points of the `sample` design (default `16`).
    pub samples: usize,
    /// Seed of the `sample` design's random shift (default `0`).
    pub seed: u64,
    /// RMS or worst case (default `rms`).
    pub reduction: Reduction,
}

impl Default for MultiParameter {
    fn default() -> Self {
        MultiParameter {
            design: Design::Corners,
            variations: PAPER_VARIATIONS.to_vec(),
            centre: false,
            axes: false,
            samples: 16,
            seed: 0,
            reduction: Reduction::Rms,
        }
    }
}

/// The first `k` primes, the Halton bases.
fn primes(k: usize) -> Vec<u64> {
    let mut p = Vec::with_capacity(k);
    let mut n = 2u64;
    while p.len() < k {
        if p.iter().all(|q| n % q != 0) {
            p.push(n);
        }
        n += 1;
    }
    p
}

/// The radical inverse of `i` in `base`, in `[0, 1)`.
fn radical_inverse(mut i: u64, base: u64) -> f64 {
    let (mut f, mut r) = (1.0, 0.0);
    while i > 0 {
        f /= base as f64;
        r += f * (i % base) as f64;
        i /= base;
    }
    r
}

/// SplitMix64: the shift of each Halton coordinate, from the seed.
fn splitmix(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

impl MultiParameter {
    fn range(&self) -> (f64, f64) {
        let lo = self
            .variations
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let hi = self
            .variations
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    }

    fn points(&self, k: usize) -> Vec<Vec<f64>> {
        let (lo, hi) = self.range();
        match self.design {
            Design::Grid => {
                let mut levels = self.variations.clone();
                levels.push(0.0);
                levels.sort_by(f64::total_cmp);
                levels.dedup();
                let l = levels.len();
                (0..l.pow(k as u32))
                    .map(|mut i| {
                        (0..k)
                            .map(|_| {
                                let v = levels[i % l];
                                i /= l;
                                v
                            })
                            .collect::<Vec<_>>()
                    })
                    .filter(|p| p.iter().any(|&c| c != 0.0))
                    .collect()
            }
            Design::Corners => (0..1usize << k)
                .map(|m| {
                    (0..k)
                        .map(|j| if m >> j & 1 == 1 { hi } else { lo })
                        .collect()
                })
                .collect(),
            Design::Sample => {
                let bases = primes(k);
                let mut state = self.seed;
                let shift: Vec<f64> = (0..k).map(|_| splitmix(&mut state)).collect();
                (1..=self.samples as u64)
                    .map(|i| {
                        (0..k)
                            .map(|j| {
                                let u = (radical_inverse(i, bases[j]) + shift[j]).fract();
                                lo + (hi - lo) * u
                            })
                            .collect()
                    })
                    .collect()
            }
        }
    }
}

crate::register!(objective "multi_parameter");

#[typetag::serde(name = "multi_parameter")]
impl Objective for MultiParameter {
    fn variants(
        &self,
        studied: &[usize],
        _parameters: &[Parameter],
    ) -> Result<Vec<Variant>, String> {
        if studied.is_empty() {
            return Err("no parameter under study".into());
        }
        let k = studied.len();
        if self.design == Design::Grid && (self.variations.len() + 1).pow(k as u32) > 100_000 {
            return Err(format!(
                "a grid over {k} parameters has more than 100000 variants"
            ));
        }
        let mut out: Vec<Variant> = self
            .points(k)
            .into_iter()
            .map(|p| Variant {
                changes: studied
                    .iter()
                    .copied()
                    .zip(p)
                    .filter(|&(_, c)| c != 0.0)
                    .collect(),
            })
            .collect();
        if self.axes {
            for &i in studied {
                out.extend(self.variations.iter().map(|&c| Variant::single(i, c)));
            }
        }
        if self.centre {
            out.push(Variant::nominal());
        }
        Ok(out)
    }

    fn value(&self, errors: &Ensemble) -> f64 {
        match self.reduction {
            Reduction::Rms => super::Rms::default().value(errors),
            Reduction::WorstCase => super::WorstCase::default().value(errors),
        }
    }

    fn surrogate(&self, errors: &Ensemble, gradient: &mut EnsembleGradient) -> f64 {
        match self.reduction {
            Reduction::Rms => super::Rms::default().surrogate(errors, gradient),
            Reduction::WorstCase => super::WorstCase::default().surrogate(errors, gradient),
        }
    }

    fn validate(&self) -> Result<(), ValidationError> {
        check_variations(&self.variations)?;
        if self.design == Design::Sample && self.samples == 0 {
            return Err(ValidationError::new("samples", "0 must be at least 1"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_of_three_parameters() {
        let o = MultiParameter {
            centre: true,
            ..Default::default()
        };
        let v = o.variants(&[0, 1, 2], &[]).unwrap();
        assert_eq!(v.len(), 9);
        assert!(v[..8].iter().all(|v| v.changes.len() == 3));
        assert!(
            v[..8]
                .iter()
                .all(|v| v.changes.iter().all(|&(_, c)| c == 0.2 || c == -0.2))
        );
        assert_eq!(v[8], Variant::nominal());
    }

    #[test]
    fn grid_excludes_nominal() {
        let o = MultiParameter {
            design: Design::Grid,
            variations: vec![-0.1, 0.1],
            ..Default::default()
        };
        let v = o.variants(&[3, 4], &[]).unwrap();
        assert_eq!(v.len(), 8);
        assert!(v.iter().all(|v| !v.changes.is_empty()));
    }

    #[test]
    fn sample_is_seeded_and_in_the_box() {
        let o = MultiParameter {
            design: Design::Sample,
            samples: 50,
            seed: 3,
            ..Default::default()
        };
        let a = o.variants(&[0, 1], &[]).unwrap();
        let b = o.variants(&[0, 1], &[]).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.len(), 50);
        assert!(
            a.iter()
                .flat_map(|v| &v.changes)
                .all(|&(_, c)| (-0.2..=0.2).contains(&c))
        );
        let c = MultiParameter { seed: 4, ..o }
            .variants(&[0, 1], &[])
            .unwrap();
        assert_ne!(a, c);
    }

    #[test]
    fn reduction_follows_the_setting() {
        let e = [0.3, -0.4];
        let rms = MultiParameter::default();
        let worst = MultiParameter {
            reduction: Reduction::WorstCase,
            ..Default::default()
        };
        let e = Ensemble::of_errors(&e);
        assert!((rms.value(&e) - (0.125f64).sqrt()).abs() < 1e-15);
        assert_eq!(worst.value(&e), 0.4);
    }
}
