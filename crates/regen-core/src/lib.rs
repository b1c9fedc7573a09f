//! regen-core: physics and optimal control of variable impedance actuators whose damper
//! is a DC motor with hybrid dynamic/regenerative braking (Wu & Howard).
//!
//! Pure Rust (nalgebra); the Python binding lives in the `regen-py` crate.

pub mod circuit;
pub mod damping;
pub mod error;

pub use error::{RegenError, Result};
