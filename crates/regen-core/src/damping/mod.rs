//! The damping module (docs/MODEL.md §1): a DC motor braked through a switched circuit.
//!
//! Four schemes share one interface: for a command `u ∈ [0, 1]` the module yields the
//! damping coefficient `d(u)` and the regeneration coefficient `P0(u)`, so that the
//! damping torque is `d·q̇` and the power into the store is `P_rege = P0·q̇²`.
//! Both depend on `q̇²` only (four-switch bidirectional circuit).

use crate::error::{RegenError, Result, check_positive, check_range};

/// Circuit parameters of the damping motor and its store (paper §II-B, §III-D).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorCircuit {
    /// Torque constant `k_t` (= back-EMF constant `k_b`), Nm/A.
    pub k_t: f64,
    /// Motor terminal resistance `R_m`, Ω.
    pub r_m: f64,
    /// Load (store) resistance `R_l`, Ω.
    pub r_l: f64,
    /// Gear ratio `n_d` between the joint and the motor.
    pub n_d: f64,
}

impl MotorCircuit {
    pub fn validate(&self) -> Result<()> {
        check_positive("k_t", self.k_t)?;
        check_positive("r_m", self.r_m)?;
        check_positive("r_l", self.r_l)?;
        check_positive("n_d", self.n_d)
    }

    /// `n_d² k_t²`, the numerator shared by every damping bound.
    fn gain(&self) -> f64 {
        (self.n_d * self.k_t).powi(2)
    }

    /// Maximum damping of dynamic braking, `n_d² k_t² / R_m`.
    pub fn d1_bar(&self) -> f64 {
        self.gain() / self.r_m
    }

    /// Maximum damping of regenerative braking, `n_d² k_t² / (R_m + R_l)`.
    pub fn d2_bar(&self) -> f64 {
        self.gain() / (self.r_m + self.r_l)
    }

    /// Share of the generated power that reaches the load, `R_l / (R_m + R_l)`.
    pub fn alpha(&self) -> f64 {
        self.r_l / (self.r_m + self.r_l)
    }
}

/// The switching scheme of the module.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scheme {
    /// Scheme 1: the motor shorted with duty `u`; nothing is harvested.
    Dynamic,
    /// Scheme 2: the motor on the load with duty `u`.
    Regenerative,
    /// Scheme 3: regenerative up to `u_r`, then blended with dynamic braking.
    Hybrid,
    /// A constant damping `d`, realised by the hybrid module (so it regenerates as the
    /// hybrid module does at the command that gives this `d`). The command is ignored.
    Fixed { d: f64 },
}

/// Where the hybrid scheme switches from pure regenerative to blended braking. In a
/// set-up file: a number, or the string `"linear"`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "SwitchOverRepr", into = "SwitchOverRepr")]
pub enum SwitchOver {
    /// A given `u_r ∈ (0, 1)`; the paper uses 0.5.
    At(f64),
    /// `u_r = d2_bar / d3_bar`, which makes `d(u) = d3_bar·u` exactly linear.
    Linear,
}

/// The file form of [`SwitchOver`]: a number or `"linear"`.
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(untagged, expecting = "a number in (0, 1) or \"linear\"")]
enum SwitchOverRepr {
    At(f64),
    Named(String),
}

impl TryFrom<SwitchOverRepr> for SwitchOver {
    type Error = String;
    fn try_from(r: SwitchOverRepr) -> std::result::Result<Self, String> {
        match r {
            SwitchOverRepr::At(u) if u.is_finite() && u > 0.0 && u < 1.0 => Ok(Self::At(u)),
            SwitchOverRepr::At(u) => Err(format!("u_r = {u} must lie in (0, 1)")),
            SwitchOverRepr::Named(s) if s == "linear" => Ok(Self::Linear),
            SwitchOverRepr::Named(s) => {
                Err(format!("`{s}`: expected a number in (0, 1) or \"linear\""))
            }
        }
    }
}

impl From<SwitchOver> for SwitchOverRepr {
    fn from(s: SwitchOver) -> Self {
        match s {
            SwitchOver::At(u) => Self::At(u),
            SwitchOver::Linear => Self::Named("linear".into()),
        }
    }
}

/// Damping and regeneration coefficients at one command, with their derivatives in `u`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Coefficients {
    /// Damping coefficient `d(u)`, Nms/rad.
    pub d: f64,
    pub d_u: f64,
    pub d_uu: f64,
    /// Regeneration coefficient `P0(u)`: `P_rege = P0·q̇²`, W·s²/rad².
    pub p0: f64,
    pub p0_u: f64,
    pub p0_uu: f64,
}

/// PWM duty cycles of the two switches: `D_r` (load) and `D_d` (short).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DutyCycles {
    pub d_r: f64,
    pub d_d: f64,
}

/// A power and its partial derivatives in the command and the joint speed.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PowerTerm {
    pub value: f64,
    pub d_u: f64,
    pub d_qdot: f64,
    pub d_uu: f64,
    pub d_uqdot: f64,
    pub d_qdotqdot: f64,
}

/// A damping module: bounds `(d2_bar, d3_bar, alpha)`, a scheme and the switch-over point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingModule {
    pub d2_bar: f64,
    /// `d3_bar = d1_bar`, the maximum damping (all switches shorting the motor).
    pub d3_bar: f64,
    pub alpha: f64,
    pub u_r: f64,
    pub scheme: Scheme,
    /// Width of the smoothing of the duty-cycle kink at `u_r` (0 = the exact module).
    /// Only the optimiser's homotopy sets this; plants always run with 0.
    pub smoothing: f64,
    /// Whether [`DampingModule::coefficients`] returns the right-sided derivatives at the
    /// kink `u = u_r` (the values are continuous there; by default the derivatives are the
    /// left-sided ones, of the branch `u ≤ u_r`). Only the optimiser's linearisation on a
    /// breakpoint sets this, through [`DampingModule::with_right_derivatives`].
    pub right_derivatives_at_kink: bool,
}

impl DampingModule {
    /// Build from `(d2_bar, d3_bar, alpha)` directly (the pendulum study gives only these).
    pub fn from_bounds(
        d2_bar: f64,
        d3_bar: f64,
        alpha: f64,
        scheme: Scheme,
        switch_over: SwitchOver,
    ) -> Result<Self> {
        check_positive("d2_bar", d2_bar)?;
        check_positive("d3_bar", d3_bar)?;
        check_range("alpha", alpha, 0.0, 1.0)?;
        if d2_bar > d3_bar {
            return Err(RegenError::InvalidParameter {
                name: "d2_bar".into(),
                value: d2_bar,
                reason: format!("must not exceed d3_bar = {d3_bar} (a load only adds resistance)"),
            });
        }
        let u_r = match switch_over {
            SwitchOver::At(u_r) => u_r,
            SwitchOver::Linear => d2_bar / d3_bar,
        };
        if !(u_r.is_finite() && u_r > 0.0 && u_r < 1.0) {
            return Err(RegenError::InvalidParameter {
                name: "u_r".into(),
                value: u_r,
                reason: "must lie in (0, 1)".into(),
            });
        }
        let module = Self {
            d2_bar,
            d3_bar,
            alpha,
            u_r,
            scheme,
            smoothing: 0.0,
            right_derivatives_at_kink: false,
        };
        if let Scheme::Fixed { d } = scheme {
            check_range("d", d, 0.0, module.hybrid_max_damping())?;
        }
        Ok(module)
    }

    /// Build from the motor's circuit parameters.
    pub fn from_circuit(
        circuit: &MotorCircuit,
        scheme: Scheme,
        switch_over: SwitchOver,
    ) -> Result<Self> {
        circuit.validate()?;
        Self::from_bounds(
            circuit.d2_bar(),
            circuit.d1_bar(),
            circuit.alpha(),
            scheme,
            switch_over,
        )
    }

    /// The same module with its kink smoothed over a width `eps` (for the optimiser only).
    pub fn smoothed(mut self, eps: f64) -> Self {
        self.smoothing = eps.max(0.0);
        self
    }

    /// The same module with the right-sided derivatives at its kink (see
    /// [`DampingModule::right_derivatives_at_kink`]); away from the kink nothing changes.
    pub fn with_right_derivatives(mut self) -> Self {
        self.right_derivatives_at_kink = true;
        self
    }

    /// Where `d(u)` has a kink: `u_r` for the exact (unsmoothed) hybrid scheme, unless its
    /// two slopes `d2_bar/u_r` and `alpha·d3_bar/(1 − u_r)` agree to round-off (as with
    /// [`SwitchOver::Linear`]); otherwise `d` is smooth in `u` and this is `None`.
    pub fn damping_kink(&self) -> Option<f64> {
        if self.scheme != Scheme::Hybrid || self.smoothing > 0.0 {
            return None;
        }
        let left = self.d2_bar / self.u_r;
        let right = self.alpha * self.d3_bar / (1.0 - self.u_r);
        ((left - right).abs() > 1e-12 * left.max(right)).then_some(self.u_r)
    }

    /// Where `P0(u)` has a kink: `u_r` for the exact hybrid scheme (its maximum, with slopes
    /// of opposite sign), unless nothing is harvested (`alpha·d2_bar = 0`).
    pub fn rege_kink(&self) -> Option<f64> {
        (self.scheme == Scheme::Hybrid && self.smoothing == 0.0 && self.alpha * self.d2_bar > 0.0)
            .then_some(self.u_r)
    }

    /// `d′_right(u) / d′_left(u)`, the ratio of the one-sided slopes of `d` at `u` (1 off
    /// the kink), or `None` where the left slope is zero or not finite.
    ///
    /// Why: a model in which `u` enters only through `d(u)`, held over the interval, has
    /// `∂x⁺/∂u = (∂x⁺/∂d)·d′(u)`, so its right-sided column is the left one times this.
    #[inline]
    pub fn kink_slope_ratio(&self, u: f64) -> Option<f64> {
        let left = self.coefficients(u).d_u;
        let right = self.with_right_derivatives().coefficients(u).d_u;
        (left != 0.0 && left.is_finite() && right.is_finite()).then(|| right / left)
    }

    pub fn d1_bar(&self) -> f64 {
        self.d3_bar
    }

    /// The damping of the hybrid module at `u = 1`: `d2_bar + alpha·d3_bar`.
    /// It equals `d3_bar` when the bounds come from one circuit (`d2 = (1 − alpha)·d3`).
    pub fn hybrid_max_damping(&self) -> f64 {
        self.d2_bar + self.alpha * self.d3_bar
    }

    /// The damping range this module can realise, `[0, d_max]`.
    pub fn max_damping(&self) -> f64 {
        match self.scheme {
            Scheme::Dynamic => self.d3_bar,
            Scheme::Regenerative => self.d2_bar,
            Scheme::Hybrid => self.hybrid_max_damping(),
            Scheme::Fixed { d } => d,
        }
    }

    /// The hybrid command that realises damping `d` (inverse of the hybrid `d(u)`).
    pub fn hybrid_command_for(&self, d: f64) -> f64 {
        let d = d.clamp(0.0, self.hybrid_max_damping());
        if d <= self.d2_bar {
            self.u_r * d / self.d2_bar
        } else {
            self.u_r + (1.0 - self.u_r) * (d - self.d2_bar) / (self.alpha * self.d3_bar)
        }
    }

    /// Duty cycles of the load switch (`D_r`) and the short switch (`D_d`) for command `u`.
    pub fn duty_cycles(&self, u: f64) -> DutyCycles {
        let u = u.clamp(0.0, 1.0);
        let hybrid = |u: f64| {
            let (d_r, d_d) = self.hybrid_duties(u, 0.0, false);
            // `(1 − u_r)·1/(1 − u_r)` can round to 1 + ε: a duty cycle is a fraction of time.
            DutyCycles {
                d_r: d_r[0].clamp(0.0, 1.0),
                d_d: d_d[0].clamp(0.0, 1.0),
            }
        };
        match self.scheme {
            Scheme::Dynamic => DutyCycles { d_r: 0.0, d_d: u },
            Scheme::Regenerative => DutyCycles { d_r: u, d_d: 0.0 },
            Scheme::Hybrid => hybrid(u),
            Scheme::Fixed { d } => hybrid(self.hybrid_command_for(d)),
        }
    }

    /// Hybrid duty cycles (eq. D1D2) as `[value, d/du, d²/du²]`, optionally smoothed.
    ///
    /// With `z = u − u_r` and `ramp(z) = max(z, 0)`: `D_r = (u − ramp(z))/u_r`,
    /// `D_d = ramp(z)/(1 − u_r)`. Smoothing replaces `ramp` by `(z + √(z² + ε²))/2`.
    /// At `z = 0` the exact ramp's derivative is the left one (0), or the right one (1)
    /// with `right`.
    #[inline]
    fn hybrid_duties(&self, u: f64, eps: f64, right: bool) -> ([f64; 3], [f64; 3]) {
        let z = u - self.u_r;
        let ramp = if eps > 0.0 {
            let s = (z * z + eps * eps).sqrt();
            [
                0.5 * (z + s),
                0.5 * (1.0 + z / s),
                0.5 * eps * eps / (s * s * s),
            ]
        } else if z > 0.0 || (right && z == 0.0) {
            [z, 1.0, 0.0]
        } else {
            [0.0, 0.0, 0.0]
        };
        let d_r = [
            (u - ramp[0]) / self.u_r,
            (1.0 - ramp[1]) / self.u_r,
            -ramp[2] / self.u_r,
        ];
        let k = 1.0 / (1.0 - self.u_r);
        let d_d = [ramp[0] * k, ramp[1] * k, ramp[2] * k];
        (d_r, d_d)
    }

    /// The duty cycles `D_r` (load) and `D_d` (short) at command `u`, each as
    /// `[value, d/du, d²/du²]`, smoothed and one-sided at the kink as
    /// [`DampingModule::coefficients`] is (the storage law of MODEL.md §9 needs them apart:
    /// the load conducts for `D_r − D_d` of the time, the short for `D_d`).
    #[inline]
    pub fn duty_derivatives(&self, u: f64) -> ([f64; 3], [f64; 3]) {
        let inside = (0.0..=1.0).contains(&u);
        let u = u.clamp(0.0, 1.0);
        let g = if inside { 1.0 } else { 0.0 };
        let (d_r, d_d) = match self.scheme {
            Scheme::Dynamic => ([0.0; 3], [u, 1.0, 0.0]),
            Scheme::Regenerative => ([u, 1.0, 0.0], [0.0; 3]),
            Scheme::Hybrid => self.hybrid_duties(u, self.smoothing, self.right_derivatives_at_kink),
            Scheme::Fixed { d } => {
                let (r, s) = self.hybrid_duties(self.hybrid_command_for(d), 0.0, false);
                return ([r[0], 0.0, 0.0], [s[0], 0.0, 0.0]);
            }
        };
        (
            [d_r[0], g * d_r[1], g * d_r[2]],
            [d_d[0], g * d_d[1], g * d_d[2]],
        )
    }

    /// Damping and regeneration coefficients at command `u` (saturated to `[0, 1]`,
    /// as a PWM duty cycle saturates; outside the range the derivatives are zero).
    #[inline]
    pub fn coefficients(&self, u: f64) -> Coefficients {
        let inside = (0.0..=1.0).contains(&u);
        let u = u.clamp(0.0, 1.0);
        let g = if inside { 1.0 } else { 0.0 };
        match self.scheme {
            Scheme::Dynamic => Coefficients {
                d: self.d3_bar * u,
                d_u: g * self.d3_bar,
                ..Default::default()
            },
            Scheme::Regenerative => Coefficients {
                d: self.d2_bar * u,
                d_u: g * self.d2_bar,
                p0: self.alpha * self.d2_bar * u,
                p0_u: g * self.alpha * self.d2_bar,
                ..Default::default()
            },
            Scheme::Hybrid => {
                let (d_r, d_d) =
                    self.hybrid_duties(u, self.smoothing, self.right_derivatives_at_kink);
                let (a, b) = (self.d2_bar, self.alpha * self.d3_bar);
                let c = self.alpha * self.d2_bar;
                Coefficients {
                    d: a * d_r[0] + b * d_d[0],
                    d_u: g * (a * d_r[1] + b * d_d[1]),
                    d_uu: g * (a * d_r[2] + b * d_d[2]),
                    p0: c * (d_r[0] - d_d[0]),
                    p0_u: g * c * (d_r[1] - d_d[1]),
                    p0_uu: g * c * (d_r[2] - d_d[2]),
                }
            }
            Scheme::Fixed { d } => {
                let (d_r, d_d) = self.hybrid_duties(self.hybrid_command_for(d), 0.0, false);
                Coefficients {
                    d,
                    p0: self.alpha * self.d2_bar * (d_r[0] - d_d[0]),
                    ..Default::default()
                }
            }
        }
    }

    /// Regeneration power `P_rege = P0(u)·q̇²` and its derivatives.
    #[inline]
    pub fn rege_power(&self, u: f64, qdot: f64) -> PowerTerm {
        Self::quadratic_in_speed(self.coefficients(u), qdot, |c| (c.p0, c.p0_u, c.p0_uu))
    }

    /// Mechanical power absorbed by the damper, `d(u)·q̇²`, and its derivatives.
    pub fn damping_power(&self, u: f64, qdot: f64) -> PowerTerm {
        Self::quadratic_in_speed(self.coefficients(u), qdot, |c| (c.d, c.d_u, c.d_uu))
    }

    #[inline]
    fn quadratic_in_speed(
        c: Coefficients,
        qdot: f64,
        pick: impl Fn(&Coefficients) -> (f64, f64, f64),
    ) -> PowerTerm {
        let (v, v_u, v_uu) = pick(&c);
        let w = qdot * qdot;
        PowerTerm {
            value: v * w,
            d_u: v_u * w,
            d_qdot: 2.0 * v * qdot,
            d_uu: v_uu * w,
            d_uqdot: 2.0 * v_u * qdot,
            d_qdotqdot: 2.0 * v,
        }
    }
}

#[cfg(test)]
mod tests;
