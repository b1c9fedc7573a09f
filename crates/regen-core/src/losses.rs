//! The hardware's losses (docs/MODEL.md §9): optional terms of the MACCEPA-VD model, each
//! off by default (the paper's lossless model, Table I, is then unchanged bit for bit).
//!
//! - [`ServoDrive`]: the servos' electrical side (copper and gear losses, a driver that may
//!   or may not return energy to its supply); energy books and costs only.
//! - [`Losses::gear_efficiency`]: the damper gearbox's efficiency `η_g` (the link sees the
//!   generator's torque divided by `η_g`).
//! - [`Coulomb`]: Coulomb friction on the link and on the damper rotor, `τ_c·tanh(q̇/v_c)`.
//! - [`Storage`]: a storage voltage and the rectifier's diode drops, below which the
//!   regenerative branch does not conduct, and the store's charging efficiency.
//!
//! The laws here are scalar and know no model; `models::maccepa` composes them.

use serde::{Deserialize, Serialize};

use crate::error::{Result, check_non_negative, check_positive, check_range};

/// The servos' motors and gearheads (both servos alike).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ServoDrive {
    /// Motor torque constant `k_s` (= back-EMF constant), N·m/A.
    pub k_s: f64,
    /// Winding resistance `R_s`, Ω.
    pub r_s: f64,
    /// Gear ratio `n_s` (motor turns per output turn).
    pub n_s: f64,
    /// Gearhead efficiency `η_s ∈ (0, 1]`.
    pub eta_s: f64,
    /// Whether the driver returns a negative electrical power to the supply (a four-quadrant
    /// driver); a hobby servo's does not, and its supply sees `max(P_el, 0)`.
    pub regenerative: bool,
}

/// Coulomb friction `τ_c·tanh(q̇/v_c)` at the joint: the link's own and the damper rotor's
/// (at the motor shaft, reflected to the joint as `n_d·τ_rotor`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Coulomb {
    /// The link's Coulomb friction torque, N·m.
    pub link: f64,
    /// The damper rotor's Coulomb friction torque at the motor shaft, N·m.
    pub rotor: f64,
    /// The smoothing speed `v_c` at the joint, rad/s (the law is `tanh(q̇/v_c)`).
    pub speed: f64,
}

/// The store as a voltage behind the rectifier: the regenerative branch conducts only while
/// the back-EMF `n_d k_t |q̇|` exceeds `V_s + 2 V_D`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Storage {
    /// Storage voltage `V_s`, V.
    pub voltage: f64,
    /// Forward drop `V_D` of one rectifier diode (two conduct), V.
    pub diode_drop: f64,
    /// Charging efficiency `η_c ∈ (0, 1]`: the share of `V_s·I` that is stored.
    pub efficiency: f64,
    /// Width of the threshold's smoothing in the planner's model, V (0: the exact law; the
    /// plants the movements run on always use the exact law).
    pub width: f64,
}

/// The optional loss terms (`[losses]` of a reaching set-up). Absent sections are off.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Losses {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub servo: Option<ServoDrive>,
    /// The damper gearbox's efficiency `η_g ∈ (0, 1]`; absent: 1 (lossless).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gear_efficiency: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coulomb: Option<Coulomb>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub storage: Option<Storage>,
}

impl Losses {
    /// No loss term on: the paper's model.
    pub fn is_off(&self) -> bool {
        *self == Self::default()
    }

    /// Whether a term makes the joint's resisting torque nonlinear in `q̇` (Coulomb
    /// friction, the storage threshold): the model then takes the generic RK4 paths.
    pub fn nonlinear(&self) -> bool {
        self.coulomb.is_some() || self.storage.is_some()
    }

    /// `η_g` (1 when the term is off).
    #[inline]
    pub fn eta_g(&self) -> f64 {
        self.gear_efficiency.unwrap_or(1.0)
    }

    /// The same terms with the storage threshold exact (the plants movements run on).
    pub fn exact(mut self) -> Self {
        if let Some(s) = &mut self.storage {
            s.width = 0.0;
        }
        self
    }

    /// Field names are relative to `[losses]`.
    pub fn validate(&self) -> Result<()> {
        if let Some(s) = &self.servo {
            check_positive("servo.k_s", s.k_s)?;
            check_non_negative("servo.r_s", s.r_s)?;
            check_positive("servo.n_s", s.n_s)?;
            check_efficiency("servo.eta_s", s.eta_s)?;
        }
        if let Some(e) = self.gear_efficiency {
            check_efficiency("gear_efficiency", e)?;
        }
        if let Some(c) = &self.coulomb {
            check_non_negative("coulomb.link", c.link)?;
            check_non_negative("coulomb.rotor", c.rotor)?;
            check_positive("coulomb.speed", c.speed)?;
        }
        if let Some(s) = &self.storage {
            check_non_negative("storage.voltage", s.voltage)?;
            check_non_negative("storage.diode_drop", s.diode_drop)?;
            check_efficiency("storage.efficiency", s.efficiency)?;
            check_non_negative("storage.width", s.width)?;
        }
        Ok(())
    }
}

fn check_efficiency(name: &str, v: f64) -> Result<()> {
    check_positive(name, v)?;
    check_range(name, v, 0.0, 1.0)
}

/// Coulomb friction as the model uses it: one torque at the joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoulombAtJoint {
    /// `τ_link + n_d·τ_rotor`, N·m.
    pub torque: f64,
    /// `v_c`, rad/s.
    pub speed: f64,
}

/// The loss terms as the model uses them (circuit values folded in). The default is the
/// lossless model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LossTerms {
    pub servo: Option<ServoDrive>,
    /// `η_g` (1: lossless).
    pub eta_g: f64,
    pub coulomb: Option<CoulombAtJoint>,
    pub storage: Option<StorageBranch>,
}

impl Default for LossTerms {
    fn default() -> Self {
        Self {
            servo: None,
            eta_g: 1.0,
            coulomb: None,
            storage: None,
        }
    }
}

impl LossTerms {
    /// The terms of `losses` with the damper circuit `(k_t, R_m, R_l, n_d)`.
    pub fn new(losses: &Losses, k_t: f64, r_m: f64, r_l: f64, n_d: f64) -> Self {
        Self {
            servo: losses.servo,
            eta_g: losses.eta_g(),
            coulomb: losses.coulomb.map(|c| CoulombAtJoint {
                torque: c.link + n_d * c.rotor,
                speed: c.speed,
            }),
            storage: losses
                .storage
                .map(|s| StorageBranch::new(&s, k_t, n_d, r_m, r_l)),
        }
    }

    /// A term nonlinear in `q̇` is on (Coulomb friction, the storage threshold).
    #[inline(always)]
    pub fn nonlinear(&self) -> bool {
        self.coulomb.is_some() || self.storage.is_some()
    }
}

/// A scalar and its first two derivatives in one variable.
pub type Scalar2 = [f64; 3];

/// `ramp_w(z) = ½ (z + √(z² + w²))`, the smoothed `max(z, 0)`, with its derivatives; the
/// exact ramp at `w = 0` (derivative 0 at `z = 0`, the non-conducting side).
#[inline]
pub fn smooth_ramp(z: f64, w: f64) -> Scalar2 {
    if w > 0.0 {
        let s = (z * z + w * w).sqrt();
        [
            0.5 * (z + s),
            0.5 * (1.0 + z / s),
            0.5 * w * w / (s * s * s),
        ]
    } else if z > 0.0 {
        [z, 1.0, 0.0]
    } else {
        [0.0, 0.0, 0.0]
    }
}

/// The smoothed unit step `σ_ε(P) = ½ (1 + P/√(P² + ε²))` and its derivatives; exact at
/// `ε = 0`: 1 for `P ≥ 0` (a servo at rest holds its load as when it drives it), else 0.
#[inline]
pub fn smooth_step(p: f64, eps: f64) -> Scalar2 {
    if eps > 0.0 {
        let r = (p * p + eps * eps).sqrt();
        let r3 = r * r * r;
        [
            0.5 * (1.0 + p / r),
            0.5 * eps * eps / r3,
            -1.5 * eps * eps * p / (r3 * r * r),
        ]
    } else if p >= 0.0 {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 0.0, 0.0]
    }
}

/// A function of two scalars `(P, T)` with its gradient and Hessian.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TwoVar {
    pub value: f64,
    pub d_p: f64,
    pub d_t: f64,
    pub d_pp: f64,
    pub d_pt: f64,
    pub d_tt: f64,
}

/// The parts of one servo's electrical power.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ServoPowers {
    /// `P_el = k_s n_s θ̇ I + R_s I²`, W (negative while the spring drives the servo back
    /// through a lossy gear faster than the copper heats).
    pub electrical: f64,
    /// `R_s I²`, W.
    pub copper: f64,
    /// The gearhead's loss `k_s n_s θ̇ I − τ θ̇ ≥ 0`, W.
    pub gear: f64,
    /// What the supply delivers: `P_el`, or `max(P_el, 0)` for a driver that does not
    /// regenerate, W.
    pub supply: f64,
}

impl ServoDrive {
    /// `R_s/(n_s k_s)²`: `R_s I² = c·(τ·g)²` with the motor current `I = τ g/(n_s k_s)`.
    #[inline]
    fn copper_gain(&self) -> f64 {
        self.r_s / (self.n_s * self.k_s).powi(2)
    }

    /// The gear factor `g(P) = η + (1/η − η)·σ(P)`: the motor torque is `τ·g/n_s`, `τ/(n_s η)`
    /// while the servo does positive work `P = τ θ̇` and `τ η/n_s` while it is driven back.
    #[inline]
    fn gear_factor(&self, p: f64, eps: f64) -> Scalar2 {
        let s = smooth_step(p, eps);
        let k = 1.0 / self.eta_s - self.eta_s;
        [self.eta_s + k * s[0], k * s[1], k * s[2]]
    }

    /// `P_el(P, T) = P·g(P) + c·T²·g(P)²` (`P = τθ̇`, `T = τ`) with its derivatives, the
    /// step in `g` smoothed over `eps` (W).
    ///
    /// Why this form: `k_s n_s θ̇ I = n_s θ̇ τ_m = θ̇ τ g` and `R_s I² = R_s (τ g)²/(n_s k_s)²`.
    pub fn electrical(&self, p: f64, t: f64, eps: f64) -> TwoVar {
        let [g, g1, g2] = self.gear_factor(p, eps);
        let c = self.copper_gain();
        TwoVar {
            value: p * g + c * t * t * g * g,
            d_p: g + p * g1 + 2.0 * c * t * t * g * g1,
            d_t: 2.0 * c * t * g * g,
            d_pp: 2.0 * g1 + p * g2 + 2.0 * c * t * t * (g1 * g1 + g * g2),
            d_pt: 4.0 * c * t * g * g1,
            d_tt: 2.0 * c * g * g,
        }
    }

    /// The exact books of one servo delivering torque `t` at speed `speed` (`P = t·speed`).
    pub fn powers(&self, t: f64, speed: f64) -> ServoPowers {
        let p = t * speed;
        let g = self.gear_factor(p, 0.0)[0];
        let copper = self.copper_gain() * (t * g).powi(2);
        let shaft_motor = p * g;
        let electrical = shaft_motor + copper;
        ServoPowers {
            electrical,
            copper,
            gear: shaft_motor - p,
            supply: if self.regenerative {
                electrical
            } else {
                electrical.max(0.0)
            },
        }
    }
}

/// The regenerative branch behind the rectifier, from the damper's circuit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StorageBranch {
    /// `n_d k_t`, V·s/rad at the joint (the back-EMF per joint speed).
    pub emf_gain: f64,
    /// `R_m + R_l`, Ω.
    pub resistance: f64,
    /// `V_s + 2 V_D`, V.
    pub threshold: f64,
    pub voltage: f64,
    pub diode_drop: f64,
    pub efficiency: f64,
    /// Smoothing width, V (0: exact).
    pub width: f64,
}

/// The branch's current and torque at one joint speed, with derivatives in `q̇`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BranchState {
    /// `|I|`, A: `(ramp(e − V₀) + ramp(−e − V₀))/R`, `e = n_d k_t q̇`.
    pub current: Scalar2,
    /// The branch's braking torque at the joint (circuit side, per unit duty),
    /// `n_d k_t (ramp(e − V₀) − ramp(−e − V₀))/R`, N·m; odd in `q̇`.
    pub torque: Scalar2,
}

impl StorageBranch {
    pub fn new(storage: &Storage, k_t: f64, n_d: f64, r_m: f64, r_l: f64) -> Self {
        Self {
            emf_gain: n_d * k_t,
            resistance: r_m + r_l,
            threshold: storage.voltage + 2.0 * storage.diode_drop,
            voltage: storage.voltage,
            diode_drop: storage.diode_drop,
            efficiency: storage.efficiency,
            width: storage.width,
        }
    }

    /// The branch at joint speed `qdot`. Written as the difference (torque) and sum
    /// (current) of the two rectifier half-waves, so that the smoothed law is smooth at
    /// `q̇ = 0` too and the exact law at `V₀ = 0` is the resistor store's `n_d² k_t² q̇/R`.
    #[inline]
    pub fn at(&self, qdot: f64) -> BranchState {
        let k = self.emf_gain;
        let e = k * qdot;
        let pos = smooth_ramp(e - self.threshold, self.width);
        let neg = smooth_ramp(-e - self.threshold, self.width);
        let r = 1.0 / self.resistance;
        let current = [
            (pos[0] + neg[0]) * r,
            k * (pos[1] - neg[1]) * r,
            k * k * (pos[2] + neg[2]) * r,
        ];
        let torque = [
            k * (pos[0] - neg[0]) * r,
            k * k * (pos[1] + neg[1]) * r,
            k * k * k * (pos[2] - neg[2]) * r,
        ];
        BranchState { current, torque }
    }
}

/// `τ_c·tanh(q̇/v_c)` with its first two derivatives in `q̇`.
#[inline]
pub fn coulomb_torque(tau_c: f64, v_c: f64, qdot: f64) -> Scalar2 {
    let t = (qdot / v_c).tanh();
    let sech2 = 1.0 - t * t;
    [
        tau_c * t,
        tau_c * sech2 / v_c,
        -2.0 * tau_c * t * sech2 / (v_c * v_c),
    ]
}

#[cfg(test)]
mod tests;
