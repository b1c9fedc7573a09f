//! The simulated circuit-test rig (docs/MODEL.md §2, paper §III-D, Fig. `circuit_exp_result`).
//!
//! Two identical DC motors (`k_t`, `R_m`, gearheads `n_d`) are coupled 1:1 at their gearhead
//! outputs. The driver is held at `V_bb`; the damper is wired to the hybrid damping module,
//! whose two switches are driven by PWM at `f` (both signals start each period together).
//! The state is `x = (i1, i2, ω)` (driver current, damper current, output-shaft speed):
//!
//! ```text
//!   L di1/dt = V_bb − R_m i1 − n_d k_t ω
//!   J dω/dt  = n_d k_t i1 − n_d k_t i2 − b ω,        J = 2 n_d² J_rotor + J_gear
//!   damper, e = n_d k_t ω:
//!     load         L di2/dt = e − (R_m + R_l) i2                 i_r = i2
//!     short        L di2/dt = e − R_m i2                         i_r = 0
//!     commutation  L di2/dt = e − (R_m + R_l) i2 − V_c           i_r = i2   (until i2 = 0)
//!     open         i2 = 0                                        i_r = 0
//! ```
//!
//! Switching: in the regenerative region (`u ≤ u_r`, `D_d = 0`) the load switch is on for
//! `D_r·T` and off for the rest of the period; in the hybrid region the load switch is always
//! on and the short switch is on for the first `D_d·T` of each period.
//!
//! **Commutation path.** An inductive current cannot stop when the load switch opens. Each
//! switch of the paper's circuit is a pair of back-to-back MOSFETs (IRF520), so when the pair
//! is off the current commutates through the body diode of one MOSFET and the blocking
//! (avalanche) path of the other, still in series with the store: it keeps flowing into the
//! store (it is counted as load current `i_r`) against the voltage
//! `V_c = diode_drop + blocking_voltage` until it reaches zero. After that the circuit is
//! open, and zero current stays zero: the load resistor stands in for a store whose voltage
//! blocks conduction from zero current (with the default `V_c` this also holds physically,
//! since the EMF never exceeds `V_bb = 10 V ≪ V_c`). Setting `blocking_voltage = 0` gives the
//! plain body-diode equation `L di2/dt = e − (R_m + R_l) i2 − V_diode`; with a diode drop
//! below the EMF that current never decays, so the load switch can no longer interrupt it
//! and the regenerative region loses its modulation — a consequence of that model, kept
//! available as an option. The energy `V_c·i_r` spent in the commutation path is reported
//! separately from the load power. The rig is driven forward (`V_bb > 0`), so `ω > 0` and
//! `i2 ≥ 0`; the four-switch bridge makes reverse driving its mirror image.
//!
//! **Integration.** Every topology is a linear ODE `ẋ = A x + c`. Its monomials up to degree 2,
//! `m = (x_i x_j, x_i, 1)` (10 of them), obey a linear ODE `ṁ = N m` as well, so one matrix
//! exponential `exp([[N, I], [0, 0]]·h)` gives, exactly, the propagator over a sub-step `h`
//! *and* the integrals of every current, speed and square over it (the time averages a
//! multimeter reads, the mean load power `⟨i_r² R_l⟩` and the energy balance). These are
//! precomputed per topology and sub-step length (the scheme is exact and unconditionally
//! stable for any inductance, including the stiff limit `L → 0`). The diode-commutation zero
//! crossing is located by a dyadic bisection on the exact solution with cached propagators
//! of lengths `r/2^k` (the commutation and open propagators of the same lengths reassemble
//! the rest of the off interval exactly), to `r·2^-32`.
//!
//! **Readings.** After settling, each repetition reads one consecutive window of whole PWM
//! periods: the time averages of `i1`, `i2`, `i_r` with seeded Gaussian reading noise
//! `σ = noise_rel·|reading| + noise_abs`, plus the noise-free mean load power and mean speed.
//! Estimators as the paper (§III-D): `ω̂ = (V_bb − I1 R_m)/(n_d k_t)`,
//! `d̂ = n_d² k_t² I2/(V_bb − I1 R_m)`, `P̂0 = n_d² k_t² I_r² R_l/(V_bb − I1 R_m)²`, and
//! `P0_true = ⟨i_r² R_l⟩/⟨ω⟩²`. Note that `P̂0` squares an averaged current: under ideal
//! switching it is `alpha·d2_bar·D_r²` (regenerative region) and `alpha·d2_bar·(1 − D_d)²`
//! (hybrid region), not the theory `alpha·d2_bar·(D_r − D_d)`.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use rand::RngExt;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;

use crate::damping::{DampingModule, DutyCycles, MotorCircuit, Scheme, SwitchOver};
use crate::error::{
    RegenError, Result, check_finite, check_non_negative, check_positive, check_range,
};

type M10 = SMatrix<f64, 10, 10>;
type M20 = SMatrix<f64, 20, 20>;
type V10 = SVector<f64, 10>;

/// Index of the monomial `x_i x_j` in `m`.
const QIDX: [[usize; 3]; 3] = [[0, 1, 2], [1, 3, 4], [2, 4, 5]];
/// Index of the first linear monomial `x_0` in `m`.
const LIN: usize = 6;
/// Index of the constant monomial `1` in `m`.
const ONE: usize = 9;
/// Bisection depth of the commutation zero crossing (resolution `r·2^-32`).
const DYADIC_LEVELS: usize = 32;
/// State indices.
const I1: usize = 0;
const I2: usize = 1;
const W: usize = 2;

/// Parameters of the simulated test rig.
///
/// `Default` gives the paper's values where the paper states them (§III-D) and documented
/// assumptions elsewhere:
///
/// | field | default | source |
/// |---|---|---|
/// | `motor` | `k_t = 0.0212 Nm/A`, `R_m = 21.2 Ω`, `R_l = 25.3 Ω`, `n_d = 20` | paper §III-D |
/// | `v_bb` | 10 V | paper §III-D |
/// | `inductance` | 1 mH | **assumed**, typical of Maxon A-max 22 windings (terminal inductance ~1 mH) |
/// | `rotor_inertia` | 4 g·cm² = 4e-7 kg·m² | **assumed**, typical A-max 22 rotor inertia (~4 g·cm²) |
/// | `gear_inertia` | 0 | **assumed**: gearhead and coupling inertia neglected |
/// | `friction` | 1e-4 Nms/rad at the output shaft | **assumed**, a few % of the damper's range (`d2_bar = 3.9e-3`) |
/// | `pwm_hz` | 490 Hz | Arduino Mega 2560 default PWM frequency (docs/MODEL.md §2) |
/// | `switch_over` | `u_r = 0.5` | paper (eq. D1D2) |
/// | `diode_drop` | 1.0 V | **assumed**, IRF520 body-diode forward voltage (datasheet max 2.5 V) |
/// | `blocking_voltage` | 100 V | **assumed**: IRF520 `V_(BR)DSS` = 100 V, the voltage the off MOSFET of a back-to-back pair holds before it conducts |
/// | `settle_time` | 0.5 s | **assumed**: > 10 mechanical time constants (`J/(d + K²/R_m) ≈ 20–40 ms`) |
/// | `average_time` | 0.2 s per reading | **assumed** DMM averaging window (≈ 100 PWM periods) |
/// | `noise_rel`, `noise_abs` | 0.005, 1e-4 A | **assumed** 3½-digit DMM (Rapid DMM 318) DC-current accuracy class: 0.5 % of reading + 0.1 mA |
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigParams {
    /// Both motors (identical) and the load resistor; `n_d` is the gearhead ratio.
    pub motor: MotorCircuit,
    /// Driver supply voltage `V_bb`, V (must be > 0: the rig is driven forward).
    pub v_bb: f64,
    /// Terminal inductance `L` of each motor, H.
    pub inductance: f64,
    /// Rotor inertia of each motor, kg·m² (motor side; reflected as `n_d²·J_rotor`).
    pub rotor_inertia: f64,
    /// Extra inertia at the output shaft (gears, coupling), kg·m².
    pub gear_inertia: f64,
    /// Viscous friction `b` at the output shaft, Nms/rad.
    pub friction: f64,
    /// PWM frequency `f` of both switches, Hz.
    pub pwm_hz: f64,
    /// The hybrid module's switch-over point `u_r`.
    #[serde(rename = "u_r")]
    pub switch_over: SwitchOver,
    /// Forward drop of the body diode in the commutation path, V.
    pub diode_drop: f64,
    /// Voltage the off switch blocks before it conducts (avalanche of the back-to-back
    /// MOSFET), V. Adds to `diode_drop` in the commutation path; 0 gives the plain
    /// body-diode model (see the module documentation).
    pub blocking_voltage: f64,
    /// Time simulated before the first reading, s.
    pub settle_time: f64,
    /// Averaging window of one reading, s (rounded to whole PWM periods, at least one).
    pub average_time: f64,
    /// Relative reading noise (standard deviation per unit reading).
    pub noise_rel: f64,
    /// Absolute reading noise, A.
    pub noise_abs: f64,
}

impl RigParams {
    pub fn validate(&self) -> Result<()> {
        self.motor.validate()?;
        check_positive("v_bb", self.v_bb)?;
        check_positive("inductance", self.inductance)?;
        check_positive("rotor_inertia", self.rotor_inertia)?;
        check_non_negative("gear_inertia", self.gear_inertia)?;
        check_non_negative("friction", self.friction)?;
        check_positive("pwm_hz", self.pwm_hz)?;
        check_non_negative("diode_drop", self.diode_drop)?;
        check_non_negative("blocking_voltage", self.blocking_voltage)?;
        check_positive("average_time", self.average_time)?;
        check_non_negative("noise_rel", self.noise_rel)?;
        check_non_negative("noise_abs", self.noise_abs)?;
        // Ranges in which the rig is a rig: beyond them the switched circuit's time
        // constants leave what double precision and a finite run can resolve.
        check_range("pwm_hz", self.pwm_hz, 1.0, 1.0e6)?;
        check_range("inductance", self.inductance, 1.0e-9, 10.0)?;
        check_range("rotor_inertia", self.rotor_inertia, 1.0e-12, 1.0)?;
        check_range("settle_time", self.settle_time, 0.0, 100.0)?;
        check_range("average_time", self.average_time, 1.0e-6, 100.0)?;
        check_range("noise_rel", self.noise_rel, 0.0, 1.0)?;
        check_range("noise_abs", self.noise_abs, 0.0, 1.0)?;
        check_range("v_bb", self.v_bb, 1.0e-3, 1.0e3)?;
        // Guard against runs that would never finish (more than 1e9 PWM periods).
        let periods = (self.settle_time + self.average_time) * self.pwm_hz;
        if periods.is_nan() || periods > 1.0e9 {
            return Err(RegenError::InvalidParameter {
                name: "pwm_hz".into(),
                value: self.pwm_hz,
                reason: format!(
                    "(settle_time + average_time)·pwm_hz = {periods:e} PWM periods is too many"
                ),
            });
        }
        self.module().map(|_| ())
    }

    /// The hybrid module this rig's damper realises.
    pub fn module(&self) -> Result<DampingModule> {
        DampingModule::from_circuit(&self.motor, Scheme::Hybrid, self.switch_over)
    }

    /// Inertia of the shared mechanics at the output shaft, `2 n_d² J_rotor + J_gear`.
    pub fn total_inertia(&self) -> f64 {
        2.0 * self.motor.n_d * self.motor.n_d * self.rotor_inertia + self.gear_inertia
    }

    /// The voltage opposing the current in the commutation path, `diode_drop + blocking_voltage`.
    pub fn commutation_voltage(&self) -> f64 {
        self.diode_drop + self.blocking_voltage
    }

    fn emf_constant(&self) -> f64 {
        self.motor.n_d * self.motor.k_t
    }
}

/// Exact time averages over one reading window (whole PWM periods).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WindowAverages {
    /// Window length, s.
    pub duration: f64,
    /// `⟨i1⟩`, `⟨i2⟩`, `⟨i_r⟩`, A.
    pub i1: f64,
    pub i2: f64,
    pub i_r: f64,
    /// `⟨i1²⟩`, `⟨i2²⟩`, A².
    pub i1_sq: f64,
    pub i2_sq: f64,
    /// `⟨ω⟩` (rad/s) and `⟨ω²⟩`.
    pub omega: f64,
    pub omega_sq: f64,
    /// Mean load power `⟨i_r² R_l⟩`, W.
    pub load_power: f64,
    /// Mean power spent in the commutation path, `V_c·⟨i_r⟩_commutation`, W.
    pub commutation_loss: f64,
    /// Stored energy `½L(i1² + i2²) + ½Jω²` at the start and end of the window, J.
    pub stored_energy_start: f64,
    pub stored_energy_end: f64,
}

/// Noise-free result of [`simulate_rig`].
#[derive(Debug, Clone, PartialEq)]
pub struct RigTrace {
    pub u: f64,
    pub duty: DutyCycles,
    /// PWM periods simulated before the first window and per window.
    pub settle_periods: usize,
    pub window_periods: usize,
    /// One entry per consecutive reading window.
    pub windows: Vec<WindowAverages>,
    /// `(i1, i2, ω)` at the end of the last window.
    pub final_state: [f64; 3],
}

/// One command of the circuit test: duty cycles, theory and the per-repetition estimates.
#[derive(Debug, Clone, PartialEq)]
pub struct CircuitReading {
    pub u: f64,
    pub d_r: f64,
    pub d_d: f64,
    /// Theory `d(u)` and `P0(u)` of the hybrid module (the paper's red line).
    pub d_theory: f64,
    pub p0_theory: f64,
    /// `d̂` from the noisy readings, one per repetition.
    pub d_hat: Vec<f64>,
    /// `P̂0` from the noisy readings, one per repetition.
    pub p0_hat: Vec<f64>,
    /// `⟨i_r² R_l⟩/⟨ω⟩²`, noise-free, one per repetition.
    pub p0_true: Vec<f64>,
    /// True mean speed `⟨ω⟩`, rad/s, one per repetition.
    pub omega: Vec<f64>,
    /// Estimated speed `ω̂ = (V_bb − I1 R_m)/(n_d k_t)`, one per repetition.
    pub omega_hat: Vec<f64>,
    /// Noisy current readings `(I1, I2, I_r)`, A, one per repetition.
    pub currents: Vec<[f64; 3]>,
}

/// Mean and sample standard deviation (0 for fewer than two values).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (mean, 0.0);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

impl CircuitReading {
    pub fn d_hat_mean_std(&self) -> (f64, f64) {
        mean_std(&self.d_hat)
    }
    pub fn p0_hat_mean_std(&self) -> (f64, f64) {
        mean_std(&self.p0_hat)
    }
    pub fn p0_true_mean_std(&self) -> (f64, f64) {
        mean_std(&self.p0_true)
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Topology {
    Load,
    Short,
    Commutation,
    Open,
}

/// Exact propagator and integrals of the monomials over one sub-step.
#[derive(Debug, Clone)]
struct Segment {
    topology: Topology,
    /// `m(h) = p·m(0)`.
    p: M10,
    /// `∫₀ʰ m dt = q·m(0)`.
    q: M10,
}

/// Integrals of the monomials, split by where the damper current goes.
#[derive(Debug, Clone, Copy, Default)]
struct Integrals {
    time: f64,
    all: V10,
    /// Over load and commutation (the current through the store).
    store: V10,
    /// Over commutation only.
    commutation: V10,
}

fn monomials(x: &[f64; 3]) -> V10 {
    let mut m = V10::zeros();
    for i in 0..3 {
        for j in i..3 {
            m[QIDX[i][j]] = x[i] * x[j];
        }
        m[LIN + i] = x[i];
    }
    m[ONE] = 1.0;
    m
}

impl Segment {
    /// The exact sub-step of length `h` of `ẋ = A x + c`.
    fn new(topology: Topology, a: &Matrix3<f64>, c: &Vector3<f64>, h: f64) -> Self {
        let mut n = M10::zeros();
        for i in 0..3 {
            for j in i..3 {
                let r = QIDX[i][j];
                for k in 0..3 {
                    n[(r, QIDX[k][j])] += a[(i, k)];
                    n[(r, QIDX[i][k])] += a[(j, k)];
                }
                n[(r, LIN + j)] += c[i];
                n[(r, LIN + i)] += c[j];
            }
            for k in 0..3 {
                n[(LIN + i, LIN + k)] = a[(i, k)];
            }
            n[(LIN + i, ONE)] = c[i];
        }
        let mut g = M20::zeros();
        g.fixed_view_mut::<10, 10>(0, 0).copy_from(&(n * h));
        g.fixed_view_mut::<10, 10>(0, 10)
            .copy_from(&(M10::identity() * h));
        let e = g.exp();
        Self {
            topology,
            p: e.fixed_view::<10, 10>(0, 0).into_owned(),
            q: e.fixed_view::<10, 10>(0, 10).into_owned(),
        }
    }

    /// The state after this sub-step (only the linear rows of the propagator).
    fn state_after(&self, x: &[f64; 3]) -> [f64; 3] {
        let mut out = [0.0; 3];
        for (i, o) in out.iter_mut().enumerate() {
            let row = LIN + i;
            let mut s = self.p[(row, ONE)];
            for k in 0..3 {
                s += self.p[(row, LIN + k)] * x[k];
            }
            *o = s;
        }
        out
    }

    fn advance(&self, x: &mut [f64; 3], h: f64, acc: &mut Integrals) {
        let m0 = monomials(x);
        let int = self.q * m0;
        acc.time += h;
        acc.all += int;
        match self.topology {
            Topology::Load => acc.store += int,
            Topology::Commutation => {
                acc.store += int;
                acc.commutation += int;
            }
            Topology::Short | Topology::Open => {}
        }
        *x = self.state_after(x);
        if self.topology == Topology::Open {
            x[I2] = 0.0;
        }
    }
}

/// The off phase of the load switch in the regenerative region: commutation, then open.
#[derive(Debug, Clone)]
struct OffPhase {
    r: f64,
    comm_full: Segment,
    open_full: Segment,
    /// Lengths `r/2^(k+1)`, `k = 0..DYADIC_LEVELS`.
    comm_dyadic: Vec<Segment>,
    open_dyadic: Vec<Segment>,
}

/// One plan per command and simulation, so the size of its variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum PeriodPlan {
    /// Load for `D_r·T`, then the off phase (either may be absent).
    Regenerative {
        load: Option<(Segment, f64)>,
        off: Option<OffPhase>,
    },
    /// Short for `D_d·T`, then load (either may be absent).
    Hybrid {
        short: Option<(Segment, f64)>,
        load: Option<(Segment, f64)>,
    },
}

/// The rig at one command, with its cached propagators.
#[derive(Debug, Clone)]
struct Rig {
    l: f64,
    j: f64,
    plan: PeriodPlan,
    period: f64,
}

impl Rig {
    fn new(params: &RigParams, duty: DutyCycles) -> Self {
        let m = &params.motor;
        let (l, jm, b, k) = (
            params.inductance,
            params.total_inertia(),
            params.friction,
            params.emf_constant(),
        );
        let r_load = m.r_m + m.r_l;
        let system = |topology: Topology| {
            let mut a = Matrix3::zeros();
            let mut c = Vector3::zeros();
            a[(I1, I1)] = -m.r_m / l;
            a[(I1, W)] = -k / l;
            c[I1] = params.v_bb / l;
            a[(W, I1)] = k / jm;
            a[(W, I2)] = -k / jm;
            a[(W, W)] = -b / jm;
            match topology {
                Topology::Load => {
                    a[(I2, I2)] = -r_load / l;
                    a[(I2, W)] = k / l;
                }
                Topology::Short => {
                    a[(I2, I2)] = -m.r_m / l;
                    a[(I2, W)] = k / l;
                }
                Topology::Commutation => {
                    a[(I2, I2)] = -r_load / l;
                    a[(I2, W)] = k / l;
                    c[I2] = -params.commutation_voltage() / l;
                }
                Topology::Open => {
                    a[(W, I2)] = 0.0;
                }
            }
            (a, c)
        };
        let seg = |topology: Topology, h: f64| {
            let (a, c) = system(topology);
            Segment::new(topology, &a, &c, h)
        };
        // Each level by its own exponential: building them by repeated squaring from the
        // finest one amplifies rounding by 2^32 (a 2e-5 error in the energy balance).
        let dyadic = |topology: Topology, r: f64| {
            (1..=DYADIC_LEVELS)
                .map(|k| seg(topology, r / 2f64.powi(k as i32)))
                .collect::<Vec<_>>()
        };
        let period = 1.0 / params.pwm_hz;
        let part = |topology: Topology, frac: f64| {
            (frac > 0.0).then(|| (seg(topology, frac * period), frac * period))
        };
        let plan = if duty.d_d > 0.0 {
            PeriodPlan::Hybrid {
                short: part(Topology::Short, duty.d_d),
                load: part(Topology::Load, 1.0 - duty.d_d),
            }
        } else {
            let r = (1.0 - duty.d_r) * period;
            let off = (r > 0.0).then(|| OffPhase {
                r,
                comm_full: seg(Topology::Commutation, r),
                open_full: seg(Topology::Open, r),
                comm_dyadic: dyadic(Topology::Commutation, r),
                open_dyadic: dyadic(Topology::Open, r),
            });
            PeriodPlan::Regenerative {
                load: part(Topology::Load, duty.d_r),
                off,
            }
        };
        Self {
            l,
            j: jm,
            plan,
            period,
        }
    }

    fn stored_energy(&self, x: &[f64; 3]) -> f64 {
        0.5 * self.l * (x[I1] * x[I1] + x[I2] * x[I2]) + 0.5 * self.j * x[W] * x[W]
    }

    fn run_period(&self, x: &mut [f64; 3], acc: &mut Integrals) {
        match &self.plan {
            PeriodPlan::Hybrid { short, load } => {
                for (s, h) in [short, load].into_iter().flatten() {
                    s.advance(x, *h, acc);
                }
            }
            PeriodPlan::Regenerative { load, off } => {
                if let Some((s, h)) = load {
                    s.advance(x, *h, acc);
                }
                if let Some(off) = off {
                    Self::run_off(off, x, acc);
                }
            }
        }
    }

    /// Commutation until the current reaches zero (located by dyadic bisection on the exact
    /// solution), then open for the rest of the off interval.
    fn run_off(off: &OffPhase, x: &mut [f64; 3], acc: &mut Integrals) {
        if x[I2] <= 0.0 {
            x[I2] = 0.0;
            off.open_full.advance(x, off.r, acc);
            return;
        }
        if off.comm_full.state_after(x)[I2] > 0.0 {
            off.comm_full.advance(x, off.r, acc);
            return;
        }
        let mut rejected = [false; DYADIC_LEVELS];
        let mut h = off.r;
        for (k, seg) in off.comm_dyadic.iter().enumerate() {
            h *= 0.5;
            if seg.state_after(x)[I2] > 0.0 {
                seg.advance(x, h, acc);
            } else {
                rejected[k] = true;
            }
        }
        // The crossing lies within the last (finest) step: the current is zero from here on.
        x[I2] = 0.0;
        let mut h = off.r;
        for (k, seg) in off.open_dyadic.iter().enumerate() {
            h *= 0.5;
            if rejected[k] {
                seg.advance(x, h, acc);
            }
        }
        off.open_dyadic[DYADIC_LEVELS - 1].advance(x, h, acc);
    }
}

fn check_command(u: f64) -> Result<()> {
    check_range("u", u, 0.0, 1.0)
}

/// Simulate the rig at command `u`: settle for `settle_time`, then read `windows`
/// consecutive windows of `average_time` each (whole PWM periods), noise-free.
///
/// Initial state: the driver current and speed of the theory's steady state (the damper
/// taking `d(u)`), `i2 = 0`, at the start of a PWM period; the settling run removes the
/// transient.
pub fn simulate_rig(params: &RigParams, u: f64, windows: usize) -> Result<RigTrace> {
    params.validate()?;
    check_command(u)?;
    let module = params.module()?;
    let duty = module.duty_cycles(u);
    let rig = Rig::new(params, duty);
    let m = &params.motor;
    let k = params.emf_constant();
    let d = module.coefficients(u).d;
    let omega0 = k * params.v_bb / m.r_m / (k * k / m.r_m + params.friction + d);
    let mut x = [(params.v_bb - k * omega0) / m.r_m, 0.0, omega0];

    let settle_periods = (params.settle_time * params.pwm_hz).ceil() as usize;
    let window_periods = ((params.average_time * params.pwm_hz).round() as usize).max(1);
    let mut scratch = Integrals::default();
    for _ in 0..settle_periods {
        rig.run_period(&mut x, &mut scratch);
    }
    let v_c = params.commutation_voltage();
    let mut out = Vec::with_capacity(windows);
    for _ in 0..windows {
        let e0 = rig.stored_energy(&x);
        let mut acc = Integrals::default();
        for _ in 0..window_periods {
            rig.run_period(&mut x, &mut acc);
        }
        let t = window_periods as f64 * rig.period;
        let avg = |v: &V10, i: usize| v[i] / t;
        let w = WindowAverages {
            duration: t,
            i1: avg(&acc.all, LIN + I1),
            i2: avg(&acc.all, LIN + I2),
            i_r: avg(&acc.store, LIN + I2),
            i1_sq: avg(&acc.all, QIDX[I1][I1]),
            i2_sq: avg(&acc.all, QIDX[I2][I2]),
            omega: avg(&acc.all, LIN + W),
            omega_sq: avg(&acc.all, QIDX[W][W]),
            load_power: avg(&acc.store, QIDX[I2][I2]) * m.r_l,
            commutation_loss: v_c * avg(&acc.commutation, LIN + I2),
            stored_energy_start: e0,
            stored_energy_end: rig.stored_energy(&x),
        };
        let finite = [
            w.i1,
            w.i2,
            w.i_r,
            w.i1_sq,
            w.i2_sq,
            w.omega,
            w.omega_sq,
            w.load_power,
            w.commutation_loss,
        ]
        .iter()
        .all(|v| v.is_finite());
        if !finite {
            return Err(RegenError::NonFinite(format!(
                "circuit rig at u = {u}: {w:?}"
            )));
        }
        out.push(w);
    }
    Ok(RigTrace {
        u,
        duty,
        settle_periods,
        window_periods,
        windows: out,
        final_state: x,
    })
}

/// Random stream of repetition `rep` at command index `ui`: independent of thread count.
fn reading_rng(seed: u64, ui: usize, rep: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(((ui as u64) << 32) | rep as u64);
    rng
}

/// The circuit test: for each command, simulate the rig, read `reps` consecutive windows
/// with seeded multimeter noise and apply the paper's estimators. Commands run in parallel
/// (rayon); the results do not depend on the thread count.
pub fn run_circuit_test(
    params: &RigParams,
    commands: &[f64],
    reps: usize,
    seed: u64,
) -> Result<Vec<CircuitReading>> {
    run_circuit_test_controlled(params, commands, reps, seed, None)
}

/// [`run_circuit_test`] with progress (commands done) and a stop request, honoured
/// between commands.
pub fn run_circuit_test_controlled(
    params: &RigParams,
    commands: &[f64],
    reps: usize,
    seed: u64,
    control: Option<&crate::control::RunControl>,
) -> Result<Vec<CircuitReading>> {
    use crate::control::RunControl;
    params.validate()?;
    if reps == 0 {
        return Err(RegenError::InvalidInput("reps must be at least 1".into()));
    }
    for &u in commands {
        check_command(u)?;
    }
    let module = params.module()?;
    let m = params.motor;
    let k = params.emf_constant();
    let (v, r_m, r_l) = (params.v_bb, m.r_m, m.r_l);
    commands
        .par_iter()
        .enumerate()
        .map(|(ui, &u)| {
            RunControl::check(control)?;
            let trace = simulate_rig(params, u, reps)?;
            let c = module.coefficients(u);
            let mut reading = CircuitReading {
                u,
                d_r: trace.duty.d_r,
                d_d: trace.duty.d_d,
                d_theory: c.d,
                p0_theory: c.p0,
                d_hat: Vec::with_capacity(reps),
                p0_hat: Vec::with_capacity(reps),
                p0_true: Vec::with_capacity(reps),
                omega: Vec::with_capacity(reps),
                omega_hat: Vec::with_capacity(reps),
                currents: Vec::with_capacity(reps),
            };
            for (rep, w) in trace.windows.iter().enumerate() {
                let mut rng = reading_rng(seed, ui, rep);
                let mut read = |x: f64| {
                    let z: f64 = rng.sample(StandardNormal);
                    x + (params.noise_rel * x.abs() + params.noise_abs) * z
                };
                let (i1, i2, i_r) = (read(w.i1), read(w.i2), read(w.i_r));
                let emf = v - i1 * r_m;
                reading.d_hat.push(k * k * i2 / emf);
                reading.p0_hat.push(k * k * i_r * i_r * r_l / (emf * emf));
                reading.p0_true.push(w.load_power / (w.omega * w.omega));
                reading.omega.push(w.omega);
                reading.omega_hat.push(emf / k);
                reading.currents.push([i1, i2, i_r]);
            }
            for (name, vals) in [
                ("d_hat", &reading.d_hat),
                ("p0_hat", &reading.p0_hat),
                ("p0_true", &reading.p0_true),
            ] {
                for &x in vals.iter() {
                    check_finite(name, x)
                        .map_err(|_| RegenError::NonFinite(format!("{name} at u = {u}")))?;
                }
            }
            RunControl::done(control);
            Ok(reading)
        })
        .collect()
}

/// The paper's sweep `u = 0, 0.1, …, 1`.
pub fn paper_commands() -> Vec<f64> {
    (0..=10).map(|i| i as f64 / 10.0).collect()
}

#[cfg(test)]
mod tests;
