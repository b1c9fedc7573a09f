//! Open-loop simulation of a control sequence: the states on the control grid and the
//! energies accumulated by the integrator's quadrature.

use nalgebra::SVector;

use crate::error::{RegenError, Result};
use crate::integrator::Rk4;
use crate::models::EnergyFlows;

/// A simulated trajectory on the control grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory<const NX: usize, const NU: usize, const NQ: usize> {
    /// `x_0 … x_N`.
    pub states: Vec<SVector<f64, NX>>,
    /// `u_0 … u_{N−1}`.
    pub controls: Vec<SVector<f64, NU>>,
    /// Cumulative energies `∫_0^{t_k} P dt`, `k = 0 … N` (the first is zero).
    pub energies: Vec<SVector<f64, NQ>>,
    pub dt: f64,
}

impl<const NX: usize, const NU: usize, const NQ: usize> Trajectory<NX, NU, NQ> {
    pub fn len(&self) -> usize {
        self.controls.len()
    }

    pub fn is_empty(&self) -> bool {
        self.controls.is_empty()
    }

    /// Energies accumulated over the whole trajectory.
    pub fn total_energy(&self) -> SVector<f64, NQ> {
        *self
            .energies
            .last()
            .expect("a trajectory has at least its initial point")
    }

    pub fn final_state(&self) -> SVector<f64, NX> {
        *self
            .states
            .last()
            .expect("a trajectory has at least its initial point")
    }
}

/// Simulate `controls` from `x0` with the given integrator.
/// Fails with `NonFinite` if the state leaves the finite numbers.
pub fn simulate<M, const NX: usize, const NU: usize, const NQ: usize>(
    model: &M,
    rk4: &Rk4,
    x0: &SVector<f64, NX>,
    controls: &[SVector<f64, NU>],
) -> Result<Trajectory<NX, NU, NQ>>
where
    M: EnergyFlows<NX, NU, NQ>,
{
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(RegenError::NonFinite("initial state".into()));
    }
    if let Some(k) = controls
        .iter()
        .position(|u| u.iter().any(|v| !v.is_finite()))
    {
        return Err(RegenError::NonFinite(format!("control at step {k}")));
    }
    let mut states = Vec::with_capacity(controls.len() + 1);
    let mut energies = Vec::with_capacity(controls.len() + 1);
    states.push(*x0);
    energies.push(SVector::<f64, NQ>::zeros());
    let mut x = *x0;
    let mut e = SVector::<f64, NQ>::zeros();
    for (k, u) in controls.iter().enumerate() {
        let (xn, de) = rk4.step_with_energy(model, &x, u);
        if xn.iter().chain(de.iter()).any(|v| !v.is_finite()) {
            return Err(RegenError::NonFinite(format!("state after step {k}")));
        }
        x = xn;
        e += de;
        states.push(x);
        energies.push(e);
    }
    Ok(Trajectory {
        states,
        controls: controls.to_vec(),
        energies,
        dt: rk4.dt,
    })
}

/// Simulate `steps` intervals from `x0` under a policy `u_k = policy(k, x_k)` (feedback
/// execution); the controls actually applied are recorded in the trajectory.
pub fn simulate_policy<M, const NX: usize, const NU: usize, const NQ: usize>(
    model: &M,
    rk4: &Rk4,
    x0: &SVector<f64, NX>,
    steps: usize,
    mut policy: impl FnMut(usize, &SVector<f64, NX>) -> SVector<f64, NU>,
) -> Result<Trajectory<NX, NU, NQ>>
where
    M: EnergyFlows<NX, NU, NQ>,
{
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(RegenError::NonFinite("initial state".into()));
    }
    let mut states = Vec::with_capacity(steps + 1);
    let mut controls = Vec::with_capacity(steps);
    let mut energies = Vec::with_capacity(steps + 1);
    states.push(*x0);
    energies.push(SVector::<f64, NQ>::zeros());
    let mut x = *x0;
    let mut e = SVector::<f64, NQ>::zeros();
    for k in 0..steps {
        let u = policy(k, &x);
        let (xn, de) = rk4.step_with_energy(model, &x, &u);
        if u.iter()
            .chain(xn.iter())
            .chain(de.iter())
            .any(|v| !v.is_finite())
        {
            return Err(RegenError::NonFinite(format!("state after step {k}")));
        }
        x = xn;
        e += de;
        states.push(x);
        controls.push(u);
        energies.push(e);
    }
    Ok(Trajectory {
        states,
        controls,
        energies,
        dt: rk4.dt,
    })
}

/// The control applied at grid point `k` (the last point reuses the last control, as a
/// zero-order hold that is still engaged at the end of the horizon).
pub fn control_at<const NU: usize>(controls: &[SVector<f64, NU>], k: usize) -> SVector<f64, NU> {
    controls[k.min(controls.len().saturating_sub(1))]
}
