//! One error type for the whole core. The Python binding maps each variant onto an
//! exception class (`InvalidParameter` → `regendamp.InvalidParameter(RegenError, ValueError)`).

use thiserror::Error;

/// A number as a message shows it: as written (`0.5`, `-1`, `100`) unless that runs long,
/// then in exponent form (`1e-300`, not three hundred digits).
pub fn number(x: f64) -> String {
    let plain = x.to_string();
    if plain.len() <= 16 {
        plain
    } else {
        format!("{x:e}")
    }
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum RegenError {
    /// A parameter is out of its physical or numerical range (the caller's input is at fault).
    #[error("invalid parameter `{name}` = {}: {reason}", number(*.value))]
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

impl RegenError {
    /// The error with `place` (e.g. `trial 3, movement 7`) after its message, in brackets.
    pub fn at(self, place: &str) -> Self {
        match self {
            Self::InvalidParameter {
                name,
                value,
                reason,
            } => Self::InvalidParameter {
                name,
                value,
                reason: format!("{reason} ({place})"),
            },
            Self::InvalidInput(m) => Self::InvalidInput(format!("{m} ({place})")),
            Self::NonFinite(m) => Self::NonFinite(format!("{m} ({place})")),
            Self::Config(m) => Self::Config(format!("{m} ({place})")),
            Self::Cancelled => Self::Cancelled,
        }
    }
}

/// Text for a one-line message: every control character escaped (`\n`, `\u{1b}`), and
/// the invisible ones that break or reorder a line (line and paragraph separators, zero
/// widths, bidirectional marks), so a user's key or value neither breaks the line nor
/// reaches the terminal.
pub fn escape_controls(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        let invisible = matches!(
            c,
            '\u{200B}'..='\u{200F}' | '\u{2028}'..='\u{202E}' | '\u{2060}'..='\u{2069}' | '\u{FEFF}'
        );
        if c.is_control() || invisible {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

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

#[cfg(test)]
mod tests {
    use super::{RegenError, escape_controls};

    #[test]
    fn a_place_follows_the_message_of_every_kind() {
        let at = |e: RegenError| e.at("trial 1, movement 2").to_string();
        assert_eq!(
            at(RegenError::NonFinite("state after step 14".into())),
            "non-finite value: state after step 14 (trial 1, movement 2)"
        );
        assert_eq!(
            at(RegenError::InvalidInput("x".into())),
            "invalid input: x (trial 1, movement 2)"
        );
        assert_eq!(
            at(RegenError::Config("a.b: bad".into())),
            "a.b: bad (trial 1, movement 2)"
        );
        assert_eq!(
            at(RegenError::InvalidParameter {
                name: "kappa".into(),
                value: -1.0,
                reason: "must be > 0".into()
            }),
            "invalid parameter `kappa` = -1: must be > 0 (trial 1, movement 2)"
        );
        assert_eq!(RegenError::Cancelled.at("x"), RegenError::Cancelled);
    }

    #[test]
    fn control_characters_are_escaped_and_nothing_else() {
        assert_eq!(escape_controls("a\nb\u{1b}[2J\t π"), r"a\nb\u{1b}[2J\t π");
        assert_eq!(escape_controls("plain `text`"), "plain `text`");
        assert_eq!(
            escape_controls("x\u{2028}y\u{202E}z\u{200B}\u{FEFF}"),
            r"x\u{2028}y\u{202e}z\u{200b}\u{feff}"
        );
    }
}

#[cfg(test)]
mod number_tests {
    use super::number;

    #[test]
    fn a_number_is_shown_as_written_unless_that_runs_long() {
        for (x, shown) in [
            (0.5, "0.5"),
            (-1.0, "-1"),
            (100.0, "100"),
            (1e10, "10000000000"),
            (0.0036, "0.0036"),
            (-1e-300, "-1e-300"),
            (1e300, "1e300"),
            (9.999999999999999e-19, "9.999999999999999e-19"),
            (f64::NAN, "NaN"),
            (f64::INFINITY, "inf"),
        ] {
            assert_eq!(number(x), shown, "{x:?}");
        }
    }
}
