//! The four experimental conditions of the reaching experiment (paper §V-C): which
//! impedance channels the planner may vary.

use crate::error::{RegenError, Result};

/// Which impedance channels the planner may vary (paper §V-C).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Condition {
    /// Fixed stiffness, fixed damping: `u1 = q*` stepped at onset, `u2`, `u3` constant.
    Fsfd,
    /// Fixed stiffness, variable damping: only `u3` optimised.
    Fsvd,
    /// Variable stiffness, fixed damping: `u1`, `u2` optimised.
    Vsfd,
    /// Variable stiffness and damping: all three optimised.
    Vsvd,
}

impl Condition {
    pub const ALL: [Condition; 4] = [Self::Fsfd, Self::Fsvd, Self::Vsfd, Self::Vsvd];

    pub fn name(&self) -> &'static str {
        match self {
            Self::Fsfd => "FSFD",
            Self::Fsvd => "FSVD",
            Self::Vsfd => "VSFD",
            Self::Vsvd => "VSVD",
        }
    }

    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|c| c.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                RegenError::InvalidInput(format!(
                    "unknown condition `{name}` (FSFD, FSVD, VSFD, VSVD)"
                ))
            })
    }

    pub fn varies_stiffness(&self) -> bool {
        matches!(self, Self::Vsfd | Self::Vsvd)
    }

    pub fn varies_damping(&self) -> bool {
        matches!(self, Self::Fsvd | Self::Vsvd)
    }
}
