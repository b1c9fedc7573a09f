//! regen-core: physics and optimal control of variable impedance actuators whose damper
//! is a DC motor with hybrid dynamic/regenerative braking (Wu & Howard).
//!
//! Pure Rust (nalgebra); the Python binding lives in the `regen-py` crate.
//!
//! - [`circuit`]: the simulated test rig of the damping module (paper §III-D).
//! - [`damping`]: the damping module (schemes, duty cycles, `d(u)`, `P_rege`).
//! - [`losses`]: the hardware's optional loss terms (servo electrics, gearbox, Coulomb
//!   friction, storage threshold).
//! - [`models`]: the ideal-VIA pendulum and MACCEPA-VD, with Jacobians and energy flows.
//! - [`integrator`], [`simulate`]: RK4 with exact discrete Jacobians and energy quadrature.
//! - [`identify`]: segment sensitivities (states, parameters) for fitting the plant to logs.
//! - [`ilqr`]: box-constrained iLQR; [`ocp`], [`costs`]: the problems it solves.
//! - [`setup`]: the experiments' typed set-ups, whose defaults are the packaged TOML files
//!   (`experiments/`, compiled in: [`setup::packaged`]).
//! - [`pipeline`]: plan → execute → observe, shared by the experiments.
//! - [`pendulum_study`], [`reach`], [`targets`], [`metrics`]: the paper's experiments;
//!   [`condition`]: the reaching conditions; [`execution`]: how a plan meets the plant (open
//!   loop, gains, MPC).

#[macro_use]
pub mod choice;
pub mod circuit;
pub mod condition;
pub mod control;
pub mod costs;
pub mod damping;
pub mod error;
pub mod execution;
pub mod identify;
pub mod ilqr;
pub mod integrator;
pub mod losses;
pub mod metrics;
pub mod models;
pub mod ocp;
pub mod pendulum_study;
pub mod pipeline;
pub mod reach;
pub mod setup;
pub mod simulate;
pub mod targets;

pub use error::{RegenError, Result};
