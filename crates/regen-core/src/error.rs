//! One error type for the whole core. The Python binding maps each variant onto an
//! exception class (`InvalidParameter` → `regendamp.InvalidParameter(RegenError, ValueError)`).

use thiserror::Error;

#[derive(Debug, Clone, PartialEq, Error)]
pub enum RegenError {
    /// A parameter is out of its physical or numerical range (the caller's input is at fault).
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        name: String,
        value: f64,
        reason: String,
    },
    /// Inputs are inconsistent with each other (wrong lengths, incompatible options).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// A computation produced NaN or infinity where a finite number was required.
    #[error("non-finite value: {0}")]
    NonFinite(String),
    /// The run was cancelled by the caller (Ctrl-C in the front end).
    #[error("cancelled")]
    Cancelled,
    /// A set-up is malformed: an unknown key, a wrong type or an out-of-range value. The
    /// message starts with the field's dotted path.
    #[error("{0}")]
    Config(String),
}

pub type Result<T> = std::result::Result<T, RegenError>;

/// Validation helpers used by every parameter struct's `validate`.
pub(crate) fn check_finite(name: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(RegenError::InvalidParameter {
            name: name.into(),
            value,
            reason: "must be finite".into(),
        })
    }
}

pub(crate) fn check_positive(name: &str, value: f64) -> Result<()> {
    check_finite(name, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(RegenError::InvalidParameter {
            name: name.into(),
            value,
            reason: "must be > 0".into(),
        })
    }
}

pub(crate) fn check_non_negative(name: &str, value: f64) -> Result<()> {
    check_finite(name, value)?;
    if value >= 0.0 {
        Ok(())
    } else {
        Err(RegenError::InvalidParameter {
            name: name.into(),
            value,
            reason: "must be >= 0".into(),
        })
    }
}

pub(crate) fn check_range(name: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    check_finite(name, value)?;
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(RegenError::InvalidParameter {
            name: name.into(),
            value,
            reason: format!("must lie in [{lo}, {hi}]"),
        })
    }
}
