//! Reaching targets of the consecutive-reaching experiment (docs/MODEL.md §5).
//!
//! Each trial draws from its own ChaCha8 stream (seed, stream = trial index), so a
//! trial's targets do not depend on how many trials are drawn or on thread count.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{RegenError, Result};

/// How targets are drawn: `q*_i ~ U[lo, hi]`, redrawn until `|q*_i − q*_{i−1}| ≥ s_min`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetSpec {
    pub lo: f64,
    pub hi: f64,
    pub min_step: f64,
    /// `q*_0`, the position the first movement starts from.
    pub start: f64,
}

impl TargetSpec {
    pub fn validate(&self) -> Result<()> {
        if !(self.lo.is_finite() && self.hi.is_finite() && self.lo < self.hi) {
            return Err(RegenError::InvalidInput(format!(
                "target range [{}, {}] must be finite with lo < hi",
                self.lo, self.hi
            )));
        }
        if !self.start.is_finite() {
            return Err(RegenError::InvalidParameter {
                name: "start".into(),
                value: self.start,
                reason: "must be finite".into(),
            });
        }
        // From the middle of the range the farthest target is (hi − lo)/2 away: a larger
        // or equal minimum step leaves a set of measure zero and the sampler would hang.
        let half = 0.5 * (self.hi - self.lo);
        if !(self.min_step.is_finite() && self.min_step >= 0.0 && self.min_step < half) {
            return Err(RegenError::InvalidParameter {
                name: "s_min".into(),
                value: self.min_step,
                reason: format!(
                    "must lie in [0, {half}) (half the target range), or some targets cannot be followed"
                ),
            });
        }
        Ok(())
    }
}

/// Targets of trial `trial`: `n` values.
pub fn draw_trial_targets(spec: &TargetSpec, seed: u64, trial: u64, n: usize) -> Result<Vec<f64>> {
    spec.validate()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(trial);
    let mut out = Vec::with_capacity(n);
    let mut prev = spec.start;
    for _ in 0..n {
        // A point near the middle still has ≥ 1 − 2·s_min/(hi−lo) of the range to go to,
        // so this loop ends quickly; the cap turns a pathological spec into an error.
        let mut drawn = None;
        for _ in 0..100_000 {
            let q = rng.random_range(spec.lo..=spec.hi);
            if (q - prev).abs() >= spec.min_step {
                drawn = Some(q);
                break;
            }
        }
        let q = drawn.ok_or_else(|| {
            RegenError::InvalidInput("target sampler found no admissible target".into())
        })?;
        out.push(q);
        prev = q;
    }
    Ok(out)
}

/// Targets of trials `0 … trials−1`.
pub fn draw_targets(
    spec: &TargetSpec,
    seed: u64,
    trials: usize,
    n: usize,
) -> Result<Vec<Vec<f64>>> {
    (0..trials as u64)
        .map(|t| draw_trial_targets(spec, seed, t, n))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_3, FRAC_PI_6};

    fn spec() -> TargetSpec {
        TargetSpec {
            lo: -FRAC_PI_3,
            hi: FRAC_PI_3,
            min_step: FRAC_PI_6,
            start: 0.0,
        }
    }

    #[test]
    fn targets_respect_range_and_minimum_step() {
        let all = draw_targets(&spec(), 0, 20, 25).unwrap();
        for trial in &all {
            assert_eq!(trial.len(), 25);
            let mut prev = 0.0;
            for &q in trial {
                assert!((-FRAC_PI_3..=FRAC_PI_3).contains(&q));
                assert!((q - prev).abs() >= FRAC_PI_6);
                prev = q;
            }
        }
    }

    #[test]
    fn targets_are_deterministic_per_trial() {
        let a = draw_targets(&spec(), 42, 5, 10).unwrap();
        let b = draw_targets(&spec(), 42, 3, 10).unwrap();
        assert_eq!(a[..3], b[..]);
        assert_eq!(draw_trial_targets(&spec(), 42, 4, 10).unwrap(), a[4]);
        assert_ne!(draw_targets(&spec(), 43, 1, 10).unwrap()[0], a[0]);
        assert_ne!(a[0], a[1]);
    }

    #[test]
    fn the_papers_minimum_step_is_rejected() {
        let bad = TargetSpec {
            min_step: FRAC_PI_3,
            ..spec()
        };
        assert!(draw_targets(&bad, 0, 1, 3).is_err());
        assert!(
            draw_targets(
                &TargetSpec {
                    lo: 1.0,
                    hi: 0.0,
                    ..spec()
                },
                0,
                1,
                3
            )
            .is_err()
        );
    }
}
