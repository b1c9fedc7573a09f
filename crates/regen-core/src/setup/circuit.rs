//! The circuit test's set-up (`experiments/circuit_test.toml`; docs/MODEL.md §2).

use serde::{Deserialize, Serialize};

use super::{Setup, check, check_count, config, within};
use crate::circuit::RigParams;
use crate::error::Result;

/// The most commands of one sweep, and the most repetitions per command.
pub const MAX_COMMANDS: usize = 1_000;
pub const MAX_REPS: usize = 10_000;

/// The simulated test rig and the commands it is read at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircuitSetup {
    pub rig: RigParams,
    pub sweep: CircuitSweep,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CircuitSweep {
    /// Commands `u ∈ [0, 1]`.
    pub u: Vec<f64>,
    /// Readings per command.
    pub reps: usize,
    /// Seed of the reading noise.
    pub seed: u64,
}

impl Setup for CircuitSetup {
    const NAME: &'static str = "circuit-test";
    const DEFAULTS: &'static str = super::packaged::CIRCUIT_TEST;

    fn validate(&self) -> Result<()> {
        self.rig
            .motor
            .validate()
            .map_err(|e| within("rig.motor", e))?;
        self.rig.validate().map_err(|e| within("rig", e))?;
        let s = &self.sweep;
        if s.u.is_empty() || s.u.len() > MAX_COMMANDS {
            return Err(config(
                "sweep.u",
                &format!("must hold 1 to {MAX_COMMANDS} commands"),
            ));
        }
        for &u in &s.u {
            check("sweep.u", u, |v| (0.0..=1.0).contains(&v), "in [0, 1]")?;
        }
        check_count("sweep.reps", s.reps, 1, MAX_REPS)
    }
}
