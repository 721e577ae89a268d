//! The sampling error of the study's statistics: a seeded bootstrap of the
//! draws, every profile resampled on the same draw indices (paired).
//!
//! Resample `b` (`0 ≤ b < B`) picks `K` draw indices uniformly with
//! replacement: a ChaCha8 generator keyed by the study's seed
//! (`seed_from_u64(seed)`, as the draws themselves) on stream `b + 1` (the
//! draws use stream 0), each index the high 64 bits of a 64-bit output
//! times `K`. Every profile's RMS, mean, 95th percentile (nearest rank) and
//! share within the allowance are computed on those indices, exactly as
//! [`Summary::of`] computes them on the draws. A statistic's standard error
//! is the standard deviation (denominator `B − 1`) of its `B` resampled
//! values; the standard error of a difference between two profiles is that
//! of the `B` differences, each on one resample's indices, so that what the
//! two profiles share (the same hard draws) cancels. Each resample has its
//! own stream, so the results are the same bits on every machine and
//! thread count.
//!
//! [`Summary::of`]: crate::Summary::of

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{RngCore, SeedableRng};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Bootstrap resamples of the draws behind every standard error the study
/// reports: a standard error from `B` resamples is itself uncertain by
/// about `1/√(2B)`, 2.2 % of it at 1000.
pub const RESAMPLES: usize = 1000;

/// A difference counts as holding when it exceeds this many of its paired
/// standard errors (about a two-sided 95 % test, one pair at a time).
pub const HOLDS_BEYOND: f64 = 2.0;

/// Bootstrap standard errors of one profile's [`Summary`](crate::Summary).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StandardErrors {
    /// Of the RMS, rad.
    pub rms: f64,
    /// Of the mean, rad.
    pub mean: f64,
    /// Of the 95th percentile, rad.
    pub p95: f64,
    /// Of the share within the allowable error, if one is set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub within_allowable: Option<f64>,
}

/// A difference of one statistic between two profiles on the same draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Paired {
    /// The second profile's statistic minus the first's, rad: negative when
    /// the second has the smaller error.
    pub difference: f64,
    /// Its paired bootstrap standard error, rad.
    pub se: f64,
    /// Whether `|difference| > 2 se` ([`HOLDS_BEYOND`]): the ordering of the
    /// two is beyond the sampling error of the draws.
    pub holds: bool,
}

impl Paired {
    fn new(difference: f64, resampled: impl Iterator<Item = f64>) -> Paired {
        let se = sd(resampled);
        Paired {
            difference,
            se,
            holds: difference.abs() > HOLDS_BEYOND * se,
        }
    }
}

/// Two profiles compared on the same draws.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Comparison {
    /// The first profile's label (the earlier in the recipe).
    pub first: String,
    /// The second profile's label.
    pub second: String,
    /// RMS of the second minus RMS of the first.
    pub rms: Paired,
    /// 95th percentile of the second minus that of the first.
    pub p95: Paired,
}

/// The four statistics of one profile on one resample (or on the draws).
#[derive(Debug, Clone, Copy)]
struct Stats {
    rms: f64,
    mean: f64,
    p95: f64,
    within: f64,
}

/// One profile's errors, prepared for resampling.
struct Prepared {
    /// `|ε|` per draw, `+∞` where the draw failed.
    error: Vec<f64>,
    /// Position of each draw in the ascending order of `error`.
    rank: Vec<u32>,
    /// `error` in ascending order.
    sorted: Vec<f64>,
    /// Draws that did not fail.
    finite: usize,
}

impl Prepared {
    fn new(errors: &[Option<f64>]) -> Prepared {
        let error: Vec<f64> = errors
            .iter()
            .map(|e| e.map_or(f64::INFINITY, f64::abs))
            .collect();
        let mut order: Vec<u32> = (0..error.len() as u32).collect();
        order.sort_by(|&a, &b| error[a as usize].total_cmp(&error[b as usize]));
        let mut rank = vec![0u32; error.len()];
        for (position, &i) in order.iter().enumerate() {
            rank[i as usize] = position as u32;
        }
        let sorted: Vec<f64> = order.iter().map(|&i| error[i as usize]).collect();
        let finite = sorted.iter().filter(|e| e.is_finite()).count();
        Prepared {
            error,
            rank,
            sorted,
            finite,
        }
    }

    /// The statistics on the draws `indices`; `counts` is scratch space of
    /// one slot per draw.
    fn stats(&self, indices: &[u32], allowable: Option<f64>, counts: &mut [u32]) -> Stats {
        counts.fill(0);
        let (mut sum, mut squares, mut ok, mut within) = (0.0, 0.0, 0usize, 0usize);
        let a = allowable.unwrap_or(f64::NEG_INFINITY);
        for &i in indices {
            let i = i as usize;
            let x = self.error[i];
            counts[self.rank[i] as usize] += 1;
            if x.is_finite() {
                sum += x;
                squares += x * x;
                ok += 1;
                if x <= a {
                    within += 1;
                }
            }
        }
        if ok == 0 {
            return Stats {
                rms: f64::NAN,
                mean: f64::NAN,
                p95: f64::NAN,
                within: 0.0,
            };
        }
        // The nearest-rank 95th percentile is the `ok − rank + 1`-th largest
        // finite error drawn: count down from the largest.
        let rank = ((0.95 * ok as f64).ceil() as usize).clamp(1, ok);
        let from_top = ok - rank + 1;
        let (mut seen, mut p95) = (0usize, f64::NAN);
        for position in (0..self.finite).rev() {
            seen += counts[position] as usize;
            if seen >= from_top {
                p95 = self.sorted[position];
                break;
            }
        }
        Stats {
            rms: (squares / ok as f64).sqrt(),
            mean: sum / ok as f64,
            p95,
            within: within as f64 / indices.len() as f64,
        }
    }
}

/// The standard deviation (denominator `n − 1`) of `values`.
fn sd(values: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = values.collect();
    let n = v.len() as f64;
    if v.len() < 2 {
        return f64::NAN;
    }
    let mean = v.iter().sum::<f64>() / n;
    (v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)).sqrt()
}

/// What the bootstrap finds: every profile's standard errors, and every
/// pair of profiles compared.
#[derive(Debug, Clone, PartialEq)]
pub struct Bootstrap {
    /// Per profile, in the order given.
    pub standard_errors: Vec<StandardErrors>,
    /// Every pair `(i, j)` with `i < j`, in the order `(0, 1), (0, 2), …,
    /// (1, 2), …`.
    pub comparisons: Vec<Comparison>,
}

/// Bootstraps the errors of every profile (`errors[p][k]`: profile `p` on
/// draw `k`, `None` where it failed; every profile on the same draws) with
/// `resamples` resamples seeded by `seed` (see the module's documentation).
///
/// # Panics
/// If the profiles do not have the same number of draws, or `labels` is not
/// one per profile.
pub fn bootstrap(
    labels: &[String],
    errors: &[Vec<Option<f64>>],
    allowable: Option<f64>,
    seed: u64,
    resamples: usize,
) -> Bootstrap {
    assert_eq!(labels.len(), errors.len(), "one label per profile");
    let draws = errors.first().map_or(0, Vec::len);
    assert!(
        errors.iter().all(|e| e.len() == draws),
        "every profile on the same draws"
    );
    let prepared: Vec<Prepared> = errors.iter().map(|e| Prepared::new(e)).collect();
    // The differences themselves from the summaries the tables print (their
    // sums in ascending order, so a difference is exactly the two printed
    // statistics' difference).
    let full: Vec<Stats> = errors
        .iter()
        .map(|e| {
            let s = crate::Summary::of(e, allowable);
            Stats {
                rms: s.rms,
                mean: s.mean,
                p95: s.p95,
                within: s.within_allowable.unwrap_or(0.0),
            }
        })
        .collect();
    // resampled[b][p]: profile p's statistics on resample b.
    let resampled: Vec<Vec<Stats>> = (0..resamples)
        .into_par_iter()
        .map_init(
            || (vec![0u32; draws], vec![0u32; draws]),
            |(indices, counts), b| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                rng.set_stream(b as u64 + 1);
                for i in indices.iter_mut() {
                    *i = ((u128::from(rng.next_u64()) * draws as u128) >> 64) as u32;
                }
                prepared
                    .iter()
                    .map(|p| p.stats(indices, allowable, counts))
                    .collect()
            },
        )
        .collect();
    let column = |p: usize, f: fn(&Stats) -> f64| resampled.iter().map(move |r| f(&r[p]));
    let standard_errors = (0..prepared.len())
        .map(|p| StandardErrors {
            rms: sd(column(p, |s| s.rms)),
            mean: sd(column(p, |s| s.mean)),
            p95: sd(column(p, |s| s.p95)),
            within_allowable: allowable.map(|_| sd(column(p, |s| s.within))),
        })
        .collect();
    let mut comparisons = Vec::new();
    for i in 0..prepared.len() {
        for j in i + 1..prepared.len() {
            let paired = |f: fn(&Stats) -> f64| {
                Paired::new(
                    f(&full[j]) - f(&full[i]),
                    resampled.iter().map(|r| f(&r[j]) - f(&r[i])),
                )
            };
            comparisons.push(Comparison {
                first: labels[i].clone(),
                second: labels[j].clone(),
                rms: paired(|s| s.rms),
                p95: paired(|s| s.p95),
            });
        }
    }
    Bootstrap {
        standard_errors,
        comparisons,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Summary;

    /// Errors of two profiles on `n` draws: the second is the first scaled
    /// by 0.9 plus a little of its own.
    fn two(n: usize, seed: u64) -> Vec<Vec<Option<f64>>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for _ in 0..n {
            let x = u();
            a.push(Some(x));
            b.push(Some(0.9 * x + 0.01 * u()));
        }
        vec![a, b]
    }

    fn labels() -> Vec<String> {
        vec!["a".into(), "b".into()]
    }

    #[test]
    fn the_statistics_on_every_draw_once_are_the_summarys() {
        let mut e = two(1001, 3);
        e[0][17] = None;
        for profile in &e {
            let s = Summary::of(profile, Some(0.3));
            let p = Prepared::new(profile);
            let all: Vec<u32> = (0..profile.len() as u32).collect();
            let t = p.stats(&all, Some(0.3), &mut vec![0; profile.len()]);
            // The sums in draw order rather than ascending: the last bit.
            let close = |a: f64, b: f64| (a - b).abs() <= 4.0 * f64::EPSILON * b;
            assert!(close(t.rms, s.rms) && close(t.mean, s.mean), "{t:?} {s:?}");
            assert_eq!((t.p95, Some(t.within)), (s.p95, s.within_allowable));
        }
    }

    #[test]
    fn standard_errors_are_seeded_and_shrink_as_one_over_root_n() {
        let e = two(4000, 1);
        let b = bootstrap(&labels(), &e, Some(0.5), 7, 400);
        assert_eq!(b, bootstrap(&labels(), &e, Some(0.5), 7, 400));
        // The same in a pool of one thread: each resample has its own stream.
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| bootstrap(&labels(), &e, Some(0.5), 7, 400));
        assert_eq!(b, one);
        assert_ne!(b, bootstrap(&labels(), &e, Some(0.5), 8, 400));
        // Uniform errors on [0, 1]: the mean's SE is 1/√(12 n), the share
        // within 0.5's is 1/(2√n).
        let se = &b.standard_errors[0];
        let n = 4000f64;
        assert!(
            (se.mean / (1.0 / (12.0 * n).sqrt()) - 1.0).abs() < 0.15,
            "{se:?}"
        );
        let share = se.within_allowable.unwrap();
        assert!((share / (0.5 / n.sqrt()) - 1.0).abs() < 0.15, "{se:?}");
        // Sixteen times the draws: a quarter of the error.
        let e16 = two(64_000, 1);
        let b16 = bootstrap(&labels(), &e16, Some(0.5), 7, 400);
        let s16 = &b16.standard_errors[0];
        for (what, small, large) in [
            ("rms", se.rms, s16.rms),
            ("mean", se.mean, s16.mean),
            ("p95", se.p95, s16.p95),
        ] {
            let ratio = small / large;
            assert!((3.2..5.0).contains(&ratio), "{what}: {small} / {large}");
        }
    }

    #[test]
    fn a_paired_difference_is_far_surer_than_the_two_errors_apart() {
        let e = two(2000, 5);
        let b = bootstrap(&labels(), &e, None, 11, 400);
        let c = &b.comparisons[0];
        assert_eq!((c.first.as_str(), c.second.as_str()), ("a", "b"));
        let (sa, sb) = (&b.standard_errors[0], &b.standard_errors[1]);
        let ra = Summary::of(&e[0], None).rms;
        let rb = Summary::of(&e[1], None).rms;
        assert_eq!(c.rms.difference, rb - ra);
        assert!(c.rms.difference < 0.0 && c.rms.holds);
        // The unpaired SE of the difference would be √(sa² + sb²): the
        // draws the two share make the paired one several times smaller.
        let unpaired = (sa.rms * sa.rms + sb.rms * sb.rms).sqrt();
        assert!(c.rms.se < unpaired / 5.0, "{} vs {unpaired}", c.rms.se);
        assert!(b.standard_errors[0].within_allowable.is_none());
        // A profile against itself: no difference, which does not hold.
        let same = bootstrap(&labels(), &[e[0].clone(), e[0].clone()], None, 11, 50);
        assert_eq!(same.comparisons[0].rms.difference, 0.0);
        assert!(!same.comparisons[0].rms.holds && !same.comparisons[0].p95.holds);
    }
}
